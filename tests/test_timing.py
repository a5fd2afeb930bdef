"""Time parameterisation: limits respected, rest at both ends, the checked path followed.

Limits are checked on the stored samples (every ``sample_dt``): first differences are mean
velocities, second differences mean accelerations over the sample spacing. TOPP-RA holds
its constraints at gridpoints only, hence a small relative tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tamp.core.trajectory import GRIPPER_CLOSE_S, GRIPPER_OPEN_S, Trajectory
from tamp.motion import timing
from tamp.motion.timing import (
    APPROACH_SPEED,
    CORNER_TOLERANCE,
    DEFAULT_SAMPLE_DT,
    cartesian_duration,
    cartesian_trajectory,
    concatenate,
    hold,
    off_path,
    time_parameterize,
    trapezoidal_parameterize,
)

TOL = 0.03
JACO_V = np.radians([36.0, 36.0, 36.0, 48.0, 48.0, 48.0])
JACO_A = np.full(6, 1.5)


def ompl_like_path() -> np.ndarray:
    """A simplified-path shape: few vertices, moderate corners (rad)."""
    return np.array(
        [
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.5, 0.3, -0.2, 0.4, 0.1, 0.0],
            [0.9, 0.5, -0.1, 0.6, 0.3, 0.2],
            [1.2, 0.4, 0.3, 0.5, 0.4, 0.4],
        ]
    )


def smooth_curve(n: int = 30) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return np.stack([np.sin(2 * s), np.cos(2 * s) - 1, s, s**2, 0 * s, 0.5 * s], axis=1)


def random_paths(count: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-2.0, 2.0, (int(rng.integers(2, 7)), 6)) for _ in range(count)]


def sample_rates(trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Mean velocities per stored interval and mean accelerations on the uniform part."""
    dt = np.diff(trajectory.times)
    velocities = np.diff(trajectory.positions, axis=0) / dt[:, None]
    uniform = np.isclose(dt[:-1], dt[1:])
    accelerations = np.diff(velocities, axis=0)[uniform] / dt[1:][uniform, None]
    return velocities, accelerations


def distance_to_polyline(points: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    a, b = waypoints[:-1], waypoints[1:]
    ab = b - a
    t = np.einsum("pkd,kd->pk", points[:, None, :] - a[None], ab) / np.sum(ab * ab, axis=1)
    closest = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - closest, axis=2), axis=1)


def assert_respects_limits(trajectory: Trajectory, v_max, a_max) -> None:
    velocities, accelerations = sample_rates(trajectory)
    assert np.all(np.abs(velocities) <= np.asarray(v_max) * (1 + TOL))
    assert np.all(np.abs(accelerations) <= np.asarray(a_max) * (1 + TOL))


def assert_at_rest_at_both_ends(trajectory: Trajectory, a_max) -> None:
    velocities, _ = sample_rates(trajectory)
    dt = np.diff(trajectory.times)
    # From rest, the mean velocity over the first interval is at most a_max * dt / 2.
    assert np.all(np.abs(velocities[0]) <= np.asarray(a_max) * dt[0] * (1 + TOL))
    assert np.all(np.abs(velocities[-1]) <= np.asarray(a_max) * dt[-1] * (1 + TOL))


# --- time_parameterize ----------------------------------------------------------------------


@pytest.mark.parametrize("path", [ompl_like_path(), smooth_curve(), *random_paths(4)])
def test_trajectory_respects_joint_velocity_and_acceleration_limits(path):
    trajectory = time_parameterize(path, JACO_V, JACO_A)
    assert_respects_limits(trajectory, JACO_V, JACO_A)
    assert_at_rest_at_both_ends(trajectory, JACO_A)


def test_uniform_resampling_never_exceeds_the_velocity_limit():
    trajectory = time_parameterize(ompl_like_path(), JACO_V, JACO_A)
    for dt in (0.004, 0.01, 0.033):
        times, positions = trajectory.sample_uniform(dt)
        velocities = np.diff(positions, axis=0) / np.diff(times)[:, None]
        assert np.all(np.abs(velocities) <= JACO_V * (1 + TOL))
        assert times[0] == 0.0 and times[-1] == trajectory.duration


