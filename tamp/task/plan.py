"""Plan and Decision: what every task-layer method returns."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from tamp.task.slide import Slide


@dataclass(frozen=True, eq=False)
class Histogram:
    """A method's angular histogram over the workspace cone.

    Attributes
    ----------
    sectors_deg : ndarray, shape (S,)
        Sector centres in the approach frame (deg; 0 = towards the robot base, + = robot's
        right). Read-only.
    magnitude : ndarray, shape (S,)
        Value per sector. For ``vfh`` the summed obstacle magnitudes; for ``gaussian`` the
        density. Sectors the walls (or objects that may not be removed yet) close carry
        :attr:`closed_value`.
    closed_value : float
        The magnitude written into closed sectors (larger than any obstacle sum).
    """

    sectors_deg: np.ndarray
    magnitude: np.ndarray
    closed_value: float

    def __post_init__(self) -> None:
        for a in (self.sectors_deg, self.magnitude):
            a.flags.writeable = False

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Histogram):
            return NotImplemented
        return (self.closed_value == other.closed_value
                and np.array_equal(self.sectors_deg, other.sectors_deg)
                and np.array_equal(self.magnitude, other.magnitude))

    __hash__ = None  # type: ignore[assignment]

    @property
    def closed(self) -> np.ndarray:
        """Mask of the sectors no pull-out can use now."""
        return self.magnitude >= self.closed_value


class PickNote(StrEnum):
    """Where a pick comes from, when it is not the method's own first choice (printed as is)."""

    NONE = ""
    """The method chose it."""
    REFUTED = "after a refuted free claim"
    """Chosen again after the direction the method first found free proved blocked."""
    FALLBACK = "fallback"
    """The method's budget ran out: the accessible object nearest the target."""
    HAND_CLEARING = "hand_clearing"
    """Added by the executor's recovery: the footprint search's first pick."""
    APPROACH_BLOCKED = "approach_blocked"
    """Added by the executor's recovery: a neighbour the robot hand met."""


@dataclass(frozen=True)
class Decision:
    """One pick: an object pulled out straight along a direction that is free at its turn.

    Attributes
    ----------
    object : str
        Object id.
    approach_deg : float
        World direction (deg, counter-clockwise from +x, in [0, 360)) in which the object is
        pulled out; free under the exact test when its turn comes.
    theta_deg : float
        The same direction in the object's approach frame (deg).
    free_deg : tuple[tuple[float, float], ...]
        The exact free intervals of the object's approach frame at its turn (deg).
    blockers : tuple[str, ...]
        Obstacles that blocked the direction the method first chose for this object, when it
        first examined it: the ones it relocated (or tried to) for this object's sake.
    histogram : Histogram | None
        The histogram behind that first choice (``vfh`` and ``gaussian``).
    parent : str | None
        The object this one was relocated for; ``None`` for the target and for fallback picks.
    time_ms : float
        Planner wall time spent deciding about this object, its sub-targets excluded (ms).
    note : PickNote
        Where the pick comes from, when it is not the method's own first choice.
    slide : Slide | None
        A slide-and-pull (:mod:`tamp.task.slide`): the object first slides along
        ``approach_deg``, turns, then leaves along the slide's exit. ``None``: a straight
        pull-out along ``approach_deg``.
    """

    object: str
    approach_deg: float
    theta_deg: float
    free_deg: tuple[tuple[float, float], ...] = ()
    blockers: tuple[str, ...] = ()
    histogram: Histogram | None = None
    parent: str | None = None
    time_ms: float = 0.0
    note: PickNote = PickNote.NONE
    slide: Slide | None = None


@dataclass(frozen=True)
class Plan:
    """A method's answer for a scene: picks in physical order, ending with the target.

    Attributes
    ----------
    method : str
    target : str
    decisions : tuple[Decision, ...]
        Every pick in physical order; the last is the target when :attr:`feasible`.
    feasible : bool
        False when the target can never be retrieved; :attr:`reason` then says why.
    reason : str | None
    planning_time_ms : float
        Wall time of the whole plan (ms).
    failed_attempts : int
        Directions the method declared free that the exact test refuted (``gaussian``).
    hand : str
        The hand model planned for: ``disc`` (the paper's) or ``robot``
        (:mod:`tamp.task.hand`).
    """

    method: str
    target: str
    decisions: tuple[Decision, ...]
    feasible: bool = True
    reason: str | None = None
    planning_time_ms: float = 0.0
    failed_attempts: int = 0
    hand: str = "disc"
    extras: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    @property
    def relocations(self) -> tuple[str, ...] | None:
        """Relocated objects in physical order (target excluded); ``None`` if infeasible."""
        if not self.feasible:
            return None
        return tuple(d.object for d in self.decisions if d.object != self.target)

    @property
    def proven_optimal(self) -> bool | None:
        """For ``optimal``: whether the search finished within its budget, so the plan (or
        the infeasibility) is proven; ``None`` for the other methods, which prove nothing."""
        if self.method != "optimal":
            return None
        return bool(self.extras.get("exact", False))

    @property
    def first(self) -> Decision | None:
        """The next pick to execute, or ``None`` when there is none."""
        return self.decisions[0] if self.decisions else None

    def to_json_dict(self, scene_label: str | None = None) -> dict[str, Any]:
        """The ``tamp plan --json`` record for this plan."""
        record: dict[str, Any] = {}
        if scene_label is not None:
            record["scene"] = scene_label
        record.update(method=self.method, hand=self.hand, target=self.target,
                      relocations=None if self.relocations is None else list(self.relocations))
        record["decisions"] = [_decision_record(d) for d in self.decisions]
        record["planning_time_ms"] = round(self.planning_time_ms, 4)
        if self.proven_optimal is not None:
            record["proven_optimal"] = self.proven_optimal
        if not self.feasible:
            record["reason"] = self.reason
        if self.failed_attempts:
            record["failed_attempts"] = self.failed_attempts
        return record


def _decision_record(d: Decision) -> dict[str, Any]:
    record: dict[str, Any] = {"object": d.object, "approach_deg": round(d.approach_deg, 6)}
    if d.slide is not None:
        record["slide"] = {"distance_m": round(d.slide.distance, 6),
                           "exit_deg": round(math.degrees(d.slide.exit_phi) % 360.0, 6)}
    record["time_ms"] = round(d.time_ms, 4)
    return record
