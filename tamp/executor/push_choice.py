"""Which push to make: the one after which the footprint search finds the shortest order.

Pure geometry on the observed :class:`~tamp.scene.Scene`. Every push the planar prediction
vouches for (:func:`tamp.task.push.candidate_pushes`) is scored by the clearing search
(:func:`~tamp.executor.clearing.hand_clearing`) on the scene it predicts: the fewest picks
after which the object can be grasped. Pushes with no order are dropped; the rest are ranked low
pushes first (the finger meets the object just above the floor; carried over the objects it
meets it higher and tips most of them), then by that count, then by the shorter push, then by
the direction nearest the one to the base. When
no single push leaves an order, pushes are looked at two deep: the first pushes of the first
pairs after which an order exists are offered (the episode observes and chooses again after
the one it makes). The
episode plans them in turn (:mod:`tamp.executor.push`) and runs the first whose rollout holds.
"""

from __future__ import annotations

from collections.abc import Collection

from tamp.executor.clearing import hand_clearing
from tamp.scene import Scene
from tamp.task.hand import HandModel
from tamp.task.push import Push, PushOptions, candidate_pushes

__all__ = ["ranked_pushes"]


def ranked_pushes(scene: Scene, object_id: str, hand: HandModel, *,
                  options: PushOptions | None = None, half_angle_deg: float = 70.0,
                  skip: Collection[tuple[str, int]] = (), max_states: int = 3000,
                  pair_budget: int = 400, objects: Collection[str] | None = None,
                  limit: int | None = None, max_picks: int = 12, pair_firsts: int = 4
                  ) -> list[tuple[Push, int]]:
    """Pushes that leave ``object_id`` an order of grasps, best first, with the order's length.

    Parameters
    ----------
    scene : Scene
    object_id : str
        The object to make graspable (the target).
    hand : HandModel
        The robot hand of the clearing search.
    options : PushOptions, optional
    half_angle_deg : float
        The clearing search's cone (deg).
    skip : collection of (str, int)
        ``(object, round(direction, deg))`` of pushes already tried and refused.
    max_states : int
        The clearing search's bound per candidate (keeps the search to a second at N = 20).
    pair_budget : int
        Second pushes examined, at most, when no single push leaves an order.
    pair_firsts : int
        First pushes of working pairs returned, at most (each planned in turn).
    objects : collection of str, optional
        The objects whose pushes are considered first (default all; the pair's second push
        may move any).
    limit : int, optional
        Single pushes scored, at most: the low ones first, then those over the objects, each
        in candidate order (all by default).
    max_picks : int
        Longest order that counts (the clearing search stops there).

    Returns
    -------
    list of (Push, int)
        The pushes and the picks of the order after them (after both, for a pair's first).
    """
    def picks_after(pushed: Scene, states: int) -> int | None:
        order = hand_clearing(pushed, object_id, half_angle_deg=half_angle_deg, hand=hand,
                              max_states=states, max_picks=max_picks)
        return None if order is None else len(order)

    firsts = sorted((p for p in candidate_pushes(scene, options, objects)
                     if (p.object, round(p.phi_deg)) not in skip), key=lambda p: p.over)
    firsts = firsts[:limit]
    scored = []
    for k, push in enumerate(firsts):
        n = picks_after(push.apply(scene), max_states)
        if n is not None:
            scored.append(((push.over, n, push.distance, k), push, n))
    scored.sort(key=lambda s: s[0])
    if scored:
        return [(push, n) for _, push, n in scored]
    budget, pairs = pair_budget, []
    for push in firsts:
        pushed = push.apply(scene)
        for second in candidate_pushes(pushed, options):
            if budget <= 0 or len(pairs) >= pair_firsts:
                return pairs
            budget -= 1
            n = picks_after(second.apply(pushed), max_states // 6)
            if n is not None:
                pairs.append((push, n))
                break
    return pairs
