"""Angle rules shared by the task layer's modules (numpy only).

Each rule about directions lives here once: wrapping, the bearing from an object to the robot
base, whether a direction points out of the shelf, and the grid of directions over the search
cone (with the cone's half-angle, :data:`SEARCH_CONE_DEG`).
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SEARCH_CONE_DEG", "bearing_to_base", "cone_offsets", "cone_steps", "points_out",
           "wrap"]

#: Half-angle (deg) of the cone of directions the executor searches for a pick whose fingers
#: clear every neighbour: wider than the paper's 45 deg, since two side-by-side objects often
#: part only at a slant; IK decides what the arm reaches. The clearing search, the push search
#: and the robot hand's ``cone_deg`` all default to it.
SEARCH_CONE_DEG = 70.0

#: Slack (in grid steps) of :func:`cone_steps`: a cone a rounding error short of a grid
#: direction still holds it.
_GRID_SLACK = 1e-9


def wrap(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


@overload
def bearing_to_base(x: float, y: float, base_xy: ArrayLike) -> float: ...
@overload
def bearing_to_base(x: np.ndarray, y: np.ndarray, base_xy: ArrayLike) -> np.ndarray: ...


def bearing_to_base(x, y, base_xy):
    """World direction phi0 (rad, counter-clockwise from +x) from (x, y) to the robot base.

    ``phi0 = atan2(base_y - y, base_x - x)``: theta = 0 of the approach frame. Scalars give a
    float (``math.atan2``), arrays an array (``np.arctan2``, element-wise): each caller keeps
    the arithmetic it always had, so the bearings are bit-identical to before.
    """
    base_x, base_y = base_xy[0], base_xy[1]
    if np.ndim(x) == 0 and np.ndim(y) == 0:
        return math.atan2(base_y - y, base_x - x)
    return np.arctan2(base_y - y, base_x - x)


def points_out(phi: ArrayLike) -> NDArray[np.bool_] | np.bool_:
    """Whether world direction(s) ``phi`` (rad) point out of the shelf: ``sin phi < 0``.

    The shelf opens towards -y (its front plane is y = 0), so only a direction with a
    negative y component leaves it; the side walls' rule (:mod:`tamp.task.walls`) then says
    which of those clear the walls.
    """
    return np.sin(phi) < 0.0


def cone_steps(half_angle_deg: float, step_deg: float = 1.0) -> NDArray[np.int_]:
    """The grid over the search cone: the multiples k of ``step_deg`` with
    ``|k step| <= half_angle_deg``, nearest the direction to the base first
    (0, -1, 1, -2, 2, ...; k < 0 first on ties).

    The one grid of every search over the cone (the clearing search, the pick's directions,
    the pushes, the slide-and-pulls); each turns k into an angle its own way
    (:func:`cone_offsets`, or ``k * radians(step)``).
    """
    count = math.floor(half_angle_deg / step_deg + _GRID_SLACK)
    steps = np.arange(-count, count + 1)
    return steps[np.argsort(np.abs(steps), kind="stable")]


def cone_offsets(half_angle_deg: float, step_deg: float = 1.0) -> NDArray[np.float64]:
    """:func:`cone_steps` as offsets from the direction to the base (rad):
    ``radians(k * step_deg)``, nearest first."""
    return np.radians(cone_steps(half_angle_deg, step_deg) * float(step_deg))
