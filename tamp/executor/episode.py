"""One relocate-and-retrieve episode, end to end: a loop over typed actions.

Each round of the loop (docs/design.md, "The executor"):

1. apply the scenario events that are due, then *observe*: rebuild the :class:`Scene` from the
   executed world's object poses (only objects still standing on the shelf), with one
   :class:`~tamp.task.geometry.Layout` for the whole round, and bring the *planning world* to
   the executed world's state;
2. ask the task layer for a plan on that scene (never the rest of an old plan: every pick is
   replanned from what is observed);
3. let the recovery policy (:mod:`tamp.executor.policy`) hand out actions, starting with the
   plan's first accessible pick, and plan each on the planning world
   (:mod:`tamp.executor.pick`) until one works or the policy has nothing left to try;
4. execute its segments on the executed world (:class:`~tamp.sim.interpreter.SegmentInterpreter`)
   and record the step;
5. repeat until the target is home.

When the footprint search finds no order of grasps for the target, the task layer finds no
plan, or no pick of the round could be planned, the round pushes an object instead
(:mod:`tamp.executor.push_choice` chooses, :mod:`tamp.executor.push` plans and rolls it out
in physics), then observes and plans again. Pushes are counted apart from picks.

Planning never moves the executed world: the planners see only the planning world, a twin
synchronised from each observation. An episode that cannot succeed ends with
``success = False`` and a typed failure; it never raises for a planning failure.
"""

from __future__ import annotations

import functools
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from tamp.core.hand import HandModel
from tamp.core.pose import tilt_deg
from tamp.executor.actions import (
    ActionPlan,
    EpisodeFailure,
    FailureKind,
    PickAction,
    PlanFailure,
    PushAction,
    Recovery,
    RecoveryKind,
    Stage,
)
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.hand import EPISODE_HAND, HAND_KINDS, robot_hand
from tamp.executor.pick import Faults, PickPlanner
from tamp.executor.policy import History, PolicyOptions, RoundPolicy
from tamp.executor.push import BRANCHES, PushPlanner
from tamp.executor.push_choice import pushes_to_try
from tamp.executor.result import Disturbance, EpisodeResult, PushError, Step
from tamp.motion.ompl_adapter import seed_ompl
from tamp.scenario import Event, Scenario, conflict
from tamp.scene import Scene, SceneError
from tamp.sim.control import Controller, ControlOptions, FrameHook
from tamp.sim.interpreter import SegmentInterpreter
from tamp.sim.snapshot import copy_state
from tamp.sim.world import World
from tamp.task.geometry import Layout
from tamp.task.hand import DISC
from tamp.task.methods import get_method
from tamp.task.plan import Plan
from tamp.task.push_search import RoundOrder, is_refused, push_key, round_order

__all__ = ["TIME_PUSH_MISSES", "EpisodeOptions", "StepHook", "run_episode"]

#: Time-saving pushes planned in vain (refused, or no faster) after which an episode stops
#: looking for them: each costs a plan and a rollout, and the scene rarely changes its mind.
TIME_PUSH_MISSES = 3

_log = logging.getLogger(__name__)

