"""Rigid poses: the :class:`Pose` value and 4x4 / quaternion conversions.

Quaternions are (x, y, z, w), as pybullet holds them; positions are in metres. Transforms are
named by their frames, ``world_from_object``: it maps object coordinates to world coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Pose", "matrix_to_quaternion", "pose_matrix", "tilt_deg", "yaw_quaternion"]


class Pose(NamedTuple):
    """A rigid pose as pybullet holds it.

    Attributes
    ----------
    position : tuple[float, float, float]
        World position (m).
    orientation : tuple[float, float, float, float]
        Unit quaternion (x, y, z, w).
    """

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def matrix(self) -> NDArray[np.float64]:
        """The 4x4 homogeneous transform ``world_from_frame``."""
        return pose_matrix(self.position, self.orientation)

    @classmethod
    def from_matrix(cls, world_from_frame: ArrayLike) -> Pose:
        """The pose of a 4x4 homogeneous transform."""
        m = np.asarray(world_from_frame, dtype=float)
        return cls(tuple(float(v) for v in m[:3, 3]),  # type: ignore[arg-type]
                   matrix_to_quaternion(m[:3, :3]))


def pose_matrix(position: Sequence[float], quaternion: Sequence[float]) -> NDArray[np.float64]:
    """4x4 transform from a position (m) and a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in quaternion)
    out = np.eye(4)
    out[:3, :3] = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )
    out[:3, 3] = position
    return out


def matrix_to_quaternion(rotation: ArrayLike) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation matrix (Shepperd's method)."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (( m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    norm = math.sqrt(sum(v * v for v in q))
    return tuple(float(v) / norm for v in q)  # type: ignore[return-value]


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` (rad) about world z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def tilt_deg(q_before: Sequence[float], q_after: Sequence[float]) -> float:
    """Angle (deg) between a body's z axes at two orientations (xyzw quaternions)."""
    def z_axis(q: Sequence[float]) -> np.ndarray:
        x, y, z, w = q
        return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])

    c = float(np.clip(np.dot(z_axis(q_before), z_axis(q_after)), -1.0, 1.0))
    return math.degrees(math.acos(c))
