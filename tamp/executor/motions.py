"""Planning the arm motions of one pick (and its put-down) in the simulated world.

A pick of object o along world direction phi is, from the current arm configuration:

1. *transit* (OMPL, hand preshaped) to the pre-grasp;
2. *approach*: a straight Cartesian line into the grasp (the hand may touch o, nothing else);
3. close the fingers and attach o;
4. *lift* o straight up by the grasp's lift, then *retreat* straight along phi out of the shelf;
5. *transfer* (OMPL, holding o) to above a staging slot, or to the delivery pose for the target;
6. for an obstacle: lower it onto the table, release, *withdraw* straight back along the hand
   axis, then *return* (OMPL) home.

Every joint configuration is verified by forward kinematics and by a collision checker with the
executor's margin, and every path by the OMPL adapter's fine re-check (or, for Cartesian
lines, by IK at every 1 cm waypoint). Nothing here moves the world: functions plan inside
:meth:`World.preserved` and return :class:`Segment` values for :mod:`tamp.executor.episode` to
execute.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from tamp.executor.hand import grasp_backoff
from tamp.motion.grasps import GraspOptions, GraspPoses, cartesian_waypoints, grasp_poses
from tamp.motion.grasps import world_from_grasp_frame as side_grasp_frame
from tamp.motion.ompl_adapter import MotionOptions, MotionResult, plan_motion
from tamp.motion.timing import APPROACH_SPEED, Trajectory, cartesian_trajectory, time_parameterize
from tamp.scene import Scene, SceneObject
from tamp.sim.collision import DEFAULT_MARGIN, CollisionChecker, HeldObject, make_collision_fn
from tamp.sim.ik import IKOptions, solve_grasp_ik, solve_ik, solve_ik_path
from tamp.sim.world import STAGING_TABLE, World

#: Cartesian waypoint spacing of approach, lift, retreat, lowering and withdrawal (m).
CARTESIAN_STEP = 0.01
#: Largest joint change between two Cartesian waypoints (rad): no IK branch flips.
MAX_JOINT_STEP = 0.25


@dataclass(frozen=True)
class Segment:
    """One piece of robot activity, executed in order.

    Attributes
    ----------
    kind : str
        ``move`` (follow ``trajectory``), ``close`` (close the hand and attach ``object_id``
        at ``grasp_from_object``) or ``release`` (open to the preshape and detach).
    label : str
        ``transit``, ``approach``, ``lift``, ``retreat``, ``transfer``, ``lower``,
        ``withdraw`` or ``return``.
    trajectory : Trajectory | None
    object_id : str | None
    grasp_from_object : ndarray | None
    """

    kind: str
    label: str
    trajectory: Trajectory | None = None
    object_id: str | None = None
    grasp_from_object: np.ndarray | None = field(default=None, compare=False)


@dataclass(frozen=True)
class MotionFailure:
    """Why a pick could not be planned.

    Attributes
    ----------
    stage : str
        ``ik`` (no verified IK for a pose), ``approach`` (the straight line into the grasp
        hits something), ``cartesian`` (lift/retreat/lowering/withdrawal line has no smooth
        IK), ``transit``/``transfer``/``return`` (OMPL failed), ``placement`` (no free slot).
    detail : str
    blocking : tuple[str, ...]
        Objects the hand would hit on its way in (``approach`` only).
    motion_reason : str | None
        The OMPL adapter's failure reason, for planner stages.
    """

    stage: str
    detail: str
    blocking: tuple[str, ...] = ()
    motion_reason: str | None = None


@dataclass(frozen=True)
class PickMotions:
    """A fully planned pick: the segments up to the retreat out of the shelf, and the rest.

    Attributes
    ----------
    segments : tuple[Segment, ...]
    q_end : ndarray
        Arm configuration after the last segment.
    planner : str
        Planner of the OMPL segments (``direct`` when the straight segment was valid).
    plan_time_s : float
        Wall time spent planning (s), OMPL and IK included.
    retried_after : tuple[str, ...]
        Failure reasons of OMPL first attempts that the bigger-budget retry recovered.
    """

    segments: tuple[Segment, ...]
    q_end: np.ndarray
    planner: str
    plan_time_s: float
    retried_after: tuple[str, ...] = ()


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
    """

    motion: MotionOptions = field(default_factory=lambda: ARM_MOTION)
    budget_growth: float = 4.0
    margin: float = DEFAULT_MARGIN
    grasp: GraspOptions = field(default_factory=GraspOptions)
    ik: IKOptions = field(default_factory=IKOptions)
    approach_speed: float = APPROACH_SPEED


