"""The recovery policy: which action to try next when a plan fails.

Pure geometry on the observed :class:`~tamp.scene.Scene` (it imports no simulator): every rule
that chooses *what* to try lives here, and the episode (:mod:`tamp.executor.episode`) only
plans and executes what it is handed. One :class:`RoundPolicy` serves one observation. It starts
from the task layer's plan and, after each typed failure, answers with the next
:class:`~tamp.executor.actions.PickAction`, or with ``None`` when nothing is left to try (then
:attr:`RoundPolicy.failure` says why the episode ends).

The rules, each recorded as a :class:`~tamp.executor.actions.Recovery` in the step that needed
it (docs/design.md, "Recovery policy"):

- the plan's first pick that is accessible now comes first, along the task layer's direction;
- ``ik_direction``: no verified IK, no smooth Cartesian line, a hand blocked along that
  direction, or a transit OMPL did not plan to its pre-grasp: the next direction of
  :func:`directions` is tried (footprint-clear ones first, inside the task layer's free
  interval first, nearest the planned one, at least ``direction_step_deg`` apart; a direction
  that failed is not retried);
- ``approach_blocked``: the hand would hit a neighbour in every direction tried. The pick that
  frees it comes first: the first of the fewest footprint-clear picks that make the object
  graspable (:func:`~tamp.task.clearing.hand_clearing`, "footprint search" in the record),
  or else the neighbour itself, or else the first pick the task layer plans to free it;
- ``reach_blocked``: every direction tried is out of the arm's reach; the footprint search
  frees another direction first (the failed ones left out);
- ``other_object``: the pick failed otherwise; the plan's next accessible pick is tried;
- ``planner_budget``: the failure was an OMPL query that had already been retried with a
  bigger budget (the retry itself lives in the motion layer);
- an obstacle is put down at the first of its sites that works: a free staging slot, else,
  once no slot took it, the same pick is handed out again with free spots inside the shelf
  (:func:`~tamp.task.placement.shelf_spots`; ``shelf_placement``, recorded by
  :meth:`RoundPolicy.accept` once the planner found one).

The target's own failure, with no neighbour to free, ends the episode; so does an empty queue.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from tamp.core.hand import HandModel
from tamp.executor.actions import (
    ActionPlan,
    EpisodeFailure,
    PickAction,
    PlanFailure,
    Recovery,
    RecoveryKind,
    Stage,
)
from tamp.scene import Scene
from tamp.task.clearing import HandPick, hand_clearing
from tamp.task.directions import Directions, directions
from tamp.task.geometry import (
    Layout,
    free_intervals,
    is_accessible,
    to_world_deg,
    wrap,
)
from tamp.task.hand import PRESHAPED
from tamp.task.placement import PutDownSite, shelf_spots
from tamp.task.plan import Decision, PickNote, Plan
from tamp.task.slide import Slide

__all__ = ["History", "PolicyOptions", "RoundPolicy", "candidates"]


@dataclass(frozen=True)
class PolicyOptions:
    """The recovery policy's knobs.

    Attributes
    ----------
    direction_step_deg : float
        Spacing of the alternative directions tried for one pick (deg).
    max_directions : int
        Directions tried per pick.
    max_blocked_directions : int
        Directions tried when the hand's footprint meets a neighbour in every direction
        (the footprint is conservative; the 3D checks decide).
    shelf_spots : int
        Spots inside the shelf tried for an obstacle once no staging slot takes it.
    hand : HandModel
        The robot hand whose footprint orders the directions and drives the footprint search;
        its ``cone_deg`` is the cone searched (wider than the task layer's 45 deg: two
        side-by-side objects often part only at a slant; IK decides what the arm reaches).
    """

    direction_step_deg: float = 5.0
    max_directions: int = 8
    max_blocked_directions: int = 3
    shelf_spots: int = 6
    hand: HandModel = PRESHAPED


@dataclass(frozen=True)
class History:
    """What the episode did before this observation, as far as the policy needs it.

    Attributes
    ----------
    relocated : tuple[str, ...]
        Obstacles relocated so far, in order. One put down inside the shelf is never chosen
        by the footprint search again (moving it back and forth would loop).
    free_slots : tuple[tuple[float, float], ...]
        Staging slots still free (world xy, m).
    """

    relocated: tuple[str, ...] = ()
    free_slots: tuple[tuple[float, float], ...] = ()


def candidates(layout: Layout, decisions: Sequence[Decision]) -> list[Decision]:
    """The plan's picks that are accessible now (the exact test), in plan order."""
    present = layout.all_present()
    return [d for d in decisions if is_accessible(layout, layout.index(d.object), present)]