#: Called with each step as soon as it has been executed (e.g. to print it).
StepHook = Callable[[Step], None]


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
    policy : PolicyOptions
        The recovery policy's knobs (directions tried, search cone, shelf spots).
    max_picks : int
        Executed picks after which the episode gives up (``step_limit``).
    staging_slots : int | None
        Staging-table slots in use (``None``: all of them). Fewer slots make relocated
        obstacles go into the shelf sooner (tests, small tables).
    disturbance_m, disturbance_deg : float
        A non-relocated object that moved more than this (m) or tipped more than this (deg)
        is reported as disturbed.
    faults : tuple[int, int]
        ``(ik, planner)`` failures to inject (see :class:`~tamp.executor.pick.Faults`).
    plan_hand : {"disc", "robot"}
        The hand the task layer plans for: the paper's disc, or the robot hand's footprint
        (the one the executor checks with, :attr:`hand`).
    hand : HandModel | None
        The robot hand's footprint the executor checks with (and ``policy.hand`` is replaced
        by); ``None``: the scene robot's, its fingers fitted to each object unless
        ``motion.fit_fingers`` is off (:func:`tamp.executor.hand.robot_hand`).
    hand_radius : float | None
        Gripper radius r_g (m) of the scene handed to the task layer; ``None`` keeps the scene
        file's. The preshaped 3-finger hand spreads 74 mm to either side of the object's axis,
        far wider than the scene's r_g = 0.035 m disc; the executor's footprint search repairs
        the plans the disc makes (docs/design.md, "The hand's footprint").
    max_pushes : int
        Pushes an episode may make (0: none, grasps only).
    push_reserve : int
        Of those, how many only a round with no order of grasps (or none that plans) may use:
        pushes that merely save time stop while no more are left.
    push_tries : int
        Ranked pushes planned (and rolled out) per round before the round gives up on pushing.
    time_pushes : bool
        Also push where a push saves robot time over the round's planned pick
        (:meth:`_Episode._push`); False: push only where no grasp plan works.
    """

    method: str = "vfh"
    seed: int = 0
    physics: bool = True
    motion: MotionSettings = field(default_factory=MotionSettings)
    policy: PolicyOptions = field(default_factory=PolicyOptions)
    max_picks: int = 40
    staging_slots: int | None = None
    disturbance_m: float = 0.01
    disturbance_deg: float = 10.0
    faults: tuple[int, int] = (0, 0)
    plan_hand: str = EPISODE_HAND
    hand: HandModel | None = None
    hand_radius: float | None = None
    max_pushes: int = 6
    push_reserve: int = 2
    push_tries: int = 4
    time_pushes: bool = True

    def __post_init__(self) -> None:
        if self.plan_hand not in HAND_KINDS:
            raise ValueError(f"unknown hand {self.plan_hand!r} (known: {', '.join(HAND_KINDS)})")

    def robot_hand(self, model: str) -> HandModel:
        """The robot hand's footprint for robot ``model``."""
        if self.hand is not None:
            return self.hand
        return robot_hand(model, fitted=self.motion.fit_fingers)

    @property
    def mode(self) -> str:
        return "physics" if self.physics else "kinematic"