def near_neighbours(scene: Scene, object_id: str, margin: float) -> tuple[str, ...]:
    """Objects whose footprint disc comes within ``margin`` (m) of ``object_id``'s."""
    obj = scene.object(object_id)
    return tuple(o.id for o in scene.objects if o.id != object_id
                 and math.hypot(o.x - obj.x, o.y - obj.y) - o.radius - obj.radius < margin)


class Checkers:
    """The collision checkers of one step, made once from the world as it is observed.

    ``near`` are the objects standing within the margin of the one to pick (generated scenes
    let footprints touch). Its pull-out starts inside their margin, so the lift and the
    retreat are checked by ``pulling_lift`` and ``pulling``, which let the held object be near
    them; :func:`plan_pick` only pulls along directions that move away from every one of them,
    so the gap never shrinks.
    """

    def __init__(self, world: World, object_id: str, margin: float,
                 near: tuple[str, ...] = ()) -> None:
        preshape = world.robot.finger_positions("preshape")
        closed = world.robot.finger_positions("closed")
        self.object_id = object_id
        self.near = near
        self.free = make_collision_fn(world, margin=margin, fingers=preshape)
        self.touching = make_collision_fn(world, margin=margin, fingers=preshape,
                                          ignore=(("hand", object_id),))
        self.holding = make_collision_fn(world, margin=margin, fingers=closed,
                                         ignore=(object_id,))
        # The held object leaves the floor (or reaches the table) while these lines run.
        lifting = (object_id, (object_id, "shelf.floor"), (object_id, STAGING_TABLE))
        self.lifting = make_collision_fn(world, margin=margin, fingers=closed, ignore=lifting)
        self.pulling, self.pulling_lift = self.holding, self.lifting
        if near:
            apart = tuple((object_id, n) for n in near)
            self.pulling = make_collision_fn(world, margin=margin, fingers=closed,
                                             ignore=(object_id, *apart))
            self.pulling_lift = make_collision_fn(world, margin=margin, fingers=closed,
                                                  ignore=lifting + apart)

    def close(self) -> None:
        for c in {id(c): c for c in (self.free, self.touching, self.holding, self.lifting,
                                     self.pulling, self.pulling_lift)}.values():
            c.close()


def _limits(world: World) -> tuple[np.ndarray, np.ndarray]:
    return world.robot.lower_limits_array, world.robot.upper_limits_array


@dataclass(frozen=True)
class JointMotion:
    """An OMPL query's outcome, and whether it needed the bigger-budget retry."""

    result: MotionResult
    retried_after: str | None = None


def plan_joint_motion(world: World, q_start: np.ndarray, q_goal: np.ndarray,
                      checker: CollisionChecker, held: HeldObject | None,
                      settings: MotionSettings, inject_failure: bool = False) -> JointMotion:
    """OMPL query through the adapter; retried once with a bigger budget on failure.

    ``inject_failure`` replaces the first attempt's answer by a timeout (a recovery drill).
    """
    lower, upper = _limits(world)

    def is_valid(q: np.ndarray) -> bool:
        return checker.is_valid(q, held)

    if inject_failure:
        first = MotionResult(success=False, reason="timeout", path=None,
                             planner=settings.motion.planner, plan_time_s=0.0, n_checks=0,
                             detail="injected failure")
    else:
        first = plan_motion(q_start, q_goal, is_valid, lower, upper, settings.motion)
    if first.success or first.reason in ("start_invalid", "goal_invalid", "bad_input"):
        return JointMotion(first)
    retry = plan_motion(q_start, q_goal, is_valid, lower, upper,
                        _scaled(settings.motion, settings.budget_growth))
    return JointMotion(retry, retried_after=first.reason)


