"""Executed motion stays within the collision margin of the planned motion (physics)."""

from __future__ import annotations

import numpy as np
import pytest

from tamp.executor.arm import Arm, MotionSettings
from tamp.generator import GeneratorOptions, generate
from tamp.sim.collision import DEFAULT_MARGIN
from tamp.sim.control import Controller, ControlOptions
from tamp.sim.tracking import TrackingMonitor, hand_links
from tamp.sim.world import World

#: The Cartesian lines' tracking bound (m): measured at most 0.3-0.5 mm in
#: ``scripts/tracking_error.py`` (docs/benchmarks.md, "Tracking error").
LINE_BOUND = 0.001


@pytest.fixture(scope="module")
def world():
    w = World.build(generate(GeneratorOptions(n=2), 0))
    w.set_fingers("preshape")
    yield w
    w.close()


def _executed(world: World, trajectory) -> TrackingMonitor:
    world.set_arm(trajectory.sample(0.0))
    monitor = TrackingMonitor(world, every=1)
    monitor.observe()
    controller = Controller(world, ControlOptions())
    controller.on_setpoint = monitor.step
    monitor.begin("move")
    controller.follow(trajectory)
    monitor.end_segment()
    monitor.close()
    return monitor


def test_the_hand_links_are_the_grasp_frames_parent_and_all_below_it(world):
    links = hand_links(world)
    assert world.link_index["link_6"] in links and world.link_index["link_5"] not in links
    assert world.link_index["finger_3_distal"] in links


def test_a_full_speed_joint_move_keeps_the_hand_within_the_collision_margin(world):
    arm = Arm(world, MotionSettings(), np.random.default_rng(0))
    # the largest home-to-shelf swing: every joint of 1-3 at its speed limit for a while
    path = np.array([arm.home, arm.home + np.array([0.6, -0.5, 0.5, 0.8, 0.6, -0.8])])
    track = _executed(world, arm.timed(path)).tracks[0]
    assert max(track.hand_deviation) < DEFAULT_MARGIN


def test_a_slow_cartesian_line_is_tracked_within_a_millimetre(world):
    arm = Arm(world, MotionSettings(), np.random.default_rng(0))
    start = world.link_pose(world.robot.grasp_frame_link)
    end = start.copy()
    end[:3, 3] += (0.0, 0.0, 0.08)
    with world.preserved():
        line = arm.line(start, end, world.arm_q(), None)
    assert line is not None
    track = _executed(world, line[0]).tracks[0]
    assert max(track.hand_deviation) < LINE_BOUND


# -- a touching neighbour -----------------------------------------------------------------------


def _pick_with_crooked_lines(monkeypatch, neighbour: bool):
    """Plan a pick of ``t`` (a neighbour touching it behind, or none) where no straight line
    with the object held solves, so only a joint-space detour could lift and retreat."""
    import math

    import tamp.executor.arm as arm_module
    from tamp.executor.actions import PickAction
    from tamp.executor.pick import PickPlanner
    from tamp.scene import Scene, SceneObject
    from tamp.task.plan import Decision

    objects = [SceneObject("t", 0.30, 0.20, 0.034)]
    if neighbour:  # touching, straight behind the pull-out towards the base
        objects.append(SceneObject("n", 0.30, 0.20 + 0.068, 0.034))
    scene = Scene(target="t", objects=tuple(objects), name="touching").validated()
    straight = arm_module.solve_ik_path

    def crooked(world, poses, q_start, checker, *, held=None, **kwargs):
        return None if held is not None else straight(world, poses, q_start, checker,
                                                      held=held, **kwargs)

    monkeypatch.setattr(arm_module, "solve_ik_path", crooked)
    with World.build(scene) as planning:
        planning.set_fingers("preshape")
        picker = PickPlanner(Arm(planning, MotionSettings(), np.random.default_rng(0)))
        picker.observe(scene)
        found = picker.plan(PickAction(Decision("t", 270.0, 0.0), math.radians(-90.0)))
        picker.close()
    return found


def test_a_pick_from_a_touching_neighbour_lifts_and_retreats_straight_or_not_at_all(
        monkeypatch):
    # the checks of lift and retreat let the held object touch its neighbour, which holds
    # only for a straight line away from it: a detour would swing it through the neighbour
    # (in physics the retreat dragged such neighbours 2.5 and 5 cm, docs/benchmarks.md)
    from tamp.executor.actions import PlanFailure, Stage

    found = _pick_with_crooked_lines(monkeypatch, neighbour=True)
    assert isinstance(found, PlanFailure) and found.stage == Stage.CARTESIAN, found


def test_a_pick_with_no_touching_neighbour_may_still_detour_near_a_singularity(monkeypatch):
    from tamp.executor.actions import ActionPlan

    found = _pick_with_crooked_lines(monkeypatch, neighbour=False)
    assert isinstance(found, ActionPlan), found
