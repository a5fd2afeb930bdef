"""The grid-hash overlap check finds exactly what comparing every pair finds, in linear memory."""

from __future__ import annotations

import numpy as np
import pytest

from tamp.overlaps import candidate_pairs, worst_overlap
from tamp.scene import OVERLAP_TOLERANCE, Scene, SceneError


def brute_force(xy: np.ndarray, r: np.ndarray, tolerance: float):
    n = len(r)
    a, b = np.triu_indices(n, 1)
    depth = r[a] + r[b] - np.hypot(*(xy[a] - xy[b]).T)
    hit = depth > tolerance
    if not hit.any():
        return None
    a, b, depth = a[hit], b[hit], depth[hit]
    best = np.lexsort((b, a, -depth))[0]
    return int(a[best]), int(b[best]), float(depth[best])


@pytest.mark.parametrize("seed", range(12))
def test_the_worst_overlap_matches_every_pair_compared(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 400))
    # Sizes over four orders of magnitude, as the limits allow, some discs touching exactly.
    r = 10.0 ** rng.uniform(-4, 0, n) * rng.uniform(0.1, 1.0)
    xy = rng.uniform(0, 5.0, (n, 2))
    if seed % 3 == 0:
        r = r * 1e-3  # sparse: usually no overlap at all
    xy[1] = xy[0] + [r[0] + r[1], 0.0]  # tangent: not an overlap
    expected = brute_force(xy, r, OVERLAP_TOLERANCE)
    found = worst_overlap(xy, r, OVERLAP_TOLERANCE)
    assert (found is None) == (expected is None)
    if found is not None:
        assert found[:2] == expected[:2] and found[2] == pytest.approx(expected[2])


def test_every_meeting_pair_is_a_candidate_once() -> None:
    rng = np.random.default_rng(7)
    xy = rng.uniform(0, 1.0, (300, 2))
    r = rng.uniform(0.001, 0.08, 300)
    i, j = candidate_pairs(xy, r)
    pairs = {(min(p, q), max(p, q)) for p, q in zip(i.tolist(), j.tolist(), strict=True)}
    assert len(pairs) == len(i), "no pair twice"
    a, b = np.triu_indices(300, 1)
    meets = np.hypot(*(xy[a] - xy[b]).T) <= r[a] + r[b]
    assert set(zip(a[meets].tolist(), b[meets].tolist(), strict=True)) <= pairs


def test_a_grid_of_ten_thousand_touching_objects_loads_and_an_overlap_is_named() -> None:
    side = 100
    objects = [{"id": f"o{k}", "x": 0.04 + 0.08 * (k % side), "y": 0.04 + 0.08 * (k // side),
                "radius": 0.04} for k in range(side * side)]
    data = {"robot": {"base": [4.0, -0.2], "gripper_radius": 0.035,
                      "approach_half_angle_deg": 45.0},
            "shelf": {"width": 8.0, "depth": 8.0}, "safety_margin": 0.002, "target": "o0",
            "objects": objects}
    assert len(Scene.from_dict(data).objects) == 10_000
    objects[5001]["x"] -= 0.01
    with pytest.raises(SceneError, match="objects 'o5000' and 'o5001' overlap by 10.0 mm"):
        Scene.from_dict(data)
