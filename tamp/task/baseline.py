"""The straight-line baseline (Dogar & Srinivasa 2012, as the paper uses it).

Sub-target i leaves along the straight line towards the robot base (theta = 0). Every obstacle
whose C-space disc meets that line (touching included: the closed interval contains 0) blocks
it and is relocated, nearest to the robot first. Each
such obstacle is itself made accessible the same way, along its own line to the base, before it
is picked (the shared recursion), so every pick is physically possible. Once the line is clear
the sub-target leaves along it; if the walls close theta = 0 it takes the nearest free direction.
"""

from __future__ import annotations

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.geometry import (
    Layout,
    free_intervals,
    is_direction_free,
    obstacle_intervals,
    preferred_direction,
)
from tamp.task.hand import DISC
from tamp.task.plan import Plan
from tamp.task.recursion import Choice, plan_with


def _line_to_base(layout: Layout, i: int, present: np.ndarray
                  ) -> Choice | None | tuple[tuple[int, ...], list[int]]:
    """What the baseline sees of sub-target i: its free choice when nothing blocks the line to
    the base (None: no free direction), else the blockers and their order of removal."""
    owners, beta, gamma, _ = obstacle_intervals(layout, i, present)
    blockers = np.unique(owners[np.abs(beta) <= gamma])  # a wrapped copy never doubles one
    if blockers.size == 0:
        if is_direction_free(layout, i, present, 0.0):
            return Choice(theta=0.0, claims_free=True)
        free = free_intervals(layout, i, present)
        if free.shape[0] == 0:
            return None
        return Choice(theta=preferred_direction(free), claims_free=True)
    to_base = np.hypot(*(layout.world_xy[blockers] - layout.base_xy).T)
    return tuple(blockers.tolist()), blockers[np.argsort(to_base, kind="stable")].tolist()


def _choose(seen: Choice | None | tuple[tuple[int, ...], list[int]],
            excluded: frozenset[int]) -> Choice | None:
    if not isinstance(seen, tuple):
        return seen
    blockers, order = seen
    for j in order:
        if j not in excluded:
            return Choice(theta=0.0, claims_free=False, obstacle=j, blockers=blockers)
    return None


class _CachedBaseline:
    """The baseline's choice: remove the blocker of the line to the base nearest the robot, or
    leave along it (:func:`_line_to_base`, :func:`_choose`). What each sub-target sees is kept
    until ``present`` changes: only the choice among the blockers depends on ``excluded``."""

    def __init__(self) -> None:
        self.present = b""
        self.seen: dict[int, Choice | None | tuple[tuple[int, ...], list[int]]] = {}

    def __call__(self, layout: Layout, i: int, present: np.ndarray, excluded: frozenset[int]
                 ) -> Choice | None:
        key = present.tobytes()
        if key != self.present:
            self.present, self.seen = key, {}
        if i not in self.seen:
            self.seen[i] = _line_to_base(layout, i, present)
        return _choose(self.seen[i], excluded)


def plan_baseline(scene: Scene, *, layout: Layout | None = None,
                  hand: HandModel = DISC) -> Plan:
    """Plan with the straight-line baseline."""
    return plan_with(scene, _CachedBaseline(), "baseline", layout, hand, monotone=True)
