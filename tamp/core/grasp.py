"""Grasp values: the poses of one side grasp, and an object held rigidly in the hand."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_BACKOFF", "GraspPoses", "HeldObject"]

#: Largest distance (m) a side grasp may stop short of the object's axis (the fingertips then
#: still reach it): the default of :attr:`tamp.motion.grasps.GraspOptions.max_backoff` and of
#: the robot hand model's ``stop_short`` (:func:`tamp.robots.hand.hand_model`).
MAX_BACKOFF = 0.03


@dataclass(frozen=True, eq=False)
class GraspPoses:
    """The three grasp-frame poses of one side grasp (4x4 ``world_from_grasp_frame``, m).

    Attributes
    ----------
    pre_grasp, grasp, retreat : ndarray, shape (4, 4)
        Read-only.
    phi : float
        World pull-out direction (rad).
    world_from_object : ndarray, shape (4, 4)
        The object's frame (upright, centre at mid-height) at the grasp.
    backoff : float
        How far the grasp frame stops short of the object's axis, along u (m); 0 unless the
        object stands near the back wall.
    """

    pre_grasp: NDArray[np.float64]
    grasp: NDArray[np.float64]
    retreat: NDArray[np.float64]
    phi: float
    world_from_object: NDArray[np.float64]
    backoff: float = 0.0

    @property
    def grasp_from_object(self) -> NDArray[np.float64]:
        """Where the held object sits in the grasp frame (4x4)."""
        return np.linalg.inv(self.grasp) @ self.world_from_object

    @property
    def pull_out_direction(self) -> NDArray[np.float64]:
        """Unit vector u (world) the object leaves along."""
        return np.array([math.cos(self.phi), math.sin(self.phi), 0.0])


@dataclass(frozen=True)
class HeldObject:
    """An object rigidly held in the hand.

    Attributes
    ----------
    object_id : str
        The world object's id.
    grasp_from_object : tuple of tuples
        4x4 transform from the object's frame to the grasp frame (m); pass any 4x4 array.
    """

    object_id: str
    grasp_from_object: tuple[tuple[float, ...], ...] = field(
        default=((1.0, 0, 0, 0), (0, 1.0, 0, 0), (0, 0, 1.0, 0), (0, 0, 0, 1.0)))

    def __post_init__(self) -> None:
        m = np.asarray(self.grasp_from_object, dtype=float)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError(f"grasp_from_object must be a finite 4x4 transform, got {m.shape}")
        object.__setattr__(self, "grasp_from_object", tuple(tuple(row) for row in m.tolist()))

    @property
    def matrix(self) -> NDArray[np.float64]:
        """``grasp_from_object`` as a fresh 4x4 array."""
        return np.array(self.grasp_from_object)
