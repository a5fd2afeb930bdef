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

import dataclasses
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
from tamp.task.slide import Slide, SlideTable, blocked_by
from tamp.task.walls import leaves_between_walls

__all__ = ["EXCLUDED_HALF_WIDTH", "ClearingTables", "HandPick", "hand_clearing"]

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


def _straight(scene: Scene, i: int, offsets: np.ndarray, walls: bool, hand: HandModel,
              avoid: np.ndarray) -> np.ndarray:
    """Object i's straight candidate directions (world, rad), nearest the base first."""
    obj = scene.objects[i]
    around = bearing_to_base(obj.x, obj.y, scene.robot.base) + offsets
    keep = points_out(around)
    if walls:
        keep &= leaves_between_walls(scene, obj.id, around, DISC)  # the object's corridor
    keep &= _outside_bands(around, avoid)
    if hand.arm_reach is not None:
        keep &= hand.arm_reach.reaches(obj.x, obj.y, around, obj.radius)
    return around[keep]


def _hits(scene: Scene, i: int, candidates: np.ndarray, hand: HandModel,
          others: Sequence[int]) -> np.ndarray:
    """Rows of ``others`` (indices into ``scene.objects``, not i): which hit object i's hand
    along each candidate, shape (len(others), D)."""
    if not candidates.size or not len(others):
        return np.zeros((len(others), candidates.size), dtype=bool)
    objects = scene.objects
    # needed_backoff rows come in scene order, the object itself left out
    few = scene if len(others) == len(objects) - 1 else _replace_objects(
        scene, (objects[i], *(objects[j] for j in others)))
    return needed_backoff(few, objects[i].id, candidates, hand) > hand.stop_short


def _replace_objects(scene: Scene, objects: tuple) -> Scene:
    # a view of some of the scene's objects for the footprint's arithmetic: not a scene to
    # validate or keep
    return dataclasses.replace(scene, objects=objects)


def _entry(scene: Scene, i: int, straight: np.ndarray, hand: HandModel, avoid: np.ndarray,
           table: SlideTable | None) -> tuple[np.ndarray, np.ndarray,
                                              tuple[int, SlideTable | None, np.ndarray]]:
    """Object i's candidates (straight, then its slides' outside the avoided bands), the hit
    rows of every object, and the slide bookkeeping of :class:`_Table`."""
    n = len(scene.objects)
    row = np.zeros((n, straight.size), dtype=bool)
    row[np.arange(n) != i] = _hits(scene, i, straight, hand, [j for j in range(n) if j != i])
    ways: tuple[int, SlideTable | None, np.ndarray] = (straight.size, None, np.zeros(0))
    candidates = straight
    if table is not None:
        kept = _outside_bands(table.phis, avoid)
        candidates = np.concatenate([straight, table.phis[kept]])
        row = np.concatenate([row, table.blocked[kept].T], axis=1)
        ways = (straight.size, table, np.flatnonzero(kept))
    return candidates, row, ways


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
        avoid = np.asarray(excluded.get(obj.id, ()), dtype=float)
        table = (layout.slide_table(i) if layout is not None and obj.id not in straight_only
                 else None)
        candidates, row, ways = _entry(scene, i, _straight(scene, i, offsets, walls, hand,
                                                           avoid), hand, avoid, table)
        phis.append(candidates)
        hits.append(row)
        slides.append(ways)
    return _Table(tuple(phis), tuple(hits), tuple(slides))


