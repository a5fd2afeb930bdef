"""Time parameterisation of joint paths: TOPP-RA, a trapezoidal fallback, Cartesian moves.

A path is a polyline of waypoints (rad) that was collision-checked segment by segment
(:mod:`tamp.motion.ompl_adapter`). The trajectories made here follow that polyline:

* :func:`time_parameterize` is time-optimal under per-joint velocity and acceleration limits
  (TOPP-RA, Pham & Pham 2018, via ``toppra`` 0.6.10, seidel LP solver). A polyline cannot be
  followed at non-zero speed through a corner, so each interior corner is rounded by a circular
  arc in joint space that stays within ``corner_tolerance`` (default 1e-3 rad, Euclidean) of
  the waypoint; the straight parts are followed exactly. Collision margins must cover that
  deviation (about 1 mm at the JACO's reach). The trajectory starts and ends at rest. The
  result is verified (limits at every stored sample, 2 % slack for TOPP-RA's discretisation)
  and compared with stopping at every waypoint; the faster valid one is returned, so tight
  corners (where the arcs leave TOPP-RA almost no speed) come out as exact stops.
* :func:`trapezoidal_parameterize` is the fallback, usable on its own: it follows the polyline
  exactly, at rest at every waypoint, with a trapezoidal (or triangular) speed profile per
  segment, the time-optimal motion for an exact polyline. It is used when TOPP-RA fails or
  misses the limits, when it is not faster, for a single segment (where it *is* the
  time-optimal profile), and when ``corner_tolerance == 0``. A reversal (a turn of ~180 deg)
  is always a stop.
* :func:`cartesian_trajectory` times a joint path whose end-effector follows a straight line
  (approach and retreat) at the slow constant speed :data:`APPROACH_SPEED`, or at a speed per
  segment with ramps between them (:meth:`tamp.executor.arm.Arm.through`: slow near objects,
  fast away from them), stretched wherever a joint would exceed its velocity limit.
* :func:`off_path` lists the configurations where a rounded trajectory leaves its polyline,
  for a collision checker to pass (:meth:`tamp.executor.arm.Arm.timed` rounds corners wider
  than the default where the path's checker allows).

Trajectories are plain data (:class:`Trajectory`: times and positions, linearly interpolated);
TOPP-RA and trapezoidal results are stored densely (every ``sample_dt``, default 10 ms).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from tamp.core.trajectory import Trajectory

logger = logging.getLogger(__name__)

APPROACH_SPEED = 0.05
"""End-effector speed of the straight approach and retreat (m/s): slow enough for contact."""
CORNER_TOLERANCE = 1e-3
"""Largest joint-space distance (rad, Euclidean) between a rounded corner and its waypoint."""
DEFAULT_SAMPLE_DT = 0.01
"""Spacing of the stored samples of a TOPP-RA or trapezoidal trajectory (s)."""

# Consecutive waypoints closer than this (rad) are the same waypoint.
_SAME_POINT = 1e-9
# Interior waypoints whose turn angle is below this (rad) are on a straight line and dropped.
_STRAIGHT = 1e-6
# A turn within this of pi (rad) is a reversal: no arc can round it, the motion stops there.
_REVERSAL = 1e-3
# Gridpoint spacing of TOPP-RA on straight pieces (rad of path length) and on arcs (rad of
# turn): the acceleration constraint holds at gridpoints only, and between two of them on an
# arc the direction of the centripetal term rotates (0.02 rad keeps the overshoot ~1%).
_GRID_STEP = 0.05
_ARC_GRID_TURN = 0.02
_ARC_MIN_INTERVALS = 4
# Accepted overshoot of TOPP-RA's result over the limits (relative), from its discretisation;
# beyond it the trapezoidal fallback is used.
_LIMIT_SLACK = 0.02


# --- inputs ---------------------------------------------------------------------------------


def _as_path(path: object) -> np.ndarray:
    waypoints = np.array(path, dtype=float)
    if waypoints.ndim != 2 or waypoints.shape[0] < 1 or waypoints.shape[1] < 1:
        raise ValueError(f"path must have shape (K, dof) with K >= 1, got {waypoints.shape}")
    if not np.all(np.isfinite(waypoints)):
        raise ValueError("path must be finite")
    return waypoints


def _as_limits(limit: object, dof: int, name: str) -> np.ndarray:
    values = np.broadcast_to(np.asarray(limit, dtype=float), (dof,)).copy()
    if not (np.all(np.isfinite(values)) and np.all(values > 0)):
        raise ValueError(f"{name} must be finite and > 0 per joint, got {values}")
    return values


def _dedup(waypoints: np.ndarray) -> np.ndarray:
    """Drop waypoints equal to their predecessor."""
    steps = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    keep = np.concatenate([[True], steps > _SAME_POINT])
    return waypoints[keep]


def _turn_angles(waypoints: np.ndarray) -> np.ndarray:
    """Turn angle (rad) at each interior waypoint of a deduplicated polyline."""
    d = np.diff(waypoints, axis=0)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    return np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0))


def _drop_straight(waypoints: np.ndarray) -> np.ndarray:
    """Remove interior waypoints that lie on a straight continuation (no corner)."""
    while len(waypoints) > 2:
        straight = np.flatnonzero(_turn_angles(waypoints) < _STRAIGHT)
        if straight.size == 0:
            break
        waypoints = np.delete(waypoints, straight[0] + 1, axis=0)
    return waypoints


def _sample_times(duration: float, dt: float) -> np.ndarray:
    """0, dt, 2 dt, ... and ``duration``, without a sliver interval at the end."""
    times = np.arange(0.0, duration, dt)
    times = times[duration - times > 1e-9 * dt]
    return np.append(times, duration)


def _static(q: np.ndarray) -> Trajectory:
    return Trajectory(times=np.zeros(1), positions=q[None, :], method="static")


# --- trapezoidal fallback ------------------------------------------------------------------


def _segment_profile(delta: np.ndarray, v_max: np.ndarray, a_max: np.ndarray):
    """Rest-to-rest trapezoid along one straight segment, in its fraction s in [0, 1].

    Returns the duration (s) and s(t) as a vectorised function.
    """
    moving = np.abs(delta) > 0
    v_s = float(np.min(v_max[moving] / np.abs(delta[moving])))
    a_s = float(np.min(a_max[moving] / np.abs(delta[moving])))
    if v_s * v_s / a_s >= 1.0:  # the speed limit is never reached: triangle
        t_acc = math.sqrt(1.0 / a_s)
        v_s = a_s * t_acc
        t_flat = 0.0
    else:
        t_acc = v_s / a_s
        t_flat = (1.0 - v_s * t_acc) / v_s
    duration = 2.0 * t_acc + t_flat

    def s_of_t(t: np.ndarray) -> np.ndarray:
        t_dec = duration - t
        rising = 0.5 * a_s * t * t
        cruising = 0.5 * a_s * t_acc * t_acc + v_s * (t - t_acc)
        falling = 1.0 - 0.5 * a_s * t_dec * t_dec
        return np.where(t < t_acc, rising, np.where(t_dec < t_acc, falling, cruising))

    return duration, s_of_t


def trapezoidal_parameterize(
    path: np.ndarray,
    v_max: float | np.ndarray,
    a_max: float | np.ndarray,
    sample_dt: float = DEFAULT_SAMPLE_DT,
) -> Trajectory:
    """Follow the polyline exactly, at rest at every waypoint, trapezoidal speed per segment.

    Parameters
    ----------
    path : array_like, shape (K, dof)
        Waypoints (rad); repeated waypoints are merged.
    v_max, a_max : float or array_like, shape (dof,)
        Joint velocity (rad/s) and acceleration (rad/s^2) limits.
    sample_dt : float
        Spacing of the stored samples (s).

    Returns
    -------
    Trajectory
        ``method == "trapezoid"`` (``"static"`` for a single distinct waypoint).
    """
    waypoints = _dedup(_as_path(path))
    dof = waypoints.shape[1]
    v_lim, a_lim = _as_limits(v_max, dof, "v_max"), _as_limits(a_max, dof, "a_max")
    if len(waypoints) == 1:
        return _static(waypoints[0])
    times, positions, t_offset = [np.zeros(1)], [waypoints[:1]], 0.0
    for q_a, q_b in zip(waypoints[:-1], waypoints[1:], strict=True):
        duration, s_of_t = _segment_profile(q_b - q_a, v_lim, a_lim)
        t_local = _sample_times(duration, sample_dt)[1:]
        s = s_of_t(t_local)
        s[-1] = 1.0
        times.append(t_offset + t_local)
        positions.append(q_a + np.outer(s, q_b - q_a))
        t_offset += duration
    return Trajectory(np.concatenate(times), np.concatenate(positions), method="trapezoid")


# --- TOPP-RA on the corner-rounded polyline --------------------------------------------------


class _RoundedPolyline:
    """Polyline with circular arcs at the corners, parameterised by arc length (rad).

    Corner i (turn angle alpha) is replaced by the arc tangent to both segments whose midpoint
    is ``tolerance`` from the waypoint: radius r = tol cos(alpha/2) / (1 - cos(alpha/2)),
    tangent length r tan(alpha/2), shrunk when it would use more than half of a segment.
    Implements the geometric-path protocol toppra uses (``__call__(s, order)``, ``dof``,
    ``path_interval``, ``waypoints``).
    """

    def __init__(self, waypoints: np.ndarray, tolerance: float) -> None:
        d = np.diff(waypoints, axis=0)
        lengths = np.linalg.norm(d, axis=1)
        u = d / lengths[:, None]
        n_corners = len(waypoints) - 2
        turns = _turn_angles(waypoints) if n_corners else np.zeros(0)
        half = 0.5 * turns
        radii = tolerance * np.cos(half) / (1.0 - np.cos(half))
        room = 0.5 * np.minimum(lengths[:-1], lengths[1:])
        tangents = np.minimum(radii * np.tan(half), room)
        radii = tangents / np.tan(half)
        cut = np.concatenate([[0.0], tangents, [0.0]])  # trimmed off each waypoint's segments

        # Pieces in order: (start s, is_arc, start point, start tangent u, bend direction e2,
        # radius, turn). A line is the r -> inf limit of an arc.
        pieces, s = [], 0.0
        for i in range(len(lengths)):
            pieces.append((s, False, waypoints[i] + cut[i] * u[i], u[i], 0 * u[i], 1.0, 0.0))
            s += lengths[i] - cut[i] - cut[i + 1]
            if i < n_corners:
                e2 = u[i + 1] - (u[i] @ u[i + 1]) * u[i]
                start = waypoints[i + 1] - cut[i + 1] * u[i]
                pieces.append((s, True, start, u[i], e2 / np.linalg.norm(e2), radii[i], turns[i]))
                s += radii[i] * turns[i]
        columns = list(zip(*pieces, strict=True))
        self._starts, self._is_arc = np.array(columns[0]), np.array(columns[1])
        self._p0, self._u, self._e2 = (np.array(c) for c in columns[2:5])
        self._r, self._turn = np.array(columns[5]), np.array(columns[6])
        self._length = s
        self._dof = waypoints.shape[1]
        self.gridpoints = self._make_gridpoints()

    def _make_gridpoints(self) -> np.ndarray:
        ends = np.append(self._starts[1:], self._length)
        grid = []
        for start, end, arc, turn in zip(self._starts, ends, self._is_arc, self._turn, strict=True):
            if arc:
                n = max(_ARC_MIN_INTERVALS, math.ceil(turn / _ARC_GRID_TURN))
            else:
                n = max(2, math.ceil((end - start) / _GRID_STEP))
            grid.append(np.linspace(start, end, n + 1)[:-1])
        grid.append([self._length])
        points = np.concatenate(grid)
        return points[np.concatenate([[True], np.diff(points) > 1e-12])]

    @property
    def dof(self) -> int:
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self._length])

    @property
    def waypoints(self):
        return None

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        scalar = np.ndim(s) == 0
        s_arr = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self._length)
        piece = np.clip(np.searchsorted(self._starts, s_arr, side="right") - 1, 0, None)
        sigma = (s_arr - self._starts[piece])[:, None]
        u, e2, r = self._u[piece], self._e2[piece], self._r[piece][:, None]
        arc = self._is_arc[piece][:, None]
        # On an arc of radius r starting at p0 with tangent u and bending toward e2, the swept
        # angle is sigma / r.
        phi = np.where(arc, sigma / r, 0.0)
        if order == 0:
            on_arc = r * (np.sin(phi) * u + (1.0 - np.cos(phi)) * e2)
            out = self._p0[piece] + np.where(arc, on_arc, sigma * u)
        elif order == 1:
            out = np.where(arc, np.cos(phi) * u + np.sin(phi) * e2, u)
        elif order == 2:
            out = np.where(arc, (np.cos(phi) * e2 - np.sin(phi) * u) / r, 0.0 * u)
        else:
            raise ValueError(f"order must be 0, 1 or 2, got {order}")
        return out[0] if scalar else out


def _import_toppra():
    import toppra  # deferred: importing toppra costs about a second (scipy, matplotlib)

    # toppra logs every parameterisation at INFO and failures at WARNING; failures are
    # handled here (fallback), so its records are noise for users.
    logging.getLogger("toppra").setLevel(logging.CRITICAL + 1)
    return toppra


def _toppra(
    waypoints: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    tolerance: float,
    sample_dt: float,
) -> Trajectory | None:
    """TOPP-RA on the rounded polyline, rest to rest; ``None`` if it fails or misses limits."""
    toppra = _import_toppra()
    path = _RoundedPolyline(waypoints, tolerance)
    constraints = [
        toppra.constraint.JointVelocityConstraint(v_max),
        toppra.constraint.JointAccelerationConstraint(a_max),
    ]
    instance = toppra.algorithm.TOPPRA(
        constraints,
        path,
        gridpoints=path.gridpoints,
        solver_wrapper="seidel",
        parametrizer="ParametrizeConstAccel",
    )
    profile = instance.compute_trajectory(0.0, 0.0)
    if profile is None:
        return None
    duration = float(profile.duration)
    if not (math.isfinite(duration) and duration > 0):
        return None
    times = _sample_times(duration, sample_dt)
    positions = np.asarray(profile(times), dtype=float)
    velocities = np.asarray(profile(times, 1), dtype=float)
    accelerations = np.asarray(profile(times, 2), dtype=float)
    if not all(np.all(np.isfinite(x)) for x in (positions, velocities, accelerations)):
        return None
    v_ratio = float(np.max(np.abs(velocities) / v_max))
    a_ratio = float(np.max(np.abs(accelerations) / a_max))
    if max(v_ratio, a_ratio) > 1.0 + _LIMIT_SLACK:
        logger.debug("toppra result exceeds the limits (v x%.3f, a x%.3f)", v_ratio, a_ratio)
        return None
    positions[0], positions[-1] = waypoints[0], waypoints[-1]
    return Trajectory(times, positions, method="toppra")


def time_parameterize(
    path: np.ndarray,
    v_max: float | np.ndarray,
    a_max: float | np.ndarray,
    corner_tolerance: float = CORNER_TOLERANCE,
    sample_dt: float = DEFAULT_SAMPLE_DT,
) -> Trajectory:
    """Time-optimal trajectory along a joint path, at rest at both ends (see module docstring).

    Parameters
    ----------
    path : array_like, shape (K, dof)
        Waypoints (rad), linear in between. Repeated and collinear waypoints are merged.
    v_max, a_max : float or array_like, shape (dof,)
        Joint velocity (rad/s) and acceleration (rad/s^2) limits.
    corner_tolerance : float
        Largest distance (rad) of a rounded corner from its waypoint; 0 follows the polyline
        exactly with a stop at every waypoint (:func:`trapezoidal_parameterize`).
    sample_dt : float
        Spacing of the stored samples (s).

    Returns
    -------
    Trajectory
        ``method`` is ``"toppra"``, ``"trapezoid"`` (fallback) or ``"static"`` (one distinct
        waypoint: zero duration).

    Raises
    ------
    ValueError
        For a malformed path or non-positive limits.
    """
    waypoints = _dedup(_as_path(path))
    dof = waypoints.shape[1]
    v_lim, a_lim = _as_limits(v_max, dof, "v_max"), _as_limits(a_max, dof, "a_max")
    if not (math.isfinite(corner_tolerance) and corner_tolerance >= 0):
        raise ValueError(f"corner_tolerance must be finite and >= 0, got {corner_tolerance}")
    if len(waypoints) == 1:
        return _static(waypoints[0])
    waypoints = _drop_straight(waypoints)
    if len(waypoints) == 2 or corner_tolerance == 0:
        # On one straight segment the trapezoid is the exact time-optimal profile.
        return trapezoidal_parameterize(waypoints, v_lim, a_lim, sample_dt)
    # A reversal cannot be rounded: stop there, parameterising each side on its own.
    reversals = np.flatnonzero(_turn_angles(waypoints) > math.pi - _REVERSAL) + 1
    if reversals.size:
        cuts = [0, *reversals.tolist(), len(waypoints) - 1]
        return concatenate(
            [
                time_parameterize(waypoints[a : b + 1], v_lim, a_lim, corner_tolerance, sample_dt)
                for a, b in zip(cuts[:-1], cuts[1:], strict=True)
            ]
        )
    try:
        trajectory = _toppra(waypoints, v_lim, a_lim, corner_tolerance, sample_dt)
    except Exception:  # toppra is a numerical black box; any failure means fallback
        logger.debug("toppra raised; using the trapezoidal fallback", exc_info=True)
        trajectory = None
    stops = trapezoidal_parameterize(waypoints, v_lim, a_lim, sample_dt)
    if trajectory is None:
        logger.info("toppra failed on a %d-waypoint path; using trapezoids", len(waypoints))
        return stops
    # Tight corners leave TOPP-RA almost no speed on its arcs, plus its discretisation loss;
    # then stopping exactly at the waypoints is as fast, and follows the checked path exactly.
    return trajectory if trajectory.duration < stops.duration else stops


def off_path(trajectory: Trajectory, path: np.ndarray, tolerance: float = CORNER_TOLERANCE,
             step: float = 0.005) -> np.ndarray:
    """The configurations of ``trajectory`` that leave the polyline ``path`` by more than
    ``tolerance`` (rad, Euclidean): its rounded corners, which the path's own collision
    checks did not cover. Consecutive ones are joined by points at most ``step`` (rad)
    apart, so checking the result checks the arcs as finely as a path's edges are.

    Returns
    -------
    ndarray, shape (M, dof)
        Possibly empty.
    """
    waypoints = _dedup(_as_path(path))
    q = np.asarray(trajectory.positions, dtype=float)
    if len(waypoints) < 3 or len(q) == 0:
        return q[:0]
    a, d = waypoints[:-1], np.diff(waypoints, axis=0)
    # distance of every sample to every segment, by its clipped projection
    rel = q[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("skd,kd->sk", rel, d) / np.einsum("kd,kd->k", d, d), 0.0, 1.0)
    gap = np.linalg.norm(rel - t[..., None] * d[None], axis=2).min(axis=1)
    off = gap > tolerance
    points = []
    for k in np.flatnonzero(off):
        if k > 0 and off[k - 1]:
            between = q[k] - q[k - 1]
            pieces = int(np.ceil(np.linalg.norm(between) / step))
            points.extend(q[k - 1] + between * (j / pieces) for j in range(1, pieces))
        points.append(q[k])
    return np.array(points).reshape(-1, q.shape[1])


# --- Cartesian moves, holds and sequences ---------------------------------------------------


def cartesian_duration(path_length_m: float, speed: float = APPROACH_SPEED) -> float:
    """Duration (s) of a straight end-effector move of ``path_length_m`` (m) at ``speed`` (m/s)."""
    if not (math.isfinite(path_length_m) and path_length_m >= 0):
        raise ValueError(f"path_length_m must be finite and >= 0, got {path_length_m}")
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be finite and > 0, got {speed}")
    return path_length_m / speed


def cartesian_trajectory(
    path: np.ndarray,
    world_from_ee_positions: np.ndarray,
    v_max: float | np.ndarray,
    speed: float | np.ndarray = APPROACH_SPEED,
    acceleration: float | None = None,
) -> Trajectory:
    """Time a joint path whose end effector moves along a line, at ``speed`` per segment.

    With one speed, each segment takes ``|delta p| / speed``, or longer where a joint would
    otherwise exceed its velocity limit (``max_j |delta q_j| / v_max_j``); joint velocity is
    constant within a segment, and the end effector starts and stops at ``speed`` (no ramps),
    which at 5 cm/s the controller absorbs.

    With a speed per segment (:meth:`tamp.executor.arm.Arm.through`: slow near objects, fast
    elsewhere), the tool changes speed at ``acceleration`` at most, and starts and ends at the
    slowest of them: the waypoints' speeds are capped by both adjacent segments, then by a
    forward and a backward pass (``v_next^2 <= v^2 + 2 a ds``). Each segment's time is its
    length over its mean speed, still stretched by the joint limits.

    Parameters
    ----------
    path : array_like, shape (K, dof)
        Joint waypoints (rad), dense enough that linear joint interpolation stays on the line.
    world_from_ee_positions : array_like, shape (K, 3)
        End-effector position (m, world frame) at each waypoint.
    v_max : float or array_like, shape (dof,)
        Joint velocity limits (rad/s).
    speed : float or array_like, shape (K - 1,)
        End-effector speed (m/s), one for the whole line (default :data:`APPROACH_SPEED`) or
        a cap per segment.
    acceleration : float, optional
        Tool acceleration (m/s^2) between per-segment speeds; needed with them.

    Returns
    -------
    Trajectory
        Samples at the waypoints, ``method == "cartesian"``, with the end effector's positions
        as its ``tool_positions``.
    """
    waypoints = _as_path(path)
    ee = np.array(world_from_ee_positions, dtype=float)
    if ee.ndim != 2 or ee.shape[0] != waypoints.shape[0] or not np.all(np.isfinite(ee)):
        raise ValueError(f"need one finite EE position per waypoint, got shape {ee.shape}")
    caps = np.broadcast_to(np.asarray(speed, dtype=float), (max(len(waypoints) - 1, 0),))
    if caps.size and not (np.all(np.isfinite(caps)) and np.all(caps > 0)):
        raise ValueError(f"speed must be finite and > 0, got {speed}")
    v_lim = _as_limits(v_max, waypoints.shape[1], "v_max")
    if len(waypoints) == 1:
        return _static(waypoints[0])
    ds = np.linalg.norm(np.diff(ee, axis=0), axis=1)
    if np.ptp(caps) == 0:
        ee_time = ds / caps[0]
    else:
        if acceleration is None or not (math.isfinite(acceleration) and acceleration > 0):
            raise ValueError("per-segment speeds need a finite acceleration > 0, got "
                             f"{acceleration}")
        ee_time = ds / _ramped_mean_speed(ds, caps, acceleration)
    joint_time = np.max(np.abs(np.diff(waypoints, axis=0)) / v_lim, axis=1)
    dt = np.maximum(ee_time, joint_time)
    keep = np.concatenate([[True], dt > 0])
    if not keep.all():
        waypoints, ee, dt = waypoints[keep], ee[keep], dt[dt > 0]
    if len(waypoints) == 1:
        return _static(waypoints[0])
    return Trajectory(np.concatenate([[0.0], np.cumsum(dt)]), waypoints, method="cartesian",
                      tool_positions=ee)


def _ramped_mean_speed(ds: np.ndarray, caps: np.ndarray, acceleration: float) -> np.ndarray:
    """Mean tool speed (m/s) on each segment of lengths ``ds`` under per-segment ``caps``,
    starting and ending at the slowest cap, changing speed at ``acceleration`` at most."""
    slowest = float(caps.min())
    at = np.minimum(np.concatenate([[slowest], caps]), np.concatenate([caps, [slowest]]))
    for k in range(1, len(at)):  # speeding up
        at[k] = min(at[k], math.sqrt(at[k - 1] ** 2 + 2.0 * acceleration * ds[k - 1]))
    for k in range(len(at) - 2, -1, -1):  # slowing down
        at[k] = min(at[k], math.sqrt(at[k + 1] ** 2 + 2.0 * acceleration * ds[k]))
    return np.maximum(0.5 * (at[:-1] + at[1:]), slowest)


def hold(q: np.ndarray, duration: float) -> Trajectory:
    """Stay at ``q`` (rad) for ``duration`` (s), e.g. :data:`GRIPPER_CLOSE_S`."""
    q = np.asarray(q, dtype=float)
    if not (math.isfinite(duration) and duration >= 0):
        raise ValueError(f"duration must be finite and >= 0, got {duration}")
    if duration == 0:
        return _static(q)
    return Trajectory(np.array([0.0, duration]), np.stack([q, q]), method="hold")


def concatenate(trajectories: list[Trajectory], tolerance: float = 1e-6) -> Trajectory:
    """One trajectory running ``trajectories`` back to back.

    Raises
    ------
    ValueError
        If the list is empty, or one part does not start where the previous one ended
        (within ``tolerance`` rad).
    """
    if not trajectories:
        raise ValueError("nothing to concatenate")
    times, positions = [trajectories[0].times], [trajectories[0].positions]
    t_end, q_end = trajectories[0].duration, trajectories[0].positions[-1]
    for part in trajectories[1:]:
        gap = float(np.max(np.abs(part.positions[0] - q_end)))
        if part.dof != trajectories[0].dof or gap > tolerance:
            raise ValueError(f"trajectory part starts {gap:.3g} rad away from the previous end")
        times.append(t_end + part.times[1:])
        positions.append(part.positions[1:])
        t_end, q_end = t_end + part.duration, part.positions[-1]
    if len(trajectories) == 1:
        return trajectories[0]
    return Trajectory(np.concatenate(times), np.concatenate(positions), method="concatenated")
