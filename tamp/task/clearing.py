"""Which objects to take out so the real hand can grasp one: a search under the hand's footprint.

The task layer plans with a gripper disc; the preshaped hand is wider (:mod:`tamp.executor.hand`).
When the 3D checks find the hand blocked at an object, relocating the object in the way is not
enough if that one is hand-blocked in turn, often by the very object it blocks (two neighbours
side by side). :func:`hand_clearing` searches breadth-first over removal sets for the fewest
picks, each with a direction of the search cone where the footprint meets no remaining object
and the corridor leaves between the side walls, that end with the object itself. With a hand
that slides, each object's free slide-and-pulls (:mod:`tamp.task.slide`) count as ways out too.
Its first pick is the one to make now; after it the episode observes and replans as always.

The footprint is conservative and knows no IK: the 3D checks still decide every pick.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.angles import SEARCH_CONE_DEG, bearing_to_base, cone_offsets, points_out, wrap
from tamp.task.geometry import Layout
from tamp.task.hand import DISC, PRESHAPED, needed_backoff
from tamp.task.slide import Slide, SlideTable
from tamp.task.walls import leaves_between_walls

__all__ = ["EXCLUDED_HALF_WIDTH", "HandPick", "hand_clearing"]

#: Half-width (rad) of the band left out around each excluded direction: the executor tries
#: directions 5 deg apart, so a failed one stands for the untried ones up to its neighbours.
EXCLUDED_HALF_WIDTH = math.radians(5.0)


@dataclass(frozen=True)
class HandPick:
    """One pick of a clearing sequence.

    Attributes
    ----------
    object : str
    phi : float
        World pull-out direction (rad) where the footprint is clear, the one nearest the
        direction to the robot base (straight ones before slides).
    slide : Slide | None
        The slide-and-pull ``phi`` is the first leg of; ``None`` for a straight pull-out.
    """

    object: str
    phi: float
    slide: Slide | None = None


@dataclass(frozen=True)
class _Table:
    """Per object: its candidate directions, and which other object hits the hand in each."""

    phis: tuple[np.ndarray, ...]  # (D_i,) rad, nearest the direction to the base first
    hits: tuple[np.ndarray, ...]  # (N, D_i) bool, row j: object j hits i's hand (row i False)
    # per object: its straight directions' count, its slide table and the kept candidates'
    # indices in it (the Slide values are made only for the picks returned)
    slides: tuple[tuple[int, SlideTable | None, np.ndarray], ...]

    def way(self, i: int, k: int) -> Slide | None:
        """The slide of object i's direction k, or ``None`` for a straight one."""
        straight, table, kept = self.slides[i]
        return None if k < straight or table is None else table.slides[int(kept[k - straight])]


def _outside_bands(phis: np.ndarray, avoid: np.ndarray) -> np.ndarray:
    """Mask of the directions ``phis`` farther than :data:`EXCLUDED_HALF_WIDTH` from every
    direction of ``avoid`` (rad)."""
    if not avoid.size:
        return np.ones(phis.shape, dtype=bool)
    return ~(np.abs(wrap(phis[:, None] - avoid[None, :])) < EXCLUDED_HALF_WIDTH).any(axis=1)


