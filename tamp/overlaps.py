"""Overlapping discs in linear time: a multi-level grid hash in numpy.

Comparing every pair of N footprints costs N^2 time and memory (10,000 objects: 10^8 pairs, GBs).
Instead the discs are sorted into size classes, radius in [2^k, 2^(k+1)) m, and each class k is
hashed into square cells of side 2^(k+2) m. Two discs can overlap only when their centres are
closer than the sum of their radii; for a disc of class <= k against one of class k that sum is
below 2^(k+2), so the partner lies in the 3 x 3 cells around the disc's own cell of class k's
grid. Each disc is looked up in the grids of its own class and of every larger class.

Cost: discs of class k that do not overlap each other cover their cells at most
(4 + 2)^2 / pi ~ 12 at a time (the cell side is 4 radii, each disc at least one radius wide), so
each look-up returns a bounded number of candidates as long as the scene is valid; an invalid
scene may return more, but it is refused at its first overlap anyway. Over at most
log2(MAX_SIZE_M / MIN_SIZE_M) ~ 20 classes (:mod:`tamp.limits`), time and memory are O(N).
"""

from __future__ import annotations

import numpy as np


def _cells(coords: np.ndarray, side: float) -> np.ndarray:
    return np.floor(coords / side).astype(np.int64)


def candidate_pairs(xy: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j), i != j, each unordered pair at most once, that may overlap.

    Parameters
    ----------
    xy : ndarray, shape (N, 2)
        Disc centres (m), finite.
    r : ndarray, shape (N,)
        Radii (m), positive and finite.

    Returns
    -------
    i, j : ndarray of int64
        Every pair whose discs meet (centre distance <= r_i + r_j) is among them.
    """
    klass = np.floor(np.log2(r)).astype(np.int64)
    origin = xy.min(axis=0)
    local = xy - origin  # non-negative, so cell indices are too
    out_i: list[np.ndarray] = []
    out_j: list[np.ndarray] = []
    for k in np.unique(klass):
        side = 2.0 ** (int(k) + 2)
        members = np.flatnonzero(klass == k)
        cells = _cells(local[members], side)
        stride = int(cells[:, 1].max()) + 3  # > any row index + 1: keys never collide
        keys = cells[:, 0] * stride + cells[:, 1]
        order = np.argsort(keys, kind="stable")
        sorted_keys, sorted_members = keys[order], members[order]
        queries = np.flatnonzero(klass <= k)
        q_cells = _cells(local[queries], side)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                q_keys = (q_cells[:, 0] + dx) * stride + (q_cells[:, 1] + dy)
                lo = np.searchsorted(sorted_keys, q_keys, side="left")
                hi = np.searchsorted(sorted_keys, q_keys, side="right")
                counts = hi - lo
                total = int(counts.sum())
                if not total:
                    continue
                starts = np.repeat(lo - (np.cumsum(counts) - counts), counts)
                i = np.repeat(queries, counts)
                j = sorted_members[starts + np.arange(total)]
                # A pair inside one class is found from both ends: keep i < j. A smaller disc
                # against a larger class is found once, from the smaller one.
                keep = (klass[i] < k) | (i < j)
                out_i.append(i[keep])
                out_j.append(j[keep])
    if not out_i:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    return np.concatenate(out_i), np.concatenate(out_j)


def worst_overlap(xy: np.ndarray, r: np.ndarray,
                  tolerance: float) -> tuple[int, int, float] | None:
    """The deepest overlap deeper than ``tolerance``, or ``None``.

    Parameters
    ----------
    xy : ndarray, shape (N, 2)
        Disc centres (m).
    r : ndarray, shape (N,)
        Radii (m).
    tolerance : float
        Overlaps up to this depth (m) count as touching.

    Returns
    -------
    (a, b, depth) or None
        ``a < b``, the two discs' indices, and how deep they overlap (m). Among equally deep
        overlaps, the one with the smallest (a, b).
    """
    i, j = candidate_pairs(xy, r)
    if not len(i):
        return None
    a, b = np.minimum(i, j), np.maximum(i, j)
    depth = (r[a] + r[b]) - np.hypot(*(xy[a] - xy[b]).T)
    hit = depth > tolerance
    if not hit.any():
        return None
    a, b, depth = a[hit], b[hit], depth[hit]
    best = np.lexsort((b, a, -depth))[0]
    return int(a[best]), int(b[best]), float(depth[best])
