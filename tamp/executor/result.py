"""What an episode reports: per-step records and the episode result (JSON-ready)."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from tamp.core.pose import Pose, tilt_deg
from tamp.executor.actions import (
    ActionKind,
    ActionPlan,
    EpisodeFailure,
    PullAction,
    PushAction,
    Recovery,
    RecoveryKind,
)
from tamp.task.placement import Place
from tamp.task.slide import Slide


@dataclass(frozen=True)
class Step:
    """One action executed in an episode.

    Attributes
    ----------
    kind : ActionKind
        ``pick``, ``push`` or ``pull``.
    object : str
    is_target : bool
    approach_deg : float
        World pull-out direction actually used (deg); for a push, the direction the hand
        leaves by (it pushes the opposite way); for a pull, the direction the objects move.
    planned_deg : float
        The direction the task layer asked for (deg).
    planner : str
        Motion planner that produced the transfer motions.
    plan_time_s : float
        Planning wall time of this step: task layer, IK and motion planning (s).
    duration_s : float
        Simulated robot time of this step's trajectories and gripper actions (s).
    time_bound_s : float
        The same moves at the arm's limits (s; :mod:`tamp.motion.bound`).
    placed_at : tuple[float, float] | None
        Where a relocated obstacle was put down (world xy, m); None for the target.
    placed_in : Place | None
        ``staging`` (the staging table) or ``shelf`` (a free spot inside the shelf).
    recoveries : tuple[Recovery, ...]
    planned_object : str | None
        The task layer's first pick in the plan this step was chosen from.
    slide : Slide | None
        The slide-and-pull the object left by (:mod:`tamp.task.slide`); ``None`` for a
        straight pull-out along ``approach_deg``.
    pushed : tuple[str, ...]
        A push's moved objects, the one the hand meets first (empty for a pick).
    push_distance : float | None
        How far the hand pushed (m).
    pulled : tuple[str, ...]
        A pull's moved objects, the one the thumb drags first (empty for a pick or a push).
    pull_distance : float | None
        How far the hand pulled (m).
    reason : str | None
        Why a push or a pull was made (the round had to, or it saves robot time); ``None``
        for a pick. Not a recovery.
    """

    kind: ActionKind
    object: str
    is_target: bool
    approach_deg: float
    planned_deg: float
    planner: str
    plan_time_s: float
    duration_s: float
    placed_at: tuple[float, float] | None
    placed_in: Place | None = None
    recoveries: tuple[Recovery, ...] = ()
    planned_object: str | None = None
    slide: Slide | None = None
    pushed: tuple[str, ...] = ()
    push_distance: float | None = None
    reason: str | None = None
    pulled: tuple[str, ...] = ()
    pull_distance: float | None = None
    time_bound_s: float = 0.0

    @classmethod
    def of(cls, found: ActionPlan, *, target: str, plan_time_s: float, duration_s: float,
           recoveries: tuple[Recovery, ...], planned_object: str | None,
           reason: str | None = None, time_bound_s: float = 0.0) -> Step:
        """The record of ``found``, executed: every kind of action through one builder.

        Parameters
        ----------
        found : ActionPlan
        target : str
            The episode's target.
        plan_time_s, duration_s : float
            Its planning wall time and robot time (s).
        time_bound_s : float
            Its robot time at the arm's limits (s).
        recoveries : tuple of Recovery
            What its policy did this round.
        planned_object : str | None
            The task layer's first pick this round (for a pick; ``None`` for a push or a pull).
        reason : str | None
            Why its policy took the action (:attr:`ActionPolicy.reason
            <tamp.executor.actions.ActionPolicy.reason>`).
        """
        action, site = found.action, found.site
        push = action.push if isinstance(action, PushAction) else None
        pull = action.pull if isinstance(action, PullAction) else None
        contact = push is not None or pull is not None
        return cls(
            kind=action.kind, object=action.object, is_target=action.object == target,
            approach_deg=action.phi_deg, planned_deg=action.planned_deg,
            planner=found.planner, plan_time_s=plan_time_s, duration_s=duration_s,
            placed_at=None if site is None else site.xy,
            placed_in=None if site is None else site.place, recoveries=recoveries,
            planned_object=None if contact else planned_object,
            slide=None if contact else action.slide,
            pushed=() if push is None else push.pushed,
            push_distance=None if push is None else push.distance, reason=reason,
            pulled=() if pull is None else pull.pulled,
            pull_distance=None if pull is None else pull.distance, time_bound_s=time_bound_s)

    @property
    def substituted(self) -> bool:
        """A pick the executor made that was not the task layer's first pick for the step."""
        return self.kind == ActionKind.PICK and self.object != self.planned_object


@dataclass(frozen=True)
class Disturbance:
    """An object that was not relocated but moved anyway (the honest collision check)."""

    object: str
    moved_m: float
    tilted_deg: float


def disturbances(reference: Mapping[str, Pose], after: Mapping[str, Pose], limit_m: float,
                 limit_deg: float) -> tuple[Disturbance, ...]:
    """The objects of ``after`` that moved more than ``limit_m`` (m) or tipped more than
    ``limit_deg`` (deg) from their ``reference`` pose (where they stood at the start, or
    where the last push or event left them), in ``reference``'s order."""
    out = []
    for object_id, before in reference.items():
        if object_id not in after:
            continue
        now = after[object_id]
        shift = math.dist(before.position[:2], now.position[:2])
        tilt = tilt_deg(before.orientation, now.orientation)
        if shift > limit_m or tilt > limit_deg:
            out.append(Disturbance(object_id, round(shift, 4), round(tilt, 2)))
    return tuple(out)


