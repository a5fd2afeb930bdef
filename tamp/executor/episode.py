"""One relocate-and-retrieve episode, end to end, with replanning and recovery.

The loop (DESIGN.md, executor):

1. apply the scenario events that are due, then *observe*: rebuild the :class:`Scene` from the
   simulator's object poses (only objects still standing on the shelf);
2. ask the task layer for a plan on that scene and take its first pick (never the rest of an
   old plan: every pick is replanned from what is observed);
3. plan the pick's motions (:mod:`tamp.executor.motions`) and execute them: transit to the
   pre-grasp, straight approach, close and attach, lift and straight retreat, then the target
   goes home and an obstacle goes to a staging slot -- or, once the staging area is full, to
   a free spot inside the shelf that blocks neither the target nor the remaining plan
   (:mod:`tamp.executor.placement`);
4. repeat until the target is home.

Recoveries, each recorded in the step that needed it:

- ``ik_direction``: no verified IK (or no smooth Cartesian line) for the planned direction; the
  next directions inside the object's free interval are tried, nearest first, 5 deg apart;
- ``planner_budget``: an OMPL query failed and was retried with a bigger budget (inside
  :func:`~tamp.executor.motions.plan_joint_motion`); if that fails too, ``other_object``;
- ``other_object``: the pick is set aside for this round and the plan's next pick that is
  accessible now is taken instead;
- ``approach_blocked``: the hand would hit another object on its way in or at the grasp (the
  planar model's disc is smaller than the real hand). The pick that frees it comes first:
  the first of the fewest footprint-clear picks that make the object graspable
  (:mod:`tamp.executor.clearing`, "footprint search" in the record), or else the object in
  the way itself;
- ``reach_blocked``: every direction where the hand clears the neighbours is out of the arm's
  reach (no verified IK); the footprint search frees another direction first;
- ``shelf_placement``: no staging slot took the obstacle (the area is full, or no slot was
  reachable), so it was put down inside the shelf.

An episode that cannot succeed ends with ``success = False`` and a specific
``failure_reason``; it never raises for a planning failure.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from tamp.executor.clearing import hand_clearing
from tamp.executor.hand import hand_hits_along, leaves_between_walls
from tamp.executor.motions import (
    Checkers,
    MotionFailure,
    MotionSettings,
    PickMotions,
    PutDownSite,
    Segment,
    near_neighbours,
    plan_delivery,
    plan_pick,
    plan_put_down,
)
from tamp.executor.placement import shelf_spots
from tamp.executor.result import Disturbance, EpisodeResult, Recovery, Step
from tamp.motion.ompl_adapter import seed_ompl
from tamp.scenario import Event, Scenario
from tamp.scene import Scene, SceneError
from tamp.sim.collision import HeldObject
from tamp.sim.control import Controller, ControlOptions, FrameHook
from tamp.sim.world import Pose, World
from tamp.task.geometry import Layout, free_intervals, to_world_deg, wrap
from tamp.task.methods import get_method
from tamp.task.plan import Decision

_log = logging.getLogger(__name__)

#: Default task-layer gripper radius (m) of :class:`EpisodeOptions` (see ``hand_radius``).
HAND_RADIUS: float | None = None


@dataclass
class Faults:
    """Failures injected on purpose, to drill the recoveries (tests, ``--inject``).

    Attributes
    ----------
    ik : int
        The first ``ik`` grasp-IK solves report failure.
    planner : int
        The first ``planner`` transit queries report a timeout.
    """

    ik: int = 0
    planner: int = 0

    def take(self, kind: str) -> bool:
        left = getattr(self, kind)
        if left > 0:
            setattr(self, kind, left - 1)
            return True
        return False


@dataclass(frozen=True)
class EpisodeOptions:
    """Everything that decides an episode besides the scene.

    Attributes
    ----------
    method : str
        Task-layer method.
    seed : int
        Seeds IK restarts (``numpy.random.Generator``) and OMPL (``seed + 1``, since OMPL needs
        a positive seed and seeds once per process).
    physics : bool
        Step pybullet physics (False: ``--kinematic``).
    motion : MotionSettings
    max_picks : int
        Pick attempts before the episode gives up (``step_limit``).
    direction_step_deg : float
        Spacing of the alternative directions tried after an IK failure (deg).
    max_directions : int
        Directions tried per pick.
    staging_slots : int | None
        Staging-table slots in use (``None``: all of them). Fewer slots make relocated
        obstacles go into the shelf sooner (tests, small tables).
    shelf_spots : int
        Spots inside the shelf tried for an obstacle once no staging slot takes it.
    max_blocked_directions : int
        Directions tried when the hand's footprint meets a neighbour in every direction
        (the footprint is conservative; the 3D checks decide).
    disturbance_m, disturbance_deg : float
        A non-relocated object that moved more than this (m) or tipped more than this (deg)
        is reported as disturbed.
    faults : tuple[int, int]
        ``(ik, planner)`` failures to inject (see :class:`Faults`).
    search_half_angle_deg : float
        Half-angle (deg) of the cone of directions the executor searches for a pick whose
        fingers clear every neighbour, around the direction to the robot base. Wider than the
        task layer's workspace cone (45 deg): two side-by-side objects often can only be
        separated by pulling one of them out at a slant; IK decides what the arm reaches.
    hand_radius : float | None
        Gripper radius r_g (m) of the scene handed to the task layer; ``None`` keeps the scene
        file's. The preshaped 3-finger hand spreads 74 mm to either side of the object's axis,
        far wider than the scene's r_g = 0.035 m disc, so with the file's value the task layer
        plans picks whose fingers land in a neighbour (and two side-by-side objects then block
        each other's grasp). A wider r_g makes plan and hand agree: see
        ``scripts/bench_episodes.py`` for the values measured.
    """

    method: str = "vfh"
    seed: int = 0
    physics: bool = True
    motion: MotionSettings = field(default_factory=MotionSettings)
    max_picks: int = 40
    direction_step_deg: float = 5.0
    max_directions: int = 8
    disturbance_m: float = 0.01
    disturbance_deg: float = 10.0
    faults: tuple[int, int] = (0, 0)
    hand_radius: float | None = HAND_RADIUS
    search_half_angle_deg: float = 70.0
    max_blocked_directions: int = 3
    staging_slots: int | None = None
    shelf_spots: int = 6

    @property
    def mode(self) -> str:
        return "physics" if self.physics else "kinematic"


@dataclass
class _Attempt:
    motions: list[PickMotions] = field(default_factory=list)
    recoveries: list[Recovery] = field(default_factory=list)
    failure: MotionFailure | None = None
    phi: float = math.nan
    site: PutDownSite | None = None
    plan_time_s: float = 0.0
    #: Directions (rad) that failed for want of IK or a smooth Cartesian line.
    unreachable: list[float] = field(default_factory=list)


def _recovery_pick(layout: Layout, i: int, theta: float, free: np.ndarray,
                   note: str) -> Decision:
    """A pick the executor adds for a recovery: object i along ``theta`` (approach frame, rad).

    Unlike the task layer's picks it may lie outside the free intervals ``free`` (the hand's
    footprint chose it); the 3D checks decide.
    """
    return Decision(object=layout.ids[i], approach_deg=to_world_deg(layout, i, theta),
                    theta_deg=math.degrees(theta),
                    free_deg=tuple((math.degrees(a), math.degrees(b)) for a, b in free.tolist()),
                    note=note)


class _Episode:
    """The mutable state of one episode; :func:`run_episode` is its only user."""

    def __init__(self, scenario: Scenario, options: EpisodeOptions, world: World,
                 on_frame: FrameHook | None) -> None:
        self.scenario = scenario
        self.options = options
        self.world = world
        self.scene0 = scenario.scene
        self.method = get_method(options.method)
        self.rng = np.random.default_rng(options.seed)
        self.faults = Faults(*options.faults)
        world.set_fingers("preshape")  # the hand travels preshaped; the motors hold it so
        self.controller = Controller(world, ControlOptions(physics=options.physics), on_frame)
        self.pending: list[Event] = list(scenario.events)
        self.applied: list[str] = []
        self.reference = {i: world.object_pose(i) for i in world.object_ids}
        self.relocated: list[str] = []
        self.steps: list[Step] = []
        self.free_slots = list(world.staging.slots(self.scene0.robot.base))
        if options.staging_slots is not None:
            del self.free_slots[options.staging_slots:]
        self.planning_s = 0.0
        self.initial_plan: tuple[str, ...] = ()
        self._released: str | None = None
        #: Each picked object's pose when the hand closed on it.
        self.at_grasp: dict[str, Pose] = {}

    # ------------------------------------------------------------------ events
    def apply_due_events(self) -> None:
        for event in [e for e in self.pending
                      if e.due(len(self.relocated), self.controller.time_s)]:
            self.pending.remove(event)
            w = self.world
            if event.action == "move" and event.object_id in w.object_ids:
                assert event.to is not None
                w.set_object_pose(event.object_id, w.standing_pose(event.object_id, *event.to))
                self.reference[event.object_id] = w.object_pose(event.object_id)
            elif event.action == "remove" and event.object_id in w.object_ids:
                w.remove_object(event.object_id)
                self.reference.pop(event.object_id, None)
            elif event.action == "appear" and event.new_object is not None:
                w.add_object(event.new_object)
                self.reference[event.object_id] = w.object_pose(event.object_id)
            self.applied.append(event.describe())
            _log.info("event %s", event.describe())

    # -------------------------------------------------------------- the loop
    def run(self) -> str | None:
        """Run to the end; return None on success or the failure reason."""
        set_aside: set[str] = set()
        while True:
            if len(self.steps) >= self.options.max_picks:
                return "step_limit: too many picks without retrieving the target"
            self.apply_due_events()
            t0 = time.perf_counter()
            try:
                scene = self._task_scene(self.world.observe_scene(self.scene0))
            except SceneError as exc:
                return f"target_lost: {exc}"
            plan = self.method(scene)
            self.planning_s += time.perf_counter() - t0
            if not self.initial_plan and plan.relocations:
                self.initial_plan = plan.relocations
            if not plan.feasible:
                return f"task_infeasible: {plan.reason}"
            queue = self._candidates(scene, plan.decisions, set_aside)
            if not queue:
                return "no_candidate: every accessible pick failed in the arm's reach"
            done, attempt, decision = self._first_feasible(scene, queue)
            self.planning_s += attempt.plan_time_s
            if not done:
                failure = attempt.failure
                assert failure is not None
                if decision.object == scene.target or not queue:
                    return f"{failure.stage}_failed: {failure.detail}"
                set_aside.add(decision.object)
                continue
            set_aside.clear()
            self._execute(decision, attempt, scene)
            if decision.object == scene.target:
                return None
            self.relocated.append(decision.object)

    def _task_scene(self, observed: Scene) -> Scene:
        """The observed scene as the task layer sees it: with the hand's effective radius."""
        if self.options.hand_radius is None:
            return observed
        robot = replace(observed.robot, gripper_radius=self.options.hand_radius)
        return replace(observed, robot=robot)

    def _candidates(self, scene: Scene, decisions: tuple[Decision, ...],
                    set_aside: set[str]) -> list[Decision]:
        """The plan's picks that are accessible now, in plan order, minus those set aside."""
        layout = Layout.from_scene(scene)
        present = layout.all_present()
        out = []
        for d in decisions:
            if d.object in set_aside:
                continue
            if free_intervals(layout, layout.index(d.object), present).shape[0]:
                out.append(d)
        return out

    def _first_feasible(self, scene: Scene, queue: list[Decision]
                        ) -> tuple[bool, _Attempt, Decision]:
        """Plan the first candidate that works, with every recovery on the way."""
        carried: list[Recovery] = []
        spent = 0.0
        tried: set[str] = set()
        while queue:
            decision = queue.pop(0)
            if decision.object in tried:
                continue
            tried.add(decision.object)
            attempt = self._plan(scene, decision)
            spent += attempt.plan_time_s
            attempt.recoveries[:0] = carried
            attempt.plan_time_s = spent
            if attempt.failure is None:
                return True, attempt, decision
            failure = attempt.failure
            blocker = None
            if failure.stage == "approach" and failure.blocking:
                kind = "approach_blocked"
                blocker = (self._clearing_decision(scene, decision.object, tried,
                                                   attempt.unreachable)
                           or self._blocker_decision(scene, failure.blocking, tried))
            elif failure.stage in ("ik", "cartesian") and attempt.unreachable:
                # The clear directions are out of the arm's reach: free another one.
                kind = "reach_blocked"
                blocker = self._clearing_decision(scene, decision.object, tried,
                                                  attempt.unreachable)
            if blocker is not None:
                how = " (footprint search)" if blocker.note == "hand_clearing" else ""
                carried = [*attempt.recoveries, Recovery(
                    kind, f"{failure.detail}; relocating {blocker.object} first{how}")]
                queue.insert(0, blocker)
                continue
            if not queue or decision.object == scene.target and not failure.blocking:
                return False, attempt, decision
            carried = [*attempt.recoveries, Recovery(
                "other_object", f"{decision.object}: {failure.detail}; trying "
                                f"{queue[0].object}")]
        return False, attempt, decision

    def _clearing_decision(self, scene: Scene, object_id: str, tried: set[str],
                           unreachable: list[float]) -> Decision | None:
        """The first pick of the fewest that let the hand reach ``object_id`` (footprint search).

        Directions of ``object_id`` that already failed for want of IK (``unreachable``, rad)
        do not count as a way in. ``None`` when the footprint finds ``object_id`` clear already
        (the 3D checks saw more than it does), finds no sequence, or its first pick was tried
        this round or was relocated before.
        """
        half = max(scene.robot.approach_half_angle_deg, self.options.search_half_angle_deg)
        picks = hand_clearing(scene, object_id, half_angle_deg=half,
                              excluded={object_id: tuple(unreachable)})
        if picks is None or len(picks) < 2 or picks[0].object in tried:
            return None
        if picks[0].object in self.relocated:
            return None  # put down inside the shelf already: moving it again would loop
        layout = Layout.from_scene(scene)
        i = layout.index(picks[0].object)
        return _recovery_pick(layout, i, float(wrap(picks[0].phi - layout.phi0[i])),
                              free_intervals(layout, i, layout.all_present()), "hand_clearing")

    def _blocker_decision(self, scene: Scene, blocking: tuple[str, ...],
                          tried: set[str]) -> Decision | None:
        """The pick that clears the way for a hand blocked by ``blocking``.

        A blocker that is accessible itself is picked along the free direction nearest its
        front. One that is blocked in turn is made accessible first, by the task layer with
        the blocker as sub-target (the neighbour chain); its first pick is returned.
        """
        layout = Layout.from_scene(scene)
        present = layout.all_present()
        for object_id in blocking:
            if object_id == scene.target or object_id not in layout.ids or object_id in tried:
                continue
            i = layout.index(object_id)
            free = free_intervals(layout, i, present)
            if free.shape[0]:
                mid = float(np.clip(0.0, free[0, 0], free[0, 1]))
                return _recovery_pick(layout, i, mid, free, "approach_blocked")
        for object_id in blocking:
            if object_id == scene.target or object_id not in layout.ids:
                continue
            chain = self.method(replace(scene, target=object_id))
            for d in chain.decisions:
                if d.object not in tried and d.object != scene.target:
                    return d
        return None

    def _directions(self, scene: Scene, decision: Decision
                    ) -> tuple[list[float], tuple[str, ...]]:
        """World directions (rad) to try, and the hand's blockers if none is clear.

        Candidates lie on a 1 deg grid over the search cone, minus the directions the side
        walls close. Directions where the real hand's footprint (:mod:`tamp.executor.hand`)
        meets no other object come first, those inside the task layer's free interval before
        the others, nearest the planned direction first, at least ``direction_step_deg``
        apart. When no direction is clear, the result's second item names the objects in the
        hand's way along the direction with the fewest of them (nearest the planned one).
        """
        layout = Layout.from_scene(scene)
        phi0 = float(layout.phi0[layout.index(decision.object)])
        planned = math.radians(decision.theta_deg)
        half = math.radians(max(scene.robot.approach_half_angle_deg,
                                self.options.search_half_angle_deg))
        free = [(math.radians(lo), math.radians(hi)) for lo, hi in decision.free_deg]
        keys, phis = [], []
        for k in range(-int(math.degrees(half)), int(math.degrees(half)) + 1):
            theta = math.radians(k)
            phi = float(wrap(phi0 + theta))
            if leaves_between_walls(scene, decision.object, phi):
                inside = any(lo <= theta <= hi for lo, hi in free)
                keys.append((not inside, abs(theta - planned), theta))
                phis.append(phi)
        if abs(planned) <= half + 1e-9:
            keys.append((False, 0.0, planned))
            phis.append(float(wrap(phi0 + planned)))
        grid = [((len(hits), *key), phi, hits) for key, phi, hits
                in zip(keys, phis, hand_hits_along(scene, decision.object, phis), strict=True)]
        grid.sort(key=lambda g: g[0])
        if not grid:
            return [], ()
        step = math.radians(self.options.direction_step_deg)
        chosen: list[tuple[float, float]] = []
        for key, phi, hits in grid:
            if hits and not grid[0][2] and chosen:
                break
            theta = key[3]
            if all(abs(theta - t) >= step - 1e-9 for t, _ in chosen):
                chosen.append((theta, phi))
            if len(chosen) >= self.options.max_directions:
                break
        return [phi for _, phi in chosen], grid[0][2]

    def _plan(self, scene: Scene, decision: Decision) -> _Attempt:
        attempt = _Attempt()
        t0 = time.perf_counter()
        obj = scene.object(decision.object)
        is_target = decision.object == scene.target
        settings = self.options.motion
        checkers = Checkers(self.world, obj.id, settings.margin,
                            near_neighbours(scene, obj.id, settings.margin))
        blocked: MotionFailure | None = None
        # The footprint only orders the directions; the 3D checks decide.
        directions, hand_blockers = self._directions(scene, decision)
        if hand_blockers:
            directions = directions[:self.options.max_blocked_directions]
        try:
            for k, phi in enumerate(directions):
                if k:
                    attempt.recoveries.append(Recovery(
                        "ik_direction", f"{obj.id}: {attempt.failure.detail}; trying "
                                        f"{math.degrees(phi) % 360:.1f} deg"))
                result = self._plan_pick(obj, phi, scene, checkers, settings)
                if isinstance(result, MotionFailure):
                    attempt.failure = result
                    if result.stage == "approach" and result.blocking and blocked is None:
                        blocked = result
                    if result.stage in ("ik", "cartesian"):
                        attempt.unreachable.append(phi)
                    if result.stage in ("ik", "cartesian", "approach"):
                        continue
                    break
                pick, poses = result
                held = HeldObject(obj.id, poses.grasp_from_object)
                rest = self._plan_rest(scene, obj, held, pick.q_end, checkers, settings,
                                       is_target, attempt)
                if isinstance(rest, MotionFailure):
                    attempt.failure = rest
                    break
                attempt.motions = [pick, rest]
                attempt.phi = phi
                attempt.failure = None
                break
            else:
                # Every direction failed: a neighbour in the hand's way is the one to move.
                if blocked is not None:
                    attempt.failure = blocked
                elif hand_blockers:
                    attempt.failure = MotionFailure(
                        "approach", f"the hand would hit {', '.join(hand_blockers)} at the "
                                    f"grasp of {obj.id}", blocking=hand_blockers)
        finally:
            checkers.close()
        attempt.plan_time_s = time.perf_counter() - t0
        if attempt.failure is not None and attempt.failure.motion_reason is not None:
            attempt.recoveries.append(Recovery(
                "planner_budget", f"{attempt.failure.detail} after a budget x"
                                  f"{settings.budget_growth:g} retry"))
        return attempt

    def _plan_pick(self, obj, phi, scene, checkers, settings):
        if self.faults.take("ik"):
            return MotionFailure("ik", f"injected IK failure for {obj.id}")
        return plan_pick(self.world, obj, phi, scene, self.world.arm_q(), checkers, settings,
                         self.rng, inject_planner_failure=self.faults.take("planner"))

    def _plan_rest(self, scene, obj, held, q_start, checkers, settings, is_target, attempt):
        if is_target:
            return plan_delivery(self.world, held, q_start, checkers, settings)
        last: MotionFailure | None = None
        for site in self._put_down_sites(scene, obj.id):
            result = plan_put_down(self.world, obj, held, site, q_start, checkers, settings,
                                   self.rng)
            if not isinstance(result, MotionFailure):
                attempt.site = site
                if site.in_shelf:
                    attempt.recoveries.append(Recovery("shelf_placement", (
                        f"{obj.id}: no staging slot took it; put down inside the shelf at "
                        f"({site.x:.3f}, {site.y:.3f})")))
                return result
            _log.debug("put-down of %s at %s failed: %s", obj.id, site, result.detail)
            last = result
        detail = f" (last: {last.detail})" if last is not None else ""
        return MotionFailure("placement", f"no staging slot or free spot inside the shelf "
                                          f"takes {obj.id}{detail}")

    def _put_down_sites(self, scene: Scene, object_id: str) -> Iterator[PutDownSite]:
        """Staging slots first; free spots inside the shelf only once none of them worked."""
        for slot in self.free_slots:
            yield PutDownSite.staging_slot(slot, scene.robot.base)
        for spot in shelf_spots(scene, object_id, self.method, limit=self.options.shelf_spots):
            yield PutDownSite(spot.x, spot.y, spot.phi, in_shelf=True)

    # --------------------------------------------------------------- execute
    def _execute(self, decision: Decision, attempt: _Attempt, scene: Scene) -> None:
        start = self.controller.time_s
        planners = []
        for motions in attempt.motions:
            planners.append(motions.planner)
            for segment in motions.segments:
                self._run_segment(segment, attempt.site)
        if attempt.site is not None and not attempt.site.in_shelf:
            self.free_slots.remove(attempt.site.xy)
        site = attempt.site
        recoveries = list(attempt.recoveries)
        recoveries += [Recovery("planner_budget", f"OMPL first attempt: {reason}; the retry "
                                                  f"with a bigger budget succeeded")
                       for m in attempt.motions for reason in m.retried_after]
        self.steps.append(Step(
            object=decision.object, is_target=decision.object == scene.target,
            approach_deg=math.degrees(attempt.phi) % 360.0, planned_deg=decision.approach_deg,
            planner=planners[0], plan_time_s=attempt.plan_time_s,
            duration_s=self.controller.time_s - start,
            placed_at=None if site is None else site.xy,
            placed_in=None if site is None else ("shelf" if site.in_shelf else "staging"),
            recoveries=tuple(recoveries)))
        _log.info("step %d: %s along %.1f deg (%.1f s)", len(self.steps), decision.object,
                  self.steps[-1].approach_deg, self.steps[-1].duration_s)

    def _run_segment(self, segment: Segment, site: PutDownSite | None) -> None:
        c, w = self.controller, self.world
        if segment.kind == "move":
            assert segment.trajectory is not None
            c.follow(segment.trajectory)
            if segment.label == "withdraw" and self._released is not None:
                c.hold_contacts(self._released, True)  # the hand is clear of it again
                self._released = None
        elif segment.kind == "close":
            assert segment.object_id is not None
            # The first grasp is the one that judges it: a later one finds it where it was put.
            self.at_grasp.setdefault(segment.object_id, w.object_pose(segment.object_id))
            c.hold_contacts(segment.object_id, False)
            w.attach(segment.object_id, segment.grasp_from_object,
                     constraint=self.options.physics)
            c.fingers("closed")
        elif segment.kind == "release":
            assert segment.object_id is not None and site is not None
            w.detach(segment.object_id)
            c.fingers("preshape")
            c.place_kinematically(segment.object_id, site.x, site.y,
                                  0.0 if site.in_shelf else w.staging.top_z)
            c.settle()
            self._released = segment.object_id

    # ------------------------------------------------------------ reporting
    def disturbed(self) -> tuple[Disturbance, ...]:
        """Objects that moved without being picked: more than 1 cm or 10 deg (by default).

        An object that was picked (a relocated obstacle, the target) is judged by its pose
        when the hand closed on it; every other object by its pose now.
        """
        out = []
        for object_id, before in self.reference.items():
            if object_id in self.at_grasp:
                after = self.at_grasp[object_id]
            elif object_id in self.world.object_ids and object_id not in self.world.attachments:
                after = self.world.object_pose(object_id)
            else:
                continue
            shift = math.dist(before.position[:2], after.position[:2])
            tilt = _tilt_deg(before.orientation, after.orientation)
            if shift > self.options.disturbance_m or tilt > self.options.disturbance_deg:
                out.append(Disturbance(object_id, round(shift, 4), round(tilt, 2)))
        return tuple(out)


