"""The Gaussian-density competitor (Zacharias et al. 2006, as the paper describes it).

Around sub-target i each obstacle j contributes ``exp(-(theta - beta_j)^2 / (2 sigma_j^2))`` with
``sigma_j = sigma_scale * gamma_j``: the width is set by its enlargement angle, so a near
(wide) obstacle spreads further. The direction is the open 1-deg sector of lowest density. If
that density is below ``threshold`` the sub-target is declared free; otherwise the eligible
obstacle whose bearing is nearest the direction is removed first. A free declaration is not
checked by the method itself: the executor tries it, and a refuted one is counted as a failed
attempt, after which the method removes that nearest obstacle and goes on.

The threshold is hand-tuned, as in the paper; ``scripts/tune_gaussian.py`` picks it on training
seeds disjoint from the evaluation seeds and :data:`TUNED_THRESHOLD` records the value used.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.geometry import Layout, wrap
from tamp.task.hand import DISC
from tamp.task.histogram import SectorView, sector_view
from tamp.task.plan import Plan
from tamp.task.recursion import Choice, plan_with

#: Where scripts/tune_gaussian.py records the tuned threshold.
TUNED_PATH = Path(__file__).with_name("gaussian_tuned.json")
#: Density below which a direction is declared free, as tuned (0.5 if never tuned).
TUNED_THRESHOLD = (float(json.loads(TUNED_PATH.read_text())["threshold"])
                   if TUNED_PATH.exists() else 0.5)


@dataclass(frozen=True)
class GaussianOptions:
    """Parameters of the Gaussian-density method.

    Attributes
    ----------
    threshold : float
        Density (sum of unit-height Gaussians) below which a direction is declared free.
    sigma_scale : float
        sigma_j = sigma_scale * gamma_j (dimensionless).
    """

    threshold: float = TUNED_THRESHOLD
    sigma_scale: float = 1.0


def _density(options: GaussianOptions, view: SectorView) -> np.ndarray:
    """The summed Gaussians per sector: a function of the sub-target and the objects present,
    never of what is excluded."""
    if not view.owners.size:
        return np.zeros(view.sectors.size)
    # one Gaussian per obstacle: a wrapped copy (robot hand) would count it twice
    _, first = np.unique(view.owners, return_index=True)
    sigma = options.sigma_scale * view.gamma[first]
    offset = wrap(view.sectors[:, None] - view.beta[first][None, :])
    return np.exp(-0.5 * (offset / sigma[None, :]) ** 2).sum(axis=1)


def choose_gaussian(options: GaussianOptions, layout: Layout, i: int, present: np.ndarray,
                    excluded: frozenset[int], density: np.ndarray | None = None
                    ) -> Choice | None:
    """One Gaussian-density decision for sub-target i (``density``: its :func:`_density`, when
    the caller kept it)."""
    view = sector_view(layout, i, present, excluded)
    if density is None:
        density = _density(options, view)
    values, histogram = view.histogram(density)
    open_ = ~view.closed
    if not open_.any():
        return None
    candidates = np.flatnonzero(open_)
    order = np.lexsort((np.abs(view.sectors[candidates]), values[candidates]))
    s = int(candidates[order[0]])
    theta = float(view.sectors[s])
    eligible = ~view.fixed
    obstacle = view.nearest_eligible(theta, eligible)
    blockers = tuple(view.owners[view.blocking(theta)].tolist())
    claims_free = bool(values[s] < options.threshold) or obstacle is None
    return Choice(theta=theta, claims_free=claims_free, obstacle=obstacle, blockers=blockers,
                  histogram=histogram)


class _CachedGaussian:
    """:func:`choose_gaussian`, keeping each sub-target's density until ``present`` changes:
    the recursion asks the same sub-target again and again under other exclusions."""

    def __init__(self, options: GaussianOptions) -> None:
        self.options = options
        self.present = b""
        self.densities: dict[int, np.ndarray] = {}

    def __call__(self, layout: Layout, i: int, present: np.ndarray, excluded: frozenset[int]
                 ) -> Choice | None:
        key = present.tobytes()
        if key != self.present:
            self.present, self.densities = key, {}
        density = self.densities.get(i)
        if density is None:
            density = self.densities[i] = _density(
                self.options, sector_view(layout, i, present, excluded))
        return choose_gaussian(self.options, layout, i, present, excluded, density)


def plan_gaussian(scene: Scene, options: GaussianOptions | None = None, *,
                  layout: Layout | None = None, hand: HandModel = DISC) -> Plan:
    """Plan with the Gaussian-density method."""
    return plan_with(scene, _CachedGaussian(options or GaussianOptions()), "gaussian", layout,
                     hand)
