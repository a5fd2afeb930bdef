"""Specifications shared by every task-layer method, and the rules of each greedy method."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tamp.core.hand import HandModel
from tamp.generator import GeneratorOptions, generate
from tamp.scene import RobotSpec, Scene, SceneObject, Shelf
from tamp.task.gaussian import GaussianOptions, plan_gaussian
from tamp.task.geometry import Layout, free_intervals, is_accessible, wrap
from tamp.task.hand import DISC
from tamp.task.methods import METHODS, get_method, plan
from tamp.task.plan import Plan
from tamp.task.sweep import min_blockers
from tamp.task.vfh import plan_vfh, vfh_magnitudes

GREEDY = ("vfh", "baseline", "gaussian")


def scenes(n: int, seeds: range) -> list[Scene]:
    return [generate(GeneratorOptions(n=n), seed) for seed in seeds]


def replay(scene: Scene, result: Plan, hand: HandModel = DISC) -> None:
    """Assert the plan is physically executable under the exact test for ``hand``, in order."""
    layout = Layout.from_scene(scene, hand)
    present = layout.all_present()
    assert result.feasible, result.reason
    assert result.decisions[-1].object == scene.target
    seen = [d.object for d in result.decisions]
    assert len(seen) == len(set(seen)), "an object is picked twice"
    for d in result.decisions:
        i = layout.index(d.object)
        assert present[i]
        free = free_intervals(layout, i, present)
        assert free.shape[0] > 0, f"{d.object} picked while blocked"
        theta = float(wrap(math.radians(d.approach_deg) - layout.phi0[i]))
        assert theta == pytest.approx(math.radians(d.theta_deg), abs=1e-9)
        tol = 1e-9  # the degree round trip of approach_deg
        assert np.any((free[:, 0] - tol <= theta) & (theta <= free[:, 1] + tol)), \
            f"{d.object}: approach {d.approach_deg:.2f} deg is not free"
        present[i] = False


def signature(result: Plan) -> list[tuple[str, float, tuple[str, ...]]]:
    return [(d.object, d.approach_deg, d.blockers) for d in result.decisions]


def two_rows() -> Scene:
    """A target behind a closed front row of three touching-close cylinders."""
    objects = [SceneObject("t", 0.30, 0.30, 0.035)]
    objects += [SceneObject(f"f{k}", 0.18 + 0.08 * k, 0.20, 0.035) for k in range(4)]
    return Scene(target="t", objects=tuple(objects)).validated()


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("n", [4, 8, 12])
def test_every_pick_is_free_when_its_turn_comes(method: str, n: int) -> None:
    for scene in scenes(n, range(15)):
        replay(scene, plan(scene, method))


@pytest.mark.parametrize("method", list(METHODS))
def test_same_scene_gives_the_same_plan(method: str) -> None:
    for scene in scenes(10, range(5)):
        first, second = plan(scene, method), plan(scene, method)
        assert signature(first) == signature(second)
        assert [d.histogram for d in first.decisions] == [d.histogram for d in second.decisions]


@pytest.mark.parametrize("method", GREEDY)
def test_optimal_is_never_worse(method: str) -> None:
    for scene in scenes(10, range(20)):
        best = len(plan(scene, "optimal").relocations)
        assert best <= len(plan(scene, method).relocations)


@pytest.mark.parametrize("method", list(METHODS))
def test_accessible_target_needs_no_relocation(method: str) -> None:
    scene = Scene(target="t", objects=(SceneObject("t", 0.30, 0.30, 0.035),
                                      SceneObject("a", 0.10, 0.40, 0.035))).validated()
    result = plan(scene, method)
    assert result.relocations == ()
    replay(scene, result)


@pytest.mark.parametrize("method", list(METHODS))
def test_a_target_the_walls_trap_is_infeasible_not_looped_on(method: str) -> None:
    # A narrow, deep shelf with the robot far to the right: every direction of the 45 deg cone
    # runs into the right wall before the corridor (0.072 m half-width) reaches the opening.
    scene = Scene(target="t", shelf=Shelf(width=0.16, depth=0.5),
                  robot=RobotSpec(base=(1.0, -0.05)),
                  objects=(SceneObject("t", 0.04, 0.45, 0.035),)).validated()
    assert min_blockers(Layout.from_scene(scene), 0, np.ones(1, bool)).trapped
    result = plan(scene, method)
    assert not result.feasible
    assert result.relocations is None
    assert "walls" in result.reason


@pytest.mark.parametrize("method", GREEDY)
def test_physical_order_is_post_order(method: str) -> None:
    """An object relocated for another's sake always leaves before it (no ancestor chosen)."""
    for scene in scenes(15, range(10)):
        order = {d.object: k for k, d in enumerate(plan(scene, method).decisions)}
        for d in plan(scene, method).decisions:
            if d.parent is not None:
                assert order[d.object] < order[d.parent]


