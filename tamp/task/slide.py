"""Slide-and-pull: leave the shelf along two straight legs when one would cross a side wall.

A straight pull-out along world direction phi is closed by a side wall when the corridor's
centre line leaves the front plane closer than its half-width c to the wall
(:func:`tamp.task.walls.wall_window_at`). Two touching objects often part only along such a
slanted direction. A *slide-and-pull* of object i along phi, by ``distance`` s, to the exit
direction ``exit_phi`` is three moves of the held object:

1. **slide**: straight along u = (cos phi, sin phi) by s, from p0 to the turning point
   p1 = p0 + s u, with the hand oriented for phi (its footprint the same as for a straight
   pull along phi);
2. **turn**: about the object's own vertical axis at p1, from phi to ``exit_phi``;
3. **pull**: straight out along ``exit_phi``, a straight pull-out from p1.

The test, for the task layer's hand model (:mod:`tamp.task.hand`; lengths in metres):

- the slide's corridor is the straight one along phi: obstacle j blocks it when phi lies in
  j's interval at p0 (``beta_ij +- gamma_ij``); the walls do not, when p1 keeps ``c`` from
  both side walls (the corridor of the slide ends at p1, inside the shelf);
- the turn sweeps the footprint through every direction between phi and ``exit_phi`` at p1,
  and the pull is the straight one along ``exit_phi`` from p1: obstacle j blocks them when its
  interval at p1 meets that closed arc. At p1 the footprint is taken at full depth (no
  stop-short: the grasp's backoff was fixed at p0);
- ``exit_phi`` lies in p1's own open window (cone and walls), kept :data:`EXIT_INSET` inside
  it, at the end nearest phi: the shortest turn, whose arc every longer one contains;
- with a reach model (``hand.arm_reach``), the arm reaches the grasp along phi at p0 (the
  model measures it alone where the walls close the straight pull-out) and the pull-out
  along ``exit_phi`` from p1.

Candidates lie on a grid: directions :data:`DIRECTION_STEP_DEG` apart over the part of the
cone that the walls close, and slide distances :data:`DISTANCES`. Each candidate is blocked by
a fixed set of obstacles, so "some slide-and-pull of i is free" is a lookup over a boolean
table computed once per object and layout (:func:`compute_tables`, kept by
:meth:`tamp.task.geometry.Layout.slide_table`). The task layer uses it only
where no straight direction is free; the 3D checks still decide every move.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from tamp.core.hand import HandModel
from tamp.task.angles import bearing_to_base, cone_steps, points_out, wrap
from tamp.task.hand import hand_half_angles
from tamp.task.walls import open_windows, wall_window_at

__all__ = ["BATCH_LIMIT", "DIRECTION_STEP_DEG", "DISTANCES", "EXIT_INSET", "Slide", "SlideLayout",
           "SlideTable", "compute_tables", "free_slide"]

#: Most objects whose tables :func:`compute_tables` computes in one sweep.
BATCH_LIMIT = 64
#: Slide distances tried (m), shortest first.
DISTANCES = (0.02, 0.04, 0.06, 0.08, 0.11, 0.15)
#: Spacing of the slide directions tried (deg).
DIRECTION_STEP_DEG = 3.0
#: How far inside the turning point's open window the exit direction is kept (rad): away from
#: the tangent of the corridor with the wall.
EXIT_INSET = math.radians(2.0)


@dataclass(frozen=True)
class Slide:
    """The first leg and the turn of a slide-and-pull (the pick's ``phi`` is the slide's).

    Attributes
    ----------
    distance : float
        Slide length along the pick's direction (m).
    exit_phi : float
        World direction (rad) of the final straight pull from the turning point.
    """

    distance: float
    exit_phi: float

    def turning_point(self, x: float, y: float, phi: float) -> tuple[float, float]:
        """Where an object at (x, y) (m) ends its slide along ``phi`` (rad)."""
        return x + self.distance * math.cos(phi), y + self.distance * math.sin(phi)


@dataclass(frozen=True, eq=False)
class SlideTable:
    """Every geometrically possible slide-and-pull of one object, and what blocks each.

    Attributes
    ----------
    phis : ndarray, shape (K,)
        World slide directions (rad), in preference order (shortest slide, then nearest the
        direction to the robot base).
    distances, exits : ndarray, shape (K,)
        Slide lengths (m) and exit directions (world, rad).
    blocked : ndarray of bool, shape (K, N)
        ``blocked[k, j]``: object j blocks candidate k (the object itself never does).
    thetas : ndarray, shape (K,)
        The slide directions in the object's approach frame (rad), as the test used them
        (:func:`blocked_by` tests other obstacles exactly as the table was made).
    """

    phis: np.ndarray
    distances: np.ndarray
    exits: np.ndarray
    blocked: np.ndarray
    thetas: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def empty(self) -> bool:
        return self.phis.size == 0

    @functools.cached_property
    def slides(self) -> tuple[Slide, ...]:
        """The K candidates as :class:`Slide` values."""
        return tuple(Slide(d, e) for d, e in zip(self.distances.tolist(), self.exits.tolist(),
                                                 strict=True))

    def free(self, present: np.ndarray) -> np.ndarray:
        """Mask of the candidates no object of ``present`` blocks, shape (K,)."""
        return ~(self.blocked & present[None, :]).any(axis=1)

    def first_free(self, present: np.ndarray) -> int | None:
        """Index of the first candidate no present object blocks, or ``None``."""
        if self.empty:
            return None
        free = self.free(present)
        k = int(np.argmax(free))
        return k if free[k] else None


class SlideLayout(Protocol):
    """What the slide tables read of a layout: :class:`tamp.task.geometry.Layout` (which keeps
    its tables and imports this module; this module does not import it)."""

    world_xy: np.ndarray
    radius: np.ndarray
    base_xy: np.ndarray
    half_angle: float
    shelf_width: float
    phi0: np.ndarray
    beta: Any
    gamma: Any
    corridor: np.ndarray
    hand: HandModel

    @property
    def n(self) -> int: ...

    def slide_table(self, i: int) -> SlideTable: ...


def blocked_by(tables: Sequence[SlideTable], hand: HandModel, centres: np.ndarray,
               radii_of: np.ndarray, phi0s: np.ndarray, xy: np.ndarray, radii: np.ndarray
               ) -> list[np.ndarray]:
    """Which of the obstacles at ``xy`` (M, 2) of ``radii`` (M,) (m) block each candidate of
    each table: table k is that of an object of radius ``radii_of[k]`` at ``centres[k]``
    whose direction to the base is ``phi0s[k]`` (rad). One array (K_k, M) per table, element
    for element what :func:`compute_tables` finds for obstacles standing there (the same
    operations on the same values), in one vectorised sweep. The incremental clearing table
    (:mod:`tamp.task.clearing`) tests only the objects a push moved."""
    sizes = [t.phis.size for t in tables]
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    radii = np.asarray(radii, dtype=float)
    if not sum(sizes) or not len(radii):
        return [np.zeros((k, len(radii)), dtype=bool) for k in sizes]
    owner = np.repeat(np.arange(len(tables)), sizes)
    x0, y0 = np.asarray(centres, dtype=float)[owner].T
    radius = np.asarray(radii_of, dtype=float)[owner][:, None]
    phi0 = np.asarray(phi0s, dtype=float)[owner]
    theta = np.concatenate([t.thetas for t in tables])
    phi = np.concatenate([t.phis for t in tables])
    s = np.concatenate([t.distances for t in tables])
    exits = np.concatenate([t.exits for t in tables])
    # at p0: the pair arrays' values (Layout.from_scene) for these obstacles
    dx0 = xy[None, :, 0] - x0[:, None]
    dy0 = xy[None, :, 1] - y0[:, None]
    beta = wrap(np.arctan2(dy0, dx0) - phi0[:, None])
    gamma0 = hand_half_angles(hand, radius, np.hypot(dx0, dy0), radii[None, :])
    blocked = _angle_in(theta[:, None], beta, gamma0)
    x1, y1 = x0 + s * np.cos(phi), y0 + s * np.sin(phi)
    full_depth = replace(hand, stop_short=0.0)
    dx = xy[None, :, 0] - x1[:, None]
    dy = xy[None, :, 1] - y1[:, None]
    gamma1 = hand_half_angles(full_depth, radius, np.hypot(dx, dy), radii[None, :])
    turn = wrap(exits - phi)
    blocked |= _angle_in(np.arctan2(dy, dx), (phi + 0.5 * turn)[:, None],
                         gamma1 + 0.5 * np.abs(turn)[:, None])
    return np.split(blocked, np.cumsum(sizes)[:-1])


def _angle_in(theta: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Whether ``theta`` lies in the open circular interval ``centre +- half`` (rad)."""
    return np.abs(wrap(theta - centre)) < half


