"""The arm's motion queries on the planning world, with their settings bound once.

:class:`Arm` holds what every query of one episode shares: the world it plans in, the
:class:`MotionSettings` and the random generator that seeds IK restarts. Its methods are the
building blocks of the action planners (:mod:`tamp.executor.pick`,
:mod:`tamp.executor.put_down`): an OMPL query with its bigger-budget retry, a slow straight
line of the grasp frame, IK, and the objects the hand meets along a line.

Every joint configuration is verified by forward kinematics and by a collision checker with
the executor's margin, and every path by the OMPL adapter's fine re-check (or, for Cartesian
lines, by IK at every 1 cm waypoint). Queries move the planning world's arm (IK does) and are
run inside :meth:`World.preserved` by their callers; they never touch the executed world.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from tamp.core.contact import Contact
from tamp.core.grasp import HeldObject
from tamp.core.segment import Segment
from tamp.core.trajectory import Trajectory
from tamp.motion.grasps import GraspOptions, cartesian_waypoints
from tamp.motion.ompl_adapter import MotionOptions, MotionResult, plan_motion
from tamp.motion.timing import APPROACH_SPEED, cartesian_trajectory, time_parameterize
from tamp.robots.hand import fitted_opening
from tamp.sim.collision import DEFAULT_MARGIN, CollisionChecker
from tamp.sim.ik import IKOptions, IKResult, solve_ik, solve_ik_path
from tamp.sim.world import World

__all__ = ["ARM_MOTION", "CARTESIAN_STEP", "FALLBACK_SPEED_SCALE", "MAX_JOINT_STEP", "Arm",
           "JointMotion", "MotionSettings", "Motions"]

#: Cartesian waypoint spacing of approach, lift, retreat, lowering and withdrawal (m).
CARTESIAN_STEP = 0.01
#: Largest joint change between two Cartesian waypoints (rad): no IK branch flips.
MAX_JOINT_STEP = 0.25
#: Joint speed scale of a line that had to fall back to a joint-space plan (see :meth:`Arm.line`).
FALLBACK_SPEED_SCALE = 0.25
#: OMPL settings for the 6-DOF arm (see MotionSettings.motion).
ARM_MOTION = MotionOptions(resolution=0.04, fine_factor=8, range=1.0)


@dataclass(frozen=True)
class MotionSettings:
    """Planner, budgets and constants of the motion layer.

    Attributes
    ----------
    motion : MotionOptions
        OMPL planner and budget of the first attempt. The arm's defaults (:data:`ARM_MOTION`):
        motion checks every 0.04 rad, re-checked every 0.005 rad, planner range 1 rad -- on
        home-to-pre-grasp queries in a 20-object shelf they solved every query where OMPL's
        generic 0.02 rad / default range timed out on most deep ones.
    budget_growth : float
        A failed OMPL query is retried once with its budget (``max_checks`` or
        ``time_limit_s``, as ``motion.budget`` says) times ``budget_growth``.
    margin : float
        Collision margin (m).
    grasp : GraspOptions
    ik : IKOptions
    approach_speed : float
        End-effector speed of the Cartesian lines (m/s).
    fit_fingers : bool
        Open the hand to fit each object (:func:`tamp.robots.hand.fitted_opening`) for its
        transit, approach and release; False: the robot's named preshape, as before.
    finger_clearance : float | None
        Clearance (m) of the fitted opening; None: the robot config's (4 mm for the JACO).
    """

    motion: MotionOptions = field(default_factory=lambda: ARM_MOTION)
    budget_growth: float = 4.0
    margin: float = DEFAULT_MARGIN
    grasp: GraspOptions = field(default_factory=GraspOptions)
    ik: IKOptions = field(default_factory=IKOptions)
    approach_speed: float = APPROACH_SPEED
    fit_fingers: bool = True
    finger_clearance: float | None = None


@dataclass(frozen=True)
class JointMotion:
    """An OMPL query's outcome, and whether it needed the bigger-budget retry."""

    result: MotionResult
    retried_after: str | None = None


def _scaled(options: MotionOptions, factor: float) -> MotionOptions:
    return replace(options, time_limit_s=options.time_limit_s * factor,
                   max_checks=None if options.max_checks is None
                   else int(options.max_checks * factor))