@pytest.mark.parametrize("path", [ompl_like_path(), smooth_curve(), random_paths(1, seed=3)[0]])
def test_trajectory_starts_and_ends_exactly_at_the_path_ends(path):
    trajectory = time_parameterize(path, JACO_V, JACO_A)
    np.testing.assert_array_equal(trajectory.sample(0.0), path[0])
    np.testing.assert_array_equal(trajectory.sample(trajectory.duration), path[-1])
    assert trajectory.duration > 0


@pytest.mark.parametrize("tolerance", [CORNER_TOLERANCE, 0.01])
def test_trajectory_stays_within_the_corner_tolerance_of_the_checked_polyline(tolerance):
    path = ompl_like_path()
    trajectory = time_parameterize(path, JACO_V, JACO_A, corner_tolerance=tolerance)
    assert trajectory.method == "toppra"
    _, dense = trajectory.sample_uniform(0.002)
    assert np.max(distance_to_polyline(dense, path)) <= tolerance + 1e-9


def test_a_rounded_corner_passes_at_the_corner_tolerance_from_its_waypoint():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    trajectory = time_parameterize(path, 1.0, 1.0, corner_tolerance=0.05)
    assert trajectory.method == "toppra"
    _, dense = trajectory.sample_uniform(0.001)
    closest = np.min(np.linalg.norm(dense - path[1], axis=1))
    assert closest == pytest.approx(0.05, abs=1e-3)


def test_zero_corner_tolerance_follows_the_polyline_exactly_and_stops_at_waypoints():
    path = ompl_like_path()
    trajectory = time_parameterize(path, JACO_V, JACO_A, corner_tolerance=0.0)
    assert trajectory.method == "trapezoid"
    assert np.max(distance_to_polyline(trajectory.positions, path)) <= 1e-12
    for waypoint in path:
        assert np.min(np.linalg.norm(trajectory.positions - waypoint, axis=1)) <= 1e-12


def test_rounded_corners_make_smooth_paths_faster_than_stopping_at_every_waypoint():
    path = smooth_curve()
    rounded = time_parameterize(path, JACO_V, JACO_A)
    stops = trapezoidal_parameterize(path, JACO_V, JACO_A)
    assert rounded.method == "toppra"
    assert rounded.duration < 0.5 * stops.duration


@pytest.mark.parametrize("path", [ompl_like_path(), *random_paths(3, seed=1)])
def test_result_is_never_slower_than_stopping_at_every_waypoint(path):
    rounded = time_parameterize(path, JACO_V, JACO_A)
    assert rounded.duration <= trapezoidal_parameterize(path, JACO_V, JACO_A).duration


