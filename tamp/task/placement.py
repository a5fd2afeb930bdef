"""Where a relocated obstacle goes: a staging slot, or free space inside the shelf.

Pure geometry: a :class:`PutDownSite` is a staging slot or a spot inside the shelf; the free
staging slots are tried first, then, only once none of them took the object, spots inside the
shelf (:func:`shelf_spots`).

A spot inside the shelf is acceptable for object o when, with o standing there,

1. o overlaps nothing and stays clear of the walls by its corridor half-width;
2. o is accessible itself (the exact interval-union test), along a direction that leaves
   between the walls and where the hand's footprint, its fingers fitted to o, meets no other
   object at the full depth of the grasp (o keeps its place in the hand, so the put-down
   cannot stop short as a pick can): the put-down is the pull-out run backwards, so this is
   the direction the hand brings o in;
3. o blocks neither the target nor the remaining plan: the task layer's plan for the scene
   with o at the spot never picks o, and needs no more relocations than the plan for the
   scene with o gone (as if it had gone to the staging area).

Candidates lie on a square grid over the shelf interior and are tried farthest from the target
first, so a put-down stays out of the target's way even when the plan changes later.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene, SceneError, SceneObject
from tamp.task.angles import bearing_to_base, wrap
from tamp.task.geometry import Layout, free_intervals
from tamp.task.hand import DISC, hand_hits_along
from tamp.task.plan import Plan
from tamp.task.walls import leaves_between_walls

#: Spacing of the candidate grid (m).
GRID_STEP = 0.02


class Place(StrEnum):
    """Where a put-down site stands."""

    STAGING = "staging"
    """A staging-table slot, reached from above and lowered onto."""
    SHELF = "shelf"
    """A spot inside the shelf, reached the way a pick leaves."""


@dataclass(frozen=True)
class PutDownSite:
    """Where a held obstacle is put down, and how the hand gets there.

    Attributes
    ----------
    x, y : float
        Object centre at the site (m, world frame).
    phi : float
        World direction (rad) the object would be pulled out along from there: the hand
        axis points along ``-phi`` at the release, and withdraws along ``phi``.
    place : Place
        ``STAGING``: a staging-table slot, reached from above and lowered onto. ``SHELF``: a
        spot inside the shelf, reached the way a pick leaves: carried in straight along
        ``-phi`` at the retreat height, then lowered.
    """

    x: float
    y: float
    phi: float
    place: Place = Place.STAGING

    @property
    def in_shelf(self) -> bool:
        return self.place == Place.SHELF

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)

    @classmethod
    def staging_slot(cls, slot: tuple[float, float], base_xy: tuple[float, float]
                     ) -> PutDownSite:
        """A staging slot, the hand coming from the robot base's side."""
        return cls(slot[0], slot[1], bearing_to_base(slot[0], slot[1], base_xy))


def shelf_spots(scene: Scene, object_id: str, method: Callable[[Scene], Plan], *,
                hand: HandModel, limit: int = 4, step: float = GRID_STEP
                ) -> tuple[PutDownSite, ...]:
    """Up to ``limit`` acceptable spots for ``object_id``, best first.

    Spots where the hand's footprint (:func:`~tamp.task.hand.hand_hits`, conservative) at
    the full depth of the grasp meets no other object come first, then those where a grasp
    stopped short would clear; the 3D checks of the put-down decide.

    Parameters
    ----------
    scene : Scene
        The scene as observed before the pick, with ``object_id`` still at its place.
    object_id : str
        The obstacle being relocated (never the target).
    method : callable
        The task layer's planner, ``Scene -> Plan``.
    limit : int
        Most spots returned.
    step : float
        Grid spacing (m).
    hand : HandModel
        The robot hand that puts the object down.

    Returns
    -------
    tuple of PutDownSite
        Empty when no spot inside the shelf satisfies the three rules.
    """
    if limit <= 0:
        return ()
    obj = scene.object(object_id)
    rest = scene.without([object_id])
    baseline = method(rest)
    if not baseline.feasible:
        return ()
    budget = len(baseline.relocations or ())
    target = scene.object(scene.target)
    others = np.array([[o.x, o.y, o.radius] for o in rest.objects])
    keep_off = obj.radius + scene.safety_margin + scene.robot.gripper_radius
    xs = np.arange(keep_off, scene.shelf.width - keep_off + 1e-9, step)
    ys = np.arange(keep_off, scene.shelf.depth - keep_off + 1e-9, step)
    grid = np.array([(x, y) for x in xs for y in ys])
    if grid.size == 0:
        return ()
    gaps = np.hypot(grid[:, None, 0] - others[None, :, 0], grid[:, None, 1] - others[None, :, 1])
    clear = np.all(gaps > others[None, :, 2] + obj.radius + scene.safety_margin, axis=1)
    ranked = []
    for x, y in grid[clear]:
        placed = _placed(rest, obj.moved(x, y))
        found = None if placed is None else _put_down_direction(placed, object_id, hand)
        if found is None:
            continue
        phi, hits = found
        far = -math.hypot(x - target.x, y - target.y)
        ranked.append((hits, round(far, 9), float(x), float(y), phi, placed))
    ranked.sort(key=lambda r: r[:4])
    out: list[PutDownSite] = []
    for _, _, x, y, phi, placed in ranked:
        plan = method(placed)
        if not plan.feasible or object_id in (plan.relocations or ()):
            continue
        if len(plan.relocations or ()) > budget:
            continue
        out.append(PutDownSite(x, y, phi, Place.SHELF))
        if len(out) >= limit:
            break
    return tuple(out)


def _placed(rest: Scene, placed_obj: SceneObject) -> Scene | None:
    try:
        return rest.with_objects((*rest.objects, placed_obj))
    except SceneError:  # too close to a wall or a neighbour for the scene contract
        return None


def _put_down_direction(scene: Scene, object_id: str, hand: HandModel
                        ) -> tuple[float, tuple[int, int]] | None:
    """The free direction (rad) with the fewest hand hits, nearest the front; and the hits.

    The hits are counted for the full-depth grasp (``stop_short = 0``) and then for the hand
    as it is (which may stop short); the first count ranks first. ``None`` if the object is
    not accessible at all between the walls.
    """
    layout = Layout.from_scene(scene)
    i = layout.index(object_id)
    free = free_intervals(layout, i, layout.all_present())
    grid = [np.arange(math.ceil(math.degrees(lo)), math.degrees(hi) + 1e-9, 1.0)
            for lo, hi in free.tolist()]
    all_thetas = np.concatenate(grid) if grid else np.zeros(0)
    all_phis = wrap(layout.phi0[i] + np.radians(all_thetas))
    keep = leaves_between_walls(scene, object_id, all_phis, DISC)  # the object's corridor
    if hand.arm_reach is not None:  # the arm must reach the spot's pull-out, to put it there
        spot = scene.object(object_id)
        keep &= hand.arm_reach.reaches(spot.x, spot.y, all_phis, spot.radius)
    thetas, phis = all_thetas[keep].tolist(), all_phis[keep].tolist()
    if not phis:
        return None
    # The object keeps its place in the hand, so the put-down cannot stop short of the axis
    # to clear a neighbour as a pick can: count the hits of the full-depth grasp first.
    full = hand_hits_along(scene, object_id, phis, replace(hand, stop_short=0.0))
    hits = hand_hits_along(scene, object_id, phis, hand)
    # fewest hits, then nearest the front; the first such in grid order on ties
    k = min(range(len(phis)), key=lambda k: (len(full[k]), len(hits[k]), abs(thetas[k])))
    return phis[k], (len(full[k]), len(hits[k]))