def _recovery_pick(layout: Layout, i: int, theta: float, free: np.ndarray,
                   note: PickNote, slide: Slide | None = None) -> Decision:
    """A pick the policy adds: object i along ``theta`` (approach frame, rad), straight or as
    the first leg of ``slide``.

    Unlike the task layer's picks it may lie outside the free intervals ``free`` (the hand's
    footprint chose it); the 3D checks decide.
    """
    return Decision(object=layout.ids[i], approach_deg=to_world_deg(layout, i, theta),
                    theta_deg=math.degrees(theta),
                    free_deg=tuple((math.degrees(a), math.degrees(b)) for a, b in free.tolist()),
                    note=note, slide=slide)


def _hand_pick(layout: Layout, pick: HandPick) -> Decision:
    """The footprint search's pick as a recovery pick."""
    i = layout.index(pick.object)
    return _recovery_pick(layout, i, float(wrap(pick.phi - layout.phi0[i])),
                          free_intervals(layout, i, layout.all_present()),
                          PickNote.HAND_CLEARING, pick.slide)


class RoundPolicy:
    """The recovery policy for one observation: the actions to try, in order.

    Parameters
    ----------
    scene : Scene
        The observed scene, as the task layer sees it.
    layout : Layout
        Its layout (one per observation).
    plan : Plan
        The task layer's plan for ``scene`` (feasible).
    history : History
    method : callable
        The task layer's planner, ``Scene -> Plan`` (for a neighbour chain and shelf spots).
    options : PolicyOptions

    Attributes
    ----------
    recoveries : list[Recovery]
        The recoveries so far this round, in order: those of the action finally planned come
        last.
    failure : EpisodeFailure | None
        Once :meth:`after` returned ``None``: why the episode ends.
    reason : None
        A pick states no reason: it is the plan's (:class:`~tamp.executor.actions.ActionPolicy`).
    """

    reason: str | None = None

    def __init__(self, scene: Scene, layout: Layout, plan: Plan, history: History,
                 method: Callable[[Scene], Plan], options: PolicyOptions | None = None
                 ) -> None:
        self.scene = scene
        self.layout = layout
        self.history = history
        self.method = method
        self.options = options if options is not None else PolicyOptions()
        self.queue = candidates(layout, plan.decisions)
        self.tried: set[str] = set()
        self.recoveries: list[Recovery] = []
        self.failure: EpisodeFailure | None = None
        self._decision: Decision | None = None
        self._directions = Directions(())
        self._k = 0
        self._blocked: PlanFailure | None = None
        self._unreachable: list[float] = []
        self._slid = False  # a slide-and-pull of the current pick was out of reach
        self._in_shelf = False  # the current pick's last plan offered the spots in the shelf

    def start(self) -> PickAction | None:
        """The first action of the round; ``None`` if the plan has no accessible pick."""
        return self._next_decision()

    def accept(self, plan: ActionPlan) -> bool:
        """Record what the plan chose (an in-shelf put-down); a planned pick is always taken."""
        site = plan.site
        if site is not None and site.in_shelf:
            self.recoveries.append(Recovery(
                RecoveryKind.SHELF_PLACEMENT, plan.action.object,
                f"{plan.action.object}: no staging slot took it; put down inside the shelf at "
                f"({site.x:.3f}, {site.y:.3f})"))
        self.recoveries.extend(plan.recoveries)
        return True

    def after(self, failure: PlanFailure) -> PickAction | None:
        """The next action after the last one failed with ``failure``; ``None``: give up."""
        decision = self._decision
        assert decision is not None, "after() follows start()"
        if failure.stage == Stage.PLACEMENT and not self._in_shelf:
            self._in_shelf = True
            action = self._action(self._directions.phis[self._k])
            if action.sites:
                return action  # the same pick, put down inside the shelf
        self._in_shelf = False
        if failure.stage == Stage.APPROACH and failure.blocking and self._blocked is None:
            self._blocked = failure
        if failure.unreachable:
            self._unreachable.append(self._directions.phis[self._k])
            self._slid |= self._directions.slide(self._k) is not None
        # a transit OMPL could not plan ends at another pre-grasp when another direction is
        # tried: the goal configuration changes with it
        if failure.stage in (Stage.IK, Stage.CARTESIAN, Stage.APPROACH, Stage.TRANSIT):
            if self._k + 1 < len(self._directions.phis):
                self._k += 1
                phi = self._directions.phis[self._k]
                self.recoveries.append(Recovery(
                    RecoveryKind.IK_DIRECTION, decision.object,
                    f"{decision.object}: {failure.detail}; trying "
                    f"{math.degrees(phi) % 360:.1f} deg"))
                return self._action(phi)
            # Every direction failed: a neighbour in the hand's way is the one to move.
            if self._blocked is not None:
                failure = self._blocked
            elif self._directions.hand_blockers:
                blockers = self._directions.hand_blockers
                failure = PlanFailure(Stage.APPROACH, decision.object,
                                      f"the hand would hit {', '.join(blockers)} at the "
                                      f"grasp of {decision.object}", blocking=blockers)
        if failure.motion_reason is not None:
            self.recoveries.append(Recovery(
                RecoveryKind.PLANNER_BUDGET, decision.object,
                f"{failure.detail} after a bigger-budget retry"))
        return self._after_pick(decision, failure)

    # -------------------------------------------------------------- internals
    def _action(self, phi: float) -> PickAction:
        """The current pick along ``phi``: put down at the free staging slots, or (once none
        of them took it) at the free spots inside the shelf."""
        decision = self._decision
        assert decision is not None
        slide = self._directions.slide(self._k)
        if decision.object == self.scene.target:
            return PickAction(decision, phi, slide=slide)
        if self._in_shelf:
            sites = shelf_spots(self.scene, decision.object, self.method,
                                hand=self.options.hand, limit=self.options.shelf_spots)
        else:
            base = self.scene.robot.base
            sites = tuple(PutDownSite.staging_slot(slot, base)
                          for slot in self.history.free_slots)
        return PickAction(decision, phi, sites, slide=slide)

    def _next_decision(self) -> PickAction | None:
        while self.queue:
            decision = self.queue.pop(0)
            if decision.object in self.tried:
                continue
            self.tried.add(decision.object)
            self._decision = decision
            self._directions = directions(
                self.scene, self.layout, decision, self.options.hand,
                step_deg=self.options.direction_step_deg,
                max_directions=self.options.max_directions,
                max_blocked=self.options.max_blocked_directions)
            self._k = 0
            self._blocked = None
            self._unreachable = []
            self._slid = False
            if self._directions.phis:
                return self._action(self._directions.phis[0])
        return None

    def _give_up(self, failure: PlanFailure) -> None:
        self.failure = EpisodeFailure.of_plan(failure)

    def _after_pick(self, decision: Decision, failure: PlanFailure) -> PickAction | None:
        blocker, kind = None, None
        if failure.stage == Stage.APPROACH and failure.blocking:
            kind = RecoveryKind.APPROACH_BLOCKED
            blocker = (self._clearing_pick(decision.object)
                       or self._blocker_pick(failure.blocking))
        elif failure.unreachable and self._unreachable:
            kind = RecoveryKind.REACH_BLOCKED
            blocker = self._clearing_pick(decision.object)
            if blocker is None and decision.object != self.scene.target:
                blocker = self._around_pick(decision.object)
        if blocker is not None and kind is not None:
            how = " (footprint search)" if blocker.note == PickNote.HAND_CLEARING else ""
            self.recoveries.append(Recovery(
                kind, decision.object,
                f"{failure.detail}; relocating {blocker.object} first{how}"))
            self.queue.insert(0, blocker)
            return self._next_or_give_up(failure)
        if not self.queue or decision.object == self.scene.target and not failure.blocking:
            self._give_up(failure)
            return None
        self.recoveries.append(Recovery(
            RecoveryKind.OTHER_OBJECT, decision.object,
            f"{decision.object}: {failure.detail}; trying {self.queue[0].object}"))
        return self._next_or_give_up(failure)

    def _next_or_give_up(self, failure: PlanFailure) -> PickAction | None:
        action = self._next_decision()
        if action is None:
            self._give_up(failure)
        return action

    def _clearing_pick(self, object_id: str) -> Decision | None:
        """The first pick of the fewest that let the hand reach ``object_id`` (footprint search).

        Directions of ``object_id`` that already failed for want of IK do not count as a way
        in, nor, once one of its slide-and-pulls was out of reach, any of them (the arm reaches
        few of the slants the walls close). ``None`` when the footprint finds ``object_id``
        clear already (the 3D checks saw more than it does), finds no sequence, or its first
        pick was tried this round or was relocated before.
        """
        scene, layout = self.scene, self.layout
        half = self.options.hand.half_angle_deg(scene.robot.approach_half_angle_deg)
        picks = hand_clearing(scene, object_id, half_angle_deg=half, hand=self.options.hand,
                              excluded={object_id: tuple(self._unreachable)},
                              straight_only=(object_id,) if self._slid else ())
        if picks is None or len(picks) < 2 or picks[0].object in self.tried:
            return None
        if picks[0].object in self.history.relocated:
            return None  # put down inside the shelf already: moving it again would loop
        return _hand_pick(layout, picks[0])

    def _around_pick(self, object_id: str) -> Decision | None:
        """The first pick of the fewest that free the target without ``object_id``, which
        the arm reaches in none of the directions tried (footprint search, ``object_id``
        pinned). ``None`` if there is none, or it was tried this round."""
        scene, layout = self.scene, self.layout
        half = self.options.hand.half_angle_deg(scene.robot.approach_half_angle_deg)
        picks = hand_clearing(scene, scene.target, half_angle_deg=half, hand=self.options.hand,
                              pinned=(object_id,))
        if picks is None or picks[0].object in self.tried:
            return None
        if picks[0].object in self.history.relocated and len(picks) > 1:
            return None  # put down inside the shelf already: moving it again would loop
        return _hand_pick(layout, picks[0])

    def _blocker_pick(self, blocking: tuple[str, ...]) -> Decision | None:
        """The pick that clears the way for a hand blocked by ``blocking``.

        A blocker that is accessible itself is picked along the free direction nearest its
        front. One that is blocked in turn is made accessible first, by the task layer with
        the blocker as sub-target (the neighbour chain); its first pick is returned. A blocker
        already put down inside the shelf is not moved again: the spots that block neither
        the target nor the plan are chosen on the footprint, which the arm's links can
        exceed (the Panda's), so the same spot could be chosen again and the hand be blocked
        again, round after round.
        """
        scene, layout = self.scene, self.layout
        present = layout.all_present()
        blocking = tuple(b for b in blocking if b not in self.history.relocated)
        for object_id in blocking:
            if (object_id == scene.target or object_id not in layout.ids
                    or object_id in self.tried):
                continue
            i = layout.index(object_id)
            free = free_intervals(layout, i, present)
            if free.shape[0]:
                mid = float(np.clip(0.0, free[0, 0], free[0, 1]))
                return _recovery_pick(layout, i, mid, free, PickNote.APPROACH_BLOCKED)
        for object_id in blocking:
            if object_id == scene.target or object_id not in layout.ids:
                continue
            chain = self.method(replace(scene, target=object_id))
            for d in chain.decisions:
                if d.object not in self.tried and d.object != scene.target:
                    return d
        return None
