"""The hand a plan is made for, as a value: its kind and its planar footprint's numbers.

A leaf of the layers: the robot layer computes a :class:`HandModel` from the URDF
(:func:`tamp.robots.hand.hand_model`), the task layer plans with it and measures its footprint
(:mod:`tamp.task.hand`), and neither imports the other. :class:`HandKind` names the two hands
a plan can be made for; their JSON and command-line spelling is the kind's value.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.reach import ReachModel

__all__ = ["EPISODE_HAND", "HandKind", "HandModel"]


class HandKind(StrEnum):
    """The hand models a plan can be made for (docs/design.md, "The hand's footprint").

    ``disc``: the paper's gripper disc of the scene's ``gripper_radius``. ``robot``: the
    side-grasping hand's planar footprint.
    """

    DISC = "disc"
    ROBOT = "robot"

    @classmethod
    def from_name(cls, value: str) -> HandKind:
        """The kind called ``value``; ValueError naming the known ones otherwise."""
        try:
            return cls(value)
        except ValueError:
            known = ", ".join(k.value for k in cls)
            raise ValueError(f"unknown hand {value!r} (known: {known})") from None


#: The hand every command and episode plans for unless told (``--hand``).
EPISODE_HAND = HandKind.ROBOT


@dataclass(frozen=True)
class HandModel:
    """The planar hand model of the task layer (lengths in metres).

    Attributes
    ----------
    kind : HandKind
        ``disc``: the paper's gripper disc of the scene's ``gripper_radius``; every other
        field is unused. ``robot``: the footprint below.
    radii : tuple of float
        Object radii at which the hand was measured, increasing. Between them the numbers are
        interpolated linearly; outside, the nearest is used.
    half_width, reach : tuple of float
        Per radius: the preshaped (fitted) fingers' sideways extent from the object's axis and
        their reach beyond it at a full-depth grasp.
    closed_half_width, closed_reach : tuple of float
        The same for the closed fingers at the grasp.
    palm_half_width : float
        Sideways extent of the hand body behind the fingers: the strip back to the robot is
        never narrower.
    stop_short : float
        Largest distance the grasp may stop short of the object's axis.
    clearance : float
        The clearance the fingers were opened to leave each side of the object (recorded).
    cone_deg : float
        Half-angle of the cone of pull-out directions the arm reaches with this hand, around
        the direction to the robot base (deg). The task layer plans in the wider of it and the
        scene's cone: the real hand often parts two neighbours only at a slant.
    slide : bool
        Whether an object may leave by a slide-and-pull where the side walls close the
        straight pull (:mod:`tamp.task.slide`). Only for the robot's hand: the disc is the
        paper's model, straight pulls only.
    arm_reach : ReachModel, optional
        Which pull-out directions the arm reaches from each point of the shelf floor, for the
        robot and mount in use (:mod:`tamp.core.reach`); ``None``: every direction of the
        cone. Only for the robot's hand.
    """

    kind: HandKind = HandKind.DISC
    radii: tuple[float, ...] = ()
    half_width: tuple[float, ...] = ()
    reach: tuple[float, ...] = ()
    closed_half_width: tuple[float, ...] = ()
    closed_reach: tuple[float, ...] = ()
    palm_half_width: float = 0.0
    stop_short: float = 0.0
    clearance: float = 0.0
    cone_deg: float = 0.0
    slide: bool = False
    arm_reach: ReachModel | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", HandKind(self.kind))
        except ValueError:
            known = " or ".join(repr(k.value) for k in HandKind)
            raise ValueError(f"hand kind must be {known}, got {self.kind!r}") from None
        if self.kind == HandKind.DISC:
            if self.slide or self.arm_reach is not None:
                raise ValueError("the disc hand is the paper's model: it does not slide and "
                                 "knows no arm")
            return
        n = len(self.radii)
        tables = (self.half_width, self.reach, self.closed_half_width, self.closed_reach)
        if n == 0 or any(len(t) != n for t in tables):
            raise ValueError("a robot hand needs one half_width, reach, closed_half_width and "
                             "closed_reach per radius")
        if any(b <= a for a, b in zip(self.radii, self.radii[1:], strict=False)):
            raise ValueError("radii must increase")
        values = (*self.radii, *(v for t in tables for v in t), self.palm_half_width,
                  self.stop_short, self.clearance)
        if not all(np.isfinite(values)) or min(values) < 0.0:
            raise ValueError("hand model lengths must be finite and >= 0")
        if not 0.0 <= self.cone_deg < 90.0:
            raise ValueError(f"cone_deg must be in [0, 90), got {self.cone_deg}")

    @property
    def is_disc(self) -> bool:
        return self.kind == HandKind.DISC

    def half_angle_deg(self, scene_deg: float) -> float:
        """The cone (deg) the task layer plans in for a scene whose cone is ``scene_deg``."""
        return scene_deg if self.is_disc else max(scene_deg, self.cone_deg)

    def _at(self, table: tuple[float, ...], radius: ArrayLike) -> NDArray[np.float64]:
        return np.interp(np.asarray(radius, dtype=float), self.radii, table)

    def strip_half_width(self, radius: ArrayLike) -> NDArray[np.float64]:
        """Half-width (m) of the strip the hand and arm sweep, for objects of ``radius``."""
        return np.maximum(self._at(self.half_width, radius), self.palm_half_width)

    def rectangles(self, radius: ArrayLike
                   ) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]:
        """The footprint's rectangles ``(reach, half_width)`` for objects of ``radius`` (m).

        The preshaped strip (with the palm), then the closed fingers. Reaches are those of a
        full-depth grasp; :attr:`stop_short` shortens them.
        """
        return ((self._at(self.reach, radius), self.strip_half_width(radius)),
                (self._at(self.closed_reach, radius), self._at(self.closed_half_width, radius)))
