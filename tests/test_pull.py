"""Pulls: the planar prediction, the candidates, their ranking with pushes, the plan."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tamp.executor.actions import PullAction, Stage
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.hand import robot_hand
from tamp.executor.pull import PullPlanner
from tamp.executor.push import HAND_ABOVE, TIP_HEIGHT, pusher_fingers
from tamp.robots.hand import pusher_sizes
from tamp.robots.registry import get_robot
from tamp.scene import RobotSpec, Scene, SceneObject, Shelf
from tamp.sim.world import World
from tamp.task.clearing import hand_clearing
from tamp.task.pull import Pull, PullOptions, candidate_pulls, predict_pull
from tamp.task.push import Push, PushOptions
from tamp.task.push_search import is_refused, push_key, ranked_pushes

HAND = robot_hand("jaco6")
STRAIGHT_ONLY = replace(HAND, slide=False)
#: The objects move along -90 deg: straight out of the shelf (-y).
OUT = -math.pi / 2


def scene_of(*objects: SceneObject, target: str = "t") -> Scene:
    return Scene(target=target, objects=objects,
                 robot=RobotSpec(base=(0.30, -0.20), approach_half_angle_deg=45.0),
                 shelf=Shelf(width=0.6, depth=0.5), name="pull").validated()


# ----------------------------------------------------------------- the prediction
def test_a_lone_object_pulled_straight_out_ends_the_distance_nearer_the_front() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03))
    pull = predict_pull(scene, "t", OUT, 0.09)
    assert isinstance(pull, Pull) and pull.pulled == ("t",) and pull.over
    (_, x, y), = pull.moved
    assert (x, y) == pytest.approx((0.30, 0.21))
    moved = pull.apply(scene)
    assert (moved.object("t").x, moved.object("t").y) == pytest.approx((0.30, 0.21))


def test_a_slanted_pull_moves_the_object_along_its_direction() -> None:
    phi = math.radians(-70.0)
    pull = predict_pull(scene_of(SceneObject("t", 0.30, 0.30, 0.03)), "t", phi, 0.06)
    assert pull is not None
    (_, x, y), = pull.moved
    assert (x, y) == pytest.approx((0.30 + 0.06 * math.cos(phi), 0.30 + 0.06 * math.sin(phi)))


def test_an_object_in_front_met_head_on_joins_the_pull_by_what_is_left() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03), SceneObject("f", 0.30, 0.22, 0.03))
    pull = predict_pull(scene, "t", OUT, 0.06)
    assert pull is not None and pull.pulled == ("t", "f")
    ends = {name: (x, y) for name, x, y in pull.moved}
    # t meets f after 2 cm and drags it the 4 cm left
    assert ends["t"] == pytest.approx((0.30, 0.24))
    assert ends["f"] == pytest.approx((0.30, 0.18))


def test_an_oblique_contact_is_not_offered() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03), SceneObject("f", 0.345, 0.24, 0.03))
    assert predict_pull(scene, "t", OUT, 0.06) is None


def test_with_no_free_floor_behind_the_object_no_pull_is_offered() -> None:
    behind = scene_of(SceneObject("t", 0.30, 0.30, 0.03), SceneObject("b", 0.30, 0.37, 0.03))
    assert predict_pull(behind, "t", OUT, 0.03) is None, "an object stands behind it"
    wall = scene_of(SceneObject("t", 0.30, 0.45, 0.03))
    assert predict_pull(wall, "t", OUT, 0.03) is None, "the back wall stands behind it"
    # with room for the thumb before the back wall the same object can be pulled
    assert predict_pull(scene_of(SceneObject("t", 0.30, 0.40, 0.03)), "t", OUT, 0.03)


def test_a_pull_ends_clear_of_the_walls_and_the_other_objects() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03), SceneObject("s", 0.36, 0.17, 0.03))
    # 15 cm straight out it would end 1 cm from s's side and move nothing else
    assert predict_pull(scene, "t", OUT, 0.09) is not None
    assert predict_pull(scene, "t", OUT, 0.15) is None
    near_side = scene_of(SceneObject("t", 0.04, 0.30, 0.03))
    assert predict_pull(near_side, "t", math.radians(-150.0), 0.15) is None


def test_a_pull_that_would_slide_along_a_touching_neighbour_is_refused() -> None:
    # a touching row of two: straight out rubs along n; slanted away from n parts them
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03), SceneObject("n", 0.24, 0.30, 0.03))
    assert predict_pull(scene, "t", OUT, 0.06) is None
    away = predict_pull(scene, "t", OUT + math.radians(25.0), 0.06)
    assert away is not None and away.pulled == ("t",)


def test_the_hand_goes_as_low_as_the_objects_under_it_allow_and_never_tips_the_object() -> None:
    options = PullOptions()
    lone = predict_pull(scene_of(SceneObject("t", 0.30, 0.30, 0.03, height=0.12)), "t", OUT,
                        0.06)
    assert lone is not None and lone.hand_height == pytest.approx(0.12 + options.hand_above)
    # a taller object far to the side is not under the hand: it does not raise it
    aside = scene_of(SceneObject("t", 0.30, 0.30, 0.03, height=0.12),
                     SceneObject("x", 0.50, 0.30, 0.03, height=0.2))
    assert predict_pull(aside, "t", OUT, 0.06).hand_height == pytest.approx(lone.hand_height)
    # a tall one in front, under the hand body, lifts the thumb too high: a slim t would tip
    tall = scene_of(SceneObject("t", 0.30, 0.30, 0.03, height=0.12),
                    SceneObject("x", 0.33, 0.12, 0.03, height=0.2))
    assert predict_pull(tall, "t", math.radians(-95.0), 0.03) is None
    slim = scene_of(SceneObject("t", 0.30, 0.30, 0.02, height=0.12))
    assert predict_pull(slim, "t", OUT, 0.06) is None, "its thumb tip is above r / 0.4"


def test_the_candidates_are_the_pulls_the_prediction_vouches_for() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.39, 0.0375), SceneObject("n", 0.2285, 0.39, 0.034))
    options = PullOptions()
    pulls = candidate_pulls(scene, options)
    assert pulls and all(isinstance(p, Pull) for p in pulls)
    for pull in pulls:
        again = predict_pull(scene, pull.object, pull.phi, pull.distance, options)
        assert again == pull
    assert {p.distance for p in pulls} <= set(options.distances)


def test_the_pullers_sizes_are_the_jacos_and_the_executors() -> None:
    jaco = get_robot("jaco6")
    measured = pusher_sizes(jaco, pusher_fingers(jaco))
    options = PullOptions()
    # never a lower tip than the hand's: the tipping check stays conservative
    assert measured.thumb_down - 5e-4 <= options.thumb_down <= measured.thumb_down
    assert (options.hand_above, options.tip_height) == (HAND_ABOVE, TIP_HEIGHT)
    assert options.pusher_half_width == PushOptions().pusher_half_width


# ------------------------------------------------------------------ the choice
def back_row_scene() -> Scene:
    """The target near the back wall (room for the thumb behind it), a neighbour touching it
    on the left: no straight grasp parts them."""
    return scene_of(SceneObject("t", 0.30, 0.39, 0.0375),
                    SceneObject("n", 0.2285, 0.39, 0.034))


def test_pulls_are_ranked_with_pushes_low_first_then_fewest_picks_then_short() -> None:
    scene = back_row_scene()
    assert hand_clearing(scene, "t", hand=STRAIGHT_ONLY) is None
    ranked = list(ranked_pushes(scene, "t", STRAIGHT_ONLY))
    kinds = {type(m).__name__ for m, _ in ranked}
    assert kinds == {"Push", "Pull"}, kinds
    for move, picks in ranked:
        order = hand_clearing(move.apply(scene), "t", hand=STRAIGHT_ONLY)
        assert order is not None and len(order) == picks
    keys = [(m.high, n, m.distance) for m, n in ranked]
    assert keys == sorted(keys)
    without = list(ranked_pushes(scene, "t", STRAIGHT_ONLY, pulls=False))
    assert without and all(type(m).__name__ == "Push" for m, _ in without)


def test_a_refused_pull_rules_out_that_pull_and_not_the_push_along_the_same_line() -> None:
    scene = back_row_scene()
    pull = predict_pull(scene, "t", OUT + math.radians(30.0), 0.06)
    assert pull is not None
    key = push_key(pull)
    assert key.kind == "pull" and is_refused(pull, {key})
    push = Push(pull.object, pull.phi, pull.distance, pull.moved)
    assert push_key(push).kind == "push" and not is_refused(push, {key})


# ------------------------------------------------------------------ the plan and rollout
def test_a_pull_is_planned_in_full_its_rollout_ends_near_the_prediction_the_world_put_back(
        ) -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.35, 0.0375))
    pull = predict_pull(scene, "t", math.radians(-70.0), 0.06)
    assert pull is not None
    world = World.build(scene)
    try:
        planner = PullPlanner(Arm(world, MotionSettings(), np.random.default_rng(0)))
        planner.observe(scene)
        before = world.object_pose("t")
        plan = planner.plan(PullAction(pull))
        assert not hasattr(plan, "stage"), plan
        assert [s.label for s in plan.segments] == ["transit", "lower", "pull", "lift"]
        assert [s.contact for s in plan.segments] == [False, True, True, True]
        assert plan.rollout.error_m < 0.02 and plan.rollout.tilt_deg < 10.0
        (name, x, y), = plan.rollout.ends
        assert name == "t" and y < 0.35 - 0.03, "it came out towards the opening"
        assert world.object_pose("t") == before, "the planning world is put back"
    finally:
        world.close()


def test_a_pull_whose_rollout_moves_a_neighbour_is_refused() -> None:
    # the prediction is bypassed: it leaves out the object right in front, which t then drags
    scene = scene_of(SceneObject("t", 0.30, 0.35, 0.0375),
                     SceneObject("f", 0.30 + 0.08 * math.cos(math.radians(-70.0)),
                                 0.35 + 0.08 * math.sin(math.radians(-70.0)), 0.03))
    blind = Pull("t", math.radians(-70.0), 0.06, (("t", 0.30 + 0.06 * math.cos(
        math.radians(-70.0)), 0.35 + 0.06 * math.sin(math.radians(-70.0))),), hand_height=0.175)
    world = World.build(scene)
    try:
        planner = PullPlanner(Arm(world, MotionSettings(), np.random.default_rng(0)))
        planner.observe(scene)
        failure = planner.plan(PullAction(blind))
    finally:
        world.close()
    assert getattr(failure, "stage", None) == Stage.ROLLOUT, failure
    assert "moved another object" in failure.detail and "pull of t" in failure.detail