def _table(scene: Scene, half_angle_deg: float, walls: bool, hand: HandModel,
           excluded: Mapping[str, Sequence[float]], straight_only: Collection[str] = ()
           ) -> _Table:
    offsets = cone_offsets(half_angle_deg)
    phis, hits, slides = [], [], []
    layout = Layout.from_scene(scene, hand) if hand.slide else None
    if layout is not None:  # one vectorised sweep for every object's table
        layout.build_slide_tables([i for i, o in enumerate(scene.objects)
                                   if o.id not in straight_only])
    for i, obj in enumerate(scene.objects):
        phi0 = bearing_to_base(obj.x, obj.y, scene.robot.base)
        avoid = np.asarray(excluded.get(obj.id, ()), dtype=float)
        around = phi0 + offsets
        keep = points_out(around)
        if walls:
            keep &= leaves_between_walls(scene, obj.id, around, DISC)  # the object's corridor
        keep &= _outside_bands(around, avoid)
        if hand.arm_reach is not None:
            keep &= hand.arm_reach.reaches(obj.x, obj.y, around, obj.radius)
        candidates = around[keep]
        row = np.zeros((len(scene.objects), candidates.size), dtype=bool)
        if candidates.size:
            hit = needed_backoff(scene, obj.id, candidates, hand) > hand.stop_short
            row[np.arange(len(scene.objects)) != i] = hit
        ways: tuple[int, SlideTable | None, np.ndarray] = (candidates.size, None, np.zeros(0))
        if layout is not None and obj.id not in straight_only:
            table = layout.slide_table(i)
            kept = _outside_bands(table.phis, avoid)
            candidates = np.concatenate([candidates, table.phis[kept]])
            row = np.concatenate([row, table.blocked[kept].T], axis=1)
            ways = (ways[0], table, np.flatnonzero(kept))
        phis.append(candidates)
        hits.append(row)
        slides.append(ways)
    return _Table(tuple(phis), tuple(hits), tuple(slides))


def _clear_direction(table: _Table, i: int, present: np.ndarray
                     ) -> tuple[float, Slide | None] | None:
    clear = ~table.hits[i][present].any(axis=0)
    k = int(np.argmax(clear)) if clear.size else 0
    return (float(table.phis[i][k]), table.way(i, k)) if clear.size and clear[k] else None


def hand_clearing(scene: Scene, object_id: str, *,
                  half_angle_deg: float = SEARCH_CONE_DEG,
                  walls: bool = True, hand: HandModel = PRESHAPED,
                  max_picks: int = 12, max_states: int = 20000,
                  excluded: Mapping[str, Sequence[float]] | None = None,
                  pinned: Collection[str] = (), straight_only: Collection[str] = ()
                  ) -> tuple[HandPick, ...] | None:
    """The fewest picks, under the hand's footprint, after which ``object_id`` can be grasped.

    Parameters
    ----------
    scene : Scene
    object_id : str
        The object to make graspable (the target or a sub-target).
    half_angle_deg : float
        Half-angle of the cone of directions searched around the direction to the robot base
        (deg, 1 deg grid).
    walls : bool
        Keep only directions whose corridor leaves between the side walls.
    hand : HandModel
        The robot hand whose footprint must clear the neighbours.
    max_picks : int
        Longest sequence searched, ``object_id``'s own pick included.
    max_states : int
        Removal sets examined before giving up (bounds the time at N = 20).
    excluded : mapping of str to sequence of float, optional
        World directions (rad) per object that do not count, each with the
        :data:`EXCLUDED_HALF_WIDTH` around it (directions the arm was found not to reach).
    pinned : collection of str
        Objects never picked (the arm reached none of their directions): the sequence must
        work around them.
    straight_only : collection of str
        Objects whose slide-and-pulls do not count (the arm was found not to reach them).

    Returns
    -------
    tuple of HandPick or None
        The picks in order, ending with ``object_id``'s; ``None`` if no sequence within the
        limits exists.
    """
    ids = [o.id for o in scene.objects]
    target = ids.index(object_id)
    table = _table(scene, half_angle_deg, walls, hand, excluded or {}, straight_only)
    start = np.ones(len(ids), dtype=bool)
    parent: dict[bytes, tuple[bytes, HandPick] | None] = {start.tobytes(): None}
    queue = deque([(start, 0)])
    while queue:
        present, depth = queue.popleft()
        way = _clear_direction(table, target, present)
        if way is not None:
            picks = [HandPick(object_id, *way)]
            key = present.tobytes()
            while parent[key] is not None:
                key, pick = parent[key]
                picks.append(pick)
            return tuple(reversed(picks))
        if depth + 1 >= max_picks:
            continue
        for j in np.flatnonzero(present):
            if j == target or ids[j] in pinned:
                continue
            after = present.copy()
            after[j] = False
            key = after.tobytes()
            if key in parent:
                continue
            way = _clear_direction(table, int(j), present)
            if way is None:
                continue
            parent[key] = (present.tobytes(), HandPick(ids[j], *way))
            if len(parent) > max_states:
                return None
            queue.append((after, depth + 1))
    return None