def _scaled(options: MotionOptions, factor: float) -> MotionOptions:
    return replace(options, time_limit_s=options.time_limit_s * factor,
                   max_checks=None if options.max_checks is None
                   else int(options.max_checks * factor))


def _timed(world: World, path: np.ndarray | tuple[np.ndarray, ...]) -> Trajectory:
    robot = world.robot
    return time_parameterize(np.asarray(path), robot.max_velocity_array,
                             robot.max_acceleration_array)


#: Joint speed scale of a line that had to fall back to a joint-space plan (see :func:`_line`).
FALLBACK_SPEED_SCALE = 0.25


def _planner_failure(stage: str, what: str, result: MotionResult) -> MotionFailure:
    """The failure of an OMPL stage, carrying the adapter's reason."""
    return MotionFailure(stage, f"{what}: {result.reason}", motion_reason=result.reason)


def _line(world: World, start: np.ndarray, end: np.ndarray, q_start: np.ndarray,
          checker: CollisionChecker, held: HeldObject | None, settings: MotionSettings,
          rng: np.random.Generator, *, detour: bool = True
          ) -> tuple[Trajectory, np.ndarray] | None:
    """A slow straight move of the grasp frame from ``start`` to ``end`` (4x4 poses).

    First a true Cartesian line: IK at every 1 cm, no joint jump, every waypoint checked. Near
    a wrist singularity that line can need a branch flip; then the move falls back to an OMPL
    path between the line's end configurations, checked the same way (same checker, same held
    object) and timed at :data:`FALLBACK_SPEED_SCALE` of the joint limits: not straight, but
    just as collision-free and slow. ``detour=False`` forbids that fallback: a checker that
    lets the hand touch an object (approach, withdrawal) only vouches for a straight line,
    since in physics a wandering path would push the object it is allowed to touch.
    """
    poses = cartesian_waypoints(start, end, CARTESIAN_STEP)
    path = solve_ik_path(world, poses, q_start, checker, held=held,
                         max_joint_step=MAX_JOINT_STEP, options=settings.ik)
    robot = world.robot
    if path is not None:
        positions = np.array([pose[:3, 3] for pose in poses])
        return (cartesian_trajectory(path, positions, robot.max_velocity_array,
                                     settings.approach_speed), path[-1])
    if not detour:
        return None
    goal = solve_ik(world, end, seeds=(q_start, robot.home_array), rng=rng, checker=checker,
                    held=held, options=settings.ik)
    if goal is None:
        return None
    query = plan_joint_motion(world, q_start, goal.q, checker, held, settings)
    if not query.result.success:
        return None
    trajectory = time_parameterize(np.asarray(query.result.path),
                                   robot.max_velocity_array * FALLBACK_SPEED_SCALE,
                                   robot.max_acceleration_array * FALLBACK_SPEED_SCALE)
    return trajectory, np.asarray(query.result.path[-1])


def _hits_on_line(world: World, poses: list[np.ndarray], q_start: np.ndarray,
                  checker: CollisionChecker, settings: MotionSettings) -> tuple[str, ...]:
    """Objects the hand would hit along a line, by IK without collision checks."""
    path = solve_ik_path(world, poses, q_start, None, max_joint_step=MAX_JOINT_STEP,
                         options=settings.ik)
    if path is None:
        return ()
    hits: set[str] = set()
    objects = set(world.object_ids)
    for q in path:
        for pair in checker.colliding(q):
            other = pair.split("~", 1)[1]
            if other in objects:
                hits.add(other)
    return tuple(sorted(hits))