class Arm:
    """Motion queries for one robot in one (planning) world.

    Parameters
    ----------
    world : World
        The world planned in; queries move its arm and put it back only through the
        callers' :meth:`World.preserved`.
    settings : MotionSettings
    rng : numpy.random.Generator
        Seeds IK restarts.
    """

    def __init__(self, world: World, settings: MotionSettings, rng: np.random.Generator
                 ) -> None:
        self.world = world
        # the side grasp's frame is turned by the robot's own hand and cylinder axes
        robot = world.robot
        self.settings = replace(settings, grasp=replace(
            settings.grasp, hand_axis=robot.hand_axis_in_grasp_frame,
            cylinder_axis=robot.cylinder_axis_in_grasp_frame))
        self.rng = rng

    @property
    def home(self) -> np.ndarray:
        return self.world.robot.home_array

    def opening(self, radius: float) -> tuple[float, ...]:
        """Finger positions of the approach to an object of ``radius`` (m).

        The opening fitted to it (:func:`tamp.robots.hand.fitted_opening`) when the settings
        and the robot's config allow, else the robot's named preshape.
        """
        robot = self.world.robot
        if not self.settings.fit_fingers or robot.finger_fit is None:
            return robot.finger_preshape
        return fitted_opening(robot, radius, self.settings.finger_clearance).positions

    def timed(self, path: np.ndarray | tuple[np.ndarray, ...], speed_scale: float = 1.0
              ) -> Trajectory:
        """Time-optimal parameterisation of a joint path under the robot's limits."""
        robot = self.world.robot
        return time_parameterize(np.asarray(path), robot.max_velocity_array * speed_scale,
                                 robot.max_acceleration_array * speed_scale)

    def ik(self, world_from_grasp: np.ndarray, q_start: np.ndarray,
           checker: CollisionChecker | None, held: HeldObject | None = None
           ) -> IKResult | None:
        """Verified IK for a grasp-frame pose, seeded from ``q_start`` and home."""
        return solve_ik(self.world, world_from_grasp, seeds=(q_start, self.home), rng=self.rng,
                        checker=checker, held=held, options=self.settings.ik)

    def other_branches(self, world_from_grasp: np.ndarray, checker: CollisionChecker | None,
                       seeds: int, *, restarts: bool = True) -> Iterator[np.ndarray]:
        """Verified IK solutions for a grasp-frame pose, one for each of ``seeds`` random
        seeds (the arm's generator) that leads to one: other branches than :meth:`ik`'s,
        which starts from the arm's own configuration and home. ``restarts``: a seed that
        does not converge is followed by the IK's own random restarts (the Panda's grasps
        need them: a lone seed rarely converges); without, it yields nothing. Lazy: a caller
        that stops early pays for no more."""
        lower, upper = self.world.robot.lower_limits_array, self.world.robot.upper_limits_array
        for _ in range(seeds):
            found = solve_ik(self.world, world_from_grasp, seeds=(self.rng.uniform(lower, upper),),
                             rng=self.rng if restarts else None, checker=checker,
                             options=self.settings.ik)
            if found is not None:
                yield found.q

    def joint_motion(self, q_start: np.ndarray, q_goal: np.ndarray, checker: CollisionChecker,
                     held: HeldObject | None, inject_failure: bool = False,
                     retry: bool = True) -> JointMotion:
        """OMPL query through the adapter; retried once with a bigger budget on failure
        (``retry``; without it the first attempt's answer stands).

        ``inject_failure`` replaces the first attempt's answer by a timeout (a recovery drill).
        """
        robot, settings = self.world.robot, self.settings
        lower, upper = robot.lower_limits_array, robot.upper_limits_array

        def is_valid(q: np.ndarray) -> bool:
            return checker.is_valid(q, held)

        if inject_failure:
            first = MotionResult(success=False, reason="timeout", path=None,
                                 planner=settings.motion.planner, plan_time_s=0.0, n_checks=0,
                                 detail="injected failure")
        else:
            first = plan_motion(q_start, q_goal, is_valid, lower, upper, settings.motion)
        if first.success or not retry or first.reason in ("start_invalid", "goal_invalid",
                                                           "bad_input"):
            return JointMotion(first)
        retry = plan_motion(q_start, q_goal, is_valid, lower, upper,
                            _scaled(settings.motion, settings.budget_growth))
        return JointMotion(retry, retried_after=first.reason)

    def line(self, start: np.ndarray, end: np.ndarray, q_start: np.ndarray,
             checker: CollisionChecker, held: HeldObject | None = None, *, detour: bool = True,
             speed: float | None = None) -> tuple[Trajectory, np.ndarray] | None:
        """A slow straight move of the grasp frame from ``start`` to ``end`` (4x4 poses).

        First a true Cartesian line: IK at every 1 cm, no joint jump, every waypoint checked.
        Near a wrist singularity that line can need a branch flip; then the move falls back to
        an OMPL path between the line's end configurations, checked the same way (same
        checker, same held object) and timed at :data:`FALLBACK_SPEED_SCALE` of the joint
        limits: not straight, but just as collision-free and slow. ``detour=False`` forbids
        that fallback: a checker that lets the hand touch an object (approach, withdrawal)
        only vouches for a straight line, since in physics a wandering path would push the
        object it is allowed to touch.

        Returns
        -------
        (Trajectory, ndarray) or None
            The timed move and the arm configuration at its end.
        """
        return self.through((start, end), q_start, checker, held, detour=detour, speed=speed)

    def through(self, key_poses: Sequence[np.ndarray], q_start: np.ndarray,
                checker: CollisionChecker, held: HeldObject | None = None, *,
                detour: bool = True, speed: float | None = None
                ) -> tuple[Trajectory, np.ndarray] | None:
        """:meth:`line` through several key poses: straight Cartesian moves joined end to end,
        one timed trajectory (a slide-and-pull's slide, turn and pull). ``speed``: the grasp
        frame's speed (m/s; default the settings' ``approach_speed``)."""
        poses = [np.asarray(key_poses[0], dtype=float)]
        for a, b in zip(key_poses, key_poses[1:], strict=False):
            poses += cartesian_waypoints(a, b, CARTESIAN_STEP)[1:]
        end = poses[-1]
        path = solve_ik_path(self.world, poses, q_start, checker, held=held,
                             max_joint_step=MAX_JOINT_STEP, options=self.settings.ik)
        if path is not None:
            positions = np.array([pose[:3, 3] for pose in poses])
            return (cartesian_trajectory(path, positions, self.world.robot.max_velocity_array,
                                         speed or self.settings.approach_speed), path[-1])
        if not detour:
            return None
        goal = self.ik(end, q_start, checker, held)
        if goal is None:
            return None
        query = self.joint_motion(q_start, goal.q, checker, held)
        if not query.result.success:
            return None
        return (self.timed(query.result.path, FALLBACK_SPEED_SCALE),
                np.asarray(query.result.path[-1]))

    def hits_on_line(self, poses: list[np.ndarray], q_start: np.ndarray,
                     checker: CollisionChecker) -> tuple[str, ...]:
        """Objects the hand would hit along a line of poses, by IK without collision checks."""
        path = solve_ik_path(self.world, poses, q_start, None, max_joint_step=MAX_JOINT_STEP,
                             options=self.settings.ik)
        if path is None:
            return ()
        hits: set[str] = set()
        for q in path:
            hits |= self.objects_met(checker.colliding(q))
        return tuple(sorted(hits))

    def objects_met(self, contacts: set[Contact]) -> set[str]:
        """The world's objects among the ``other`` sides of ``contacts``."""
        objects = set(self.world.object_ids)
        return {c.other for c in contacts if c.other in objects}


@dataclass(frozen=True)
class Motions:
    """A planned stretch of an action: its segments and where it leaves the arm.

    Attributes
    ----------
    segments : tuple[Segment, ...]
    q_end : ndarray
        Arm configuration after the last segment (rad).
    planner : str
        Planner of its first OMPL query (``direct`` when the straight segment was valid).
    retried_after : tuple[str, ...]
        Failure reasons of OMPL first attempts that the bigger-budget retry recovered.
    """

    segments: tuple[Segment, ...]
    q_end: np.ndarray
    planner: str
    retried_after: tuple[str, ...] = ()
