"""Which pushes a round tries: the policy part of the push search (:mod:`tamp.task.push_search`)."""

from __future__ import annotations

from collections.abc import Collection, Iterator

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.push import Push
from tamp.task.push_search import RoundOrder, ranked_pushes

__all__ = ["TIME_PUSH_CANDIDATES", "pushes_to_try"]

#: Pushes scored, at most, when looking for one that saves robot time (each costs a footprint
#: search, about 30 ms at N = 20): low ones first, nearest the direction to the base first.
TIME_PUSH_CANDIDATES = 16


def pushes_to_try(scene: Scene, hand: HandModel, order: RoundOrder,
                  refused: Collection[tuple], *, saving: bool
                  ) -> Iterator[tuple[Push, int]]:
    """The pushes to plan this round, best first, each with the picks left after it.

    ``saving``: the round has a planned pick and the question is whether a push saves robot
    time over it. Then only pushes of the order's objects are scored (pushing others rarely
    shortens it), at most :data:`TIME_PUSH_CANDIDATES`, and only orders shorter than the one
    now count; otherwise every object's pushes, two deep if need be.
    """
    if not saving:
        return ranked_pushes(scene, scene.target, hand, half_angle_deg=order.cone_deg,
                             skip=refused)
    assert order.objects is not None, "a push saves time over an order that exists"
    return ranked_pushes(scene, scene.target, hand, half_angle_deg=order.cone_deg,
                         skip=refused, objects=order.objects, pair_budget=0,
                         limit=TIME_PUSH_CANDIDATES, max_picks=len(order.objects) - 1)
