"""Turning "object i leaves now" into a :class:`~tamp.task.plan.Decision`, shared by all methods."""

from __future__ import annotations

import math

import numpy as np

from tamp.task.geometry import (
    Layout,
    free_intervals,
    in_intervals,
    preferred_direction,
    to_world_deg,
    wrap,
)
from tamp.task.plan import Decision, Histogram, PickNote
from tamp.task.slide import free_slide


class PlanningBug(AssertionError):
    """A method tried to pick an object along a direction the exact test refutes."""


def pick(layout: Layout, i: int, present: np.ndarray, *, free: np.ndarray | None = None,
         theta: float | None = None,
         blockers: tuple[int, ...] = (), histogram: Histogram | None = None,
         parent: int | None = None, time_ms: float = 0.0, note: PickNote = PickNote.NONE
         ) -> Decision:
    """Record that object i is pulled out now, and mark it gone in ``present``.

    Parameters
    ----------
    free : ndarray, optional
        Object i's free intervals now, if the caller has them already.
    theta : float, optional
        The method's direction (approach frame, rad). Kept if the exact test finds it free;
        otherwise, and when omitted, the free direction closest to theta = 0 is used
        (:func:`~tamp.task.geometry.preferred_direction`). With no straight direction free
        and a hand that slides, the first free slide-and-pull is taken instead
        (:func:`~tamp.task.slide.free_slide`).
    blockers, histogram, parent, time_ms, note
        Copied into the Decision (indices become ids).

    Raises
    ------
    PlanningBug
        If object i has no free direction at all: a method must never pick a blocked object.
    """
    if free is None:
        free = free_intervals(layout, i, present)
    slide = None
    if free.shape[0] == 0:
        found = free_slide(layout, i, present) if layout.hand.slide else None
        if found is None:
            raise PlanningBug(f"object {layout.ids[i]!r} picked while blocked")
        phi, slide = found
        theta = float(wrap(phi - layout.phi0[i]))
    elif theta is None or not in_intervals(free, theta):
        theta = preferred_direction(free)
    present[i] = False
    return Decision(
        object=layout.ids[i],
        approach_deg=to_world_deg(layout, i, theta),
        theta_deg=math.degrees(theta),
        free_deg=tuple((math.degrees(a), math.degrees(b)) for a, b in free.tolist()),
        blockers=tuple(layout.ids[j] for j in blockers),
        histogram=histogram,
        parent=None if parent is None else layout.ids[parent],
        time_ms=time_ms,
        note=note,
        slide=slide,
    )
