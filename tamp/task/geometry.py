"""Exact planar accessibility: which straight pull-out directions of an object are free.

Everything here is pure numpy on a :class:`Layout`, the array form of a :class:`~tamp.scene.Scene`.

Angles
------
Directions are measured in the *approach frame* of the object being pulled out (the paper's
convention): ``theta = 0`` points from the object towards the robot base, positive ``theta`` turns
counter-clockwise, which seen from the object looking at the robot is the robot's right (+x
side). The world direction, counter-clockwise from +x, is ``phi = phi0 + theta`` with ``phi0`` from
:func:`base_bearing`. The workspace cone is ``|theta| <= half_angle``.

The blocking model (docs/design.md, "Exact accessibility")
---------------------------------------------------------
* Obstacle j blocks object i in the open interval ``beta_j +- gamma_j`` with
  ``R_ij = r_i + r_s + r_j + r_g`` and ``gamma_j = asin(R_ij / d_ij)``. When ``d_ij <= R_ij``
  (touching neighbours) ``gamma_j`` is clamped to 90 deg: the neighbour blocks the half-plane
  of directions facing it, as in the authors' code (open point 1).
* The side walls block every direction whose centre line leaves the front plane y = 0 closer
  than ``c = r_i + r_s + r_g`` to a wall, and every direction that does not point out of the
  shelf (open point 6). They are fixed blockers that are never removed.
* Blocking intervals are open, so a ray that grazes a C-space disc is free. A direction set
  counts as free only if it has positive width (:data:`MIN_FREE_WIDTH`): a single tangent
  direction between two discs is not a corridor a hand can use.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.angles import bearing_to_base, wrap
from tamp.task.hand import DISC, hand_half_angles
from tamp.task.slide import SlideTable, compute_tables, free_slide
from tamp.task.walls import corridor_for, open_windows, wall_window_at

#: A free interval narrower than this (rad) does not count: 1e-9 rad is 0.5 nm at 0.5 m.
MIN_FREE_WIDTH = 1e-9
#: theta beyond which nothing is ever considered (rad); wall intervals extend to it.
_FAR = math.pi
#: Up to this many objects the pair arrays are precomputed whole; above it they are computed a
#: row at a time when first asked for (:class:`PairRows`): 3 N^2 floats are 96 MB at 2,000
#: objects but 2.4 GB at 10,000. Both give bit-identical values (the same element-wise
#: operations), so the limit changes memory and speed, never a plan.
DENSE_LIMIT = 2000
#: Rows a :class:`PairRows` keeps (least recently used dropped first).
ROWS_KEPT = 256


def _pair_gamma(hand: HandModel, radius_i: Any, radius_j: Any, distance: np.ndarray,
                corridor_i: Any) -> np.ndarray:
    """Enlargement half-angles of obstacles j for objects i (rad), for ``hand``.

    The disc: ``asin(R_ij / d_ij)`` with ``R_ij = c_i + r_j``, clamped to pi/2 when
    ``d_ij <= R_ij``; the robot's hand: its footprint's exact half-angles
    (:func:`tamp.task.hand.hand_half_angles`).
    """
    if not hand.is_disc:
        return hand_half_angles(hand, radius_i, distance, radius_j)
    reach = corridor_i + radius_j
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.arcsin(np.where(distance > reach, reach / distance, 1.0))


class PairRows:
    """The pair arrays of a large layout, one row (object i being pulled out) at a time.

    Row i of distance, beta and gamma is computed on first use, exactly as the dense arrays
    are (:meth:`Layout.from_scene`), and the last :data:`ROWS_KEPT` rows are kept.
    """

    def __init__(self, world_xy: np.ndarray, radius: np.ndarray, phi0: np.ndarray,
                 corridor: np.ndarray, hand: HandModel) -> None:
        self._xy, self._r, self._phi0 = world_xy, radius, phi0
        self._corridor, self._hand = corridor, hand
        self._kept: OrderedDict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()

    @property
    def n(self) -> int:
        return len(self._r)

    def against(self, i: int, others: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance, beta, gamma) of object i against ``others`` (an index array or a slice),
        fresh arrays, element for element the values of :meth:`row` (the diagonal aside)."""
        delta = self._xy[others] - self._xy[i]
        distance = np.hypot(delta[:, 0], delta[:, 1])
        beta = wrap(np.arctan2(delta[:, 1], delta[:, 0]) - self._phi0[i])
        gamma = _pair_gamma(self._hand, self._r[i], self._r[others], distance,
                            self._corridor[i])
        return distance, beta, gamma

    def row(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance, beta, gamma) of object i against every object, read-only."""
        found = self._kept.get(i)
        if found is not None:
            self._kept.move_to_end(i)
            return found
        distance, beta, gamma = self.against(i, slice(None))
        if not self._hand.is_disc:
            gamma[i] = 0.0
        for a in (distance, beta, gamma):
            a.flags.writeable = False
        self._kept[i] = (distance, beta, gamma)
        if len(self._kept) > ROWS_KEPT:
            self._kept.popitem(last=False)
        return distance, beta, gamma


class PairView:
    """One pair array of a :class:`PairRows`, indexed like the dense one: ``[i]``, ``[i, j]``."""

    def __init__(self, rows: PairRows, which: int) -> None:
        self._rows, self._which = rows, which

    @property
    def shape(self) -> tuple[int, int]:
        return (self._rows.n, self._rows.n)

    @property
    def rows(self) -> PairRows:
        return self._rows

    def __getitem__(self, key: Any) -> Any:
        i, rest = key if isinstance(key, tuple) else (key, slice(None))
        return self._rows.row(int(i))[self._which][rest]


@dataclass(frozen=True, eq=False)
class Layout:
    """Array view of a scene for the task layer, with every pairwise quantity precomputed.

    Arrays are read-only. Pair arrays are indexed ``[i, j]``: object i being pulled out, obstacle
    j. Precomputing them (O(N^2) once per scene) keeps a decision in the tens of microseconds;
    above :data:`DENSE_LIMIT` objects they are :class:`PairView` rows computed on demand, so
    memory stays linear in N.

    Attributes
    ----------
    ids : tuple[str, ...]
        Object ids; index k of every array is object ``ids[k]``.
    world_xy : ndarray, shape (N, 2)
        Object centres in the world frame (m).
    radius : ndarray, shape (N,)
        Footprint radii (m).
    base_xy : ndarray, shape (2,)
        Robot base in the world frame (m).
    gripper_radius, safety_margin : float
        r_g and r_s (m).
    half_angle : float
        Half-angle of the workspace cone (rad).
    shelf_width : float
        Interior width (m): the side walls are the planes x = 0 and x = shelf_width.
    target : int
        Index of the scene's target.
    phi0 : ndarray, shape (N,)
        World direction from each object to the base (rad).
    distance : ndarray, shape (N, N)
        Centre distances d_ij (m).
    beta : ndarray, shape (N, N)
        Bearing of j in the approach frame of i (rad, in [-pi, pi)).
    gamma : ndarray, shape (N, N)
        Enlargement half-angle asin(R_ij / d_ij), clamped to pi/2 when d_ij <= R_ij (rad).
    window : ndarray, shape (N, 2)
        Each object's open window: the cone intersected with the wall window (rad).
    hand : HandModel
        The hand the intervals are for: the paper's disc (``gamma = asin(R_ij / d_ij)``) or
        the robot's footprint (:mod:`tamp.task.hand`), whose near field can close more than
        the half-plane facing a neighbour (``gamma`` up to pi).
    corridor : ndarray, shape (N,)
        Half-width c_i of the corridor each object leaves through (m): r_i + r_s + r_g for
        the disc, the hand's strip half-width for the robot's hand.
    unreachable : tuple of (ndarray, ndarray)
        Per object, the disjoint open intervals (approach frame, rad; starts, ends, sorted) of
        directions the arm does not reach from where it stands (``hand.arm_reach``,
        :meth:`~tamp.core.reach.ReachModel.missed_directions`): fixed blockers like the walls,
        never removed. Empty without a reach model.

    What is computed on first use and then kept (never part of its value): the slide-and-pull
    tables (:meth:`slide_table`, :meth:`build_slide_tables`) and the layouts of the same scene
    for other hands (:meth:`for_hand`).
    """

    ids: tuple[str, ...]
    world_xy: np.ndarray
    radius: np.ndarray
    base_xy: np.ndarray
    gripper_radius: float
    safety_margin: float
    half_angle: float
    shelf_width: float
    target: int
    phi0: np.ndarray
    distance: np.ndarray | PairView
    beta: np.ndarray | PairView
    gamma: np.ndarray | PairView
    window: np.ndarray
    hand: HandModel = DISC
    corridor: np.ndarray = field(default_factory=lambda: np.zeros(0))
    unreachable: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    _slide_tables: dict[int, SlideTable] = field(default_factory=dict, init=False, repr=False)
    _other_hands: dict[HandModel, Layout] = field(default_factory=dict, init=False, repr=False)

    @classmethod
    def from_scene(cls, scene: Scene, hand: HandModel = DISC) -> Layout:
        """The layout of ``scene`` for ``hand`` (default the paper's disc)."""
        world_xy = np.array([(o.x, o.y) for o in scene.objects], dtype=float).reshape(-1, 2)
        radius = np.array([o.radius for o in scene.objects], dtype=float)
        base_xy = np.array(scene.robot.base, dtype=float)
        r_g, r_s = scene.robot.gripper_radius, scene.safety_margin
        half_angle = math.radians(hand.half_angle_deg(scene.robot.approach_half_angle_deg))
        phi0 = bearing_to_base(world_xy[:, 0], world_xy[:, 1], base_xy)
        corridor = np.asarray(corridor_for(hand, radius, r_s, r_g))
        pairs: tuple[Any, Any, Any]
        if len(radius) <= DENSE_LIMIT:
            delta = world_xy[None, :, :] - world_xy[:, None, :]
            distance = np.hypot(delta[..., 0], delta[..., 1])
            beta = wrap(np.arctan2(delta[..., 1], delta[..., 0]) - phi0[:, None])
            gamma = _pair_gamma(hand, radius[:, None], radius[None, :], distance,
                                corridor[:, None])
            if not hand.is_disc:
                np.fill_diagonal(gamma, 0.0)
            for a in (distance, beta, gamma):
                a.flags.writeable = False
            pairs = (distance, beta, gamma)
        else:
            rows = PairRows(world_xy, radius, phi0, corridor, hand)
            pairs = (PairView(rows, 0), PairView(rows, 1), PairView(rows, 2))
        window = np.stack(open_windows(world_xy[:, 0], world_xy[:, 1], corridor,
                                       scene.shelf.width, phi0, half_angle), axis=1)
        for a in (world_xy, radius, base_xy, phi0, window, corridor):
            a.flags.writeable = False
        return cls(ids=scene.ids, world_xy=world_xy, radius=radius, base_xy=base_xy,
                   gripper_radius=r_g, safety_margin=r_s, half_angle=half_angle,
                   shelf_width=scene.shelf.width, target=scene.ids.index(scene.target),
                   phi0=phi0, distance=pairs[0], beta=pairs[1], gamma=pairs[2], window=window,
                   hand=hand, corridor=corridor,
                   unreachable=_unreachable(hand, world_xy, radius, phi0))

    @property
    def n(self) -> int:
        return len(self.ids)

    def index(self, object_id: str) -> int:
        return self.ids.index(object_id)

    def all_present(self) -> np.ndarray:
        """A fresh boolean mask with every object present."""
        return np.ones(self.n, dtype=bool)

    def slide_table(self, i: int) -> SlideTable:
        """The slide-and-pull candidates of object i (:mod:`tamp.task.slide`), computed on
        first use and then kept; empty when the hand does not slide."""
        table = self._slide_tables.get(i)
        if table is None:
            self.build_slide_tables([i])
            table = self._slide_tables[i]
        return table

    def build_slide_tables(self, objects: Iterable[int]) -> None:
        """Compute and keep the slide tables of ``objects`` not kept yet, in one vectorised
        sweep per :data:`~tamp.task.slide.BATCH_LIMIT` objects (far cheaper than one at a time,
        for a search that will need most of them; memory stays bounded)."""
        todo = [i for i in objects if i not in self._slide_tables]
        for i, built in zip(todo, compute_tables(self, todo), strict=True):
            self._slide_tables[i] = built

    def for_hand(self, scene: Scene, hand: HandModel) -> Layout:
        """This layout's scene (``scene``, which must be it) laid out for ``hand``: this layout
        when it is for ``hand``, else one made on first use and then kept."""
        if hand == self.hand:
            return self
        other = self._other_hands.get(hand)
        if other is None:
            other = self._other_hands[hand] = Layout.from_scene(scene, hand)
        return other


def _unreachable(hand: HandModel, world_xy: np.ndarray, radius: np.ndarray, phi0: np.ndarray
                 ) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Per object, the directions out of the arm's reach (approach frame, rad), as open
    intervals; none without a reach model."""
    reach = hand.arm_reach
    if reach is None:
        return ()
    missed = reach.missed_at(world_xy[:, 0], world_xy[:, 1], radius)
    centres = reach.grid_phis
    step = math.radians(reach.step_deg)
    out = []
    for i in range(len(phi0)):
        theta = np.sort(wrap(centres[missed[i]] - phi0[i]))
        # merged into disjoint intervals: neighbouring grid directions' intervals overlap,
        # and an owner's intervals must not (optimal's segments toggle each owner's bit)
        starts, ends = [], []
        for t in theta.tolist():
            if ends and t - step <= ends[-1]:
                ends[-1] = t + step
            else:
                starts.append(t - step)
                ends.append(t + step)
        pair = (np.array(starts), np.array(ends))
        for a in pair:
            a.flags.writeable = False
        out.append(pair)
    return tuple(out)


def fixed_intervals(layout: Layout, i: int) -> tuple[np.ndarray, np.ndarray]:
    """The open intervals (approach frame, rad; starts, ends) that close object i's
    directions whatever is removed, beyond its window: the directions out of the arm's
    reach (empty without a reach model)."""
    if not layout.unreachable:
        return np.empty(0), np.empty(0)
    return layout.unreachable[i]


def layout_for(scene: Scene, layout: Layout | None = None, hand: HandModel = DISC) -> Layout:
    """``layout`` if given (it must be ``scene``'s, for ``hand``), else a new one.

    Raises
    ------
    ValueError
        ``layout`` was made from another scene.
    """
    if layout is None:
        return Layout.from_scene(scene, hand)
    same = (layout.hand == hand and layout.ids == scene.ids
            and layout.ids[layout.target] == scene.target
            and layout.gripper_radius == scene.robot.gripper_radius
            and np.array_equal(layout.world_xy,
                               np.array([(o.x, o.y) for o in scene.objects]).reshape(-1, 2))
            and np.array_equal(layout.radius, [o.radius for o in scene.objects]))
    if not same:
        raise ValueError("the layout given was made from another scene")
    return layout


def base_bearing(layout: Layout, i: int) -> float:
    """World direction phi0 (rad, counter-clockwise from +x) from object i to the robot base."""
    return float(layout.phi0[i])


def to_world_deg(layout: Layout, i: int, theta: float) -> float:
    """Convert an approach-frame direction of object i (rad) to world degrees in [0, 360)."""
    return math.degrees(base_bearing(layout, i) + theta) % 360.0


def corridor_half_width(layout: Layout, i: int) -> float:
    """Half-width c (m) of the corridor object i leaves through (``Layout.corridor``)."""
    return float(layout.corridor[i])


def obstacle_intervals(layout: Layout, i: int, present: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Blocking intervals of every present obstacle when object i is pulled out.

    Parameters
    ----------
    layout : Layout
    i : int
        Index of the object being pulled out.
    present : ndarray of bool, shape (N,)
        Objects still on the shelf; ``present[i]`` is ignored.

    Returns
    -------
    owners : ndarray of int
        Obstacle indices, in index order; then, for the robot's hand only, once more each
        obstacle whose interval is wider than a half-plane (its wrapped copy).
    beta, gamma : ndarray
        Bearing of each obstacle in the approach frame of i, and its enlargement half-angle
        (rad; at most pi/2 for the disc, up to pi for the hand): entry m blocks the open
        interval ``beta[m] +- gamma[m]``. A copy's bearing is shifted by 2 pi; the two never
        overlap, so a direction is blocked by each obstacle at most once.
    distance : ndarray
        Centre distance d_ij (m).
    """
    mask = present.copy()
    mask[i] = False
    owners = np.flatnonzero(mask)
    beta, gamma = layout.beta[i, owners], layout.gamma[i, owners]
    distance = layout.distance[i, owners]
    # An interval wider than a half-plane (the robot hand's near field) can wrap round past
    # +-pi into the cone from the other side: that part is its copy shifted by 2 pi.
    wraps = gamma > math.pi / 2
    if wraps.any():
        shift = np.where(beta[wraps] > 0.0, -2.0 * math.pi, 2.0 * math.pi)
        owners = np.concatenate([owners, owners[wraps]])
        beta = np.concatenate([beta, beta[wraps] + shift])
        gamma = np.concatenate([gamma, gamma[wraps]])
        distance = np.concatenate([distance, distance[wraps]])
    return owners, beta, gamma, distance


def wall_window(layout: Layout, i: int) -> tuple[float, float]:
    """Directions (approach frame, rad) the side walls leave open for object i: [lo, hi]
    (:func:`tamp.task.walls.wall_window_at`, with the layout's corridor)."""
    x0, y0 = layout.world_xy[i].tolist()
    return wall_window_at(x0, y0, corridor_half_width(layout, i), layout.shelf_width,
                          base_bearing(layout, i))


def trapped(layout: Layout) -> np.ndarray:
    """Mask of the objects the walls, the cone and the arm's reach leave no way out at all:
    never retrievable as they stand.

    With a hand that slides, an object whose straight directions the walls all close is not
    trapped while some slide-and-pull of it exists (:mod:`tamp.task.slide`).
    """
    closed = layout.window[:, 1] - layout.window[:, 0] <= MIN_FREE_WIDTH
    if layout.unreachable:  # the arm reaches none of the directions the walls leave
        for i in np.flatnonzero(~closed).tolist():
            closed[i] = subtract_intervals(open_window(layout, i),
                                           *fixed_intervals(layout, i)).shape[0] == 0
    if layout.hand.slide:
        which = np.flatnonzero(closed).tolist()
        layout.build_slide_tables(which)  # one sweep for all of them
        for i in which:
            closed[i] = layout.slide_table(i).empty
    return closed


def open_window(layout: Layout, i: int) -> tuple[float, float]:
    """The cone intersected with the wall window (rad); ``lo > hi`` when the walls close it."""
    lo, hi = layout.window[i].tolist()
    return lo, hi


def free_intervals(layout: Layout, i: int, present: np.ndarray) -> np.ndarray:
    """Exact free pull-out directions of object i: the open window minus every obstacle interval.

    Returns
    -------
    ndarray, shape (K, 2)
        Disjoint intervals [lo, hi] (approach frame, rad) sorted by lo, each wider than
        :data:`MIN_FREE_WIDTH`; empty when object i is inaccessible.
    """
    _, beta, gamma, _ = obstacle_intervals(layout, i, present)
    fixed_starts, fixed_ends = fixed_intervals(layout, i)
    return subtract_intervals(open_window(layout, i), np.concatenate([beta - gamma, fixed_starts]),
                              np.concatenate([beta + gamma, fixed_ends]))


def subtract_intervals(window: tuple[float, float], starts: np.ndarray, ends: np.ndarray
                       ) -> np.ndarray:
    """The parts of ``window`` wider than :data:`MIN_FREE_WIDTH` outside every open interval."""
    lo, hi = window
    if hi - lo <= MIN_FREE_WIDTH:
        return np.empty((0, 2))
    keep = (ends > lo) & (starts < hi)
    order = np.argsort(starts[keep], kind="stable")
    # A plain loop over a few dozen intervals beats numpy's per-call overhead.
    free = []
    cursor = lo
    for s, e in zip(starts[keep][order].tolist(), ends[keep][order].tolist(), strict=True):
        if s - cursor > MIN_FREE_WIDTH:
            free.append((cursor, s))
        if e > cursor:
            cursor = e
            if cursor >= hi:
                break
    if hi - cursor > MIN_FREE_WIDTH:
        free.append((cursor, hi))
    return np.array(free, dtype=float).reshape(-1, 2)


#: Radii (m) of the neighbourhoods :func:`is_accessible` tries first on a large layout.
NEAR_RADII = (0.25, 1.0)


def _closed_by_neighbours(layout: Layout, i: int, present: np.ndarray) -> bool:
    """True if the present obstacles near object i alone leave it no straight direction.

    Exact, never a guess: more obstacles only close more, so a window the near ones close is
    closed by all of them, and their intervals are the very values of the layout's rows
    (:meth:`PairRows.against`). Only for a large layout (rows computed on demand), where it
    spares computing object i's row against every object: near neighbours usually close it.
    """
    if not isinstance(layout.beta, PairView):
        return False
    window = open_window(layout, i)
    if window[1] - window[0] <= MIN_FREE_WIDTH:
        return True
    fixed_starts, fixed_ends = fixed_intervals(layout, i)
    rows = layout.beta.rows
    delta = layout.world_xy - layout.world_xy[i]
    squared = delta[:, 0] ** 2 + delta[:, 1] ** 2
    others = present.copy()
    others[i] = False
    for radius in NEAR_RADII:
        near = np.flatnonzero(others & (squared <= radius * radius))
        _, beta, gamma = rows.against(i, near)
        if not layout.hand.is_disc:  # wrapped copies, as obstacle_intervals adds them
            wraps = gamma > math.pi / 2
            beta = np.concatenate([beta, beta[wraps] + np.where(beta[wraps] > 0.0, -2.0 * math.pi,
                                                                2.0 * math.pi)])
            gamma = np.concatenate([gamma, gamma[wraps]])
        if subtract_intervals(window, np.concatenate([beta - gamma, fixed_starts]),
                              np.concatenate([beta + gamma, fixed_ends])).shape[0] == 0:
            return True
    return False


def is_accessible(layout: Layout, i: int, present: np.ndarray) -> bool:
    """True if object i can be pulled out straight in some direction of positive width, or,
    with a hand that slides, by a free slide-and-pull (:func:`tamp.task.slide.free_slide`)."""
    if not _closed_by_neighbours(layout, i, present) and free_intervals(
            layout, i, present).shape[0] > 0:
        return True
    return layout.hand.slide and free_slide(layout, i, present) is not None


def in_intervals(free: np.ndarray, theta: float) -> bool:
    """True if theta (rad) lies in one of the closed intervals ``free`` (shape (K, 2))."""
    return bool(np.any((free[:, 0] <= theta) & (theta <= free[:, 1])))


def is_direction_free(layout: Layout, i: int, present: np.ndarray, theta: float) -> bool:
    """True if direction theta (rad) lies in a free interval of positive width (closed ends).

    A direction squeezed between two touching intervals is not free, matching
    :func:`is_accessible`.
    """
    return in_intervals(free_intervals(layout, i, present), theta)


def preferred_direction(free: np.ndarray, margin: float = math.radians(2.0)) -> float:
    """The free direction closest to theta = 0, kept ``margin`` (rad) inside its interval.

    The margin keeps a reported direction away from the tangent of a neighbouring C-space disc
    (half the interval width when it is narrower than two margins).
    """
    if free.shape[0] == 0:
        raise ValueError("no free interval")
    inset = np.minimum(margin, (free[:, 1] - free[:, 0]) / 2.0)
    lo, hi = free[:, 0] + inset, free[:, 1] - inset
    candidates = np.clip(0.0, lo, hi)
    return float(candidates[np.argmin(np.abs(candidates))])