@dataclass(frozen=True)
class PushError:
    """A pushed (or pulled) object that ended more than 2 cm from its prediction, or tipped."""

    object: str
    error_m: float
    tilted_deg: float


@dataclass(frozen=True)
class EpisodeResult:
    """The outcome of one episode (``tamp run --json`` prints :meth:`to_json_dict`).

    ``failure`` is ``None`` on success; ``failure_reason`` is its readable form.
    """

    scene: str
    method: str
    hand: str
    planner: str
    seed: int
    mode: str
    success: bool
    failure: EpisodeFailure | None
    relocations: tuple[str, ...]
    steps: tuple[Step, ...]
    execution_time_s: float
    planning_time_s: float
    disturbed: tuple[Disturbance, ...]
    push_errors: tuple[PushError, ...] = ()
    pull_errors: tuple[PushError, ...] = ()
    events_applied: tuple[str, ...] = ()
    initial_plan: tuple[str, ...] = ()
    budget: str = "count"  # what stopped the OMPL searches: "count" (checks) or "wall" (s)
    #: where the staging table stood seen from the base (deg; the robot's or the scene's)
    staging_bearing_deg: float | None = None

    @property
    def placements(self) -> dict[str, tuple[float, float]]:
        return {s.object: s.placed_at for s in self.steps if s.placed_at is not None}

    @property
    def failure_reason(self) -> str | None:
        return None if self.failure is None else str(self.failure)

    @property
    def robot_time_bound_s(self) -> float:
        """The executed moves at the arm's limits (s): the steps' :attr:`Step.time_bound_s`."""
        return sum(s.time_bound_s for s in self.steps)

    @property
    def recoveries(self) -> tuple[Recovery, ...]:
        return tuple(r for s in self.steps for r in s.recoveries)

    @property
    def picks(self) -> int:
        """Grasps made, the target's included."""
        return sum(s.kind == ActionKind.PICK for s in self.steps)

    @property
    def pushes(self) -> int:
        """Pushes made (not picks)."""
        return sum(s.kind == ActionKind.PUSH for s in self.steps)

    @property
    def pulls(self) -> int:
        """Pulls made (neither picks nor relocations)."""
        return sum(s.kind == ActionKind.PULL for s in self.steps)

    @property
    def picks_substituted(self) -> int:
        """Picks that were not the task layer's first pick for their step."""
        return sum(s.substituted for s in self.steps)

    @property
    def slides(self) -> int:
        """Picks whose object left by a slide-and-pull."""
        return sum(s.slide is not None for s in self.steps)

    @property
    def recovery_counts(self) -> dict[str, int]:
        """Recoveries per kind, every kind listed (zero included), in the enum's order."""
        counts = Counter(r.kind for r in self.recoveries)
        return {kind.value: counts.get(kind, 0) for kind in RecoveryKind}

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "scene": self.scene,
            "method": self.method,
            "hand": self.hand,
            "planner": self.planner,
            "seed": self.seed,
            "mode": self.mode,
            "budget": self.budget,
            "success": self.success,
            "failure_reason": self.failure_reason,
            "failure": None if self.failure is None else self.failure.to_json_dict(),
            "picks": self.picks,
            "picks_substituted": self.picks_substituted,
            "slides": self.slides,
            "pushes": self.pushes,
            "pulls": self.pulls,
            "recoveries": self.recovery_counts,
            "relocations": list(self.relocations),
            "initial_plan": list(self.initial_plan),
            "placements": {k: [round(v[0], 4), round(v[1], 4)] for k, v in
                           self.placements.items()},
            "staging_bearing_deg": self.staging_bearing_deg,
            "execution_time_s": round(self.execution_time_s, 3),
            "robot_time_bound_s": round(self.robot_time_bound_s, 3),
            "planning_time_s": round(self.planning_time_s, 3),
            "disturbed": [asdict(d) for d in self.disturbed],
            "push_errors": [asdict(e) for e in self.push_errors],
            "pull_errors": [asdict(e) for e in self.pull_errors],
            "events_applied": list(self.events_applied),
            "steps": [
                {"kind": s.kind.value, "object": s.object, "target": s.is_target,
                 "planned_object": s.planned_object,
                 "direction_deg": round(s.approach_deg, 3),
                 "planned_deg": round(s.planned_deg, 3), "planner": s.planner,
                 "plan_time_s": round(s.plan_time_s, 4), "duration_s": round(s.duration_s, 3),
                 "time_bound_s": round(s.time_bound_s, 3),
                 "placed_at": None if s.placed_at is None else [round(v, 4) for v in s.placed_at],
                 "placed_in": s.placed_in,
                 "slide": _slide_record(s.slide),
                 "pushed": list(s.pushed),
                 "push_distance_m": _metres(s.push_distance),
                 "pulled": list(s.pulled),
                 "pull_distance_m": _metres(s.pull_distance),
                 "reason": s.reason,
                 "recoveries": [r.to_json_dict() for r in s.recoveries]}
                for s in self.steps
            ],
        }


def _metres(value: float | None) -> float | None:
    return None if value is None else round(value, 4)


def _slide_record(slide: Slide | None) -> dict[str, float] | None:
    if slide is None:
        return None
    return {"distance_m": round(slide.distance, 4),
            "exit_deg": round(math.degrees(slide.exit_phi) % 360.0, 3)}