@pytest.mark.parametrize("n", [20, 40, 60])
def test_vfh_terminates_on_dense_scenes(n: int) -> None:
    side = 0.5 * math.sqrt(n / 20)
    options = GeneratorOptions(n=n, area=(side, 0.5 * n / 20 if n > 20 else 0.5))
    for seed in range(5):
        scene = generate(options, seed)
        result = plan_vfh(scene)
        replay(scene, result)
        assert len(result.decisions) <= n


def test_vfh_never_chooses_an_object_the_walls_trap() -> None:
    for scene in scenes(15, range(30)):
        layout = Layout.from_scene(scene)
        everyone = layout.all_present()
        trapped = {layout.ids[j] for j in range(layout.n)
                   if min_blockers(layout, j, everyone).trapped}
        assert not trapped & set(plan_vfh(scene).relocations)


def test_vfh_histogram_counts_blockers_per_sector() -> None:
    scene = two_rows()
    target = plan_vfh(scene).decisions[-1]
    hist = target.histogram
    assert hist is not None
    layout = Layout.from_scene(scene)
    i = layout.target
    counts = []
    for z in np.radians(hist.sectors_deg):
        beta, gamma = layout.beta[i], layout.gamma[i]
        counts.append(sum(1 for j in range(layout.n) if j != i and abs(z - beta[j]) <= gamma[j]))
    open_ = ~hist.closed
    assert np.array_equal(hist.magnitude[open_], np.array(counts, dtype=float)[open_])
    assert hist.magnitude.min() >= 1, "the target is blocked in every sector"


def test_vfh_weights_are_one_within_a_metre_and_follow_eq3_beyond() -> None:
    near = np.array([0.05, 0.3, 0.7])
    assert np.array_equal(vfh_magnitudes(near), np.ones(3))
    far = np.array([0.5, 2.0, 3.0])  # w_s = 3 m: a = 1 + 0.5, magnitude = 1.5 - 0.5 d^2
    assert np.array_equal(vfh_magnitudes(far), np.round(1.5 - 0.5 * far**2))


def test_vfh_removes_a_blocker_of_the_least_blocked_direction() -> None:
    scene = two_rows()
    result = plan_vfh(scene)
    replay(scene, result)
    layout = Layout.from_scene(scene)
    assert not is_accessible(layout, layout.target, layout.all_present())
    target = result.decisions[-1]
    for_target = [d.object for d in result.decisions if d.parent == "t"]
    assert for_target[0] in target.blockers
    # One gap in the front row, and the picks that free the row's member, are enough.
    assert len(result.relocations) <= len(plan(scene, "baseline").relocations)


def test_baseline_clears_the_straight_line_even_when_a_detour_is_free() -> None:
    # One obstacle 0.25 m in front blocks +-34.6 deg; the walls leave +-37.2 deg open.
    scene = Scene(target="t", objects=(SceneObject("t", 0.30, 0.30, 0.035),
                                      SceneObject("a", 0.30, 0.05, 0.035))).validated()
    assert plan(scene, "baseline").relocations == ("a",)
    assert plan_vfh(scene).relocations == ()


def test_gaussian_counts_refuted_free_claims_and_still_succeeds() -> None:
    scene = two_rows()
    reckless = plan_gaussian(scene, GaussianOptions(threshold=1e9))
    assert reckless.failed_attempts >= 1
    replay(scene, reckless)


def test_unknown_method_is_rejected_with_the_known_names() -> None:
    with pytest.raises(ValueError, match="known: vfh, baseline, gaussian, optimal"):
        get_method("astar")


@pytest.mark.parametrize("method", list(METHODS))
def test_a_layout_made_once_gives_the_same_plan_and_one_of_another_scene_is_refused(
        method: str) -> None:
    scene = scenes(8, range(1))[0]
    first = scene.objects[0]
    other = scene.with_objects((first.moved(first.x + 0.001, first.y), *scene.objects[1:]))
    layout = Layout.from_scene(scene)
    assert signature(get_method(method)(scene, layout=layout)) == signature(plan(scene, method))
    with pytest.raises(ValueError, match="another scene"):
        get_method(method)(other, layout=layout)


#: The preshaped JACO hand's footprint at 0.5 rad (as measured before the fitted opening).
ROBOT_HAND = HandModel("robot", radii=(0.0375,), half_width=(0.077,), reach=(0.039,),
                       closed_half_width=(0.051,), closed_reach=(0.047,), stop_short=0.03)


@pytest.mark.parametrize("method", list(METHODS))
def test_every_pick_is_free_under_the_robot_hand_when_the_plan_is_for_it(method: str) -> None:
    planned = 0
    for scene in scenes(8, range(10)):
        result = plan(scene, method, hand=ROBOT_HAND)
        assert result.hand == "robot"
        if result.feasible:
            replay(scene, result, ROBOT_HAND)
            planned += 1
    assert planned >= 5  # the robot hand leaves most of these scenes retrievable
