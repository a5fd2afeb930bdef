"""Specification of the arm's moves between and along actions: where a transit starts, how
fast a straight line goes near and away from objects, and how far a joint path's corners
round."""

from __future__ import annotations

import numpy as np
import pytest

from tamp.executor.arm import Arm, MotionSettings
from tamp.motion.timing import APPROACH_SPEED, off_path
from tamp.scenario import load_scene
from tamp.scene import Scene, SceneObject
from tamp.sim.collision import make_collision_fn
from tamp.sim.world import World

# Three joints of the JACO's home turned a little: a corner in free space outside the shelf.
_TURNS = np.array([[0.0] * 6, [0.6, 0.0, 0.0, 0.0, 0.0, 0.0], [0.6, 0.0, 0.0, 0.6, 0.0, 0.0]])


@pytest.fixture(scope="module")
def world():
    scene = load_scene("scenes/single.json")
    with World.build(scene) as built:
        built.set_fingers("preshape")
        yield built


def _arm(world: World, **settings) -> Arm:
    return Arm(world, MotionSettings(**settings), np.random.default_rng(0))


class _Refusing:
    """A checker that finds every configuration off the polyline ``path`` in collision."""

    def __init__(self, path: np.ndarray) -> None:
        self.path = path
        self.asked = 0

    def is_valid(self, q, held=None) -> bool:
        self.asked += 1
        a, d = self.path[:-1], np.diff(self.path, axis=0)
        t = np.clip(np.einsum("kd,kd->k", q - a, d) / np.einsum("kd,kd->k", d, d), 0, 1)
        return bool(np.min(np.linalg.norm(q - a - t[:, None] * d, axis=1)) <= 1e-3)


def test_a_corner_is_rounded_as_far_as_the_paths_checker_allows(world) -> None:
    arm = _arm(world)
    path = arm.home + _TURNS
    exact = arm.timed(path)
    with world.preserved(), make_collision_fn(world) as checker:
        rounded = arm.timed(path, checker=checker)
    assert rounded.duration < exact.duration - 0.1
    assert len(off_path(rounded, path)) > 0, "it leaves the checked polyline at the corner"


def test_a_corner_the_checker_refuses_stays_within_the_margins_tolerance(world) -> None:
    arm = _arm(world)
    path = arm.home + _TURNS
    refusing = _Refusing(path)
    with world.preserved():
        kept = arm.timed(path, checker=refusing)
    assert refusing.asked > 0
    assert kept.duration == pytest.approx(arm.timed(path).duration)
    assert len(off_path(kept, path)) == 0


def test_a_corner_near_an_object_is_not_rounded_though_the_checker_passes_it(
        world, monkeypatch) -> None:
    # the arm runs through a rounded corner at speed, and its tracking error in physics is
    # larger than the margin there: a corner within 3 cm of an object keeps the 1e-3 rad arc
    # (the clearance itself is measured as a line's is, below)
    arm = _arm(world)
    path = arm.home + _TURNS
    asked = []

    def near(self, qs, poses, held):
        asked.append(len(qs))
        return np.ones(len(qs), dtype=bool)

    monkeypatch.setattr(Arm, "_near_objects", near)
    with world.preserved(), make_collision_fn(world) as checker:
        kept = arm.timed(path, checker=checker)
    assert asked and all(n > 0 for n in asked), "the arcs' clearance was measured"
    assert kept.duration == pytest.approx(arm.timed(path).duration)
    assert len(off_path(kept, path)) == 0


def test_a_transit_from_home_is_one_move_from_home(world) -> None:
    arm = _arm(world)
    world.set_arm(arm.home)
    goal = arm.home + _TURNS[1]
    with make_collision_fn(world) as free:
        transit = arm.transit(arm.here(), goal, free, world.robot.finger_preshape)
    assert transit.result.success and transit.home is None
    (move,) = transit.segments
    assert move.label == "transit"
    np.testing.assert_allclose(move.trajectory.positions[0], arm.home, atol=1e-9)


def test_a_transit_starts_where_the_last_action_left_the_arm(world) -> None:
    arm = _arm(world)
    here = arm.home + _TURNS[2]
    with world.preserved():
        world.set_arm(here)
        with make_collision_fn(world) as free:
            transit = arm.transit(arm.here(), arm.home + _TURNS[1], free,
                                  world.robot.finger_positions("open"))
    assert transit.home is None, "no stop at home on the way"
    (move,) = transit.segments
    np.testing.assert_allclose(move.trajectory.positions[0], here, atol=1e-9)
    np.testing.assert_allclose(move.fingers, world.robot.finger_positions("open"),
                               err_msg="the hand reshapes before it leaves")