def test_toppra_failure_falls_back_to_trapezoids(monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(timing, "_toppra", broken)
    trajectory = time_parameterize(smooth_curve(), JACO_V, JACO_A)
    assert trajectory.method == "trapezoid"
    assert_respects_limits(trajectory, JACO_V, JACO_A)

    monkeypatch.setattr(timing, "_toppra", lambda *args, **kwargs: None)
    assert time_parameterize(smooth_curve(), JACO_V, JACO_A).method == "trapezoid"


def test_scalar_limits_apply_to_every_joint():
    trajectory = time_parameterize(ompl_like_path(), 0.5, 1.0)
    assert_respects_limits(trajectory, np.full(6, 0.5), np.full(6, 1.0))


# --- degenerate inputs ----------------------------------------------------------------------


def test_single_waypoint_gives_a_zero_duration_trajectory():
    q = np.array([0.1, -0.2, 0.3])
    trajectory = time_parameterize([q], 1.0, 1.0)
    assert trajectory.duration == 0.0 and trajectory.method == "static"
    np.testing.assert_array_equal(trajectory.sample(5.0), q)
    times, positions = trajectory.sample_uniform(0.1)
    assert times.tolist() == [0.0] and positions.shape == (1, 3)


def test_all_identical_waypoints_give_a_zero_duration_trajectory():
    trajectory = time_parameterize(np.zeros((4, 2)), 1.0, 1.0)
    assert trajectory.duration == 0.0


def test_repeated_and_collinear_waypoints_change_nothing():
    plain = time_parameterize([[0.0, 0.0], [1.0, 2.0]], 1.0, 2.0)
    padded = time_parameterize(
        [[0.0, 0.0], [0.0, 0.0], [0.25, 0.5], [0.5, 1.0], [0.5, 1.0], [1.0, 2.0]], 1.0, 2.0
    )
    assert padded.duration == pytest.approx(plain.duration, rel=1e-9)


def test_a_reversal_stops_at_the_turning_point():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, 0.0]])
    trajectory = time_parameterize(path, 1.0, 2.0)
    stops = trapezoidal_parameterize(path, 1.0, 2.0)
    assert trajectory.duration == pytest.approx(stops.duration)
    assert np.max(trajectory.positions[:, 0]) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("path", "v_max", "a_max"),
    [
        ([[0.0, np.nan], [1.0, 1.0]], 1.0, 1.0),
        ([0.0, 1.0], 1.0, 1.0),
        (np.zeros((0, 2)), 1.0, 1.0),
        ([[0.0, 0.0], [1.0, 1.0]], 0.0, 1.0),
        ([[0.0, 0.0], [1.0, 1.0]], 1.0, -1.0),
        ([[0.0, 0.0], [1.0, 1.0]], [1.0, 1.0, 1.0], 1.0),
    ],
)
def test_malformed_paths_and_limits_raise_value_error(path, v_max, a_max):
    with pytest.raises(ValueError):
        time_parameterize(path, v_max, a_max)


# --- trapezoidal fallback on its own --------------------------------------------------------


def test_trapezoid_reaches_cruise_speed_on_a_long_segment():
    # 4 rad at 1 rad/s with 1 rad/s^2: 1 s up, 3 s cruise, 1 s down.
    trajectory = trapezoidal_parameterize([[0.0], [4.0]], 1.0, 1.0)
    assert trajectory.duration == pytest.approx(5.0)
    assert trajectory.sample(2.5)[0] == pytest.approx(2.0)


def test_trapezoid_is_a_triangle_on_a_short_segment():
    # 1 rad with 1 rad/s^2 never reaches 1 rad/s: 1 s up, 1 s down.
    trajectory = trapezoidal_parameterize([[0.0], [1.0]], 1.0, 1.0)
    assert trajectory.duration == pytest.approx(2.0)
    assert trajectory.sample(1.0)[0] == pytest.approx(0.5)


def test_trapezoid_uses_the_slowest_joint_of_each_segment():
    trajectory = trapezoidal_parameterize([[0.0, 0.0], [4.0, 1.0]], [1.0, 0.1], [1.0, 1.0])
    velocities, _ = sample_rates(trajectory)
    assert np.max(np.abs(velocities[:, 1])) == pytest.approx(0.1, rel=1e-3)
    assert_respects_limits(trajectory, [1.0, 0.1], [1.0, 1.0])


def test_trapezoid_stores_samples_every_sample_dt():
    trajectory = trapezoidal_parameterize([[0.0], [4.0]], 1.0, 1.0)
    assert np.allclose(np.diff(trajectory.times)[:-1], DEFAULT_SAMPLE_DT)


# --- Trajectory value -----------------------------------------------------------------------


def test_trajectory_sampling_interpolates_linearly_and_clamps_outside_its_span():
    trajectory = Trajectory(times=[0.0, 2.0], positions=[[0.0, 0.0], [2.0, 4.0]])
    np.testing.assert_allclose(trajectory.sample(0.5), [0.5, 1.0])
    np.testing.assert_allclose(trajectory.sample(-1.0), [0.0, 0.0])
    np.testing.assert_allclose(trajectory.sample(9.0), [2.0, 4.0])
    assert trajectory.sample(np.array([0.0, 1.0, 2.0])).shape == (3, 2)
    assert trajectory.duration == 2.0 and trajectory.dof == 2


