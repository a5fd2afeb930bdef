"""Inverse kinematics of the grasp frame: pybullet's damped least squares, seeded and verified.

:func:`solve_ik` runs ``calculateInverseKinematics`` on the robot's grasp-frame link from
several seeds in a fixed order: the caller's seeds (default: the home pose), then random
configurations drawn from an explicit ``numpy.random.Generator``. From each seed it iterates
(set the joints to the last answer, ask again) until the grasp frame is well within tolerance
or the iteration budget is spent. The plain damped least squares comes first; when its answer
breaks the limits of joints 2 or 3 (the only ones that cannot be fixed by whole turns), the
null-space form with the joint limits (lower/upper limits, ranges, rest poses at the clipped
answer) pulls it back inside. On this arm the null-space form alone converged from only about
half as many seeds (measured), hence the order. A solution is accepted only if

- forward kinematics puts the grasp frame within :attr:`IKOptions.position_tolerance` (1 mm)
  and :attr:`IKOptions.orientation_tolerance` (1 deg) of the target, and
- after shifting every angle by whole turns into the joint limits (nearest the seed), the
  collision checker passes it.

Random seeds are cheap insurance: a seed typically converges in one or two calls, and about a
third of uniform seeds reach a collision-free solution of a shelf grasp, so the 40 default
random seeds make a miss by bad luck negligible; a grasp that fails them all is a true miss
(the map in ``scripts/reachability_map.py`` lists them). The world is left exactly as it was
(:meth:`World.preserved`).

:func:`solve_ik_path` follows a Cartesian line (e.g. from
:func:`tamp.motion.grasps.cartesian_waypoints`), seeding each waypoint with the previous
solution and refusing a joint jump larger than ``max_joint_step``. :func:`solve_grasp_ik`
solves the three poses of a side grasp on one IK branch.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.grasp import GraspPoses, HeldObject
from tamp.core.pose import matrix_to_quaternion
from tamp.sim.collision import CollisionChecker
from tamp.sim.world import World

__all__ = ["GraspIK", "IKOptions", "IKResult", "nearest_equivalent", "pose_error",
           "solve_grasp_ik", "solve_ik", "solve_ik_path"]


@dataclass(frozen=True)
class IKOptions:
    """IK budget and acceptance.

    Attributes
    ----------
    random_seeds : int
        Random seeds tried after the caller's seeds.
    iterations : int
        Outer iterations per seed (each one ``calculateInverseKinematics`` call).
    inner_iterations : int
        pybullet's own ``maxNumIterations`` per call.
    residual : float
        pybullet's ``residualThreshold`` (m).
    position_tolerance : float
        Largest accepted grasp-frame position error (m).
    orientation_tolerance : float
        Largest accepted grasp-frame orientation error (rad).
    damping : float
        Joint damping of the damped least squares.
    """

    random_seeds: int = 40
    iterations: int = 16
    inner_iterations: int = 100
    residual: float = 1e-6
    position_tolerance: float = 1e-3
    orientation_tolerance: float = math.radians(1.0)
    damping: float = 0.05


@dataclass(frozen=True, eq=False)
class IKResult:
    """A verified IK solution.

    Attributes
    ----------
    q : ndarray, shape (dof,)
        Arm joint angles (rad), inside the joint limits.
    position_error : float
        Grasp-frame position error by forward kinematics (m).
    orientation_error : float
        Grasp-frame orientation error (rad).
    seed_index : int
        Which seed led to it (0 = the first of the caller's seeds).
    calls : int
        ``calculateInverseKinematics`` calls spent, over all seeds tried.
    seconds : float
        Wall time of the solve.
    """

    q: NDArray[np.float64]
    position_error: float
    orientation_error: float
    seed_index: int
    calls: int
    seconds: float


def pose_error(world_from_a: NDArray[np.float64], world_from_b: NDArray[np.float64]
               ) -> tuple[float, float]:
    """Position (m) and rotation angle (rad) between two 4x4 poses."""
    position = float(np.linalg.norm(world_from_a[:3, 3] - world_from_b[:3, 3]))
    cos = (np.trace(world_from_a[:3, :3].T @ world_from_b[:3, :3]) - 1.0) / 2.0
    return position, math.acos(float(np.clip(cos, -1.0, 1.0)))


def nearest_equivalent(q: ArrayLike, reference: ArrayLike, lower: ArrayLike,
                       upper: ArrayLike) -> NDArray[np.float64] | None:
    """Shift each angle of q by whole turns to be nearest ``reference`` within the limits.

    Returns
    -------
    ndarray or None
        None if some angle has no equivalent inside its limits.
    """
    q, ref = np.asarray(q, dtype=float), np.asarray(reference, dtype=float)
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    turn = 2.0 * math.pi
    out = q - turn * np.round((q - ref) / turn)
    # the nearest equivalent may sit just past a limit while another one is inside
    out = np.where(out > hi, out - turn, out)
    out = np.where(out < lo, out + turn, out)
    if np.any(out < lo) or np.any(out > hi):
        return None
    return out


class _Solver:
    """Per-call constants for pybullet's IK on one world."""

    def __init__(self, world: World, options: IKOptions) -> None:
        p, robot = world.p, world.robot
        self.world, self.p, self.options = world, p, options
        self.link = world.link_index[robot.grasp_frame_link]
        movable = [j for j in sorted(world.link_parent)
                   if p.getJointInfo(world.robot_id, j, physicsClientId=world.client)[2]
                   != p.JOINT_FIXED]
        self.arm_slots = [movable.index(j) for j in world.arm_joints]
        lower, upper = [], []
        for j in movable:
            info = p.getJointInfo(world.robot_id, j, physicsClientId=world.client)
            lower.append(float(info[8]))
            upper.append(float(info[9]))
        self.lower, self.upper = lower, upper
        self.ranges = [u - lo for lo, u in zip(lower, upper, strict=True)]
        self.rest = [0.5 * (lo + u) for lo, u in zip(lower, upper, strict=True)]
        self.damping = [options.damping] * len(movable)
        self.arm_lower = robot.lower_limits_array
        self.arm_upper = robot.upper_limits_array

    def _iterate(self, q: NDArray[np.float64], target: NDArray[np.float64], position,
                 orientation, limits: bool) -> tuple[NDArray[np.float64], float, float, int]:
        world, p, o = self.world, self.p, self.options
        kwargs = {}
        if limits:
            rest = list(self.rest)
            for slot, value in zip(self.arm_slots, np.clip(q, self.arm_lower, self.arm_upper),
                                   strict=True):
                rest[slot] = float(value)
            kwargs = {"lowerLimits": self.lower, "upperLimits": self.upper,
                      "jointRanges": self.ranges, "restPoses": rest}
        world.set_arm(q)
        errors = (math.inf, math.inf)
        calls = 0
        for _ in range(o.iterations):
            solution = p.calculateInverseKinematics(
                world.robot_id, self.link, position, orientation, jointDamping=self.damping,
                maxNumIterations=o.inner_iterations, residualThreshold=o.residual,
                physicsClientId=world.client, **kwargs)
            calls += 1
            q = np.array([solution[s] for s in self.arm_slots])
            world.set_arm(q)
            errors = pose_error(world.link_pose(world.robot.grasp_frame_link), target)
            # iterate past mere acceptance, so accepted solutions are well inside tolerance
            if (errors[0] <= 0.1 * o.position_tolerance
                    and errors[1] <= 0.1 * o.orientation_tolerance):
                break
        return q, errors[0], errors[1], calls

    def run(self, seed: NDArray[np.float64], target: NDArray[np.float64]
            ) -> tuple[NDArray[np.float64], float, float, int]:
        """Converge from ``seed``: unconstrained first, then a limit-aware repair if needed.

        pybullet's null-space form (limits, ranges, rest poses) converged from only about
        half the seeds that the plain damped least squares solves on this arm, so it serves
        to pull an otherwise good answer back inside the limits of joints 2 and 3 (the others
        turn +-2 pi, so wrapping always fixes them).
        """
        position = target[:3, 3].tolist()
        orientation = matrix_to_quaternion(target[:3, :3])
        q, position_error, orientation_error, calls = self._iterate(
            seed, target, position, orientation, limits=False)
        if nearest_equivalent(q, seed, self.arm_lower, self.arm_upper) is None:
            q, position_error, orientation_error, more = self._iterate(
                q, target, position, orientation, limits=True)
            calls += more
        return q, position_error, orientation_error, calls


def solve_ik(world: World, world_from_grasp: ArrayLike, *,
             seeds: Sequence[ArrayLike] | None = None, rng: np.random.Generator | None = None,
             checker: CollisionChecker | None = None, held: HeldObject | None = None,
             options: IKOptions | None = None) -> IKResult | None:
    """A verified, collision-free arm configuration putting the grasp frame at a pose.

    Parameters
    ----------
    world : World
        Left unchanged.
    world_from_grasp : array_like, shape (4, 4)
        Target pose of the robot's grasp frame (m).
    seeds : sequence of array_like, optional
        Seeds tried first, in order; default ``(robot.home,)``.
    rng : numpy.random.Generator, optional
        Draws :attr:`IKOptions.random_seeds` uniform configurations within the joint limits
        after the given seeds; without it only the given seeds are tried.
    checker : CollisionChecker, optional
        Every solution must pass ``checker.is_valid(q, held)``; without it no collision check
        is made.
    held : HeldObject, optional
        Passed to the checker.
    options : IKOptions, optional

    Returns
    -------
    IKResult or None
        The first verified solution in seed order, or None if no seed gives one.
    """
    start = time.perf_counter()
    options = options if options is not None else IKOptions()
    target = np.asarray(world_from_grasp, dtype=float)
    if target.shape != (4, 4):
        raise ValueError(f"world_from_grasp must be 4x4, got shape {target.shape}")
    robot = world.robot
    given = [np.asarray(s, dtype=float) for s in (seeds if seeds is not None
                                                   else (robot.home_array,))]
    lower, upper = robot.lower_limits_array, robot.upper_limits_array
    solver = _Solver(world, options)
    calls = 0

    def candidates():
        yield from given
        if rng is not None:
            for _ in range(options.random_seeds):
                yield rng.uniform(lower, upper)

    with world.preserved():
        for index, seed in enumerate(candidates()):
            q, position_error, orientation_error, used = solver.run(seed, target)
            calls += used
            if (position_error > options.position_tolerance
                    or orientation_error > options.orientation_tolerance):
                continue
            # given seeds (home, the previous waypoint) are where the arm is: stay near them
            reference = seed if index < len(given) else given[0]
            wrapped = nearest_equivalent(q, reference, lower, upper)
            if wrapped is None:
                continue
            if checker is not None and not checker.is_valid(wrapped, held):
                continue
            return IKResult(q=wrapped, position_error=position_error,
                            orientation_error=orientation_error, seed_index=index,
                            calls=calls, seconds=time.perf_counter() - start)
    return None


def solve_ik_path(world: World, poses: Sequence[ArrayLike], q_start: ArrayLike,
                  checker: CollisionChecker | None = None, *, held: HeldObject | None = None,
                  max_joint_step: float = 0.2, options: IKOptions | None = None
                  ) -> NDArray[np.float64] | None:
    """Joint path following a sequence of grasp-frame poses, without joint jumps.

    Parameters
    ----------
    world : World
        Left unchanged.
    poses : sequence of array_like, shape (4, 4)
        Waypoints of the grasp frame; the first is where ``q_start`` puts it (or near).
    q_start : array_like, shape (dof,)
        Configuration at the first waypoint (rad); it seeds the second, and so on.
    checker : CollisionChecker, optional
        Every waypoint's solution must be valid.
    held : HeldObject, optional
        Passed to the checker.
    max_joint_step : float
        Largest change of any joint between consecutive waypoints (rad).
    options : IKOptions, optional

    Returns
    -------
    ndarray, shape (len(poses), dof), or None
        Row 0 is ``q_start``; None when a waypoint has no verified solution near the
        previous one.
    """
    q_prev = np.asarray(q_start, dtype=float)
    path = [q_prev]
    robot = world.robot
    for pose in list(poses)[1:]:
        result = solve_ik(world, pose, seeds=(q_prev,), rng=None, checker=checker, held=held,
                          options=options)
        if result is None:
            return None
        q = nearest_equivalent(result.q, q_prev, robot.lower_limits_array,
                               robot.upper_limits_array)
        if q is None or float(np.max(np.abs(q - q_prev))) > max_joint_step:
            return None
        path.append(q)
        q_prev = q
    return np.vstack(path)


@dataclass(frozen=True, eq=False)
class GraspIK:
    """Verified configurations for the three poses of one side grasp."""

    pre_grasp: IKResult
    grasp: IKResult
    retreat: IKResult


def solve_grasp_ik(world: World, poses: GraspPoses, object_id: str, *,
                   approach_checker: CollisionChecker | None,
                   grasp_checker: CollisionChecker | None,
                   retreat_checker: CollisionChecker | None,
                   rng: np.random.Generator | None, seeds: Sequence[ArrayLike] | None = None,
                   options: IKOptions | None = None) -> GraspIK | None:
    """IK for pre-grasp, grasp and retreat of one grasp, each verified by its own checker.

    The grasp is solved first (``seeds``, default home, then random seeds); the pre-grasp and
    the retreat are seeded with the grasp solution, so all three normally lie on one IK branch
    and the straight approach and retreat lines between them are short in joint space; they
    fall back to random seeds only if that fails.

    Parameters
    ----------
    world : World
    poses : GraspPoses
    object_id : str
        The grasped object; the retreat holds it (``poses.grasp_from_object``).
    approach_checker : CollisionChecker or None
        For the pre-grasp: the arm against everything, the object included (fingers
        preshaped).
    grasp_checker : CollisionChecker or None
        For the grasp: the hand may touch the object (e.g. ``ignore=(("hand", object_id),)``).
    retreat_checker : CollisionChecker or None
        For the retreat: checked with the object held (fingers closed).
    rng : numpy.random.Generator or None
    seeds : sequence of array_like, optional
    options : IKOptions, optional

    Returns
    -------
    GraspIK or None
        None if any of the three poses has no verified solution.
    """
    grasp = solve_ik(world, poses.grasp, seeds=seeds, rng=rng, checker=grasp_checker,
                     options=options)
    if grasp is None:
        return None
    pre = solve_ik(world, poses.pre_grasp, seeds=(grasp.q,), rng=rng,
                   checker=approach_checker, options=options)
    if pre is None:
        return None
    held = HeldObject(object_id, poses.grasp_from_object)
    retreat = solve_ik(world, poses.retreat, seeds=(grasp.q,), rng=rng,
                       checker=retreat_checker, held=held, options=options)
    if retreat is None:
        return None
    return GraspIK(pre_grasp=pre, grasp=grasp, retreat=retreat)
