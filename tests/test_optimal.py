"""Specification of the ``optimal`` task-layer method (docs/design.md, "Optimal")."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tamp.scene import RobotSpec, Scene, SceneObject, Shelf
from tamp.task.geometry import (
    Layout,
    base_bearing,
    is_accessible,
    is_direction_free,
    wrap,
)
from tamp.task.optimal import OptimalOptions, plan_optimal
from tamp.task.plan import Plan
from tamp.task.sweep import min_blockers


# ------------------------------------------------------------------ scenes
def _scene(objects, target, *, width=0.6, depth=0.5, base=(0.30, -0.20), half_angle=45.0):
    return Scene(
        target=target,
        objects=tuple(SceneObject(id=i, x=x, y=y, radius=r) for i, x, y, r in objects),
        robot=RobotSpec(base=base, approach_half_angle_deg=half_angle),
        shelf=Shelf(width=width, depth=depth),
    ).validated()


def _random_scene(rng: np.random.Generator, n: int, *, width: float = 0.6, depth: float = 0.5,
                  area: tuple[float, float] = (0.5, 0.5), blocked_target: bool = True
                  ) -> Scene | None:
    """Cylinders of diameter U(6, 7.5) cm placed uniformly without overlap in an area centred
    across the shelf (the paper's distribution with the defaults); None if they do not fit or
    no object is blocked when a blocked target is asked for."""
    x0 = (width - area[0]) / 2.0
    placed: list[tuple[float, float, float]] = []
    for _ in range(20_000):
        if len(placed) == n:
            break
        r = rng.uniform(0.03, 0.0375)
        x, y = rng.uniform(x0 + r, x0 + area[0] - r), rng.uniform(r, area[1] - r)
        if all(math.hypot(x - a, y - b) >= r + c for a, b, c in placed):
            placed.append((x, y, r))
    else:
        return None
    scene = _scene([(f"o{k}", x, y, r) for k, (x, y, r) in enumerate(placed)], "o0",
                   width=width, depth=depth, base=(width / 2.0, -0.20))
    layout = Layout.from_scene(scene)
    pool = [k for k in range(n) if not blocked_target
            or not is_accessible(layout, k, layout.all_present())]
    if not pool:
        return None
    return replace(scene, target=scene.ids[pool[int(rng.integers(len(pool)))]])


def _small_varied_scene(seed: int) -> Scene | None:
    """N <= 7 in a compact area, in shelves down to 0.13 m wide, some with the robot base
    anywhere in front and a random cone: dense chains, walls that close cones, infeasible
    targets."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    width = rng.uniform(0.13, 0.6)
    area = (min(width, rng.uniform(0.15, 0.3)), rng.uniform(0.15, 0.35))
    scene = _random_scene(rng, n, width=width, area=area, blocked_target=bool(seed % 2))
    if scene is not None and seed % 3 == 0:
        scene = replace(scene, robot=RobotSpec(
            base=(float(rng.uniform(-0.3, width + 0.3)), float(rng.uniform(-0.4, -0.02))),
            approach_half_angle_deg=float(rng.uniform(20.0, 70.0))))
    return scene


# ------------------------------------------------------------- references
def _brute_force(scene: Scene) -> int | None:
    """The definition, literally: breadth-first over removal sets, an object may leave when the
    exact test finds it accessible among the objects still present (target included). Returns
    the fewest removals after which the target is accessible, or None."""
    layout = Layout.from_scene(scene)
    t, n = layout.target, layout.n

    def present(removed: frozenset[int]) -> np.ndarray:
        mask = layout.all_present()
        mask[list(removed)] = False
        return mask

    level, seen = {frozenset()}, {frozenset()}
    for depth in range(n):
        if any(is_accessible(layout, t, present(r)) for r in level):
            return depth
        following = set()
        for removed in level:
            p = present(removed)
            for j in range(n):
                if j != t and p[j] and is_accessible(layout, j, p):
                    grown = removed | {j}
                    if grown not in seen:
                        seen.add(grown)
                        following.add(grown)
        level = following
    return None


def _assert_executable(scene: Scene, plan: Plan) -> None:
    """Every pick is accessible at its turn along its reported direction; the target is last."""
    layout = Layout.from_scene(scene)
    assert plan.feasible
    assert plan.decisions[-1].object == scene.target
    assert [d.object for d in plan.decisions].count(scene.target) == 1
    assert len({d.object for d in plan.decisions}) == len(plan.decisions)
    present = layout.all_present()
    for d in plan.decisions:
        i = layout.index(d.object)
        assert is_accessible(layout, i, present), d.object
        theta = float(wrap(math.radians(d.approach_deg) - base_bearing(layout, i)))
        assert theta == pytest.approx(math.radians(d.theta_deg), abs=1e-9)
        assert is_direction_free(layout, i, present, theta), d.object
        present[i] = False


def _essence(plan: Plan):
    return [(d.object, d.approach_deg, d.parent, d.blockers) for d in plan.decisions]


# ------------------------------------------------------------ hand-made
#: T needs A and B gone (each covers T's whole cone); C stands right in front of A and covers
#: A's whole cone; B and C can leave at once. The optimum is 3: the pair plus the chain.
CHAIN = _scene([("T", 0.30, 0.40, 0.034), ("A", 0.26, 0.30, 0.034),
                ("B", 0.34, 0.30, 0.034), ("C", 0.26, 0.22, 0.034)], "T")


def test_chain_case_relocates_both_blockers_and_the_blocker_of_one():
    layout = Layout.from_scene(CHAIN)
    assert min_blockers(layout, layout.target, layout.all_present()).count == 2
    plan = plan_optimal(CHAIN)
    assert sorted(plan.relocations) == ["A", "B", "C"]
    order = list(plan.relocations)
    assert order.index("C") < order.index("A")
    assert plan.extras["exact"] is True
    assert _brute_force(CHAIN) == 3
    _assert_executable(CHAIN, plan)


def test_parents_say_whom_each_relocation_made_room_for():
    decisions = {d.object: d for d in plan_optimal(CHAIN).decisions}
    assert decisions["C"].parent == "A"
    assert decisions["A"].parent == "T" and decisions["B"].parent == "T"
    assert decisions["T"].parent is None
    assert decisions["A"].blockers == ("C",)
    assert sorted(decisions["T"].blockers) == ["A", "B"]


def test_accessible_target_needs_zero_relocations():
    scene = _scene([("T", 0.30, 0.10, 0.034), ("A", 0.10, 0.40, 0.034)], "T")
    plan = plan_optimal(scene)
    assert plan.feasible and plan.relocations == ()
    assert [d.object for d in plan.decisions] == ["T"]
    assert plan.decisions[0].theta_deg == pytest.approx(0.0)
    assert plan.extras["exact"] is True


def test_target_walled_in_is_infeasible_with_reason():
    # A 0.10 m shelf: the corridor (r + r_s + r_g = 0.071 m) clears neither wall.
    scene = _scene([("T", 0.05, 0.30, 0.034)], "T", width=0.10, base=(0.05, -0.20))
    plan = plan_optimal(scene)
    assert not plan.feasible and plan.decisions == () and plan.relocations is None
    assert "walls" in plan.reason and "'T'" in plan.reason


def test_target_behind_a_walled_in_blocker_is_infeasible_with_reason():
    # The small target fits its 0.12 m shelf; the big blocker in front of it never can leave.
    scene = _scene([("T", 0.06, 0.40, 0.01), ("A", 0.06, 0.20, 0.034)], "T",
                   width=0.12, base=(0.06, -0.20))
    plan = plan_optimal(scene)
    assert not plan.feasible and plan.decisions == ()
    assert "never leave" in plan.reason
    assert _brute_force(scene) is None


def test_blockers_that_block_each_other_make_the_target_infeasible():
    # A and B touch; the walls close their outer sides, so each waits on the other.
    scene = _scene([("T", 0.08, 0.40, 0.03), ("A", 0.0375, 0.20, 0.035),
                    ("B", 0.1225, 0.20, 0.035)], "T", width=0.16, base=(0.08, -0.20))
    plan = plan_optimal(scene)
    assert not plan.feasible and plan.decisions == ()
    assert "no order of removals" in plan.reason
    assert plan.extras["exact"] is True
    assert _brute_force(scene) is None


# ----------------------------------------------------------- random scenes
def test_relocation_count_equals_brute_force_on_small_random_scenes():
    answers = []
    for seed in range(400):
        scene = _small_varied_scene(seed)
        if scene is None:
            continue
        expected = _brute_force(scene)
        plan = plan_optimal(scene)
        got = len(plan.relocations) if plan.feasible else None
        assert got == expected, (seed, scene.to_json())
        assert plan.extras["exact"] is True
        if plan.feasible:
            _assert_executable(scene, plan)
        answers.append(expected)
    # The sample must exercise chains and infeasible targets, not only easy cases.
    assert len(answers) > 250
    assert None in answers and max(a for a in answers if a is not None) >= 4


@pytest.mark.parametrize("n", [10, 20])
def test_every_plan_on_paper_scenes_is_executable_and_proven(n):
    rng = np.random.default_rng(1000 + n)
    checked = 0
    while checked < 25:
        scene = _random_scene(rng, n)
        if scene is None:
            continue
        plan = plan_optimal(scene)
        _assert_executable(scene, plan)
        layout = Layout.from_scene(scene)
        assert len(plan.relocations) >= plan.extras["lower_bound"]
        assert plan.extras["lower_bound"] >= min_blockers(
            layout, layout.target, layout.all_present()).count >= 1
        assert plan.extras["exact"] is True
        assert plan.planning_time_ms > 0.0
        assert sum(d.time_ms for d in plan.decisions) <= plan.planning_time_ms
        checked += 1


def test_same_scene_gives_the_same_plan():
    rng = np.random.default_rng(7)
    scene = None
    while scene is None:
        scene = _random_scene(rng, 20)
    first, second = plan_optimal(scene), plan_optimal(Scene.from_json(scene.to_json()))
    assert _essence(first) == _essence(second)


def test_doom_horizon_changes_speed_never_the_answer():
    for seed in range(60):
        scene = _small_varied_scene(seed)
        if scene is None:
            continue
        narrow = plan_optimal(scene, OptimalOptions(doom_horizon=1))
        wide = plan_optimal(scene)
        assert narrow.relocations is None or len(narrow.relocations) == len(wide.relocations)
        assert narrow.feasible == wide.feasible


# ------------------------------------------------------------------ budget
def _deep_scene() -> Scene:
    """40 objects in a 0.7 m deep shelf: a chain of several relocations, a real search."""
    rng = np.random.default_rng(3)
    scene = None
    while scene is None or len(plan_optimal(scene).relocations) < 6:
        scene = _random_scene(rng, 40, width=0.8, depth=0.7, area=(0.7, 0.7))
    return scene


def test_exhausted_budget_returns_a_valid_plan_marked_inexact_or_says_so():
    scene = _deep_scene()
    full = plan_optimal(scene)
    assert full.extras["exact"] is True
    outcomes = set()
    for budget in range(1, full.extras["expansions"]):
        plan = plan_optimal(scene, OptimalOptions(max_expansions=budget))
        assert plan.extras["exact"] is False
        if plan.feasible:
            _assert_executable(scene, plan)
            assert len(plan.relocations) >= len(full.relocations)
            outcomes.add("plan")
        else:
            assert "budget" in plan.reason
            outcomes.add("none")
    assert outcomes == {"plan", "none"}


def test_options_reject_non_positive_limits():
    with pytest.raises(ValueError, match="max_expansions"):
        OptimalOptions(max_expansions=0)
    with pytest.raises(ValueError, match="doom_horizon"):
        OptimalOptions(doom_horizon=0)


def test_plan_names_its_method_and_target():
    plan = plan_optimal(CHAIN)
    assert plan.method == "optimal" and plan.target == "T"
    assert plan.to_json_dict()["relocations"] == list(plan.relocations)