def compute_tables(layout: SlideLayout, objects: Sequence[int]) -> list[SlideTable]:
    """The slide tables of ``objects`` (the layout's hand must slide, else they are empty),
    computed in one vectorised sweep per :data:`BATCH_LIMIT` objects. Not kept: the layout
    keeps them (:meth:`tamp.task.geometry.Layout.slide_table`)."""
    out: list[SlideTable] = []
    for start in range(0, len(objects), BATCH_LIMIT):
        out += _build(layout, list(objects[start:start + BATCH_LIMIT]))
    return out


def free_slide(layout: SlideLayout, i: int, present: np.ndarray
               ) -> tuple[float, Slide] | None:
    """The first free slide-and-pull of object i with the objects of ``present`` standing.

    Returns
    -------
    (float, Slide) or None
        The slide's world direction (rad) and the slide; ``None`` when none is free (or the
        hand does not slide).
    """
    table = layout.slide_table(i)
    k = table.first_free(present)
    return None if k is None else (float(table.phis[k]), table.slides[k])


def _empty(n: int) -> SlideTable:
    return SlideTable(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, n), dtype=bool),
                      np.zeros(0))


def _candidates(layout: SlideLayout, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions (approach frame, rad) and distances (m) of object i's candidates, in
    preference order: the cone's wall-closed directions that leave the shelf, nearest the
    direction to the base first, repeated for every distance, shortest first."""
    phi0 = float(layout.phi0[i])
    x0, y0 = layout.world_xy[i].tolist()
    wall_lo, wall_hi = wall_window_at(x0, y0, float(layout.corridor[i]), layout.shelf_width, phi0)
    # k * step in radians (not radians(k * step), a last bit apart for a 3 deg step)
    steps = cone_steps(math.degrees(layout.half_angle), DIRECTION_STEP_DEG)
    thetas = steps * math.radians(DIRECTION_STEP_DEG)
    thetas = thetas[(thetas < wall_lo) | (thetas > wall_hi)]
    thetas = thetas[points_out(phi0 + thetas)]
    return (np.tile(thetas, len(DISTANCES)),
            np.repeat(np.asarray(DISTANCES, dtype=float), thetas.size))


def _build(layout: SlideLayout, objects: list[int]) -> list[SlideTable]:
    """The tables of ``objects``, computed in one sweep over all their candidates."""
    n = layout.n
    if not layout.hand.slide:
        return [_empty(n) for _ in objects]
    parts = [_candidates(layout, i) for i in objects]
    owner = np.repeat(np.arange(len(objects)), [t.size for t, _ in parts])
    if owner.size == 0:
        return [_empty(n) for _ in objects]
    index = np.asarray(objects)[owner]
    theta = np.concatenate([t for t, _ in parts])
    s = np.concatenate([d for _, d in parts])
    phi = layout.phi0[index] + theta
    x0, y0 = layout.world_xy[index, 0], layout.world_xy[index, 1]
    c = layout.corridor[index]
    width = layout.shelf_width
    x1, y1 = x0 + s * np.cos(phi), y0 + s * np.sin(phi)
    # the slide ends inside the shelf, its corridor clear of both side walls
    inside = (x1 >= c) & (x1 <= width - c) & (y1 > 0.0)
    # the turning point's own window, and the exit at its end nearest phi
    phi0_1 = bearing_to_base(x1, y1, layout.base_xy.tolist())
    lo, hi = open_windows(x1, y1, c, width, phi0_1, layout.half_angle)
    keep = inside & (hi - lo > 2.0 * EXIT_INSET)
    rel = wrap(phi - phi0_1)
    exits = phi0_1 + np.minimum(np.maximum(rel, lo + EXIT_INSET), hi - EXIT_INSET)
    reach = layout.hand.arm_reach
    if reach is not None:  # the grasp along phi (where measured) and the pull-out at p1
        radius = layout.radius[index]
        keep &= reach.reaches(x0, y0, phi, radius) & reach.reaches(x1, y1, exits, radius)
    owner, index, theta, s, phi, x1, y1, exits = (
        a[keep] for a in (owner, index, theta, s, phi, x1, y1, exits))
    if index.size == 0:
        return [_empty(n) for _ in objects]
    # the slide: the straight corridor along phi at p0 (rows of the pair arrays)
    if isinstance(layout.beta, np.ndarray):
        beta, gamma0 = layout.beta[index], layout.gamma[index]
    else:  # a large layout's rows, computed on demand
        beta = np.stack([layout.beta[k] for k in index.tolist()]).reshape(-1, n)
        gamma0 = np.stack([layout.gamma[k] for k in index.tolist()]).reshape(-1, n)
    blocked = _angle_in(theta[:, None], beta, gamma0)
    # the turn and the pull at p1: the footprint at full depth against the arc phi..exit
    full_depth = replace(layout.hand, stop_short=0.0)
    dx = layout.world_xy[None, :, 0] - x1[:, None]
    dy = layout.world_xy[None, :, 1] - y1[:, None]
    gamma1 = hand_half_angles(full_depth, layout.radius[index][:, None], np.hypot(dx, dy),
                              layout.radius[None, :])
    turn = wrap(exits - phi)
    blocked |= _angle_in(np.arctan2(dy, dx), (phi + 0.5 * turn)[:, None],
                         gamma1 + 0.5 * np.abs(turn)[:, None])
    blocked[np.arange(index.size), index] = False
    out = []
    for k in range(len(objects)):
        rows = owner == k
        table = SlideTable(phi[rows], s[rows], exits[rows], blocked[rows], theta[rows])
        for a in (table.phis, table.distances, table.exits, table.blocked, table.thetas):
            a.flags.writeable = False
        out.append(table)
    return out
