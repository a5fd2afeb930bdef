"""The side walls' rule: which straight pull-out directions leave the shelf between its walls.

Pure numpy on positions, corridor half-widths and the shelf's width (docs/design.md, "Walls"):
the one place of the rule, for the task layer's layouts (:mod:`tamp.task.geometry`), the
slide-and-pulls (:mod:`tamp.task.slide`) and the executor's candidate directions
(:func:`leaves_between_walls`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.hand import HandModel
from tamp.scene import Scene

__all__ = ["corridor_for", "leaves_between_walls", "open_windows", "wall_window_at"]


def corridor_for(hand: HandModel, radius: ArrayLike, safety_margin: float,
                 gripper_radius: float) -> NDArray[np.float64] | float:
    """Half-width c (m) of the corridor an object of ``radius`` leaves through, for ``hand``.

    The disc: the object with the safety margin and the gripper disc around it,
    ``c = r + r_s + r_g``; the robot's hand: its strip (fingers or palm, whichever is wider,
    :meth:`~tamp.task.hand.HandModel.strip_half_width`).
    """
    if hand.is_disc:
        return radius + safety_margin + gripper_radius
    return hand.strip_half_width(radius)


def wall_window_at(x0: float, y0: float, c: float, width: float, phi0: float
                   ) -> tuple[float, float]:
    """Directions (rad, relative to ``phi0``) the side walls leave open at (x0, y0): [lo, hi].

    The centre line of world direction phi (with sin phi < 0) meets the front plane y = 0 at
    ``x_e = x0 - y0 cot(phi)``; it must keep ``c`` from the left wall when it heads left and from
    the right wall when it heads right. Straight out (phi = -90 deg) is never wall-blocked, and
    no direction with sin phi >= 0 leaves the shelf. :func:`open_windows` for one position,
    without the cone.
    """
    lo, hi = open_windows(np.float64(x0), np.float64(y0), c, width, np.float64(phi0), math.inf)
    return float(lo), float(hi)


def open_windows(x0: ArrayLike, y0: ArrayLike, c: ArrayLike, width: float, phi0: ArrayLike,
                 half_angle: float) -> tuple[np.ndarray, np.ndarray]:
    """The open windows of many positions at once: the cone intersected with the wall window.

    The one place of the wall rule (:func:`wall_window_at` explains it): the leftmost and the
    rightmost free world directions, in (pi, 2 pi), minus the direction to the base.

    Parameters
    ----------
    x0, y0 : array_like
        Object centres (m).
    c : array_like
        Corridor half-widths (m).
    width : float
        Shelf interior width (m).
    phi0 : array_like
        World direction from each position to the robot base (rad).
    half_angle : float
        The cone's half-angle (rad); ``inf`` for the wall window alone.

    Returns
    -------
    (ndarray, ndarray)
        lo and hi of each window (approach frame of each position, rad); lo > hi when closed.
    """
    x0, y0, c = np.asarray(x0, dtype=float), np.asarray(y0, dtype=float), np.asarray(c)
    phi_left = math.pi + np.minimum(np.arctan2(y0, x0 - c), math.pi / 2)
    phi_right = 2.0 * math.pi - np.minimum(np.arctan2(y0, width - c - x0), math.pi / 2)
    phi0 = np.mod(phi0, 2.0 * math.pi)
    return np.maximum(-half_angle, phi_left - phi0), np.minimum(half_angle, phi_right - phi0)


def leaves_between_walls(scene: Scene, object_id: str, phi: np.ndarray | float,
                         hand: HandModel) -> np.ndarray | bool:
    """Whether object ``object_id`` pulled out along world direction(s) ``phi`` (rad) clears the
    side walls: the rule of :func:`wall_window_at`, with the corridor half-width of ``hand``
    (:func:`corridor_for`; no default: the caller says whose corridor it checks).

    The executor's candidate grids (the pick's directions, the clearing search, the put-down's
    direction) pass :data:`~tamp.task.hand.DISC` whatever hand picks: the object's own
    corridor, r + r_s + r_g (docs/design.md, "Walls").

    Returns a bool for a scalar ``phi``, a boolean array otherwise.
    """
    obj = scene.object(object_id)
    c = float(corridor_for(hand, obj.radius, scene.safety_margin, scene.robot.gripper_radius))
    lo, hi = wall_window_at(obj.x, obj.y, c, scene.shelf.width, 0.0)
    world = np.mod(np.asarray(phi, dtype=float), 2.0 * math.pi)
    inside = (lo <= world) & (world <= hi)
    return bool(inside) if inside.ndim == 0 else inside