class ClearingTables:
    """The footprint search's tables of one scene, and of scenes that differ from it only in
    where a few objects stand (a push's or a pull's prediction), computed incrementally.

    For such a scene only the moved objects' own entries are computed again; every other
    object keeps its candidate directions and slide table, and only the rows of the moved
    objects (which of them hit its hand, which block its slides) are tested again, element
    for element as :func:`hand_clearing` would (:func:`tamp.task.slide.blocked_by`). So
    :func:`hand_clearing` with ``tables=`` gives the very picks it gives without.

    Parameters
    ----------
    scene : Scene
        The scene the candidates are predicted from.
    half_angle_deg, walls, hand, excluded, straight_only
        As :func:`hand_clearing`'s.
    """

    def __init__(self, scene: Scene, *, half_angle_deg: float = SEARCH_CONE_DEG,
                 walls: bool = True, hand: HandModel = PRESHAPED,
                 excluded: Mapping[str, Sequence[float]] | None = None,
                 straight_only: Collection[str] = ()) -> None:
        self.scene = scene
        self._args = (half_angle_deg, walls, hand, dict(excluded or {}), tuple(straight_only))
        self.base = _table(scene, *self._args)

    def same_search(self, half_angle_deg: float, walls: bool, hand: HandModel,
                    excluded: Mapping[str, Sequence[float]] | None,
                    straight_only: Collection[str]) -> bool:
        """Whether a search with these arguments reads these tables."""
        return self._args == (half_angle_deg, walls, hand, dict(excluded or {}),
                              tuple(straight_only))

    def table(self, scene: Scene) -> _Table:
        """The table of ``scene``: the base scene's with moved objects computed again (a
        scene with other objects, or other sizes, is computed whole)."""
        base_objects = self.scene.objects
        if len(scene.objects) != len(base_objects) or any(
                a.id != b.id or a.radius != b.radius or a.height != b.height
                for a, b in zip(base_objects, scene.objects, strict=True)) or (
                scene.shelf != self.scene.shelf or scene.robot != self.scene.robot):
            return _table(scene, *self._args)
        moved = [i for i, (a, b) in enumerate(zip(base_objects, scene.objects, strict=True))
                 if (a.x, a.y) != (b.x, b.y)]
        if not moved:
            return self.base
        half_angle_deg, walls, hand, excluded, straight_only = self._args
        offsets = cone_offsets(half_angle_deg)
        new_tables: dict[int, SlideTable] = {}
        slides_of = [i for i in moved if scene.objects[i].id not in straight_only]
        if hand.slide and slides_of:
            layout = Layout.from_scene(scene, hand)
            layout.build_slide_tables(slides_of)
            new_tables = {i: layout.slide_table(i) for i in slides_of}
        moved_xy = np.array([(scene.objects[j].x, scene.objects[j].y) for j in moved])
        moved_r = np.array([scene.objects[j].radius for j in moved])
        # the moved objects' columns of every other object's slide table, in one sweep
        kept_tables = [i for i, (_, t, _) in enumerate(self.base.slides)
                       if t is not None and i not in moved]
        columns = dict(zip(kept_tables, blocked_by(
            [self.base.slides[i][1] for i in kept_tables], hand,
            np.array([(scene.objects[i].x, scene.objects[i].y) for i in kept_tables]),
            np.array([scene.objects[i].radius for i in kept_tables]),
            np.array([bearing_to_base(scene.objects[i].x, scene.objects[i].y,
                                      scene.robot.base) for i in kept_tables]),
            moved_xy, moved_r), strict=True))
        phis, hits, slides = [], [], []
        for i, obj in enumerate(scene.objects):
            avoid = np.asarray(excluded.get(obj.id, ()), dtype=float)
            if i in moved:
                candidates, row, ways = _entry(scene, i, _straight(
                    scene, i, offsets, walls, hand, avoid), hand, avoid, new_tables.get(i))
            else:
                candidates, row, ways = self._patched(scene, i, moved, columns.get(i), hand)
            phis.append(candidates)
            hits.append(row)
            slides.append(ways)
        return _Table(tuple(phis), tuple(hits), tuple(slides))

    def _patched(self, scene: Scene, i: int, moved: list[int], columns: np.ndarray | None,
                 hand: HandModel):
        """Object i's base entry with the moved objects' rows tested again (``columns``: which
        of them block its slides)."""
        candidates = self.base.phis[i]
        straight, table, kept = self.base.slides[i]
        row = self.base.hits[i].copy()
        row[moved, :straight] = _hits(scene, i, candidates[:straight], hand, moved)
        if table is not None and columns is not None:
            blocked = table.blocked.copy()
            blocked[:, moved] = columns
            table = SlideTable(table.phis, table.distances, table.exits, blocked, table.thetas)
            row[moved, straight:] = blocked[kept.astype(int)][:, moved].T
        return candidates, row, (straight, table, kept)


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
                  pinned: Collection[str] = (), straight_only: Collection[str] = (),
                  tables: ClearingTables | None = None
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
    tables : ClearingTables, optional
        Tables of a scene ``scene`` differs from only in where some objects stand, made for
        the same arguments: the search reads them, computing only what the moves change
        (the same picks as without).

    Returns
    -------
    tuple of HandPick or None
        The picks in order, ending with ``object_id``'s; ``None`` if no sequence within the
        limits exists.
    """
    ids = [o.id for o in scene.objects]
    target = ids.index(object_id)
    if tables is not None and tables.same_search(half_angle_deg, walls, hand, excluded,
                                                 straight_only):
        table = tables.table(scene)
    else:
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
