"""Planning never moves the executed world: the planners work on a synchronised twin."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from tamp.executor.actions import ActionPlan
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.pick import PickPlanner
from tamp.executor.policy import History, RoundPolicy
from tamp.generator import GeneratorOptions, generate
from tamp.sim.control import Controller, ControlOptions
from tamp.sim.interpreter import SegmentInterpreter
from tamp.sim.snapshot import copy_state, take
from tamp.sim.world import World
from tamp.task.geometry import Layout
from tamp.task.methods import get_method


class ClientSpy:
    """Stands in for the pybullet module and counts the calls made on one physics client."""

    def __init__(self, p: Any, client: int) -> None:
        self._p = p
        self._client = client
        self.calls: list[str] = []

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._p, name)
        if not callable(attr):
            return attr

        def call(*args: Any, **kwargs: Any) -> Any:
            if kwargs.get("physicsClientId") == self._client:
                self.calls.append(name)
            return attr(*args, **kwargs)

        return call


@pytest.fixture
def worlds():
    scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
    executed = World.build(scene)
    planning = executed.twin()
    try:
        yield scene, executed, planning
    finally:
        planning.close()
        executed.close()


def spy_on(executed: World, *others: World) -> ClientSpy:
    spy = ClientSpy(executed.p, executed.client)
    for world in (executed, *others):
        world.p = spy
    return spy


def first_plan(scene, planning: World, executed: World) -> tuple[PickPlanner, RoundPolicy]:
    method = get_method("vfh")
    observed = executed.observe_scene(scene)
    copy_state(executed, planning)
    policy = RoundPolicy(observed, Layout.from_scene(observed), method(observed),
                         History((), tuple(executed.staging.slots(scene.robot.base))), method)
    picker = PickPlanner(Arm(planning, MotionSettings(), np.random.default_rng(0)))
    picker.observe(observed)
    return picker, policy


def test_planning_a_pick_makes_no_call_on_the_executed_worlds_client(worlds) -> None:
    scene, executed, planning = worlds
    picker, policy = first_plan(scene, planning, executed)
    before = take(executed)
    spy = spy_on(executed, planning)
    plan = picker.plan(policy.start())
    picker.close()
    assert isinstance(plan, ActionPlan), plan
    assert spy.calls == []
    # the spy does see the executed world when it is used: execution goes through it
    SegmentInterpreter(executed, Controller(executed, ControlOptions(physics=False))).run(
        plan.segments[0])
    assert spy.calls
    executed.p = spy._p
    assert take(executed) != before  # the arm moved for real only when executed


def test_the_twin_reads_back_the_executed_worlds_state_exactly(worlds) -> None:
    scene, executed, planning = worlds
    moved = scene.objects[0].id
    executed.set_object_pose(moved, executed.standing_pose(moved, 0.05, 0.05))
    executed.set_arm(executed.robot.home_array + 0.1)
    executed.remove_object(scene.objects[1].id)
    copy_state(executed, planning)
    assert take(planning) == take(executed)
    assert planning.object_ids == executed.object_ids
