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
from tamp.core.segment import Segment, SegmentKind
from tamp.core.trajectory import Trajectory
from tamp.motion.grasps import GraspOptions, cartesian_waypoints
from tamp.motion.ompl_adapter import MotionOptions, MotionResult, plan_motion
from tamp.motion.timing import APPROACH_SPEED, cartesian_trajectory, off_path, time_parameterize
from tamp.robots.hand import fitted_opening
from tamp.sim.collision import DEFAULT_MARGIN, CollisionChecker, make_collision_fn
from tamp.sim.ik import IKOptions, IKResult, solve_ik, solve_ik_path
from tamp.sim.world import World

__all__ = ["ARM_MOTION", "CARTESIAN_STEP", "FALLBACK_SPEED_SCALE", "MAX_JOINT_STEP",
           "ARC_CLEARANCE_STRIDE", "RESHAPE_STEPS", "ROUNDED_CORNERS", "Arm",
           "JointMotion", "MotionSettings", "Motions", "Transit"]

#: Cartesian waypoint spacing of approach, lift, retreat, lowering and withdrawal (m).
CARTESIAN_STEP = 0.01
#: Largest joint change between two Cartesian waypoints (rad): no IK branch flips.
MAX_JOINT_STEP = 0.25
#: Joint speed scale of a line that had to fall back to a joint-space plan (see :meth:`Arm.line`).
FALLBACK_SPEED_SCALE = 0.25
#: Corner tolerances (rad) a joint path's rounding tries, widest first, where its checker
#: passes the arcs (:meth:`Arm.timed`); on the default scene 0.2 rad took 10 % off the robot
#: time that 1e-3 rad gives, and wider took no more.
ROUNDED_CORNERS = (0.2, 0.05)
#: Fractions of the way between two hand shapes checked where the hand reshapes away from
#: home (:meth:`Arm.transit`); the new shape itself is the transit's start check. The finger
#: joints turn monotonically between the two, so the halfway shape stands for the sweep.
RESHAPE_STEPS = (0.5,)
#: Every how many arc configurations (5 mrad apart) a rounded corner's clearance from the
#: objects is measured (:meth:`Arm.timed`).
ARC_CLEARANCE_STRIDE = 4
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
    clear_speed : float | None
        Tool speed of a Cartesian line where the arm and the held object keep
        ``slow_clearance`` from every object (m/s), capped by the robot's published
        ``max_cartesian_speed``; ``None``: every line at ``approach_speed``. Pushes and pulls
        keep their own contact speeds.
    slow_clearance : float
        Distance (m) from an object within which a line slows to ``approach_speed``.
    tool_acceleration : float
        How fast a line changes between those speeds (m/s^2).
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
    clear_speed: float | None = 0.2
    slow_clearance: float = 0.03
    tool_acceleration: float = 0.5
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

    def timed(self, path: np.ndarray | tuple[np.ndarray, ...], speed_scale: float = 1.0,
              checker: CollisionChecker | None = None, held: HeldObject | None = None
              ) -> Trajectory:
        """Time-optimal parameterisation of a joint path under the robot's limits.

        With the ``checker`` (and ``held`` object) the path was planned with, corners are
        rounded as far as that checker allows: each of :data:`ROUNDED_CORNERS` in turn,
        widest first, is kept if it is faster, every configuration on its arcs (those more
        than the default 1e-3 rad off the checked path, at 5 mrad) is valid, and on them
        the arm and the held object keep ``slow_clearance`` from every object (every
        :data:`ARC_CLEARANCE_STRIDE`-th configuration): the arm runs through a rounded corner
        at speed, and there its tracking error in physics exceeds the margin. Otherwise, and
        without a checker, corners stay within 1e-3 rad (covered by the margin).
        """
        robot = self.world.robot
        v_max = robot.max_velocity_array * speed_scale
        a_max = robot.max_acceleration_array * speed_scale
        waypoints = np.asarray(path)
        if checker is not None and len(waypoints) > 2:
            for tolerance in ROUNDED_CORNERS:
                rounded = time_parameterize(waypoints, v_max, a_max, tolerance)
                if rounded.method != "toppra":  # stopping at every waypoint was as fast
                    continue
                arcs = off_path(rounded, waypoints)
                if all(checker.is_valid(q, held) for q in arcs) and \
                        not self._near_objects(arcs[::ARC_CLEARANCE_STRIDE], None, held).any():
                    return rounded
        return time_parameterize(waypoints, v_max, a_max)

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

    def here(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the arm stands and how the hand is shaped (rad), read before a plan moves
        the planning world's arm: where its :meth:`transit` starts."""
        return self.world.arm_q(), self.world.finger_q()

    def transit(self, here: tuple[np.ndarray, np.ndarray], q_goal: np.ndarray,
                checker: CollisionChecker, fingers: tuple[float, ...], *,
                inject_failure: bool = False) -> Transit:
        """The move from ``here`` (:meth:`here`) to ``q_goal``, the hand shaped to
        ``fingers`` (as ``checker`` checks it).

        An action ends where its last move leaves the arm (a put-down at the staging table
        goes on from there, with no stop at home); the hand reshapes before the transit
        leaves. The arm first goes home with the hand as it is, and the transit starts from
        there, as every transit did before actions went on from where the last one ended,
        where the hand cannot reshape where the arm stands (a shape on the way, at
        :data:`RESHAPE_STEPS`, or the new one itself meets something), or where OMPL's first
        attempt finds no way from there. (On the default scene the transit out of the shelf
        after a push, the hand opened to fit the next object, found no way in 160,000
        checks, where home and on from there took 5,000: the bigger budget is kept for the
        way from home.)
        """
        world = self.world
        q_start, fingers_now = here
        if np.allclose(q_start, self.home, atol=1e-9, rtol=0.0):
            return Transit.of(self, self.joint_motion(q_start, q_goal, checker, None,
                                                      inject_failure=inject_failure),
                              checker, fingers)
        if self._reshapes(q_start, fingers_now, fingers):
            query = self.joint_motion(q_start, q_goal, checker, None,
                                      inject_failure=inject_failure, retry=False)
            if query.result.success:
                return Transit.of(self, query, checker, fingers)
        with make_collision_fn(world, margin=self.settings.margin,
                               fingers=fingers_now) as as_it_is:
            home = self.joint_motion(q_start, self.home, as_it_is, None)
            if not home.result.success:
                return Transit(home, ())
            back = (Segment(SegmentKind.MOVE, "return",
                            self.timed(home.result.path, checker=as_it_is)),)
        return Transit.of(self, self.joint_motion(self.home, q_goal, checker, None), checker,
                          fingers, home, back)

    def _reshapes(self, q: np.ndarray, fingers_now: np.ndarray,
                  fingers: tuple[float, ...]) -> bool:
        """Whether the hand turns its fingers from ``fingers_now`` to ``fingers`` at ``q``
        without meeting anything: each shape on the way is checked (the last one is the
        transit's own start check)."""
        start, end = np.asarray(fingers_now, dtype=float), np.asarray(fingers, dtype=float)
        if np.allclose(start, end, atol=1e-9, rtol=0.0):
            return True
        for step in RESHAPE_STEPS:
            with make_collision_fn(self.world, margin=self.settings.margin,
                                   fingers=start + step * (end - start)) as shaped:
                if not shaped.is_valid(q):
                    return False
        return True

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
            caps = speed if speed is not None else self._speeds(path, poses, held)
            return (cartesian_trajectory(path, positions, self.world.robot.max_velocity_array,
                                         caps, self.settings.tool_acceleration), path[-1])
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

    def _speeds(self, path: Sequence[np.ndarray], poses: Sequence[np.ndarray],
                held: HeldObject | None) -> float | np.ndarray:
        """Speed cap (m/s) of each segment of a line: ``approach_speed`` where either end
        has the arm, the hand opened to the robot's preshape (its widest) or closed on the
        held object, or the held object within ``slow_clearance`` of an object; the clear
        speed elsewhere."""
        settings, world = self.settings, self.world
        slow = settings.approach_speed
        fast = settings.clear_speed
        if fast is not None and world.robot.max_cartesian_speed is not None:
            fast = min(fast, world.robot.max_cartesian_speed)
        if fast is None or fast <= slow:
            return slow
        near = self._near_objects(path, poses, held)
        slow_segment = near[:-1] | near[1:]
        return np.where(slow_segment, slow, fast)

    def _near_objects(self, path: Sequence[np.ndarray], poses: Sequence[np.ndarray] | None,
                      held: HeldObject | None) -> np.ndarray:
        """Whether the arm or the held object is within ``slow_clearance`` of an object, at
        each waypoint (pybullet's closest points for the arm; the held object as the upright
        disc it stays, against the others' footprint discs). ``poses``: the grasp frame at
        each waypoint (4x4), default by forward kinematics. Moves the world's arm and hand:
        run inside :meth:`World.preserved`."""
        world, clearance = self.world, self.settings.slow_clearance
        p, cid = world.p, world.client
        others = [i for i in world.object_ids if held is None or i != held.object_id]
        bodies = [world.object_body(i) for i in others]
        specs = [world.object_spec(i) for i in others]
        world.set_fingers("preshape" if held is None else "closed")
        near = np.zeros(len(path), dtype=bool)
        if held is not None:
            spec = world.object_spec(held.object_id)
            xy = np.array([world.object_pose(i).position[:2] for i in others]).reshape(-1, 2)
            radii = np.array([o.radius for o in specs])
            tops = np.array([o.height for o in specs])
        for k, q in enumerate(path):
            world.set_arm(q)
            if any(p.getClosestPoints(world.robot_id, body, clearance, physicsClientId=cid)
                   for body in bodies):
                near[k] = True
                continue
            if held is not None and len(specs):
                world_from_grasp = (poses[k] if poses is not None
                                    else world.link_pose(world.robot.grasp_frame_link))
                world_from_object = world_from_grasp @ held.matrix
                centre = world_from_object[:3, 3]
                bottom = centre[2] - spec.height / 2.0
                apart = (np.linalg.norm(xy - centre[:2], axis=1) - radii - spec.radius)
                near[k] = bool(np.any((apart < clearance) & (bottom < tops + clearance)))
        return near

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
class Transit:
    """The way to an action's first pose (:meth:`Arm.transit`): the OMPL query, its timed
    moves (none where it failed), and the one home before it where the hand could not
    reshape where the arm stood."""

    query: JointMotion
    segments: tuple[Segment, ...]
    home: JointMotion | None = None

    @classmethod
    def of(cls, arm: Arm, query: JointMotion, checker: CollisionChecker,
           fingers: tuple[float, ...], home: JointMotion | None = None,
           before: tuple[Segment, ...] = ()) -> Transit:
        """The transit ``query`` timed with its ``checker``; the hand reshapes before it
        leaves."""
        if not query.result.success:
            return cls(query, (), home)
        move = Segment(SegmentKind.MOVE, "transit",
                       arm.timed(query.result.path, checker=checker), fingers=fingers)
        return cls(query, (*before, move), home)

    @property
    def result(self) -> MotionResult:
        return self.query.result

    @property
    def retried_after(self) -> tuple[str, ...]:
        return tuple(q.retried_after for q in (self.home, self.query)
                     if q is not None and q.retried_after)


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
