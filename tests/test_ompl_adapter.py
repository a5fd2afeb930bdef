"""plan_motion: OMPL planners behind plain callables, failures as values, re-checked paths.

Worlds (no pybullet):

* 2-D: the unit square split by a wall x in [0.45, 0.55] with one gap y in [0.15, 0.25]; the
  start (0.2, 0.8) and goal (0.8, 0.8) see each other only through the gap.
* 6-D: the box [-1, 1]^6 split by a slab q0 in [-0.1, 0.1] with a window q1, q2 in [0.3, 0.7].

The planner gets geometry inflated by ``MARGIN`` (the fine re-check step), as the robot's
checker inflates its obstacles; the independent re-check at 4x the fine resolution uses the
true geometry. A segment can clip an inflated corner between two fine checks by less than one
fine step, so with that margin the true geometry is never touched.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from tamp.motion.ompl_adapter import (
    DEFAULT_PLANNER,
    DIRECT,
    FOCUS_MARGIN,
    REASONS,
    WALL_ONLY_PLANNERS,
    MotionOptions,
    MotionResult,
    available_planners,
    interpolate_path,
    plan_motion,
    planner_factory,
)

FINE = MotionOptions().fine_resolution
MARGIN = FINE
LO2, HI2 = np.zeros(2), np.ones(2)
START2, GOAL2 = np.array([0.2, 0.8]), np.array([0.8, 0.8])
LO6, HI6 = -np.ones(6), np.ones(6)
START6 = np.array([-0.8, -0.5, -0.5, 0.0, 0.0, 0.0])
GOAL6 = np.array([0.8, -0.5, -0.5, 0.0, 0.0, 0.0])
REQUIRED_PLANNERS = (
    "rrtconnect",
    "rrt",
    "bitstar",
    "aorrtc",
    "prm",
    "prmstar",
    "rrtstar",
    "informedrrtstar",
    "kpiece",
    "lbkpiece",
)


def wall_2d(margin: float = 0.0):
    def is_valid(q: np.ndarray) -> bool:
        in_wall = 0.45 - margin <= q[0] <= 0.55 + margin
        in_gap = 0.15 + margin <= q[1] <= 0.25 - margin
        return not in_wall or in_gap

    return is_valid


def slab_6d(margin: float = 0.0):
    def is_valid(q: np.ndarray) -> bool:
        if -0.1 - margin <= q[0] <= 0.1 + margin:
            # numpy.bool_ on purpose: the adapter must convert it for OMPL.
            return np.all((0.3 + margin <= q[1:3]) & (q[1:3] <= 0.7 - margin))
        return True

    return is_valid


def enclosed_goal_2d(q: np.ndarray) -> bool:
    """The 2-D wall plus a closed square ring around the goal."""
    ring = (0.7 <= q[0] <= 0.9 and 0.7 <= q[1] <= 0.9) and not (
        0.75 <= q[0] <= 0.85 and 0.75 <= q[1] <= 0.85
    )
    return wall_2d()(q) and not ring


def options_for(planner: str, **kwargs) -> MotionOptions:
    """Options for ``planner`` under the default count budget, or wall time if it has none."""
    budget = "wall" if planner in WALL_ONLY_PLANNERS else "count"
    return MotionOptions(planner=planner, budget=budget, **kwargs)


def invalid_points(path, is_valid, step: float) -> list[np.ndarray]:
    """Independent dense re-check of a polyline (vertices and segments)."""
    dense = interpolate_path(np.array(path), step)
    return [q for q in dense if not is_valid(q)]


def assert_solved(result: MotionResult, start, goal, is_valid_true) -> None:
    assert result.success, result
    assert result.reason == "ok"
    assert result.path is not None and len(result.path) >= 2
    np.testing.assert_array_equal(result.path[0], start)
    np.testing.assert_array_equal(result.path[-1], goal)
    assert invalid_points(result.path, is_valid_true, FINE / 4) == []


# --- registry and options -------------------------------------------------------------------


def test_registry_offers_the_required_planners_and_defaults_to_rrt():
    assert set(REQUIRED_PLANNERS) <= set(available_planners())
    assert DEFAULT_PLANNER == "rrt" == MotionOptions().planner
    assert list(available_planners()) == sorted(available_planners())


def test_unknown_planner_name_raises_value_error_listing_the_names():
    with pytest.raises(ValueError, match="rrtconnect") as info:
        MotionOptions(planner="bitrrt")
    assert "bitrrt" in str(info.value)
    with pytest.raises(ValueError, match="bitstar"):
        planner_factory("nope")


@pytest.mark.parametrize(
    "bad",
    [
        {"time_limit_s": 0.0},
        {"time_limit_s": float("nan")},
        {"resolution": -0.01},
        {"fine_factor": 0},
        {"fine_factor": 2.5},
        {"max_checks": 0},
        {"max_checks": 10.5},
        {"budget": "cpu"},
        {"range": 0.0},
        {"max_waypoint_step": -1.0},
        {"seed": 0},
        {"goal_bias": 1.5},
        {"goal_bias": -0.1},
    ],
)
def test_options_reject_invalid_values(bad):
    with pytest.raises(ValueError):
        MotionOptions(**bad)


def test_default_resolution_is_documented_0_02_rad_rechecked_at_a_quarter():
    options = MotionOptions()
    assert options.resolution == 0.02
    assert options.fine_resolution == pytest.approx(0.005)


# --- solving --------------------------------------------------------------------------------


@pytest.mark.parametrize("planner", available_planners())
def test_every_planner_solves_the_2d_toy_with_a_path_valid_at_4x_finer_resolution(planner):
    result = plan_motion(START2, GOAL2, wall_2d(MARGIN), LO2, HI2, options_for(planner))
    assert_solved(result, START2, GOAL2, wall_2d())
    assert result.planner == planner
    assert result.n_checks > 0
    assert result.plan_time_s > 0


@pytest.mark.parametrize("planner", ["rrtconnect", "bitstar", "aorrtc"])
def test_6d_box_world_is_solved_with_a_path_valid_at_4x_finer_resolution(planner):
    result = plan_motion(START6, GOAL6, slab_6d(MARGIN), LO6, HI6, MotionOptions(planner=planner))
    assert_solved(result, START6, GOAL6, slab_6d())


def test_free_straight_segment_is_returned_directly_without_a_planner():
    goal = np.array([0.3, 0.6])
    for planner in ("rrtconnect", "aorrtc"):  # AORRTC alone fails this query in OMPL 2.0.1
        result = plan_motion(START2, goal, wall_2d(), LO2, HI2, MotionOptions(planner=planner))
        assert result.success and result.planner == DIRECT
        assert len(result.path) == 2


def test_identical_start_and_goal_is_a_trivial_direct_path():
    result = plan_motion(START2, START2, wall_2d(), LO2, HI2)
    assert result.success and result.planner == DIRECT


def test_n_checks_counts_every_call_of_is_valid():
    calls = []

    def counting(q):
        calls.append(1)
        return wall_2d(MARGIN)(q)

    result = plan_motion(START2, GOAL2, counting, LO2, HI2)
    assert result.success
    assert result.n_checks == len(calls)


def test_is_valid_receives_fresh_float_arrays_of_the_right_dimension():
    seen = []

    def recording(q):
        seen.append(q)
        return slab_6d(MARGIN)(q)

    assert plan_motion(START6, GOAL6, recording, LO6, HI6).success
    assert all(q.dtype == np.float64 and q.shape == (6,) for q in seen)
    assert not any(np.shares_memory(a, b) for a, b in zip(seen[:-1], seen[1:], strict=True))


def test_max_waypoint_step_interpolates_the_returned_path():
    options = MotionOptions(max_waypoint_step=0.05)
    result = plan_motion(START2, GOAL2, wall_2d(MARGIN), LO2, HI2, options)
    steps = np.linalg.norm(np.diff(np.array(result.path), axis=0), axis=1)
    assert result.success and len(result.path) > 10
    assert np.all(steps <= 0.05 + 1e-12)


def test_unsimplified_paths_are_also_rechecked():
    options = MotionOptions(simplify=False)
    result = plan_motion(START2, GOAL2, wall_2d(MARGIN), LO2, HI2, options)
    assert_solved(result, START2, GOAL2, wall_2d())


def thin_wall(gap: bool):
    """A wall 0.008 thick: thinner than the search step (0.02), thicker than the fine (0.005)."""

    def is_valid(q: np.ndarray) -> bool:
        in_wall = 0.496 <= q[0] <= 0.504
        return not in_wall or (gap and 0.15 <= q[1] <= 0.25)

    return is_valid


def test_fine_recheck_catches_a_wall_the_coarse_search_steps_over():
    for _ in range(3):
        result = plan_motion(START2, GOAL2, thin_wall(gap=True), LO2, HI2)
        assert result.success and result.path is not None, result
        # Checks are discrete: between two fine checks a segment may clip the gap's corner,
        # but never by more than the fine step; crossing the wall elsewhere is what the fine
        # re-check exists to catch.
        clipped = invalid_points(result.path, thin_wall(gap=True), FINE / 4)
        assert all(0.15 - FINE <= q[1] <= 0.25 + FINE for q in clipped), clipped


def test_path_through_a_wall_the_search_missed_is_reported_as_invalid_path():
    options = MotionOptions(retry_fine=False, max_checks=10_000)
    result = plan_motion(START2, GOAL2, thin_wall(gap=False), LO2, HI2, options)
    assert not result.success
    assert result.reason == "invalid_path"
    assert result.path is None


def test_a_closed_wall_never_yields_a_path_even_with_the_fine_retry():
    options = MotionOptions(max_checks=2000)
    result = plan_motion(START2, GOAL2, thin_wall(gap=False), LO2, HI2, options)
    assert result.reason in ("invalid_path", "timeout")


def test_the_search_resolution_is_a_euclidean_step_in_radians():
    # A closed wall 0.021 thick: no edge checked every 0.02 rad (Euclidean) can step over it,
    # so the search finds nothing -- it never returns a path for the re-check to reject.
    # (Taken as OMPL's fraction of the extent, 0.02 would be a 0.028 step here.)
    def is_valid(q: np.ndarray) -> bool:
        return not 0.4895 <= q[0] <= 0.5105

    options = MotionOptions(retry_fine=False, max_checks=3000)
    for _ in range(3):
        assert plan_motion(START2, GOAL2, is_valid, LO2, HI2, options).reason == "timeout"


def corridor_2d(margin: float = 0.0):
    """The 2-D wall, and the block x in [0.6, 1], y in [0.5, 1] with a corridor y in
    [0.77, 0.83] through it: the goal CORRIDOR_GOAL at its end is the constrained end."""

    def is_valid(q: np.ndarray) -> bool:
        x, y = q
        in_block = x >= 0.6 - margin and y >= 0.5 - margin
        in_corridor = x >= 0.6 - margin and 0.77 + margin <= y <= 0.83 - margin
        return wall_2d(margin)(q) and (not in_block or in_corridor)

    return is_valid


CORRIDOR_GOAL = np.array([0.9, 0.8])


def test_the_search_grows_from_the_more_constrained_end_and_the_path_still_starts_at_start():
    result = plan_motion(START2, CORRIDOR_GOAL, corridor_2d(MARGIN), LO2, HI2)
    assert_solved(result, START2, CORRIDOR_GOAL, corridor_2d())
    assert "grown from the goal" in result.detail
    backwards = plan_motion(CORRIDOR_GOAL, START2, corridor_2d(MARGIN), LO2, HI2)
    assert_solved(backwards, CORRIDOR_GOAL, START2, corridor_2d())
    assert "grown from the goal" not in backwards.detail


def test_a_path_outside_the_focus_box_is_still_found_in_the_full_bounds():
    # start and goal 1 apart, but the only gap in the wall is 4.5 away: outside the box the
    # search tries first (start and goal widened by FOCUS_MARGIN)
    lo, hi = np.array([-6.0, -6.0]), np.array([6.0, 6.0])
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    assert FOCUS_MARGIN < 4.5

    def is_valid(q: np.ndarray) -> bool:
        return not (-0.05 <= q[0] <= 0.05) or 4.5 + MARGIN <= q[1] <= 5.5 - MARGIN

    result = plan_motion(start, goal, is_valid, lo, hi, MotionOptions(max_checks=80_000))
    assert result.success, result
    assert "(focused)" in result.detail
    assert max(q[1] for q in result.path) > 4.5


def test_the_fine_recheck_skips_only_configurations_the_search_checked():
    from tamp.motion.ompl_adapter import _bisection_order, _edge_key, _Recheck, _segment_valid

    for n in (1, 2, 3, 7, 8, 100):
        assert sorted(_bisection_order(n).tolist()) == list(range(1, n))
    q_a, q_b = np.array([0.1, 0.2, 0.3]), np.array([0.4, -0.35, 0.9])
    coarse, factor = 0.04, 8
    n = math.ceil(float(np.linalg.norm(q_b - q_a)) / coarse)
    searched = [q_b] + [q_a + k / n * (q_b - q_a) for k in _bisection_order(n)]
    for edges in ({_edge_key(q_a, q_b)}, {_edge_key(q_b, q_a)}, set()):
        rechecked = []

        def record(q, rechecked=rechecked):
            rechecked.append(q.copy())
            return True

        recheck = _Recheck(step=coarse / factor, coarse=coarse, per_edge=factor,
                           valid_edges=edges)
        assert _segment_valid(q_a, q_b, record, recheck)
        known = [q_a] + (searched if edges else [q_b])
        points = np.array(known + rechecked)
        t = np.sort((points - q_a) @ (q_b - q_a) / float(np.sum((q_b - q_a) ** 2)))
        assert t[0] == pytest.approx(0.0) and t[-1] == pytest.approx(1.0)
        spacing = np.diff(t) * float(np.linalg.norm(q_b - q_a))
        assert np.max(spacing) <= coarse / factor + 1e-12
        if edges:  # nothing checked twice: (n - 1) interior points and q_b were searched
            assert len(rechecked) + len(searched) == factor * n


# --- failures are values --------------------------------------------------------------------


def test_start_inside_an_obstacle_is_start_invalid():
    result = plan_motion([0.5, 0.8], GOAL2, wall_2d(), LO2, HI2)
    assert (result.success, result.reason, result.path) == (False, "start_invalid", None)
    assert result.n_checks == 1


def test_goal_inside_an_obstacle_is_goal_invalid():
    result = plan_motion(START2, [0.5, 0.5], wall_2d(), LO2, HI2)
    assert (result.success, result.reason, result.path) == (False, "goal_invalid", None)


@pytest.mark.parametrize("planner", ["rrtconnect", "prm", "bitstar"])
def test_enclosed_goal_with_a_small_time_budget_is_returned_not_raised(planner):
    options = MotionOptions(planner=planner, budget="wall", time_limit_s=0.1)
    result = plan_motion(START2, GOAL2, enclosed_goal_2d, LO2, HI2, options)
    assert not result.success
    assert result.reason in ("timeout", "no_solution")
    assert result.path is None


def test_check_budget_stops_the_search_as_a_timeout():
    options = MotionOptions(max_checks=500, time_limit_s=30.0)
    result = plan_motion(START2, GOAL2, enclosed_goal_2d, LO2, HI2, options)
    assert result.reason == "timeout"
    assert result.n_checks < 1000


@pytest.mark.parametrize(
    ("q_start", "q_goal", "lower", "upper"),
    [
        ([0.2, 0.8, 0.0], GOAL2, LO2, HI2),  # wrong dimension
        ([[0.2, 0.8]], GOAL2, LO2, HI2),  # wrong shape
        ([np.nan, 0.8], GOAL2, LO2, HI2),  # not finite
        (START2, [1.5, 0.8], LO2, HI2),  # outside the bounds
        (START2, GOAL2, HI2, LO2),  # lower > upper
        (START2, GOAL2, [0.0, 0.0], [1.0, 0.0]),  # empty interval
        (START2, GOAL2, [], []),  # zero dimensions
        (["a", "b"], GOAL2, LO2, HI2),  # not numeric
    ],
)
def test_bad_input_is_reported_without_checking_anything(q_start, q_goal, lower, upper):
    result = plan_motion(q_start, q_goal, wall_2d(), lower, upper)
    assert (result.success, result.reason, result.path) == (False, "bad_input", None)
    assert result.n_checks == 0
    assert result.detail


def test_every_reason_is_a_documented_one():
    assert set(REASONS) == {
        "ok",
        "start_invalid",
        "goal_invalid",
        "timeout",
        "no_solution",
        "invalid_path",
        "bad_input",
    }


def test_exceptions_of_is_valid_propagate_and_the_adapter_stays_usable():
    def broken(q):
        if q[0] > 0.6:
            raise RuntimeError("checker bug")
        return wall_2d(MARGIN)(q)

    with pytest.raises(RuntimeError, match="checker bug"):
        plan_motion(START2, [0.58, 0.8], broken, LO2, HI2)
    assert plan_motion(START2, GOAL2, wall_2d(MARGIN), LO2, HI2).success


# --- process-wide behaviour (fresh interpreters) ----------------------------------------------

_TOY = textwrap.dedent(
    """
    import numpy as np
    from tamp.motion.ompl_adapter import MotionOptions, plan_motion

    def is_valid(q):
        return not (0.45 <= q[0] <= 0.55) or (0.155 <= q[1] <= 0.245)

    def plan(planner="rrtconnect", seed=None, goal=(0.8, 0.8)):
        budget = "wall" if planner in ("prm", "prmstar") else "count"
        options = MotionOptions(planner=planner, seed=seed, budget=budget)
        return plan_motion([0.2, 0.8], goal, is_valid, np.zeros(2), np.ones(2), options)
    """
)


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", _TOY + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_same_seed_gives_the_same_paths_in_fresh_processes():
    code = """
        results = [plan(seed=1234), plan(seed=1234), plan("bitstar", seed=1234),
                   plan("rrt", seed=1234), plan("rrt", seed=1234, goal=(0.9, 0.95))]
        assert all(r.success and r.planner != "direct" for r in results)
        print(repr([np.round(np.array(r.path), 12).tolist() for r in results]))
    """
    first, second = run_python(code), run_python(code)
    assert first.returncode == 0, first.stderr
    assert first.stdout == second.stdout
    assert len(first.stdout) > 50


def test_seed_is_set_once_per_process_and_a_different_one_is_refused():
    code = """
        import logging
        logging.basicConfig(level=logging.WARNING)
        from tamp.motion.ompl_adapter import ompl_seed, seed_ompl
        assert seed_ompl(7) and seed_ompl(7)
        assert plan(seed=7).success
        assert not seed_ompl(8)
        assert ompl_seed() == 7
        print("ok")
    """
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
    assert "seed 8 requested but 7 is in force" in done.stderr


def test_planning_is_silent_and_leaves_no_nanobind_leak_report_at_exit():
    code = """
        for planner in ("rrtconnect", "aorrtc", "prm", "bitstar", "kpiece"):
            assert plan(planner).success
        assert plan("aorrtc", goal=(0.3, 0.6)).planner == "direct"
        assert not plan(goal=(0.5, 0.5)).success
        def broken(q):
            raise ValueError("boom")
        try:
            plan_motion([0.2, 0.8], [0.8, 0.8], lambda q: q[0] < 0.3 or broken(q),
                        np.zeros(2), np.ones(2))
        except ValueError as exc:
            kept_until_exit = exc
        print("done")
    """
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "done\n"
    assert done.stderr == ""


def test_set_verbose_turns_ompl_logging_back_on():
    code = """
        from tamp.motion.ompl_adapter import set_verbose
        set_verbose(True)
        assert plan().success
    """
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert "RRTConnect" in done.stdout + done.stderr