def test_a_hand_that_cannot_reshape_where_it_stands_goes_home_first(world, monkeypatch) -> None:
    arm = _arm(world)
    here = arm.home + _TURNS[2]
    monkeypatch.setattr(Arm, "_reshapes", lambda self, q, now, fingers: False)
    with world.preserved():
        world.set_arm(here)
        with make_collision_fn(world) as free:
            transit = arm.transit(arm.here(), arm.home + _TURNS[1], free,
                                  world.robot.finger_positions("open"))
    back, move = transit.segments
    assert (back.label, move.label) == ("return", "transit")
    assert back.fingers is None, "home with the hand as it is"
    np.testing.assert_allclose(back.trajectory.positions[0], here, atol=1e-9)
    np.testing.assert_allclose(back.trajectory.positions[-1], arm.home, atol=1e-9)
    np.testing.assert_allclose(move.trajectory.positions[0], arm.home, atol=1e-9)


def _speeds(trajectory) -> np.ndarray:
    steps = np.linalg.norm(np.diff(trajectory.tool_positions, axis=0), axis=1)
    return steps / np.diff(trajectory.times)


def _line_at_home(world: World, arm: Arm, offset) -> tuple:
    world.set_arm(arm.home)
    start = world.link_pose(world.robot.grasp_frame_link)
    end = start.copy()
    end[:3, 3] += offset
    with make_collision_fn(world) as free:
        return arm.line(start, end, arm.home, free)


def test_a_line_away_from_every_object_goes_faster_than_the_contact_speed(world) -> None:
    with world.preserved():
        arm = _arm(world)
        line = _line_at_home(world, arm, (0.0, -0.15, 0.0))  # back, away from the shelf
        slow = _line_at_home(world, _arm(world, clear_speed=None), (0.0, -0.15, 0.0))
    assert line is not None and slow is not None
    assert _speeds(line[0]).max() > 2 * APPROACH_SPEED
    assert _speeds(line[0]).max() <= 0.2 + 1e-9, "never beyond the JACO2's Cartesian limit"
    np.testing.assert_allclose(_speeds(slow[0]), APPROACH_SPEED, rtol=1e-6)
    assert line[0].duration < 0.6 * slow[0].duration


def _robot_gap(world: World, object_id: str) -> float:
    p = world.p
    points = p.getClosestPoints(world.robot_id, world.object_body(object_id), 1.0,
                                physicsClientId=world.client)
    return min(point[8] for point in points)


def test_a_line_near_an_object_keeps_the_contact_speed(world) -> None:
    with world.preserved():
        arm = _arm(world)
        world.set_arm(arm.home)
        hand = world.link_pose(world.robot.grasp_frame_link)[:3, 3]
        # a short post held beside the hand, 2 cm from the arm: inside the slow clearance
        # (3 cm), outside the collision margin; the line then moves away from it
        world.add_object(SceneObject("post", 0.0, 0.0, 0.03, 0.06))
        try:
            side = 0.15
            for _ in range(4):  # the closest part of the hand shifts as the post comes in
                world.set_object_pose("post", hand + (side, 0.0, 0.0))
                side -= _robot_gap(world, "post") - 0.02
            world.set_object_pose("post", hand + (side, 0.0, 0.0))
            assert 0.015 < _robot_gap(world, "post") < 0.025
            line = _line_at_home(world, arm, (-0.10, 0.0, 0.0))
        finally:
            world.remove_object("post")
    assert line is not None
    speeds = _speeds(line[0])
    np.testing.assert_allclose(speeds[0], APPROACH_SPEED, rtol=1e-6)
    assert speeds.max() > 2 * APPROACH_SPEED, "and faster once clear of it"


def test_an_episode_goes_from_move_to_move_without_a_stop_at_home(monkeypatch) -> None:
    from tamp.executor.episode import run_episode
    from tamp.executor.options import EpisodeOptions
    from tamp.sim.interpreter import SegmentInterpreter

    run = SegmentInterpreter.run
    moves, worlds = [], []

    def recording(self, segment):
        worlds.append(self.world)
        # the executed world's moves only (the first one's), not the pushes' rollouts
        if segment.trajectory is not None and self.world is worlds[0]:
            moves.append(segment)
        return run(self, segment)

    monkeypatch.setattr(SegmentInterpreter, "run", recording)
    scene: Scene = load_scene("scenes/default.json")
    result = run_episode(scene, EpisodeOptions(physics=False))
    assert result.success and result.pushes > 0 and len(result.relocations) > 0
    labels = [m.label for m in moves]
    assert labels.count("transit") == len(result.steps)
    # the first transit leaves from home
    away = [m for m in moves if m.label == "transit"
            and not np.allclose(m.trajectory.positions[0], moves[0].trajectory.positions[0])]
    assert away, "some transit starts where the last action left the arm"
    for k, label in enumerate(labels):
        if label == "return":  # only ever the way home a transit takes first
            assert labels[k + 1] == "transit"
    for before, after in zip(moves, moves[1:], strict=False):
        # (a line's first waypoint is its own IK solution, within 1e-4 rad of the last end)
        np.testing.assert_allclose(after.trajectory.positions[0],
                                   before.trajectory.positions[-1], atol=1e-3)