def test_trajectory_rejects_times_that_do_not_increase_from_zero():
    with pytest.raises(ValueError):
        Trajectory(times=[0.0, 1.0, 1.0], positions=np.zeros((3, 1)))
    with pytest.raises(ValueError):
        Trajectory(times=[0.5, 1.0], positions=np.zeros((2, 1)))
    with pytest.raises(ValueError):
        Trajectory(times=[0.0, 1.0], positions=np.zeros((3, 1)))


def test_trajectory_arrays_are_read_only():
    trajectory = time_parameterize(ompl_like_path(), JACO_V, JACO_A)
    with pytest.raises(ValueError):
        trajectory.positions[0, 0] = 1.0
    with pytest.raises(ValueError):
        trajectory.times[0] = 1.0


# --- Cartesian moves, gripper, sequences ----------------------------------------------------


def test_cartesian_duration_is_length_over_the_documented_slow_speed():
    assert APPROACH_SPEED == 0.05
    assert cartesian_duration(0.1) == pytest.approx(2.0)
    assert cartesian_duration(0.1, speed=0.1) == pytest.approx(1.0)
    assert cartesian_duration(0.0) == 0.0
    with pytest.raises(ValueError):
        cartesian_duration(-0.1)
    with pytest.raises(ValueError):
        cartesian_duration(0.1, speed=0.0)


def test_cartesian_trajectory_moves_the_end_effector_at_constant_speed():
    joints = np.linspace([0.0, 0.0], [0.2, 0.1], 11)
    world_from_ee = np.linspace([0.3, -0.2, 0.1], [0.3, 0.0, 0.1], 11)
    trajectory = cartesian_trajectory(joints, world_from_ee, v_max=1.0)
    assert trajectory.method == "cartesian"
    np.testing.assert_allclose(np.diff(trajectory.times), 0.02 / APPROACH_SPEED)
    assert trajectory.duration == pytest.approx(cartesian_duration(0.2))


def test_cartesian_trajectory_stretches_time_where_a_joint_would_be_too_fast():
    joints = np.array([[0.0, 0.0], [0.01, 0.0], [0.5, 0.0]])  # second step: 0.49 rad
    world_from_ee = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0]])
    trajectory = cartesian_trajectory(joints, world_from_ee, v_max=[0.5, 0.5])
    velocities = np.diff(trajectory.positions, axis=0) / np.diff(trajectory.times)[:, None]
    assert np.max(np.abs(velocities)) <= 0.5 + 1e-12
    np.testing.assert_allclose(np.diff(trajectory.times), [0.2, 0.98])


def test_cartesian_trajectory_needs_one_end_effector_position_per_waypoint():
    with pytest.raises(ValueError):
        cartesian_trajectory(np.zeros((3, 2)), np.zeros((2, 3)), v_max=1.0)


def test_gripper_durations_are_fixed_and_positive():
    assert GRIPPER_CLOSE_S == 1.0 and GRIPPER_OPEN_S == 1.0
    q = np.array([0.1, 0.2])
    waiting = hold(q, GRIPPER_CLOSE_S)
    assert waiting.duration == GRIPPER_CLOSE_S
    np.testing.assert_array_equal(waiting.sample(0.5), q)


def test_concatenated_trajectories_run_back_to_back():
    a = time_parameterize([[0.0, 0.0], [1.0, 0.5]], 1.0, 1.0)
    b = hold([1.0, 0.5], GRIPPER_CLOSE_S)
    c = time_parameterize([[1.0, 0.5], [0.0, 0.0]], 1.0, 1.0)
    whole = concatenate([a, b, c])
    assert whole.duration == pytest.approx(a.duration + b.duration + c.duration)
    np.testing.assert_allclose(whole.sample(a.duration + 0.5), [1.0, 0.5])
    np.testing.assert_array_equal(whole.sample(whole.duration), [0.0, 0.0])


