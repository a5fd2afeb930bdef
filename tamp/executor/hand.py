"""The real hand's planar footprint at a side grasp, to choose directions the fingers clear.

The task layer sweeps a disc of radius r_g (0.035 m) along the pull-out corridor, and clamps the
enlargement angle of a touching neighbour to 90 deg (docs/design.md, "Touching neighbours"): a
neighbour beside the object then blocks only the half-plane facing it, and the direction at 90
deg from it counts as free. The preshaped 3-finger hand is wider: its fingertips spread 73.4 mm
to either side of the object's axis and reach 35 mm beyond it (``GraspOptions.fingertips``), so
that neighbour is hit.

In the grasp frame of object o pulled out along u (``a`` along the hand axis -u, positive beyond
the object's centre; ``b`` sideways), the hand and the arm behind it occupy the half-strip
``a < reach, |b| < half_width``. A neighbour j of radius r_j is hit when its centre is in the
strip grown by r_j (with rounded corners: a disc diagonally past the fingertips may clear).
The strip runs back to the robot: the whole approach and retreat sweep it.
A neighbour clears the hand when it stands beside the strip, or beyond the fingertips.
Closing the fingers (to the robot's ``closed`` state, past contact) curls them in and forward:
at the grasp they reach 43.3 mm beyond the axis within 47.4 mm of it (measured on the URDF's
finger boxes), a second, narrower and longer rectangle ``a < closed_reach,
|b| < closed_half_width`` that a neighbour must clear as well.

Grasp depth: a neighbour just behind the object (beyond its axis) is cleared by a shallower
grasp. The hand stops short of the object's axis by up to ``max_backoff`` (the side grasp's
limit, :attr:`tamp.motion.grasps.GraspOptions.max_backoff`: the fingertips then still reach the
object's axis), which shortens the footprint's reach by as much. :func:`grasp_backoff` gives
the least stop-short that clears the neighbours behind; :func:`hand_hits` names only the
neighbours no allowed stop-short clears.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.motion.grasps import GraspOptions
from tamp.scene import Scene


@dataclass(frozen=True)
class HandFootprint:
    """Planar extent of the preshaped hand around a grasped object's axis (m).

    Attributes
    ----------
    half_width : float
        Sideways reach of the preshaped fingers (73.4 mm), plus the 3 mm collision margin and
        0.3 mm for the inflated boxes' corners.
    reach : float
        Reach of the preshaped fingertips beyond the object's axis (35.4 mm) at a full-depth
        grasp, with the same allowance.
    closed_half_width, closed_reach : float
        The same for the closed hand at the grasp (47.4 mm and 43.3 mm).
    max_backoff : float
        Largest distance the grasp may stop short of the object's axis (the side grasp's).
    """

    half_width: float = 0.077
    reach: float = 0.039
    closed_half_width: float = 0.051
    closed_reach: float = 0.047
    max_backoff: float = GraspOptions().max_backoff


def needed_backoff(scene: Scene, object_id: str, phis: ArrayLike,
                   footprint: HandFootprint | None = None) -> NDArray[np.float64]:
    """How far the grasp must stop short of the axis to clear each neighbour (m).

    Parameters
    ----------
    scene : Scene
    object_id : str
    phis : array_like, shape (D,)
        World pull-out directions (rad).
    footprint : HandFootprint, optional

    Returns
    -------
    ndarray, shape (N - 1, D)
        Row k for the k-th other object of ``scene.objects``: the stop-short (m) the
        fingertips need to pass in front of it, ``-inf`` where it stands beside the strip or
        beyond the fingertips (nothing needed). Above ``footprint.max_backoff`` it is a hit.
    """
    fp = footprint or HandFootprint()
    obj = scene.object(object_id)
    others = [o for o in scene.objects if o.id != object_id]
    phis = np.atleast_1d(np.asarray(phis, dtype=float))
    if not others:
        return np.full((0, phis.size), -np.inf)
    delta = np.array([(o.x - obj.x, o.y - obj.y) for o in others])
    radius = np.array([o.radius for o in others])[:, None]
    # along the hand (into the shelf, -u) and sideways of it, for every direction
    a = -(delta[:, :1] * np.cos(phis) + delta[:, 1:] * np.sin(phis))
    b = delta[:, :1] * np.sin(phis) - delta[:, 1:] * np.cos(phis)
    needed = np.maximum(_past(a, b, radius, fp.reach, fp.half_width),
                        _past(a, b, radius, fp.closed_reach, fp.closed_half_width))
    return np.where(needed > 0.0, needed, -np.inf)


def _past(a: NDArray[np.float64], b: NDArray[np.float64], radius: NDArray[np.float64],
          reach: float, half_width: float) -> NDArray[np.float64]:
    """How far the rectangle ``a < reach, |b| < half_width`` must back off to clear the discs.

    Exact for a disc against the rectangle's corner (the rectangle grown by the disc has
    rounded corners); ``-inf`` for a disc beside it.
    """
    side = np.abs(b) - half_width
    depth = np.sqrt(np.clip(radius ** 2 - np.clip(side, 0.0, None) ** 2, 0.0, None))
    return np.where(side < radius, reach + depth - a, -np.inf)


def hand_hits_along(scene: Scene, object_id: str, phis: ArrayLike,
                    footprint: HandFootprint | None = None) -> list[tuple[str, ...]]:
    """:func:`hand_hits` for many directions at once (one footprint evaluation).

    Returns
    -------
    list of tuple of str
        Per direction of ``phis``, the ids of the objects hit, nearest the object first.
    """
    fp = footprint or HandFootprint()
    obj = scene.object(object_id)
    others = sorted((math.hypot(o.x - obj.x, o.y - obj.y), k, o.id)
                    for k, o in enumerate(o for o in scene.objects if o.id != object_id))
    hit = needed_backoff(scene, object_id, phis, fp) > fp.max_backoff
    return [tuple(i for _, k, i in others if hit[k, d]) for d in range(hit.shape[1])]


def hand_hits(scene: Scene, object_id: str, phi: float,
              footprint: HandFootprint | None = None) -> tuple[str, ...]:
    """Objects the hand meets when ``object_id`` is grasped to leave along ``phi``.

    Only neighbours that no allowed stop-short (``footprint.max_backoff``) clears count.

    Parameters
    ----------
    scene : Scene
    object_id : str
    phi : float
        World pull-out direction (rad).
    footprint : HandFootprint, optional

    Returns
    -------
    tuple of str
        Ids of the objects hit, nearest the object first.
    """
    return hand_hits_along(scene, object_id, [phi], footprint)[0]


def grasp_backoff(scene: Scene, object_id: str, phi: float,
                  footprint: HandFootprint | None = None) -> float:
    """Least distance (m) the grasp must stop short of the object's axis to clear neighbours.

    The neighbours behind the object that a stop-short of at most ``footprint.max_backoff``
    clears are cleared; 0 when none is in the way. The hits that remain are
    :func:`hand_hits`'s.
    """
    fp = footprint or HandFootprint()
    needed = needed_backoff(scene, object_id, [phi], fp)[:, 0]
    return float(needed[needed <= fp.max_backoff].max(initial=0.0))
