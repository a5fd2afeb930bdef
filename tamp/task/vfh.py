"""The paper's modified VFH+ obstacle selection (Sec. IV, Alg. 1 and 2).

Per sub-target i (Alg. 2, AccessibilityCheck):

1. ``d_max`` is the largest distance from i to any remaining object, recomputed every time
   (Alg. 1 lines 3-8; open point 5). ``FindObj`` keeps the objects within ``d_max``: all of them.
2. Each obstacle j adds its magnitude ``c^2 (a - b d_j^2)`` to every 1-deg sector in
   ``beta_j +- gamma_j`` (Eq. 3), with c = 1 and, as in the authors' code (open point 2),
   ``b = 0.5``, ``w_s = d_max``, ``a = 1 + b ((w_s - 1) / 2)^2`` (so Eq. 1 holds), each magnitude
   rounded to an integer. Within ``d_max < 1 m`` every obstacle weighs exactly 1 and the histogram
   counts blockers per sector; the weights are kept so the histogram stays the paper's.
3. Direction (open point 3): if i is free under the exact test, it leaves along the free direction
   closest to 0 deg. *Refinement:* the exact interval union replaces "an empty 1-deg sector", so a
   free gap narrower than a sector is not missed and a sampled empty sector never hides a blocked
   one. Otherwise the direction is the midpoint of the run of minimum-magnitude open sectors
   closest to 0 deg (*refinement:* the authors take the midpoint of all minimum sectors, which can
   land between two runs on a non-minimum sector). Of two runs equally close, the robot's left.
4. Obstacle: the one whose bearing is closest to that direction (Alg. 2 lines 9-13), *refined* to
   the obstacles that actually block the direction: one whose C-space interval misses it frees
   nothing there.

The recursion, cycle rule and fallback are :mod:`tamp.task.recursion`'s.
"""

from __future__ import annotations

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.geometry import Layout, preferred_direction
from tamp.task.hand import DISC
from tamp.task.histogram import run_nearest_zero, sector_view
from tamp.task.plan import Plan
from tamp.task.recursion import Choice, plan_with

#: b of Eq. 1 in the authors' code.
MAGNITUDE_B = 0.5


def vfh_magnitudes(distance: np.ndarray) -> np.ndarray:
    """Rounded Eq. 3 magnitudes for obstacles at ``distance`` (m), with w_s = d_max."""
    if distance.size == 0:
        return distance.copy()
    d_max = float(distance.max())
    a = 1.0 + MAGNITUDE_B * ((d_max - 1.0) / 2.0) ** 2
    return np.round(a - MAGNITUDE_B * distance**2)


def choose_vfh(layout: Layout, i: int, present: np.ndarray, excluded: frozenset[int]
               ) -> Choice | None:
    """Alg. 2 (AccessibilityCheck) for sub-target i; see the module docstring."""
    view = sector_view(layout, i, present, excluded)
    values, histogram = view.histogram(view.sum_over(vfh_magnitudes(view.distance)))
    free = view.free()
    if free.shape[0]:
        return Choice(theta=preferred_direction(free), claims_free=True, histogram=histogram,
                      free=free)
    open_ = ~view.closed
    if not open_.any():
        return None
    best = values[open_].min()
    first, last = run_nearest_zero(open_ & (values == best), view.sectors)
    theta = 0.5 * float(view.sectors[first] + view.sectors[last])
    blocking = view.blocking(theta)
    eligible = blocking & ~view.fixed
    obstacle = view.nearest_eligible(theta, eligible)
    if obstacle is None:
        return None
    return Choice(theta=theta, claims_free=False, obstacle=obstacle,
                  blockers=tuple(view.owners[blocking].tolist()), histogram=histogram)


def plan_vfh(scene: Scene, *, layout: Layout | None = None,
             hand: HandModel = DISC) -> Plan:
    """Plan with the modified VFH+ (parameter-free)."""
    return plan_with(scene, choose_vfh, "vfh", layout, hand)
