"""One relocate-and-retrieve episode, end to end: a loop over typed actions.

Each round of the loop (docs/design.md, "The executor"):

1. apply the scenario events that are due, then *observe*: rebuild the :class:`Scene` from the
   executed world's object poses (only objects still standing on the shelf), with one
   :class:`~tamp.task.geometry.Layout` for the whole round, and bring the *planning world* to
   the executed world's state;
2. ask the task layer for a plan on that scene (never the rest of an old plan: every pick is
   replanned from what is observed);
3. ask the policies in order for actions (:class:`~tamp.executor.actions.ActionPolicy`) and
   plan each on the planning world with the planner of its kind
   (:class:`~tamp.executor.actions.ActionPlanner`) until a policy accepts a plan or has
   nothing left to try. The push policy (:mod:`tamp.executor.push_policy`) comes first when
   the task layer finds no plan or the footprint search no order of grasps for the target;
   then the pick policy (:mod:`tamp.executor.policy`), starting with the plan's first
   accessible pick; then, if no pick plans, the push policy again; and after a planned
   obstacle pick, the push policy's one push that saves robot time over it;
4. execute the accepted plan's segments on the executed world
   (:class:`~tamp.sim.interpreter.SegmentInterpreter`) and record the step
   (:meth:`~tamp.executor.result.Step.of`);
5. repeat until the target is home.

Pushes are counted apart from picks.

Planning never moves the executed world: the planners see only the planning world, a twin
synchronised from each observation. An episode that cannot succeed ends with
``success = False`` and a typed failure; it never raises for a planning failure.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from tamp.core.pose import tilt_deg
from tamp.executor.actions import (
    ActionKind,
    ActionPlan,
    ActionPlanner,
    ActionPolicy,
    EpisodeFailure,
    FailureKind,
    PlanFailure,
)
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.hand import EPISODE_HAND, HAND_KINDS, robot_hand
from tamp.executor.pick import Faults, PickPlanner
from tamp.executor.policy import History, PolicyOptions, RoundPolicy
from tamp.executor.push import PushPlanner
from tamp.executor.push_policy import PushPolicy, PushPolicyOptions
from tamp.executor.result import Disturbance, EpisodeResult, PushError, Step
from tamp.motion.ompl_adapter import seed_ompl
from tamp.scenario import EventQueue, Scenario
from tamp.scene import Scene, SceneError
from tamp.sim.control import Controller, ControlOptions, FrameHook
from tamp.sim.interpreter import SegmentInterpreter
from tamp.sim.snapshot import copy_state
from tamp.sim.world import World
from tamp.task.geometry import Layout
from tamp.task.hand import DISC, HandModel
from tamp.task.methods import get_method

__all__ = ["EpisodeOptions", "StepHook", "run_episode"]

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
    pushes : PushPolicyOptions
        The push policy's knobs (``max_pushes=0``: grasps only).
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
    pushes: PushPolicyOptions = field(default_factory=PushPolicyOptions)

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
        arm = Arm(planning, options.motion, np.random.default_rng(options.seed))
        self.planners: dict[ActionKind, ActionPlanner] = {
            ActionKind.PICK: PickPlanner(arm, Faults(*options.faults), hand),
            ActionKind.PUSH: PushPlanner(arm)}
        self.pushes = PushPolicy(hand, options.pushes)
        self.push_errors: list[PushError] = []
        self.events = EventQueue(scenario.events)
        self.reference = {i: world.object_pose(i) for i in world.object_ids}
        self.relocated: list[str] = []
        self.steps: list[Step] = []
        self.free_slots = list(world.staging.slots(self.scene0.robot.base))
        if options.staging_slots is not None:
            del self.free_slots[options.staging_slots:]
        self.planning_s = 0.0
        self.initial_plan: tuple[str, ...] = ()

    # -------------------------------------------------------------- the loop
    def run(self) -> EpisodeFailure | None:
        """Run to the end; return None on success or why the episode failed."""
        target = self.scene0.target
        while True:
            if sum(s.kind == ActionKind.PICK for s in self.steps) >= self.options.max_picks:
                return EpisodeFailure(FailureKind.STEP_LIMIT, None,
                                      "too many picks without retrieving the target")
            for event in self.events.apply_due(self.world, self.scene0, len(self.relocated),
                                               self.controller.time_s):
                # an object an event moved or brought is judged from where it stands now
                if event.object_id in self.world.object_ids:
                    self.reference[event.object_id] = self.world.object_pose(event.object_id)
                else:
                    self.reference.pop(event.object_id, None)
            if self.on_planning is not None:
                self.on_planning(len(self.steps) + 1)
            t0 = time.perf_counter()
            try:
                scene = self.observe()
            except SceneError as exc:
                return EpisodeFailure(FailureKind.TARGET_LOST, target, str(exc))
            layout = Layout.from_scene(scene, self.task_hand)
            plan = self.method(scene, layout=layout, hand=self.task_hand)
            if not self.initial_plan and plan.relocations:
                self.initial_plan = plan.relocations
            self.pushes.observe(scene)
            found, failure = None, None
            if not plan.feasible:
                found = self._first(scene, self.pushes.needed("the task layer finds no plan"))
                failure = EpisodeFailure(FailureKind.TASK_INFEASIBLE, target, str(plan.reason))
            elif self.pushes.must_push:
                found = self._first(scene, self.pushes.needed(
                    f"no order of grasps frees {target}"))
            if found is None and failure is None:
                picks = RoundPolicy(scene, layout, plan,
                                    History(tuple(self.relocated), tuple(self.free_slots)),
                                    self.plan_for, self.policy_options)
                found = self._first(scene, picks)
                if found is None:
                    failure = picks.failure or EpisodeFailure(
                        FailureKind.NO_CANDIDATE, None,
                        "none of the plan's picks is accessible now")
                    found = self._first(scene, self.pushes.needed(str(failure)))
                elif self.pushes.saves_time(found[0]):
                    found = self._first(scene, self.pushes.saving(found[0])) or found
            if found is None:
                self.planning_s += time.perf_counter() - t0
                return failure
            self._execute(*found, plan_time_s=time.perf_counter() - t0,
                          planned_object=plan.decisions[0].object if plan.decisions else None)
            action = found[0].action
            if action.kind == ActionKind.PICK:
                if action.object == target:
                    return None
                self.relocated.append(action.object)

    def observe(self) -> Scene:
        """The scene as the task layer sees it, with the planning world brought up to date."""
        observed = self.world.observe_scene(self.scene0)
        copy_state(self.world, self.planning)
        if self.options.hand_radius is None:
            return observed
        robot = replace(observed.robot, gripper_radius=self.options.hand_radius)
        return replace(observed, robot=robot)

    def _first(self, scene: Scene, policy: ActionPolicy
               ) -> tuple[ActionPlan, ActionPolicy] | None:
        """Plan ``policy``'s actions in turn; the first plan it accepts, or None."""
        for planner in self.planners.values():
            planner.observe(scene)
        try:
            action = policy.start()
            while action is not None:
                result = self.planners[action.kind].plan(action)
                if not isinstance(result, PlanFailure):
                    return (result, policy) if policy.accept(result) else None
                _log.debug("plan failed: %s %s", result.stage, result.detail)
                action = policy.after(result)
            return None
        finally:
            for planner in self.planners.values():
                planner.close()

    # --------------------------------------------------------------- execute
    def _execute(self, found: ActionPlan, policy: ActionPolicy, *, plan_time_s: float,
                 planned_object: str | None) -> None:
        """Run ``found``'s segments on the executed world and record the step."""
        self.planning_s += plan_time_s
        start = self.controller.time_s
        for segment in found.segments:
            self.interpreter.run(segment)
        duration_s = self.controller.time_s - start
        site = found.site
        if site is not None and not site.in_shelf:
            self.free_slots.remove(site.xy)
        if found.rollout is not None:
            self._check_moved(found)
        step = Step.of(found, target=self.scene0.target, plan_time_s=plan_time_s,
                       duration_s=duration_s, recoveries=tuple(policy.recoveries),
                       planned_object=planned_object)
        _log.info("step %d: %s %s along %.1f deg (%.1f s)", len(self.steps) + 1, step.kind,
                  ", ".join(step.pushed) or step.object, step.approach_deg, step.duration_s)
        self.steps.append(step)
        if self.on_step is not None:
            self.on_step(step)

    def _check_moved(self, found: ActionPlan) -> None:
        """Objects a contact move pushed: an error where one ended farther from its
        prediction, or tipped more, than its rollout was allowed; from here on each is judged
        from where it now stands."""
        assert found.rollout is not None
        limits = found.rollout.limits
        for name, x, y in found.action.moved:
            before, now = self.reference[name], self.world.object_pose(name)
            error = math.dist(now.position[:2], (x, y))
            tilt = tilt_deg(before.orientation, now.orientation)
            if error > limits.error_m or tilt > limits.tilt_deg:
                self.push_errors.append(PushError(name, round(error, 4), round(tilt, 2)))
            self.reference[name] = now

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
            events_applied=tuple(episode.events.applied),
            initial_plan=episode.initial_plan, budget=options.motion.motion.budget)
    finally:
        if planning is not None:
            planning.close()
        world.close()
