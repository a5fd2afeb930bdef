"""Large layouts compute pair rows on demand: the same bits, hence the same plans, as dense."""

from __future__ import annotations

import numpy as np
import pytest

import tamp.task.geometry as geometry
from tamp.generator import GeneratorOptions, generate
from tamp.task.geometry import Layout, PairView
from tamp.task.methods import plan


@pytest.mark.parametrize("seed", range(3))
def test_rows_on_demand_equal_the_dense_arrays_bit_for_bit(seed: int, monkeypatch) -> None:
    scene = generate(GeneratorOptions.for_count(60), seed)
    dense = Layout.from_scene(scene)
    monkeypatch.setattr(geometry, "DENSE_LIMIT", 10)
    monkeypatch.setattr(geometry, "ROWS_KEPT", 7)  # rows are dropped and recomputed too
    rows = Layout.from_scene(scene)
    assert isinstance(rows.distance, PairView) and rows.distance.shape == (60, 60)
    owners = np.arange(0, 60, 3)
    for _ in range(2):
        for i in range(60):
            for name in ("distance", "beta", "gamma"):
                full, lazy = getattr(dense, name), getattr(rows, name)
                assert np.array_equal(full[i], lazy[i], equal_nan=True)
                assert np.array_equal(full[i, owners], lazy[i, owners], equal_nan=True)
                assert full[i, 5] == lazy[i, 5] or (np.isnan(full[i, 5]) and np.isnan(lazy[i, 5]))


@pytest.mark.parametrize("method", ["vfh", "baseline", "gaussian", "optimal"])
def test_every_method_plans_the_same_from_rows_on_demand(method: str, monkeypatch) -> None:
    scene = generate(GeneratorOptions(n=10), 4)
    expected = plan(scene, method)
    monkeypatch.setattr(geometry, "DENSE_LIMIT", 3)
    got = plan(scene, method)
    assert got.relocations == expected.relocations
    assert [d.approach_deg for d in got.decisions] == [d.approach_deg for d in expected.decisions]


@pytest.mark.parametrize("hand", ["disc", "robot"])
def test_near_first_accessibility_equals_the_full_test(hand: str, monkeypatch) -> None:
    from tamp.executor.hand import hand_for

    scene = generate(GeneratorOptions.for_count(150), 2)
    model = hand_for(hand, scene, reach=False)  # a shelf too large to measure
    monkeypatch.setattr(geometry, "DENSE_LIMIT", 10)
    layout = Layout.from_scene(scene, model)
    rng = np.random.default_rng(0)
    for present in (layout.all_present(), rng.random(layout.n) < 0.5):
        for i in range(layout.n):
            full = geometry.free_intervals(layout, i, present).shape[0] > 0
            if geometry._closed_by_neighbours(layout, i, present):
                assert not full
            assert geometry.is_accessible(layout, i, present) == (
                full or (model.slide and geometry.free_slide(layout, i, present) is not None))


def test_rows_against_a_subset_are_the_rows_values() -> None:
    scene = generate(GeneratorOptions.for_count(80), 1)
    layout = Layout.from_scene(scene)
    rows = geometry.PairRows(layout.world_xy, layout.radius, layout.phi0, layout.corridor,
                             layout.hand)
    some = np.arange(1, 80, 7)
    for i in range(0, 80, 5):
        for got, full in zip(rows.against(i, some), rows.row(i), strict=True):
            assert np.array_equal(got, full[some], equal_nan=True)