def test_concatenation_refuses_a_jump_between_parts():
    a = time_parameterize([[0.0], [1.0]], 1.0, 1.0)
    with pytest.raises(ValueError, match="away from the previous end"):
        concatenate([a, hold([2.0], 1.0)])
    with pytest.raises(ValueError):
        concatenate([])


def test_sample_uniform_rejects_a_non_positive_step():
    trajectory = hold([0.0], 1.0)
    with pytest.raises(ValueError):
        trajectory.sample_uniform(0.0)
    assert math.isclose(trajectory.sample_uniform(0.3)[0][-1], 1.0)


def _tool_speeds(trajectory):
    steps = np.linalg.norm(np.diff(trajectory.tool_positions, axis=0), axis=1)
    return steps / np.diff(trajectory.times)


def test_a_line_with_a_speed_per_segment_ramps_between_them_at_the_acceleration():
    # 30 cm in 1 cm steps: slow for the first and last 5 cm (near objects), fast in between
    joints = np.linspace([0.0, 0.0], [0.3, 0.0], 31)
    tool = np.linspace([0.0, 0.0, 0.0], [0.3, 0.0, 0.0], 31)
    caps = np.full(30, 0.2)
    caps[:5] = caps[-5:] = APPROACH_SPEED
    trajectory = cartesian_trajectory(joints, tool, v_max=10.0, speed=caps, acceleration=0.5)
    speeds = _tool_speeds(trajectory)
    assert np.all(speeds <= caps + 1e-9)
    np.testing.assert_allclose(speeds[:5], APPROACH_SPEED)  # slow where the caps say so
    np.testing.assert_allclose(speeds[-5:], APPROACH_SPEED)
    assert speeds.max() > 0.15  # and faster where it is free
    # from one segment to the next the mean speed changes no faster than the acceleration
    # allows over the 1 cm between their midpoints (a ramp through both)
    assert np.all(np.abs(np.diff(speeds ** 2)) <= 2 * 0.5 * 0.02 + 1e-9)
    slow = cartesian_trajectory(joints, tool, v_max=10.0)
    assert trajectory.duration < 0.6 * slow.duration  # 2 s of it the 10 cm at 5 cm/s


def test_a_line_with_one_speed_per_segment_is_the_constant_speed_line():
    joints = np.linspace([0.0, 0.0], [0.2, 0.1], 11)
    tool = np.linspace([0.3, -0.2, 0.1], [0.3, 0.0, 0.1], 11)
    same = cartesian_trajectory(joints, tool, v_max=1.0, speed=np.full(10, APPROACH_SPEED))
    np.testing.assert_allclose(same.times, cartesian_trajectory(joints, tool, v_max=1.0).times)


def test_per_segment_speeds_need_an_acceleration_and_positive_speeds():
    joints = np.linspace([0.0], [0.1], 3)
    tool = np.linspace([0.0, 0.0, 0.0], [0.02, 0.0, 0.0], 3)
    with pytest.raises(ValueError, match="acceleration"):
        cartesian_trajectory(joints, tool, v_max=1.0, speed=[0.05, 0.2])
    with pytest.raises(ValueError, match="speed"):
        cartesian_trajectory(joints, tool, v_max=1.0, speed=[0.05, 0.0], acceleration=0.5)


def test_off_path_finds_the_rounded_corner_and_only_it_at_the_check_step():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    rounded = time_parameterize(path, 1.0, 1.0, corner_tolerance=0.1)
    assert rounded.method == "toppra"
    off = off_path(rounded, path)
    assert len(off) > 0
    corner = np.array([1.0, 0.0])
    # every point it returns is off the polyline, within the rounding's reach of the corner
    assert np.all(np.linalg.norm(off - corner, axis=1) < 0.5)
    assert np.all(np.minimum(np.abs(off[:, 1]), np.abs(off[:, 0] - 1.0)) > 1e-3 - 1e-12)
    assert np.max(np.linalg.norm(np.diff(off, axis=0), axis=1)) <= 0.005 + 1e-12
    # the exact polyline (a stop at the corner) leaves it nowhere
    assert len(off_path(time_parameterize(path, 1.0, 1.0, corner_tolerance=0.0), path)) == 0
