"""The 1-degree sector grid over the workspace cone, shared by ``vfh`` and ``gaussian``.

A sector is *closed* when no pull-out through it is possible right now whatever the method
removes: the walls close it (docs/design.md, "Walls"), the arm does not reach it
(docs/design.md, "Reach"), or an object that may not be removed for
this sub-target covers it (an ancestor, a wall-trapped object, an object put aside). Closed
sectors carry a value larger than any sum of obstacle magnitudes, so the argmin never lands
there and no obstacle is ever chosen because of a wall.

Angles need no wrapping here: sectors lie inside the cone (|theta| < 90 deg) and every interval
``beta +- gamma`` has ``|beta| <= 180 deg`` and ``gamma <= 90 deg``, so a sector lies in the
wrapped interval exactly when it lies in the unwrapped one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tamp.task.geometry import (
    Layout,
    fixed_intervals,
    obstacle_intervals,
    subtract_intervals,
    wall_window,
)
from tamp.task.plan import Histogram

#: The paper's angular resolution alpha (deg).
SECTOR_DEG = 1.0


@dataclass(frozen=True, eq=False)
class SectorView:
    """Obstacles of sub-target i seen on the sector grid.

    Attributes
    ----------
    sectors : ndarray, shape (S,)
        Sector centres (approach frame, rad): every multiple of 1 deg inside the cone.
    owners, beta, gamma, distance : ndarray, shape (M,)
        As returned by :func:`~tamp.task.geometry.obstacle_intervals`.
    first, last : ndarray of int, shape (M,)
        Each obstacle covers sectors ``first[m] .. last[m]`` (its closed interval, Eq. 3's
        support); ``first > last`` when it covers none.
    fixed : ndarray of bool, shape (M,)
        Owners that may not be removed for this sub-target.
    closed : ndarray of bool, shape (S,)
    window : tuple[float, float]
        The cone intersected with the wall window (rad).
    unreachable : tuple of (ndarray, ndarray)
        The open intervals (rad; starts, ends) out of the arm's reach
        (:func:`~tamp.task.geometry.fixed_intervals`).
    """

    sectors: np.ndarray
    owners: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    distance: np.ndarray
    first: np.ndarray
    last: np.ndarray
    fixed: np.ndarray
    closed: np.ndarray
    window: tuple[float, float]
    unreachable: tuple[np.ndarray, np.ndarray] = (np.empty(0), np.empty(0))

    def sum_over(self, weights: np.ndarray) -> np.ndarray:
        """Per-sector sum of ``weights`` (shape (M,)) over the obstacles covering each sector."""
        size = self.sectors.size
        live = self.first <= self.last
        steps = (np.bincount(self.first[live], weights=weights[live], minlength=size + 1)
                 - np.bincount(self.last[live] + 1, weights=weights[live], minlength=size + 1))
        return np.cumsum(steps[:size])

    def histogram(self, per_sector: np.ndarray) -> tuple[np.ndarray, Histogram]:
        """Per-sector values with closed sectors set high, and the Histogram record.

        Parameters
        ----------
        per_sector : ndarray, shape (S,)
            The method's value in each sector, closed or not.
        """
        closed_value = float(per_sector.max(initial=0.0)) + 1.0
        values = np.where(self.closed, closed_value, per_sector)
        record = Histogram(sectors_deg=np.round(np.degrees(self.sectors), 9), magnitude=values,
                           closed_value=closed_value)
        return values, record

    def free(self) -> np.ndarray:
        """The exact free intervals (rad) of the sub-target, from the intervals held here."""
        starts, ends = self.unreachable
        return subtract_intervals(self.window, np.concatenate([self.beta - self.gamma, starts]),
                                  np.concatenate([self.beta + self.gamma, ends]))

    def blocking(self, theta: float) -> np.ndarray:
        """Mask over owners: the open interval contains theta (exact, not sampled)."""
        return np.abs(theta - self.beta) < self.gamma

    def nearest_eligible(self, theta: float, eligible: np.ndarray) -> int | None:
        """The eligible obstacle whose bearing is closest to theta (rad), or None."""
        if not eligible.any():
            return None
        gap = np.where(eligible, np.abs(self.beta - theta), np.inf)
        return int(self.owners[int(np.argmin(gap))])


def sector_view(layout: Layout, i: int, present: np.ndarray,
                excluded: frozenset[int]) -> SectorView:
    """Build the sector grid of sub-target i, closing what the walls and ``excluded`` close."""
    step = math.radians(SECTOR_DEG)
    half = math.floor(layout.half_angle / step + 1e-9)
    sectors = np.arange(-half, half + 1) * step
    owners, beta, gamma, distance = obstacle_intervals(layout, i, present)
    # Sector k (k = 0 .. 2 half) sits at (k - half) * step.
    first = np.maximum(np.ceil((beta - gamma) / step - 1e-9).astype(int) + half, 0)
    last = np.minimum(np.floor((beta + gamma) / step + 1e-9).astype(int) + half, 2 * half)
    wall_lo, wall_hi = wall_window(layout, i)
    closed = (sectors < wall_lo) | (sectors > wall_hi)
    unreachable = fixed_intervals(layout, i)
    if unreachable[0].size:  # a sector inside an open interval the arm does not reach
        closed |= ((sectors[:, None] > unreachable[0][None, :])
                   & (sectors[:, None] < unreachable[1][None, :])).any(axis=1)
    excluded_mask = np.zeros(layout.n, dtype=bool)
    excluded_mask[list(excluded)] = True
    fixed = excluded_mask[owners]
    view = SectorView(sectors, owners, beta, gamma, distance, first, last, fixed, closed,
                      (max(-layout.half_angle, wall_lo), min(layout.half_angle, wall_hi)),
                      unreachable)
    if fixed.any():
        closed |= view.sum_over(fixed.astype(float)) > 0.5
    return view


def run_nearest_zero(mask: np.ndarray, sectors: np.ndarray) -> tuple[int, int] | None:
    """The maximal run of True in ``mask`` holding the True sector closest to theta = 0.

    Returns inclusive (first, last) indices, or None when ``mask`` has no True. Ties between
    sectors equally close to 0 go to the lower (robot's left) one.
    """
    hits = np.flatnonzero(mask)
    if hits.size == 0:
        return None
    k = int(hits[np.argmin(np.abs(sectors[hits]))])
    flags = mask.tolist()
    first, last = k, k
    while first > 0 and flags[first - 1]:
        first -= 1
    while last + 1 < len(flags) and flags[last + 1]:
        last += 1
    return first, last
