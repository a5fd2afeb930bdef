"""The hand the task layer plans for: the paper's disc, or the robot's real hand as numbers.

A :class:`~tamp.core.hand.HandModel` is a plain value: the task layer stays pure geometry, and
the robot layer (:func:`tamp.robots.hand.hand_model`) computes the real hand's numbers from the
URDF once. This module measures its footprint against the scene.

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

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.grasp import MAX_BACKOFF
from tamp.core.hand import HandKind, HandModel
from tamp.scene import Scene
from tamp.task.angles import SEARCH_CONE_DEG

__all__ = ["DISC", "PRESHAPED", "blocked_half_angle", "grasp_backoff",
           "hand_half_angles", "hand_hits", "hand_hits_along", "needed_backoff"]

#: The paper's model.
DISC = HandModel()

#: The preshaped JACO hand at 0.5 rad, the same for every object radius (docs/design.md, "The
#: hand's footprint"): the preshaped fingertips spread 73.4 mm to either side of the object's
#: axis and reach 35.4 mm beyond it; closed (past contact) they spread 47.4 mm and reach
#: 43.3 mm; each number carries the 3 mm collision margin and 0.3 mm for the inflated boxes'
#: corners. It may stop short by the side grasp's largest backoff
#: (:data:`tamp.core.grasp.MAX_BACKOFF`).
PRESHAPED = HandModel(HandKind.ROBOT, radii=(0.0375,), half_width=(0.077,), reach=(0.039,),
                      closed_half_width=(0.051,), closed_reach=(0.047,),
                      stop_short=MAX_BACKOFF, cone_deg=SEARCH_CONE_DEG)


def blocked_half_angle(distance: ArrayLike, other_radius: ArrayLike, reach: ArrayLike,
                       half_width: ArrayLike) -> NDArray[np.float64]:
    """Half-angle (rad) of the pull-out directions in which one footprint rectangle hits a disc.

    Object i leaves along u; the rectangle ``a < reach, |b| < half_width`` (``a`` along -u,
    beyond i's axis; ``b`` sideways) runs back to the robot. A disc of radius ``other_radius``
    whose centre is ``distance`` from i's axis is hit when its bearing lies within the returned
    angle of u: the Minkowski sum of the rectangle and the disc (a half-strip with rounded
    corners, convex, holding i's axis) meets the circle of radius ``distance`` there. Computed
    exactly from the circle's crossings with the three pieces of that boundary (the strip's
    side, its rounded corner, its far end): the crossing farthest round from u bounds the set.
    Where the hit set is two arcs (a disc just beside the strip, reached again by the corner),
    the gap between them is counted as hit: never clearer than the footprint.

    Parameters
    ----------
    distance, other_radius : array_like
        Centre distance d (m, > 0) and the disc's radius (m).
    reach, half_width : array_like
        The rectangle, reach already shortened by any stop-short (m).

    Returns
    -------
    ndarray
        In [0, pi]; pi when the disc is hit in every direction.
    """
    d, rj, reach_, hw = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                              (distance, other_radius, reach, half_width)))
    side = hw + rj
    # Beyond the grown rectangle's far corner only the strip's side can be crossed, and the
    # crossing nearer the robot bounds the set: the same expression as below, for most pairs
    # at a fraction of the cost.
    far = d > np.hypot(reach_ + rj, side) + 1e-12
    out = np.empty(d.shape)
    out[far] = np.arctan2(side[far], np.sqrt(d[far] * d[far] - side[far] * side[far]))
    near = ~far
    if near.any():
        out[near] = _blocked_near(d[near], rj[near], reach_[near], hw[near])
    return out


def _blocked_near(d: NDArray[np.float64], rj: NDArray[np.float64],
                  reach_: NDArray[np.float64], hw: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`blocked_half_angle` for pairs within reach of the rectangle's corners."""
    side = hw + rj
    end = reach_ + rj
    best = np.full(d.shape, -np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        # the strip's side, b = hw + rj, where a <= reach
        s = np.sqrt(d * d - side * side)
        for a in (-s, s):
            ok = (d >= side) & (a <= reach_)
            best = np.where(ok, np.maximum(best, np.arctan2(side, -a)), best)
        # the far end, a = reach + rj, where |b| <= hw
        b = np.sqrt(d * d - end * end)
        ok = (d >= np.abs(end)) & (b <= hw)
        best = np.where(ok, np.maximum(best, np.arctan2(b, -end)), best)
        # the rounded corner: the circle of radius rj about (reach, hw), where a >= reach and
        # b >= hw
        centre = np.hypot(reach_, hw)
        x = (d * d - rj * rj + centre * centre) / (2.0 * centre)
        h = np.sqrt(d * d - x * x)
        ea, eb = reach_ / centre, hw / centre
        for sign in (-1.0, 1.0):
            a = x * ea - sign * h * eb
            b = x * eb + sign * h * ea
            ok = (d * d >= x * x) & (a >= reach_ - 1e-12) & (b >= hw - 1e-12) & (centre > 0)
            best = np.where(ok, np.maximum(best, np.arctan2(b, -a)), best)
    # no crossing: the whole circle lies inside (the direction straight at the disc always
    # hits, the strip running back to the robot)
    return np.where(np.isfinite(best), best, np.pi)


def hand_half_angles(hand: HandModel, radius: ArrayLike, distance: ArrayLike,
                     other_radius: ArrayLike) -> NDArray[np.float64]:
    """Half-angle (rad) of the directions in which the hand, grasping an object of ``radius``,
    hits a neighbour of ``other_radius`` at ``distance``: the union over its rectangles, each
    shortened by the allowed stop-short (only what no stop-short clears counts)."""
    out = None
    for reach, half_width in hand.rectangles(radius):
        gamma = blocked_half_angle(distance, other_radius, reach - hand.stop_short, half_width)
        out = gamma if out is None else np.maximum(out, gamma)
    assert out is not None
    return out


# -- the footprint against one object's neighbours, direction by direction ------------------


def needed_backoff(scene: Scene, object_id: str, phis: ArrayLike, hand: HandModel
                   ) -> NDArray[np.float64]:
    """How far the grasp must stop short of the axis to clear each neighbour (m).

    Parameters
    ----------
    scene : Scene
    object_id : str
    phis : array_like, shape (D,)
        World pull-out directions (rad).
    hand : HandModel
        A robot hand.

    Returns
    -------
    ndarray, shape (N - 1, D)
        Row k for the k-th other object of ``scene.objects``: the stop-short (m) the
        fingertips need to pass in front of it, ``-inf`` where it stands beside the strip or
        beyond the fingertips (nothing needed). Above ``hand.stop_short`` it is a hit.
    """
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
    needed = np.full(a.shape, -np.inf)
    for reach, half_width in hand.rectangles(obj.radius):
        needed = np.maximum(needed, _past(a, b, radius, float(reach), float(half_width)))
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


def hand_hits_along(scene: Scene, object_id: str, phis: ArrayLike, hand: HandModel
                    ) -> list[tuple[str, ...]]:
    """:func:`hand_hits` for many directions at once (one footprint evaluation).

    Returns
    -------
    list of tuple of str
        Per direction of ``phis``, the ids of the objects hit, nearest the object first.
    """
    obj = scene.object(object_id)
    others = sorted((math.hypot(o.x - obj.x, o.y - obj.y), k, o.id)
                    for k, o in enumerate(o for o in scene.objects if o.id != object_id))
    hit = needed_backoff(scene, object_id, phis, hand) > hand.stop_short
    return [tuple(i for _, k, i in others if hit[k, d]) for d in range(hit.shape[1])]


def hand_hits(scene: Scene, object_id: str, phi: float, hand: HandModel) -> tuple[str, ...]:
    """Objects the hand meets when ``object_id`` is grasped to leave along ``phi``.

    Only neighbours that no allowed stop-short (``hand.stop_short``) clears count.

    Parameters
    ----------
    scene : Scene
    object_id : str
    phi : float
        World pull-out direction (rad).
    hand : HandModel
        A robot hand.

    Returns
    -------
    tuple of str
        Ids of the objects hit, nearest the object first.
    """
    return hand_hits_along(scene, object_id, [phi], hand)[0]


def grasp_backoff(scene: Scene, object_id: str, phi: float, hand: HandModel) -> float:
    """Least distance (m) the grasp must stop short of the object's axis to clear neighbours.

    The neighbours behind the object that a stop-short of at most ``hand.stop_short``
    clears are cleared; 0 when none is in the way. The hits that remain are
    :func:`hand_hits`'s.
    """
    needed = needed_backoff(scene, object_id, [phi], hand)[:, 0]
    return float(needed[needed <= hand.stop_short].max(initial=0.0))