def _objects_in_the_way(world: World, poses: GraspPoses, object_id: str, q_start: np.ndarray,
                        checkers: Checkers, settings: MotionSettings,
                        rng: np.random.Generator) -> tuple[str, ...]:
    """Other objects the hand meets at the pre-grasp or the grasp, by IK without collisions.

    The planar model's gripper disc is narrower than the real preshaped hand, so a direction
    the task layer finds free can still put a finger into a neighbour: that neighbour is then
    the one to relocate first.
    """
    objects = set(world.object_ids) - {object_id}
    hits: set[str] = set()
    for pose, checker in ((poses.grasp, checkers.touching), (poses.pre_grasp, checkers.free)):
        ik = solve_ik(world, pose, seeds=(q_start, world.robot.home_array), rng=rng,
                      checker=None, options=settings.ik)
        if ik is None:
            continue
        hits |= {pair.split("~", 1)[1] for pair in checker.colliding(ik.q)} & objects
    return tuple(sorted(hits))


#: Extra fingertip clearance from the back wall tried when the closed hand touches it (m).
BACK_CLEARANCE_STEPS = (0.0, 0.012, 0.024)


def _closable_grasp(world: World, obj: SceneObject, phi: float, scene: Scene,
                    q_start: np.ndarray, checkers: Checkers, settings: MotionSettings,
                    rng: np.random.Generator):
    """Grasp poses and IK whose grasp stays valid once the fingers close on the object.

    The grasp stops short of the object's axis as far as the fingertips need to pass in front
    of the neighbours behind it (:func:`~tamp.executor.hand.grasp_backoff`). It is solved with
    the hand preshaped; closing moves the fingertips, which near the back wall can then touch
    it. Then the grasp is taken a little further from the wall (more backoff), up to
    :data:`BACK_CLEARANCE_STEPS`.
    """
    poses, ik = None, None
    min_backoff = min(grasp_backoff(scene, obj.id, phi), settings.grasp.max_backoff)
    for extra in BACK_CLEARANCE_STEPS:
        grasp = replace(settings.grasp, back_clearance=settings.grasp.back_clearance + extra,
                        max_backoff=settings.grasp.max_backoff + extra)
        poses = grasp_poses((obj.x, obj.y), obj.radius, obj.height, phi, scene, grasp,
                            min_backoff=min_backoff)
        ik = solve_grasp_ik(world, poses, obj.id, approach_checker=checkers.free,
                            grasp_checker=checkers.touching, retreat_checker=checkers.holding,
                            rng=rng, seeds=(q_start, world.robot.home_array),
                            options=settings.ik)
        if ik is None:
            return poses, None
        held = HeldObject(obj.id, poses.grasp_from_object)
        if checkers.pulling_lift.is_valid(ik.grasp.q, held):
            return poses, ik
        if poses.backoff == min_backoff and extra > 0.0:
            break  # not a back-wall case: more clearance changes nothing
    return poses, None