def _tilt_deg(q_before: tuple[float, ...], q_after: tuple[float, ...]) -> float:
    """Angle (deg) between the object's z axes before and after."""
    def z_axis(q: tuple[float, ...]) -> np.ndarray:
        x, y, z, w = q
        return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])

    c = float(np.clip(np.dot(z_axis(q_before), z_axis(q_after)), -1.0, 1.0))
    return math.degrees(math.acos(c))


def run_episode(scenario: Scenario | Scene, options: EpisodeOptions | None = None, *,
                on_frame: FrameHook | None = None, gui: bool = False,
                label: str | None = None,
                world_ready: Callable[[World], None] | None = None) -> EpisodeResult:
    """Run one episode and return its result; planning failures end it with a reason.

    Parameters
    ----------
    scenario : Scenario or Scene
    options : EpisodeOptions, optional
    on_frame : callable, optional
        Called with (world, simulated time) as the robot moves (e.g. a GIF recorder).
    gui : bool
        Open the pybullet GUI (needs a display).
    label : str, optional
        Scene label in the result (default the scene's name).
    world_ready : callable, optional
        Called with the world once it is built (e.g. to take a picture of the start).
    """
    options = options or EpisodeOptions()
    if isinstance(scenario, Scene):
        scenario = Scenario(scene=scenario)
    seed_ompl(options.seed + 1)
    world = World.build(scenario.scene, gui=gui)
    try:
        if world_ready is not None:
            world_ready(world)
        episode = _Episode(scenario, options, world, on_frame)
        t0 = time.perf_counter()
        failure = episode.run()
        wall = time.perf_counter() - t0
        _log.debug("episode wall time %.2f s", wall)
        return EpisodeResult(
            scene=label or scenario.scene.name, method=options.method,
            planner=options.motion.motion.planner, seed=options.seed, mode=options.mode,
            success=failure is None, failure_reason=failure,
            relocations=tuple(episode.relocated), steps=tuple(episode.steps),
            execution_time_s=episode.controller.time_s, planning_time_s=episode.planning_s,
            disturbed=episode.disturbed(), events_applied=tuple(episode.applied),
            initial_plan=episode.initial_plan, budget=options.motion.motion.budget)
    finally:
        world.close()