class _Episode:
    """The mutable state of one episode; :func:`run_episode` is its only user."""

    def __init__(self, scenario: Scenario, options: EpisodeOptions, world: World,
                 planning: World, on_frame: FrameHook | None,
                 on_step: StepHook | None, on_planning: Callable[[int], None] | None
                 ) -> None:
        self.scenario = scenario
        self.options = options
        self.world = world
        self.planning = planning
        self.scene0 = scenario.scene
        self.method = get_method(options.method)
        self.on_step = on_step
        self.on_planning = on_planning
        # the hand leaves home preshaped; each pick's transit opens it to fit its object
        world.set_fingers("preshape")
        self.controller = Controller(world, ControlOptions(physics=options.physics), on_frame)
        self.interpreter = SegmentInterpreter(world, self.controller)
        hand = options.robot_hand(self.scene0.robot.model)
        self.policy_options = replace(options.policy, hand=hand)
        self.task_hand = DISC if options.plan_hand == "disc" else hand
        # the policy plans a neighbour chain and in-shelf spots for the same hand
        self.plan_for = functools.partial(self.method, hand=self.task_hand)
        self.picker = PickPlanner(Arm(planning, options.motion,
                                      np.random.default_rng(options.seed)),
                                  Faults(*options.faults), hand)
        self.pusher = PushPlanner(self.picker.arm)
        self.pushes_left = options.max_pushes
        self.refused_pushes: set[tuple] = set()  # push_key()s refused or made
        self.time_push_misses = 0  # time-saving pushes planned in vain
        self.push_errors: list[PushError] = []
        self.order = RoundOrder(None, 0.0)  # the footprint search's, this round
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

    # ------------------------------------------------------------------ events
    def apply_due_events(self) -> None:
        """Apply the scenario events that are due; one the world no longer allows is skipped
        (it is then reported as not fired)."""
        for event in [e for e in self.pending
                      if e.due(len(self.relocated), self.controller.time_s)]:
            self.pending.remove(event)
            w = self.world
            try:
                reason = conflict(event, w.observe_scene(self.scene0))
            except SceneError as exc:
                reason = str(exc)
            if reason is not None:
                _log.warning("event %s skipped: %s", event.describe(), reason)
                continue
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
    def run(self) -> EpisodeFailure | None:
        """Run to the end; return None on success or why the episode failed."""
        target = self.scene0.target
        while True:
            if sum(s.kind == "pick" for s in self.steps) >= self.options.max_picks:
                return EpisodeFailure(FailureKind.STEP_LIMIT, None,
                                      "too many picks without retrieving the target")
            self.apply_due_events()
            if self.on_planning is not None:
                self.on_planning(len(self.steps) + 1)
            t0 = time.perf_counter()
            try:
                scene = self.observe()
            except SceneError as exc:
                return EpisodeFailure(FailureKind.TARGET_LOST, target, str(exc))
            hand = self.task_hand
            layout = Layout.from_scene(scene, hand)
            plan = self.method(scene, layout=layout, hand=hand)
            if not self.initial_plan and plan.relocations:
                self.initial_plan = plan.relocations
            # every push decision of the round reads this observation's order (and its cone)
            self.order = round_order(scene, self.policy_options.hand)
            if not plan.feasible:
                if self._push(scene, t0, "the task layer finds no plan"):
                    continue
                self.planning_s += time.perf_counter() - t0
                return EpisodeFailure(FailureKind.TASK_INFEASIBLE, target, str(plan.reason))
            if self.pushes_left and self.order.objects is None and self._push(
                    scene, t0, f"no order of grasps frees {target}"):
                continue
            policy = RoundPolicy(scene, layout, plan,
                                 History(tuple(self.relocated), tuple(self.free_slots)),
                                 self.plan_for, self.policy_options)
            found = self._plan_round(scene, policy)
            if found is None:
                failure = policy.failure or EpisodeFailure(
                    FailureKind.NO_CANDIDATE, None, "none of the plan's picks is accessible now")
                if self._push(scene, t0, str(failure)):
                    continue
                self.planning_s += time.perf_counter() - t0
                return failure
            if self._saves_time(scene, found) and self._push(
                    scene, t0, "a push saves robot time over the planned pick", found):
                continue
            plan_time_s = time.perf_counter() - t0
            self.planning_s += plan_time_s
            policy.accept(found)
            self._execute(found, policy, plan, plan_time_s)
            if found.action.object == target:
                return None
            self.relocated.append(found.action.object)

    def observe(self) -> Scene:
        """The scene as the task layer sees it, with the planning world brought up to date."""
        observed = self.world.observe_scene(self.scene0)
        copy_state(self.world, self.planning)
        if self.options.hand_radius is None:
            return observed
        robot = replace(observed.robot, gripper_radius=self.options.hand_radius)
        return replace(observed, robot=robot)

    # ---------------------------------------------------------------- pushes
    def _saves_time(self, scene: Scene, found: ActionPlan) -> bool:
        """Whether to look for a push that saves robot time over ``found`` (an obstacle's
        pick, with more picks to come)."""
        picks = self.order.picks
        return (self.options.time_pushes and self.pushes_left > self.options.push_reserve
                and self.time_push_misses < TIME_PUSH_MISSES
                and found.action.object != scene.target and picks is not None and picks >= 2)

    def _push(self, scene: Scene, t0: float, why: str, instead: ActionPlan | None = None
              ) -> bool:
        """Plan the best push that holds in its rollout and run it; False if there is none.

        ``t0`` is when the round's planning began (the push's step counts all of it). With
        ``instead`` (the round's planned pick), one push after which fewer picks remain is
        tried (:func:`~tamp.executor.push_choice.pushes_to_try`), and run only if its
        planned robot time is less than that of the picks it saves, each reckoned as long as
        ``instead``.
        """
        if self.pushes_left <= 0:
            return False
        hand = self.policy_options.hand
        ranked = pushes_to_try(scene, hand, self.order, self.refused_pushes,
                               saving=instead is not None)
        tries = self.options.push_tries if instead is None else 1
        self.pusher.observe(scene)
        recoveries = [Recovery(RecoveryKind.PUSH, scene.target, why)]
        for push, picks in itertools.islice(ranked, tries):
            if is_refused(push, self.refused_pushes):
                continue  # refused this round at another distance
            # a push that only saves time tries the first IK branch alone: it is optional
            result = self.pusher.plan(PushAction(push), branches=1 if instead else BRANCHES)
            self.refused_pushes.add(push_key(push, distance=isinstance(result, PlanFailure)
                                             and result.stage == Stage.ROLLOUT))
            if instead is not None and (isinstance(result, PlanFailure)
                                        or result.duration_s >= (self.order.picks - picks)
                                        * instead.duration_s):
                self.time_push_misses += 1
            if isinstance(result, PlanFailure):
                _log.debug("push refused: %s", result.detail)
                recoveries.append(Recovery(RecoveryKind.PUSH, push.object, result.detail))
                continue
            if instead is not None:
                saved = (self.order.picks - picks) * instead.duration_s
                if result.duration_s >= saved:
                    _log.debug("push of %s (%.1f s) saves no time over %d picks of %.1f s",
                               push.object, result.duration_s, self.order.picks - picks,
                               instead.duration_s)
                    return False
                recoveries.append(Recovery(RecoveryKind.PUSH, push.object, (
                    f"push {result.duration_s:.1f} s planned against "
                    f"{self.order.picks - picks} pick(s) of {instead.duration_s:.1f} s")))
            plan_time_s = time.perf_counter() - t0
            self.planning_s += plan_time_s
            self.pushes_left -= 1
            self._execute_push(result, picks, tuple(recoveries), plan_time_s)
            return True
        return False

    def _execute_push(self, found: ActionPlan, picks: int, recoveries: tuple[Recovery, ...],
                      plan_time_s: float) -> None:
        action = found.action
        assert isinstance(action, PushAction)
        duration_s = self._run(found)
        limits = self.pusher.limits  # what its rollout was held to
        for name, x, y in action.push.moved:
            before, now = self.reference[name], self.world.object_pose(name)
            error = math.dist(now.position[:2], (x, y))
            tilt = tilt_deg(before.orientation, now.orientation)
            if error > limits.error_m or tilt > limits.tilt_deg:
                self.push_errors.append(PushError(name, round(error, 4), round(tilt, 2)))
            # from here on the object is judged from where the push left it
            self.reference[name] = now
        step = Step(
            kind=action.kind, object=action.object,
            is_target=action.object == self.scene0.target,
            approach_deg=action.phi_deg, planned_deg=action.phi_deg,
            planner=found.planner, plan_time_s=plan_time_s, duration_s=duration_s,
            placed_at=None, recoveries=recoveries, planned_object=None,
            pushed=action.push.pushed, push_distance=action.push.distance)
        _log.info("step %d: pushed %s %.0f mm along %.1f deg (order of %d picks after it)",
                  len(self.steps) + 1, ", ".join(step.pushed), action.push.distance * 1000,
                  (action.phi_deg + 180.0) % 360.0, picks)
        self._record(step)

    def _plan_round(self, scene: Scene, policy: RoundPolicy) -> ActionPlan | None:
        """Plan the policy's actions in turn; the first that works, or None."""
        self.picker.observe(scene)
        try:
            action: PickAction | None = policy.start()
            while action is not None:
                result = self.picker.plan(action)
                if not isinstance(result, PlanFailure):
                    return result
                _log.debug("plan failed: %s %s", result.stage, result.detail)
                action = policy.after(result)
            return None
        finally:
            self.picker.close()

    # --------------------------------------------------------------- execute
    def _run(self, found: ActionPlan) -> float:
        """Execute a plan's segments on the executed world; the robot time they took (s)."""
        start = self.controller.time_s
        for segment in found.segments:
            self.interpreter.run(segment)
        return self.controller.time_s - start

    def _record(self, step: Step) -> None:
        self.steps.append(step)
        if self.on_step is not None:
            self.on_step(step)

    def _execute(self, found: ActionPlan, policy: RoundPolicy, plan: Plan,
                 plan_time_s: float) -> None:
        duration_s = self._run(found)
        site = found.site
        if site is not None and not site.in_shelf:
            self.free_slots.remove(site.xy)
        action = found.action
        step = Step(
            kind=action.kind, object=action.object,
            is_target=action.object == self.scene0.target,
            approach_deg=action.phi_deg, planned_deg=action.decision.approach_deg,
            planner=found.planner, plan_time_s=plan_time_s, duration_s=duration_s,
            placed_at=None if site is None else site.xy,
            placed_in=None if site is None else ("shelf" if site.in_shelf else "staging"),
            recoveries=tuple(policy.recoveries),
            planned_object=plan.decisions[0].object if plan.decisions else None,
            slide=action.slide)
        _log.info("step %d: %s along %.1f deg (%.1f s)", len(self.steps) + 1, step.object,
                  step.approach_deg, step.duration_s)
        self._record(step)

    # ------------------------------------------------------------ reporting
    def disturbed(self) -> tuple[Disturbance, ...]:
        """Objects that moved without being picked or pushed: more than 1 cm or 10 deg (by
        default).

        An object that was picked (a relocated obstacle, the target) is judged by its pose
        when the hand closed on it; every other object by its pose now; both against where it
        stood at the start, or where the last push that moved it left it.
        """
        out = []
        at_grasp = self.interpreter.at_grasp
        for object_id, before in self.reference.items():
            if object_id in at_grasp:
                after = at_grasp[object_id]
            elif object_id in self.world.object_ids and object_id not in self.world.attachments:
                after = self.world.object_pose(object_id)
            else:
                continue
            shift = math.dist(before.position[:2], after.position[:2])
            tilt = tilt_deg(before.orientation, after.orientation)
            if shift > self.options.disturbance_m or tilt > self.options.disturbance_deg:
                out.append(Disturbance(object_id, round(shift, 4), round(tilt, 2)))
        return tuple(out)


