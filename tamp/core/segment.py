"""One piece of planned robot activity: the :class:`Segment` value and its kinds."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from tamp.core.trajectory import Trajectory

__all__ = ["Segment", "SegmentKind"]


class SegmentKind(StrEnum):
    """What the interpreter does with a segment (string-valued: JSON and ``==`` still work)."""

    MOVE = "move"
    """Follow the trajectory (after shaping the hand to ``fingers``, if given)."""
    CLOSE = "close"
    """Close the hand and attach the object at ``grasp_from_object``."""
    RELEASE = "release"
    """Detach the object, open the hand to ``fingers`` (default the robot's preshape) and stand
    the object at ``place_at``."""


@dataclass(frozen=True)
class Segment:
    """One piece of robot activity, executed in order.

    Attributes
    ----------
    kind : SegmentKind
    label : str
        What the piece is for, for logs and records: ``transit``, ``approach``, ``grasp``,
        ``lift``, ``retreat``, ``transfer``, ``carry``, ``lower``, ``release``, ``rise`` (the
        first leg of a withdrawal that retraces the way in), ``withdraw`` or ``return``.
    trajectory : Trajectory | None
        For ``move``.
    object_id : str | None
        The object closed on or released.
    grasp_from_object : ndarray, shape (4, 4) | None
        Where the object sits in the grasp frame (``close``).
    place_at : tuple[float, float, float] | None
        World x, y of the object's centre and z of the surface it stands on (m), for
        ``release``.
    fingers : tuple[float, ...] | None
        Finger joint positions (rad, or m for prismatic fingers). ``move``: the hand is shaped
        to them before the motion starts (the pick's transit opens the hand to fit the object
        it goes to); ``release``: the hand opens to them. None: the hand stays as it is
        (``move``) or opens to the robot's named preshape (``release``).
    contact : bool
        The move touches objects on purpose (a push): it always steps physics, in
        ``--kinematic`` mode too, since a push has no honest kinematic model.
    """

    kind: SegmentKind
    label: str
    trajectory: Trajectory | None = None
    object_id: str | None = None
    grasp_from_object: np.ndarray | None = field(default=None, compare=False)
    place_at: tuple[float, float, float] | None = None
    fingers: tuple[float, ...] | None = None
    contact: bool = False
