"""What an episode reports: per-step records and the episode result (JSON-ready)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class Recovery:
    """One recovery the executor performed.

    Attributes
    ----------
    kind : str
        ``ik_direction`` (IK failed; another direction tried), ``planner_budget`` (planning
        failed; retried with a bigger budget), ``other_object`` (gave up on this pick for now and
        took another candidate), ``approach_blocked`` (the hand would hit an object on the way
        in or at the grasp; the pick that frees it is made first), ``reach_blocked`` (every
        direction the hand clears is out of the arm's reach; a pick that frees another is
        made first), ``shelf_placement`` (no staging slot; put down inside the shelf).
    detail : str
        Human-readable specifics.
    """

    kind: str
    detail: str


@dataclass(frozen=True)
class Step:
    """One pick executed (or attempted) in an episode.

    Attributes
    ----------
    object : str
    is_target : bool
    approach_deg : float
        World pull-out direction actually used (deg).
    planned_deg : float
        The direction the task layer asked for (deg).
    planner : str
        Motion planner that produced the transfer motions.
    plan_time_s : float
        Planning wall time of this step: task layer, IK and motion planning (s).
    duration_s : float
        Simulated robot time of this step's trajectories and gripper actions (s).
    placed_at : tuple[float, float] | None
        Where a relocated obstacle was put down (world xy, m); None for the target.
    placed_in : str | None
        ``staging`` (the staging table) or ``shelf`` (a free spot inside the shelf).
    recoveries : tuple[Recovery, ...]
    """

    object: str
    is_target: bool
    approach_deg: float
    planned_deg: float
    planner: str
    plan_time_s: float
    duration_s: float
    placed_at: tuple[float, float] | None
    placed_in: str | None = None
    recoveries: tuple[Recovery, ...] = ()


@dataclass(frozen=True)
class Disturbance:
    """An object that was not relocated but moved anyway (the honest collision check)."""

    object: str
    moved_m: float
    tilted_deg: float


@dataclass(frozen=True)
class EpisodeResult:
    """The outcome of one episode (``tamp run --json`` prints :meth:`to_json_dict`)."""

    scene: str
    method: str
    planner: str
    seed: int
    mode: str
    success: bool
    failure_reason: str | None
    relocations: tuple[str, ...]
    steps: tuple[Step, ...]
    execution_time_s: float
    planning_time_s: float
    disturbed: tuple[Disturbance, ...]
    events_applied: tuple[str, ...] = ()
    initial_plan: tuple[str, ...] = ()
    budget: str = "count"  # what stopped the OMPL searches: "count" (checks) or "wall" (s)

    @property
    def placements(self) -> dict[str, tuple[float, float]]:
        return {s.object: s.placed_at for s in self.steps if s.placed_at is not None}

    @property
    def recoveries(self) -> tuple[Recovery, ...]:
        return tuple(r for s in self.steps for r in s.recoveries)

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "scene": self.scene,
            "method": self.method,
            "planner": self.planner,
            "seed": self.seed,
            "mode": self.mode,
            "budget": self.budget,
            "success": self.success,
            "failure_reason": self.failure_reason,
            "relocations": list(self.relocations),
            "initial_plan": list(self.initial_plan),
            "placements": {k: [round(v[0], 4), round(v[1], 4)] for k, v in
                           self.placements.items()},
            "execution_time_s": round(self.execution_time_s, 3),
            "planning_time_s": round(self.planning_time_s, 3),
            "disturbed": [asdict(d) for d in self.disturbed],
            "events_applied": list(self.events_applied),
            "steps": [
                {"object": s.object, "target": s.is_target,
                 "direction_deg": round(s.approach_deg, 3),
                 "planned_deg": round(s.planned_deg, 3), "planner": s.planner,
                 "plan_time_s": round(s.plan_time_s, 4), "duration_s": round(s.duration_s, 3),
                 "placed_at": None if s.placed_at is None else [round(v, 4) for v in s.placed_at],
                 "placed_in": s.placed_in,
                 "recoveries": [asdict(r) for r in s.recoveries]}
                for s in self.steps
            ],
        }
