"""The hand the task layer plans for: the paper's disc, or the robot's real hand as numbers.

A :class:`HandModel` is a plain value: the task layer stays pure geometry, and the robot layer
(:func:`tamp.robots.hand.hand_model`) computes the real hand's numbers from the URDF once.

``disc`` is the paper's model: a disc of radius r_g (the scene's ``robot.gripper_radius``)
moving with the object, so obstacle j blocks object i on beta_ij +- asin(R_ij / d_ij) with
R_ij = r_i + r_s + r_g + r_j (docs/design.md, "Exact accessibility").

``robot`` is the side-grasping hand's planar footprint (docs/design.md, "The hand's
footprint"). In the grasp frame of object i pulled out along u (``a`` along the hand axis -u,
positive beyond the object's axis; ``b`` sideways), the preshaped hand and the arm behind it
occupy the half-strip ``a < reach, |b| < half_width`` and the closed fingers the narrower,
longer ``a < closed_reach, |b| < closed_half_width``. Every number depends on the object's
radius (the fingers are opened to fit it) and includes the 3D checks' collision margin. The
grasp may stop up to ``stop_short`` short of the object's axis, which shortens both reaches by
as much. Behind the fingers the strip is at least the palm's half-width wide.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DISC", "HandModel"]

HandKind = Literal["disc", "robot"]


@dataclass(frozen=True)
class HandModel:
    """The planar hand model of the task layer (lengths in metres).

    Attributes
    ----------
    kind : {"disc", "robot"}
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
    """

    kind: HandKind = "disc"
    radii: tuple[float, ...] = ()
    half_width: tuple[float, ...] = ()
    reach: tuple[float, ...] = ()
    closed_half_width: tuple[float, ...] = ()
    closed_reach: tuple[float, ...] = ()
    palm_half_width: float = 0.0
    stop_short: float = 0.0
    clearance: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("disc", "robot"):
            raise ValueError(f"hand kind must be 'disc' or 'robot', got {self.kind!r}")
        if self.kind == "disc":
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

    @property
    def is_disc(self) -> bool:
        return self.kind == "disc"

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


#: The paper's model.
DISC = HandModel()
