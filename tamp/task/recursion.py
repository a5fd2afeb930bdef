"""The recursion every greedy method shares (the paper's Alg. 1, TaskPlanner).

A method supplies a :data:`Chooser`: given the current sub-target and the objects that may not be
removed for it, it says "the sub-target is free along theta" or "remove obstacle j first". The
driver turns that into a physical relocation order:

* To remove an obstacle it first makes the obstacle accessible with the same method (the obstacle
  becomes the sub-target); the physical order is the recursion's post-order.
* **Cycle rule** (open point 4): a sub-target may never choose one of its ancestors, since they
  can only leave after it. Objects the walls trap are never chosen either, and a sub-target that
  cannot be freed without an ancestor is *stuck*: its parent puts it aside and chooses again.
  Put-aside objects become eligible again as soon as anything is removed.
* **Fallback**: if the target itself is stuck, the accessible object nearest the robot base is
  relocated (every such pick removes an object, so this terminates), and planning resumes.
* Termination: every iteration of a sub-target's loop either removes an object or puts one
  aside, and both are bounded by N, so every scene terminates in O(N^2) choices.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.geometry import (
    Layout,
    free_intervals,
    in_intervals,
    is_accessible,
    layout_for,
    trapped,
)
from tamp.task.hand import DISC
from tamp.task.picks import pick
from tamp.task.plan import Decision, Histogram, PickNote, Plan
from tamp.task.slide import free_slide


@dataclass(frozen=True)
class Choice:
    """A chooser's answer for sub-target i.

    Attributes
    ----------
    theta : float
        The direction the method examined (approach frame, rad).
    claims_free : bool
        The method declares i free along ``theta``. The driver checks the claim exactly; a
        refuted claim is a failed attempt (it costs the robot a try) and ``obstacle`` goes next.
    obstacle : int | None
        The obstacle to remove first (or after a refuted claim); ``None`` with a refuted claim
        means i is stuck.
    blockers : tuple[int, ...]
        Obstacles blocking ``theta`` (exact).
    histogram : Histogram | None
    free : ndarray | None
        The sub-target's exact free intervals, if the chooser computed them (saves a recompute).
    """

    theta: float
    claims_free: bool
    obstacle: int | None = None
    blockers: tuple[int, ...] = ()
    histogram: Histogram | None = None
    free: np.ndarray | None = field(default=None, compare=False)


#: ``chooser(layout, i, present, excluded) -> Choice | None``. ``excluded`` holds objects that may
#: not be chosen (ancestors, wall-trapped, put aside); ``None`` means i is stuck.
Chooser = Callable[[Layout, int, np.ndarray, frozenset[int]], "Choice | None"]


class _Run:
    """One planning run: the mutable bookkeeping of a single call to :func:`plan_with`."""

    def __init__(self, layout: Layout, chooser: Chooser, monotone: bool = False) -> None:
        self.layout = layout
        self.chooser = chooser
        self.present = layout.all_present()
        self.decisions: list[Decision] = []
        self.failed_attempts = 0
        self.trapped = frozenset(np.flatnonzero(trapped(layout)).tolist())
        self.monotone = monotone
        # With a monotone chooser: per object, the ancestor sets it was found stuck under since
        # the last removal (a removal can free anything, so it forgets them all).
        self.stuck: dict[int, list[frozenset[int]]] = {}
        self.stuck_at = len(self.decisions)
        self.slides_known: dict[int, bool] = {}
        self.slides_at = len(self.decisions)

    def _known_stuck(self, i: int, ancestors: tuple[int, ...]) -> bool:
        if self.stuck_at != len(self.decisions):
            self.stuck.clear()
            self.stuck_at = len(self.decisions)
        seen = self.stuck.get(i)
        if not seen:
            return False
        mine = frozenset(ancestors)
        return any(earlier <= mine for earlier in seen)

    def retrieve(self, i: int, ancestors: tuple[int, ...]) -> bool:
        """Relocate what object i needs, then i itself; False if i is stuck."""
        if not self.monotone:
            return self._retrieve(i, ancestors)
        if self._known_stuck(i, ancestors):
            return False
        picks, refuted = len(self.decisions), self.failed_attempts
        done = self._retrieve(i, ancestors)
        if not done and len(self.decisions) == picks and self.failed_attempts == refuted:
            self.stuck.setdefault(i, []).append(frozenset(ancestors))
        return done

    def _retrieve(self, i: int, ancestors: tuple[int, ...]) -> bool:
        layout, present = self.layout, self.present
        put_aside: set[int] = set()
        first: Choice | None = None
        own_ms = 0.0
        note = PickNote.NONE
        while True:
            t0 = time.perf_counter()
            excluded = frozenset(ancestors) | self.trapped | put_aside | {i}
            choice = self.chooser(layout, i, present, excluded)
            own_ms += (time.perf_counter() - t0) * 1e3
            if first is None:
                first = choice
            if choice is not None and choice.claims_free:
                free = choice.free if choice.free is not None else free_intervals(
                    layout, i, present)
                if in_intervals(free, choice.theta):
                    self.decisions.append(pick(
                        layout, i, present, free=free, theta=choice.theta, blockers=first.blockers,
                        histogram=first.histogram, parent=ancestors[-1] if ancestors else None,
                        time_ms=own_ms, note=note))
                    return True
                self.failed_attempts += 1
                note = PickNote.REFUTED
            t0 = time.perf_counter()
            slides = self._slides(i)
            own_ms += (time.perf_counter() - t0) * 1e3
            if slides:
                self.decisions.append(pick(
                    layout, i, present, free=np.empty((0, 2)),
                    blockers=first.blockers if first is not None else (),
                    histogram=first.histogram if first is not None else None,
                    parent=ancestors[-1] if ancestors else None, time_ms=own_ms,
                    note=note))
                return True
            if choice is None or choice.obstacle is None:
                return False
            before = len(self.decisions)  # every pick removes its object
            if not self.retrieve(choice.obstacle, ancestors + (i,)):
                put_aside.add(choice.obstacle)
            if len(self.decisions) > before:
                put_aside.clear()

    def _slides(self, i: int) -> bool:
        """Whether object i, with no straight direction free, can leave by a slide-and-pull
        (remembered until the next removal: it depends on the objects present only)."""
        layout, present = self.layout, self.present
        if not layout.hand.slide:
            return False
        if self.slides_at != len(self.decisions):
            self.slides_known.clear()
            self.slides_at = len(self.decisions)
        known = self.slides_known.get(i)
        if known is None:
            known = self.slides_known[i] = (free_intervals(layout, i, present).shape[0] == 0
                                            and free_slide(layout, i, present) is not None)
        return known

    def fallback(self) -> bool:
        """Relocate the accessible non-target object nearest the base; False if there is none."""
        layout, present = self.layout, self.present
        candidates = np.flatnonzero(present)
        candidates = candidates[candidates != layout.target]
        distance = np.hypot(*(layout.world_xy[candidates] - layout.base_xy).T)
        # Nearest first, ties in index order (as argmin over the accessible ones breaks them):
        # the first accessible one is that argmin, found without testing every object.
        for j in candidates[np.argsort(distance, kind="stable")].tolist():
            if is_accessible(layout, j, present):
                self.decisions.append(pick(layout, j, present, note=PickNote.FALLBACK))
                return True
        return False


def plan_with(scene: Scene, chooser: Chooser, method: str, layout: Layout | None = None,
              hand: HandModel = DISC, monotone: bool = False) -> Plan:
    """Run the shared recursion with ``chooser`` on ``scene`` and return the Plan.

    ``layout`` is ``scene``'s layout for ``hand`` when the caller has it already (one per
    observation).

    ``monotone``: the chooser's answers for a sub-target depend on ``excluded`` only in that
    it skips excluded obstacles, and its free claims are never refuted (the baseline). Then a
    sub-target stuck under some ancestors is stuck under any superset of them until the next
    removal (each obstacle it could try is tried under more ancestors, and by induction is
    stuck too), so the driver answers such a repeat at once instead of searching the same
    dead end again under every path that leads to it: the same plan, without the search that
    is exponential in the depth of crowded scenes.
    """
    t0 = time.perf_counter()
    layout = layout_for(scene, layout, hand)
    run = _Run(layout, chooser, monotone)
    if layout.target in run.trapped:
        return Plan(method=method, hand=layout.hand.kind, target=scene.target, decisions=(),
                    feasible=False,
                    reason="the walls close every direction of the target's cone",
                    planning_time_ms=(time.perf_counter() - t0) * 1e3)
    while not run.retrieve(layout.target, ()):
        if not run.fallback():
            return Plan(method=method, hand=layout.hand.kind, target=scene.target, decisions=(),
                        feasible=False,
                        reason="no object left that can be pulled out",
                        planning_time_ms=(time.perf_counter() - t0) * 1e3,
                        failed_attempts=run.failed_attempts)
    return Plan(method=method, hand=layout.hand.kind, target=scene.target,
                decisions=tuple(run.decisions),
                planning_time_ms=(time.perf_counter() - t0) * 1e3,
                failed_attempts=run.failed_attempts)