def run_episode(scenario: Scenario | Scene, options: EpisodeOptions | None = None, *,
                on_frame: FrameHook | None = None, on_step: StepHook | None = None,
                on_planning: Callable[[int], None] | None = None, gui: bool = False,
                label: str | None = None,
                world_ready: Callable[[World], None] | None = None) -> EpisodeResult:
    """Run one episode and return its result; planning failures end it with a reason.

    Parameters
    ----------
    scenario : Scenario or Scene
    options : EpisodeOptions, optional
    on_frame : callable, optional
        Called with (world, simulated time) as the robot moves (e.g. a GIF recorder).
    on_step : callable, optional
        Called with each :class:`Step` as soon as it has been executed.
    on_planning : callable, optional
        Called with the number of the step about to be planned.
    gui : bool
        Open the pybullet GUI (needs a display) on the executed world.
    label : str, optional
        Scene label in the result (default the scene's name).
    world_ready : callable, optional
        Called with the executed world once it is built (e.g. to take a picture of the start).
    """
    options = options or EpisodeOptions()
    if isinstance(scenario, Scene):
        scenario = Scenario(scene=scenario)
    seed_ompl(options.seed + 1)
    world = World.build(scenario.scene, gui=gui)
    planning = None
    try:
        planning = world.twin()
        if world_ready is not None:
            world_ready(world)
        episode = _Episode(scenario, options, world, planning, on_frame, on_step, on_planning)
        t0 = time.perf_counter()
        failure = episode.run()
        _log.debug("episode wall time %.2f s", time.perf_counter() - t0)
        return EpisodeResult(
            scene=label or scenario.scene.name, method=options.method, hand=options.plan_hand,
            planner=options.motion.motion.planner, seed=options.seed, mode=options.mode,
            success=failure is None, failure=failure,
            relocations=tuple(episode.relocated), steps=tuple(episode.steps),
            execution_time_s=episode.controller.time_s, planning_time_s=episode.planning_s,
            disturbed=episode.disturbed(), push_errors=tuple(episode.push_errors),
            events_applied=tuple(episode.applied),
            initial_plan=episode.initial_plan, budget=options.motion.motion.budget)
    finally:
        if planning is not None:
            planning.close()
        world.close()
