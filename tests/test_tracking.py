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