def plan_pick(world: World, obj: SceneObject, phi: float, scene: Scene, q_start: np.ndarray,
              checkers: Checkers, settings: MotionSettings, rng: np.random.Generator,
              inject_planner_failure: bool = False
              ) -> tuple[PickMotions, GraspPoses] | MotionFailure:
    """Plan transit, approach, close, lift and retreat for pulling ``obj`` out along ``phi``."""
    t0 = time.perf_counter()
    u = (math.cos(phi), math.sin(phi))
    closing = [n.id for n in map(scene.object, checkers.near)
               if (n.x - obj.x) * u[0] + (n.y - obj.y) * u[1] > 1e-9]
    if closing:
        return MotionFailure("cartesian", f"pulling {obj.id} out along "
                             f"{math.degrees(phi) % 360:.1f} deg would close on "
                             f"{', '.join(closing)}")
    with world.preserved():
        poses, ik = _closable_grasp(world, obj, phi, scene, q_start, checkers, settings, rng)
        held = HeldObject(obj.id, poses.grasp_from_object)
        if ik is None:
            blocking = _objects_in_the_way(world, poses, obj.id, q_start, checkers, settings,
                                           rng)
            if blocking:
                return MotionFailure("approach", f"the hand would hit {', '.join(blocking)} "
                                     f"at the grasp of {obj.id}", blocking=blocking)
            return MotionFailure("ik", f"no verified IK for {obj.id} at "
                                       f"{math.degrees(phi) % 360:.1f} deg")
        approach = _line(world, poses.pre_grasp, poses.grasp, ik.pre_grasp.q, checkers.touching,
                         None, settings, rng, detour=False)
        if approach is None:
            line = cartesian_waypoints(poses.pre_grasp, poses.grasp, CARTESIAN_STEP)
            blocking = tuple(b for b in _hits_on_line(world, line, ik.pre_grasp.q,
                                                      checkers.touching, settings) if b != obj.id)
            return MotionFailure("approach", f"the straight approach to {obj.id} is blocked"
                                 + (f" by {', '.join(blocking)}" if blocking else ""),
                                 blocking=blocking)
        lifted = poses.grasp.copy()
        lifted[2, 3] = poses.retreat[2, 3]
        lift = _line(world, poses.grasp, lifted, approach[1], checkers.pulling_lift, held,
                     settings, rng)
        retreat = None if lift is None else _line(world, lifted, poses.retreat, lift[1],
                                                  checkers.pulling, held, settings, rng)
        if lift is None or retreat is None:
            return MotionFailure("cartesian", f"no smooth retreat for {obj.id}")
        query = plan_joint_motion(world, q_start, ik.pre_grasp.q, checkers.free, None,
                                  settings, inject_failure=inject_planner_failure)
        transit = query.result
        if not transit.success:
            return _planner_failure("transit", f"transit to {obj.id}", transit)
    segments = (
        Segment("move", "transit", _timed(world, transit.path)),
        Segment("move", "approach", approach[0]),
        Segment("close", "grasp", object_id=obj.id, grasp_from_object=poses.grasp_from_object),
        Segment("move", "lift", lift[0]),
        Segment("move", "retreat", retreat[0]),
    )
    retried = (query.retried_after,) if query.retried_after else ()
    return (PickMotions(segments, retreat[1], transit.planner, time.perf_counter() - t0,
                        retried), poses)


def plan_delivery(world: World, held: HeldObject, q_start: np.ndarray, checkers: Checkers,
                  settings: MotionSettings) -> PickMotions | MotionFailure:
    """Bring the held target back to the home configuration."""
    t0 = time.perf_counter()
    with world.preserved():
        query = plan_joint_motion(world, q_start, world.robot.home_array, checkers.holding,
                                  held, settings)
    result = query.result
    if not result.success:
        return _planner_failure("transfer", "delivery to home", result)
    return PickMotions((Segment("move", "transfer", _timed(world, result.path)),),
                       np.asarray(result.path[-1]), result.planner, time.perf_counter() - t0,
                       (query.retried_after,) if query.retried_after else ())


@dataclass(frozen=True)
class PutDownSite:
    """Where a held obstacle is put down, and how the hand gets there.

    Attributes
    ----------
    x, y : float
        Object centre at the site (m, world frame).
    phi : float
        World direction (rad) the object would be pulled out along from there: the hand
        axis points along ``-phi`` at the release, and withdraws along ``phi``.
    in_shelf : bool
        ``False``: a staging-table slot, reached from above and lowered onto. ``True``: a spot
        inside the shelf (:mod:`tamp.executor.placement`), reached the way a pick leaves:
        carried in straight along ``-phi`` at the retreat height, then lowered.
    """

    x: float
    y: float
    phi: float
    in_shelf: bool = False

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)

    @classmethod
    def staging_slot(cls, slot: tuple[float, float], base_xy: tuple[float, float]
                     ) -> PutDownSite:
        """A staging slot, the hand coming from the robot base's side."""
        return cls(slot[0], slot[1], math.atan2(base_xy[1] - slot[1], base_xy[0] - slot[0]))


