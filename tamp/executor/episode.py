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
5. repeat until the target is home (pushes are counted apart from picks).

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
from dataclasses import replace
from typing import Any

import numpy as np

from tamp.core.hand import HandKind
from tamp.core.pose import tilt_deg
from tamp.executor.actions import (
    Action,
    ActionKind,
    ActionPlan,
    ActionPlanner,
    ActionPolicy,
    EpisodeFailure,
    FailureKind,
    PickAction,
    PlanFailure,
    Stage,
)
from tamp.executor.arm import Arm
from tamp.executor.options import EpisodeOptions
from tamp.executor.pick import Faults, PickPlanner
from tamp.executor.policy import History, RoundPolicy
from tamp.executor.pull import PullPlanner
from tamp.executor.push import PushPlanner
from tamp.executor.push_policy import PushPolicy, pushes_for
from tamp.executor.result import Disturbance, EpisodeResult, PushError, Step, disturbances
from tamp.motion.bound import ArmLimits, time_bound
from tamp.motion.ompl_adapter import seed_ompl
from tamp.scenario import EventQueue, Scenario
from tamp.scene import Scene, SceneError
from tamp.sim.control import Controller, ControlOptions, FrameHook
from tamp.sim.interpreter import SegmentInterpreter
from tamp.sim.snapshot import copy_state
from tamp.sim.world import World, staging_bearing
from tamp.task.geometry import Layout, trapped
from tamp.task.hand import DISC
from tamp.task.methods import get_method

__all__ = ["StepHook", "run_episode"]

_log = logging.getLogger(__name__)

#: Called with each step as soon as it has been executed (e.g. to print it).
StepHook = Callable[[Step], None]


def _out_of_reach(scene: Scene, layout: Layout) -> EpisodeFailure | None:
    """The ``unreachable`` failure when the arm's reach alone leaves the target no way out
    (the walls and the cone leave it some), else ``None``."""
    hand = layout.hand
    t = layout.target
    if hand.arm_reach is None or not trapped(layout)[t]:
        return None
    if trapped(layout.for_hand(scene, replace(hand, arm_reach=None)))[t]:
        return None  # the walls trap it anyway: the task layer's own reason says so
    lo, hi = (math.degrees(layout.phi0[t] + v) % 360.0 for v in layout.window[t])
    return EpisodeFailure(FailureKind.UNREACHABLE, scene.target,
                          f"{scene.target} is out of the arm's reach in every direction "
                          f"({lo:.0f}-{hi:.0f} deg tried), and no push or pull brings it "
                          "into reach")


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
        hand = options.robot_hand(self.scene0)
        self.policy_options = replace(options.policy, hand=hand)
        self.task_hand = DISC if options.plan_hand == HandKind.DISC else hand
        arm = Arm(planning, options.motion, np.random.default_rng(options.seed))
        self.planners: dict[ActionKind, ActionPlanner] = {
            ActionKind.PICK: PickPlanner(arm, Faults(*options.faults), hand),
            ActionKind.PUSH: PushPlanner(arm),
            ActionKind.PULL: PullPlanner(arm)}
        self.pushes = PushPolicy(hand, pushes_for(world.robot.pusher, options.pushes))
        self.push_errors: list[PushError] = []
        self.pull_errors: list[PushError] = []
        self.events = EventQueue(scenario.events)
        self.reference = {i: world.object_pose(i) for i in world.object_ids}
        self.relocated: list[str] = []
        self.steps: list[Step] = []
        self.free_slots = list(world.staging.slots(self.scene0.robot.base))
        if options.staging_slots is not None:
            del self.free_slots[options.staging_slots:]
        self.planning_s = 0.0
        self.initial_plan: tuple[str, ...] = ()
        self.limits = ArmLimits.of(world.robot, planned_speed=options.motion.approach_speed)

    @property
    def plan_for(self) -> Callable[..., Any]:
        """The task layer's method for the hand the episode plans with (the policy plans a
        neighbour chain and in-shelf spots with it too)."""
        return functools.partial(self.method, hand=self.task_hand)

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
                failure = (_out_of_reach(scene, layout) or
                           EpisodeFailure(FailureKind.TASK_INFEASIBLE, target, str(plan.reason)))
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
                self._learn(scene, action, result)
                action = policy.after(result)
            return None
        finally:
            for planner in self.planners.values():
                planner.close()

    def _learn(self, scene: Scene, action: Action, failure: PlanFailure) -> None:
        """Keep a straight pick's IK failure in the reach model the task layer and the
        policies plan with (docs/design.md, "Reach"): later rounds do not plan it again while
        the object stands there."""
        reach = self.task_hand.arm_reach
        if (reach is None or not isinstance(action, PickAction) or failure.stage != Stage.IK
                or failure.injected or action.slide is not None):
            return
        obj = scene.object(action.object)
        hand = replace(self.task_hand, arm_reach=reach.learning(obj.x, obj.y, action.phi))
        _log.debug("reach: %s at %.1f deg learned out of reach", obj.id,
                   math.degrees(action.phi) % 360.0)
        self.task_hand = hand
        self.policy_options = replace(self.policy_options, hand=hand)
        self.pushes.learn(hand)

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
                       planned_object=planned_object, reason=policy.reason,
                       time_bound_s=time_bound(found.segments, self.limits))
        _log.info("step %d: %s %s along %.1f deg (%.1f s)", len(self.steps) + 1, step.kind,
                  ", ".join(step.pushed or step.pulled) or step.object, step.approach_deg,
                  step.duration_s)
        self.steps.append(step)
        if self.on_step is not None:
            self.on_step(step)

    def _check_moved(self, found: ActionPlan) -> None:
        """Objects a contact move pushed or pulled: an error where one ended farther from its
        prediction, or tipped more, than its rollout was allowed; from here on each is judged
        from where it now stands."""
        assert found.rollout is not None
        limits = found.rollout.limits
        errors = self.pull_errors if found.action.kind == ActionKind.PULL else self.push_errors
        for name, x, y in found.action.moved:
            before, now = self.reference[name], self.world.object_pose(name)
            error = math.dist(now.position[:2], (x, y))
            tilt = tilt_deg(before.orientation, now.orientation)
            if error > limits.error_m or tilt > limits.tilt_deg:
                errors.append(PushError(name, round(error, 4), round(tilt, 2)))
            self.reference[name] = now

    # ------------------------------------------------------------ reporting
    def disturbed(self) -> tuple[Disturbance, ...]:
        """Objects that moved without being picked or pushed (:func:`disturbances`): a picked
        one judged by its pose when the hand closed on it, every other by its pose now."""
        at_grasp, world = self.interpreter.at_grasp, self.world
        after = {i: at_grasp[i] if i in at_grasp else world.object_pose(i)
                 for i in self.reference
                 if i in at_grasp or i in world.object_ids and i not in world.attachments}
        return disturbances(self.reference, after, self.options.disturbance_m,
                            self.options.disturbance_deg)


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
            pull_errors=tuple(episode.pull_errors),
            events_applied=tuple(episode.events.applied),
            initial_plan=episode.initial_plan, budget=options.motion.motion.budget,
            staging_bearing_deg=staging_bearing(scenario.scene, world.robot))
    finally:
        if planning is not None:
            planning.close()
        world.close()
