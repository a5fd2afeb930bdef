"""Slide-and-pull: leave the shelf along two straight legs when one would cross a side wall.

A straight pull-out along world direction phi is closed by a side wall when the corridor's
centre line leaves the front plane closer than its half-width c to the wall
(:func:`tamp.task.geometry.wall_window`). Two touching objects often part only along such a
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
  it, at the end nearest phi: the shortest turn, whose arc every longer one contains.

Candidates lie on a grid: directions :data:`DIRECTION_STEP_DEG` apart over the part of the
cone that the walls close, and slide distances :data:`DISTANCES`. Each candidate is blocked by
a fixed set of obstacles, so "some slide-and-pull of i is free" is a lookup over a boolean
table computed once per object and layout (:func:`slide_table`). The task layer uses it only
where no straight direction is free; the 3D checks still decide every move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tamp.task.hand import hand_half_angles

__all__ = ["DIRECTION_STEP_DEG", "DISTANCES", "EXIT_INSET", "Slide", "SlideTable",
           "free_slide", "slide_table"]

#: Slide distances tried (m), shortest first.
DISTANCES = (0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.10, 0.12, 0.15)
#: Spacing of the slide directions tried (deg).
DIRECTION_STEP_DEG = 2.0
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
    slides : tuple[Slide, ...]
        The K candidates.
    blocked : ndarray of bool, shape (K, N)
        ``blocked[k, j]``: object j blocks candidate k (the object itself never does).
    """

    phis: np.ndarray
    slides: tuple[Slide, ...]
    blocked: np.ndarray

    @property
    def empty(self) -> bool:
        return len(self.slides) == 0

    def first_free(self, present: np.ndarray) -> int | None:
        """Index of the first candidate no present object blocks, or ``None``."""
        if self.empty:
            return None
        free = ~(self.blocked & present[None, :]).any(axis=1)
        k = int(np.argmax(free))
        return k if free[k] else None


def _angle_in(theta: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Whether ``theta`` lies in the open circular interval ``centre +- half`` (rad)."""
    return np.abs((theta - centre + math.pi) % (2.0 * math.pi) - math.pi) < half


def slide_table(layout, i: int) -> SlideTable:
    """The slide-and-pull candidates of object i in ``layout`` (computed once, then cached).

    Parameters
    ----------
    layout : tamp.task.geometry.Layout
        Its hand must allow slides (``layout.hand.slide``); otherwise the table is empty.
    i : int
        Index of the object.
    """
    cache = layout.cache
    key = ("slide", i)
    table = cache.get(key)
    if table is None:
        table = cache[key] = _build(layout, i)
    return table


def free_slide(layout, i: int, present: np.ndarray) -> tuple[float, Slide] | None:
    """The first free slide-and-pull of object i with the objects of ``present`` standing.

    Returns
    -------
    (float, Slide) or None
        The slide's world direction (rad) and the slide; ``None`` when none is free (or the
        hand does not slide).
    """
    table = slide_table(layout, i)
    k = table.first_free(present)
    return None if k is None else (float(table.phis[k]), table.slides[k])


def _empty(n: int) -> SlideTable:
    return SlideTable(np.zeros(0), (), np.zeros((0, n), dtype=bool))


def _build(layout, i: int) -> SlideTable:
    # Imported here: geometry imports this module for its accessibility test.
    from tamp.task.geometry import _open_window, wall_window

    n = layout.n
    hand = layout.hand
    if not hand.slide:
        return _empty(n)
    x0, y0 = layout.world_xy[i].tolist()
    phi0 = float(layout.phi0[i])
    half = layout.half_angle
    c = float(layout.corridor[i])
    width = layout.shelf_width
    wall_lo, wall_hi = wall_window(layout, i)
    step = math.radians(DIRECTION_STEP_DEG)
    count = int(math.floor(half / step + 1e-9))
    thetas = np.arange(-count, count + 1) * step
    thetas = thetas[(thetas < wall_lo) | (thetas > wall_hi)]
    thetas = thetas[np.sin(phi0 + thetas) < 0.0]
    if thetas.size == 0:
        return _empty(n)
    thetas = thetas[np.argsort(np.abs(thetas), kind="stable")]
    # candidates: every distance, each over every direction (shortest slide first)
    theta = np.tile(thetas, len(DISTANCES))
    s = np.repeat(np.asarray(DISTANCES, dtype=float), thetas.size)
    phi = phi0 + theta
    x1, y1 = x0 + s * np.cos(phi), y0 + s * np.sin(phi)
    inside = (x1 >= c) & (x1 <= width - c) & (y1 > 0.0)
    # the turning point's own window and the exit at its end nearest phi
    exits = np.full(theta.shape, np.nan)
    base_x, base_y = layout.base_xy.tolist()
    for k in np.flatnonzero(inside).tolist():
        phi0_1 = math.atan2(base_y - y1[k], base_x - x1[k])
        lo, hi = _open_window(float(x1[k]), float(y1[k]), c, width, phi0_1, half)
        if hi - lo <= 2.0 * EXIT_INSET:
            continue
        rel = (phi[k] - phi0_1 + math.pi) % (2.0 * math.pi) - math.pi
        exits[k] = phi0_1 + min(max(rel, lo + EXIT_INSET), hi - EXIT_INSET)
    keep = np.isfinite(exits)
    if not keep.any():
        return _empty(n)
    theta, s, phi, x1, y1, exits = (a[keep] for a in (theta, s, phi, x1, y1, exits))
    others = np.arange(n) != i
    # the slide: the straight corridor along phi at p0
    blocked = np.zeros((theta.size, n), dtype=bool)
    blocked[:, others] = _angle_in(theta[:, None], layout.beta[i][None, others],
                                   layout.gamma[i][None, others])
    # the turn and the pull at p1: the footprint at full depth against the arc phi..exit
    full_depth = replace(hand, stop_short=0.0)
    dx = layout.world_xy[others, 0][None, :] - x1[:, None]
    dy = layout.world_xy[others, 1][None, :] - y1[:, None]
    distance = np.hypot(dx, dy)
    gamma = hand_half_angles(full_depth, layout.radius[i], distance,
                             layout.radius[others][None, :])
    bearing = np.arctan2(dy, dx)
    arc_mid = phi + 0.5 * ((exits - phi + math.pi) % (2.0 * math.pi) - math.pi)
    arc_half = 0.5 * np.abs((exits - phi + math.pi) % (2.0 * math.pi) - math.pi)
    blocked[:, others] |= _angle_in(bearing, arc_mid[:, None], gamma + arc_half[:, None])
    for a in (phi, blocked):
        a.flags.writeable = False
    slides = tuple(Slide(float(d), float(e)) for d, e in zip(s.tolist(), exits.tolist(),
                                                            strict=True))
    return SlideTable(phi, slides, blocked)