def plan_put_down(world: World, obj: SceneObject, held: HeldObject, site: PutDownSite,
                  q_start: np.ndarray, checkers: Checkers, settings: MotionSettings,
                  rng: np.random.Generator) -> PickMotions | MotionFailure:
    """Carry the held obstacle to ``site``, put it down, withdraw and go home.

    The object keeps its place in the hand, so it stands upright at the site. Both the staging
    table's top and the shelf floor are the plane z = 0 of the world.
    """
    t0 = time.perf_counter()
    floor_z = 0.0 if site.in_shelf else world.staging.top_z
    where = f"{'shelf spot' if site.in_shelf else 'slot'} ({site.x:.3f}, {site.y:.3f})"
    # world_from_grasp = world_from_object @ inv(grasp_from_object).
    grasp_from_object = held.matrix
    place = side_grasp_frame((0.0, 0.0, 0.0), site.phi)
    object_position = np.array([site.x, site.y, floor_z + obj.height / 2.0])
    place[:3, 3] = object_position - place[:3, :3] @ grasp_from_object[:3, 3]
    above = place.copy()
    above[2, 3] += settings.grasp.lift
    u = np.array([math.cos(site.phi), math.sin(site.phi), 0.0])
    entry = above
    if site.in_shelf:
        # The pick's own retreat, run backwards: from outside the shelf front straight in.
        poses = grasp_poses(site.xy, obj.radius, obj.height, site.phi, world.scene,
                            settings.grasp)
        entry = place.copy()
        entry[:3, 3] += poses.retreat[:3, 3] - poses.grasp[:3, 3]
    withdraw = place.copy()
    withdraw[:3, 3] += (obj.radius + settings.grasp.standoff) * u
    with world.preserved():
        entry_ik = solve_ik(world, entry, seeds=(q_start, world.robot.home_array), rng=rng,
                            checker=checkers.holding, held=held, options=settings.ik)
        if entry_ik is None:
            return MotionFailure("ik", f"no verified IK to reach {where}")
        carry = None
        q_above = entry_ik.q
        if site.in_shelf:
            carry = _line(world, entry, above, entry_ik.q, checkers.holding, held, settings,
                          rng)
            if carry is None:
                return MotionFailure("cartesian", f"no smooth carry into {where}")
            q_above = carry[1]
        lower = _line(world, above, place, q_above, checkers.lifting, held, settings, rng)
        if lower is None:
            return MotionFailure("cartesian", f"no smooth lowering onto {where}")
        transfer_query = plan_joint_motion(world, q_start, entry_ik.q, checkers.holding, held,
                                           settings)
        transfer = transfer_query.result
        if not transfer.success:
            return _planner_failure("transfer", f"transfer of {obj.id}", transfer)
        # After the release the object stands at the site: check the withdrawal against it.
        world.set_object_pose(obj.id, world.standing_pose(obj.id, site.x, site.y, floor_z))
        with make_collision_fn(world, margin=settings.margin,
                               fingers=world.robot.finger_positions("preshape"),
                               ignore=(("hand", obj.id),)) as after_touching, \
                make_collision_fn(world, margin=settings.margin,
                                  fingers=world.robot.finger_positions("preshape")) as after:
            back = _line(world, place, withdraw, lower[1], after_touching, None, settings, rng,
                         detour=False)
            if back is None:
                return MotionFailure("cartesian", f"no smooth withdrawal from {where}")
            home_query = plan_joint_motion(world, back[1], world.robot.home_array, after,
                                           None, settings)
        home = home_query.result
        if not home.success:
            return _planner_failure("return", "return home", home)
    segments = (
        Segment("move", "transfer", _timed(world, transfer.path)),
        *((Segment("move", "carry", carry[0]),) if carry is not None else ()),
        Segment("move", "lower", lower[0]),
        Segment("release", "release", object_id=obj.id),
        Segment("move", "withdraw", back[0]),
        Segment("move", "return", _timed(world, home.path)),
    )
    retried = tuple(q.retried_after for q in (transfer_query, home_query) if q.retried_after)
    return PickMotions(segments, world.robot.home_array.copy(), transfer.planner,
                       time.perf_counter() - t0, retried)
