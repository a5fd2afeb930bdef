"""Which move that does not grasp to make: the push or pull after which the footprint search
finds the shortest order.

Pure geometry on the observed :class:`~tamp.scene.Scene`. Every push and every pull the
planar prediction vouches for (:func:`tamp.task.push.candidate_pushes`,
:func:`tamp.task.pull.candidate_pulls`) is scored by the clearing search
(:func:`~tamp.task.clearing.hand_clearing`) on the scene it predicts: the fewest picks
after which the object can be grasped. Moves with no order are dropped; the rest are ranked
with the lines the arm's reach model says it cannot follow last (:func:`arm_follows`), low
pushes first (the finger meets the object just above the floor; carried over the objects, as
for a push from above or a pull, it meets it high up and tips most of them), then by that
count, then by the reach the moved objects lose (:func:`reach_lost`), then by the shorter
move, then by the direction nearest the one to the base.
When no single move leaves an order, moves are looked at two deep: the first moves of the
first pairs after which an order exists are offered (the episode observes and chooses again
after the one it makes). The episode plans them in turn (:mod:`tamp.executor.push`,
:mod:`tamp.executor.pull`) and runs the first whose rollout holds.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.angles import SEARCH_CONE_DEG, bearing_to_base, cone_offsets, points_out
from tamp.task.clearing import ClearingTables, hand_clearing
from tamp.task.hand import DISC
from tamp.task.pull import Pull, PullOptions, candidate_pulls
from tamp.task.push import Push, PushOptions, candidate_pushes
from tamp.task.walls import leaves_between_walls

__all__ = ["PushKey", "RoundOrder", "arm_follows", "is_refused", "push_key", "ranked_pushes",
           "reach_lost", "refused_directions", "round_order"]


@dataclass(frozen=True)
class PushKey:
    """What a refusal rules out: pushes of an object along one direction, or one distance.

    Attributes
    ----------
    object : str
    phi_deg : int
        The hand's direction, rounded (deg).
    distance_mm : int | None
        Only this distance, rounded (mm); ``None``: every distance.
    kind : str
        ``push`` or ``pull``.
    """

    object: str
    phi_deg: int
    distance_mm: int | None = None
    kind: str = "push"


def push_key(push: Push, *, distance: bool = False) -> PushKey:
    """What a refusal of ``push`` (a push or a :class:`~tamp.task.pull.Pull`) rules out: its
    kind, the object and the direction, and with ``distance`` only that distance (a rollout
    that tipped or misplaced may hold for a shorter move, while a direction the arm cannot
    follow fails at every distance). A pull and a push along the same line are different
    motions: refusing one leaves the other."""
    return PushKey(push.object, round(push.phi_deg),
                   round(push.distance * 1000.0) if distance else None,
                   "pull" if isinstance(push, Pull) else "push")


def is_refused(push: Push, refused: Collection[PushKey]) -> bool:
    """Whether ``refused`` (keys of :func:`push_key`) rules ``push`` out."""
    return push_key(push) in refused or push_key(push, distance=True) in refused


@dataclass(frozen=True)
class RoundOrder:
    """The footprint search's order of grasps that frees the target, for one observation.

    Attributes
    ----------
    objects : tuple of str or None
        The objects it picks, the target last; ``None`` when there is no order.
    cone_deg : float
        The search cone (deg) it was found in.
    """

    objects: tuple[str, ...] | None
    cone_deg: float

    @property
    def picks(self) -> int | None:
        return None if self.objects is None else len(self.objects)


def round_order(scene: Scene, hand: HandModel) -> RoundOrder:
    """The footprint search's order for ``scene``'s target with ``hand``, in its cone."""
    cone = hand.half_angle_deg(scene.robot.approach_half_angle_deg)
    order = hand_clearing(scene, scene.target, half_angle_deg=cone, hand=hand)
    return RoundOrder(None if order is None else tuple(p.object for p in order), cone)


def arm_follows(move: Push, scene: Scene, hand: HandModel) -> bool:
    """The cheap line-following test of a push or pull: the arm reaches, with the hand turned
    as for a grasp along the move's ``phi``, the moved object's place at the line's start and
    at its end (``hand.arm_reach``; always without a model). The reach model's side grasps
    stand in for the rolled hand, whose roll is joint 6's, which turns freely; the 3D checks
    still decide every move."""
    reach = hand.arm_reach
    if reach is None:
        return True
    obj = scene.object(move.object)
    _, x1, y1 = move.moved[0]
    return bool(reach.reaches(np.array([obj.x, x1]), np.array([obj.y, y1]), move.phi,
                             obj.radius).all())


def refused_directions(scene: Scene, object_id: str, hand: HandModel) -> int:
    """How many directions of the 1 deg grid over the arm's cone that leave between the side
    walls the reach model refuses ``object_id`` where it stands (0 without a model)."""
    reach = hand.arm_reach
    if reach is None:
        return 0
    obj = scene.object(object_id)
    phis = bearing_to_base(obj.x, obj.y, scene.robot.base) + cone_offsets(SEARCH_CONE_DEG)
    keep = points_out(phis) & leaves_between_walls(scene, object_id, phis, DISC)
    return int((keep & ~reach.reaches(obj.x, obj.y, phis, obj.radius)).sum())


def reach_lost(move: Push, before: Scene, after: Scene, hand: HandModel) -> int:
    """The directions the reach model refuses the moved objects after the move beyond those
    it refused before (:func:`refused_directions`), summed over them (gains count nothing):
    a move that leaves an object less reachable scores worse. Directions the side walls
    close are the walls' business, not the arm's, and do not count."""
    if hand.arm_reach is None:
        return 0
    return sum(max(refused_directions(after, name, hand) - refused_directions(before, name, hand),
                   0) for name in move.pushed)


def ranked_pushes(scene: Scene, object_id: str, hand: HandModel, *,
                  options: PushOptions | None = None,
                  half_angle_deg: float = SEARCH_CONE_DEG,
                  skip: Collection[PushKey] = (), max_states: int = 3000,
                  pair_budget: int = 1200, objects: Collection[str] | None = None,
                  limit: int | None = None, max_picks: int = 12, pulls: bool = True,
                  pull_options: PullOptions | None = None, incremental: bool = True
                  ) -> Iterator[tuple[Push, int]]:
    """Pushes that leave ``object_id`` an order of grasps, best first, with the order's length.

    Lazy: the single pushes are all scored at the first ``next``; the two-deep search, where
    no single push leaves an order, goes on only as far as the caller pulls (each first push
    it yields is planned before the next is looked for).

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
    skip : collection of PushKey
        Keys (:func:`push_key`) of pushes already refused or made.
    max_states : int
        The clearing search's bound per candidate (keeps the search to a second at N = 20).
    pair_budget : int
        Second pushes examined, at most, when no single push leaves an order.
    objects : collection of str, optional
        The objects whose pushes are considered first (default all; the pair's second push
        may move any).
    limit : int, optional
        Single pushes scored, at most: the low ones first, then those over the objects, each
        in candidate order (all by default).
    max_picks : int
        Longest order that counts (the clearing search stops there).
    pulls : bool
        Offer pulls (:mod:`tamp.task.pull`) beside the pushes.
    pull_options : PullOptions, optional
    incremental : bool
        Score each move on the footprint search's table of ``scene`` with only the moved
        objects computed again (:class:`~tamp.task.clearing.ClearingTables`; the same
        answers, in about half the time); False computes each table whole.

    Yields
    ------
    (Push, int)
        A push or a :class:`~tamp.task.pull.Pull` and the picks of the order after it (after
        both, for a pair's first); one first move per kind, object and direction.
    """
    def moves(at: Scene, only: Collection[str] | None) -> list[Push]:
        found = candidate_pushes(at, options, only)
        return found + candidate_pulls(at, pull_options, only) if pulls else found

    # every scene scored differs from this one only where the moves put their objects
    tables = (ClearingTables(scene, half_angle_deg=half_angle_deg, hand=hand) if incremental
              else None)

    def picks_after(pushed: Scene, states: int) -> int | None:
        order = hand_clearing(pushed, object_id, half_angle_deg=half_angle_deg, hand=hand,
                              max_states=states, max_picks=max_picks, tables=tables)
        return None if order is None else len(order)

    firsts = sorted((p for p in moves(scene, objects) if not is_refused(p, skip)),
                    key=lambda p: (not arm_follows(p, scene, hand), p.high))
    firsts = firsts[:limit]
    scored = []
    for k, push in enumerate(firsts):
        pushed = push.apply(scene)
        n = picks_after(pushed, max_states)
        if n is not None:
            # lines the arm's reach model says it cannot follow last; then low pushes: the
            # finger meets the object just above the floor, where a push from above or a pull
            # meets it high up and tips most; then fewest picks, then the reach the moved
            # objects lose, then the shorter move
            scored.append(((not arm_follows(push, scene, hand), push.high, n,
                            reach_lost(push, scene, pushed, hand), push.distance, k), push, n))
    scored.sort(key=lambda s: s[0])
    if scored:
        yield from ((push, n) for _, push, n in scored)
        return
    budget, offered = pair_budget, set()
    for push in firsts:
        if push_key(push) in offered:
            continue  # one per object and direction: they fail or hold alike
        pushed = push.apply(scene)
        for second in moves(pushed, None):
            if budget <= 0:
                return
            budget -= 1
            n = picks_after(second.apply(pushed), max_states // 6)
            if n is not None:
                offered.add(push_key(push))
                yield push, n
                break
