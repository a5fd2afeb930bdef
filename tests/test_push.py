"""Specification of the push: its planar prediction, its rollout in physics, and the episode."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from tamp.core.segment import SegmentKind
from tamp.executor.actions import PushAction, Stage
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.episode import run_episode
from tamp.executor.hand import robot_hand
from tamp.executor.options import EpisodeOptions
from tamp.executor.push import PushPlanner, pusher_fingers
from tamp.executor.push_policy import PushPolicyOptions
from tamp.generator import GeneratorOptions, generate
from tamp.robots.hand import pusher_sizes
from tamp.robots.registry import get_robot
from tamp.scene import RobotSpec, Scene, SceneObject, Shelf
from tamp.sim.control import Controller
from tamp.sim.world import World
from tamp.task.clearing import hand_clearing
from tamp.task.push import JACO_PUSHER, Push, PushOptions, candidate_pushes, predict
from tamp.task.push_search import ranked_pushes

HAND = robot_hand("jaco6")
STRAIGHT_ONLY = replace(HAND, slide=False)
#: The hand leaves by -90 deg: it pushes straight into the shelf (+y).
INTO = -math.pi / 2


def scene_of(*objects: SceneObject, target: str = "t") -> Scene:
    return Scene(target=target, objects=objects,
                 robot=RobotSpec(base=(0.30, -0.20), approach_half_angle_deg=45.0),
                 shelf=Shelf(width=0.6, depth=0.5), name="push").validated()


def pair_scene() -> Scene:
    """The target near the back wall, a neighbour touching it on the left."""
    return scene_of(SceneObject(id="t", x=0.30, y=0.40, radius=0.0375),
                    SceneObject(id="n", x=0.2285, y=0.40, radius=0.034))


# ----------------------------------------------------------------- the prediction
def test_a_lone_object_pushed_straight_in_ends_the_distance_further() -> None:
    push = predict(scene_of(SceneObject("t", 0.30, 0.20, 0.03)), "t", INTO, 0.06)
    assert push is not None and push.pushed == ("t",) and not push.over
    (_, x, y), = push.moved
    assert (x, y) == pytest.approx((0.30, 0.26))
    moved = push.apply(scene_of(SceneObject("t", 0.30, 0.20, 0.03)))
    assert (moved.object("t").x, moved.object("t").y) == pytest.approx((0.30, 0.26))


def test_an_object_met_head_on_is_pushed_too_by_what_is_left_of_the_distance() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.20, 0.03), SceneObject("b", 0.30, 0.28, 0.03))
    push = predict(scene, "t", INTO, 0.06)
    assert push is not None and push.pushed == ("t", "b")
    ends = {name: (x, y) for name, x, y in push.moved}
    # t meets b after 2 cm and pushes it the 4 cm left
    assert ends["b"] == pytest.approx((0.30, 0.32))


def test_an_oblique_contact_is_not_predicted() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.20, 0.03), SceneObject("b", 0.345, 0.26, 0.03))
    assert predict(scene, "t", INTO, 0.06) is None


def test_sliding_along_a_touching_neighbour_is_refused_and_parting_from_it_is_not() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.20, 0.03), SceneObject("n", 0.24, 0.20, 0.03))
    assert predict(scene, "t", INTO, 0.03) is None, "straight in rubs along n"
    away = predict(scene, "t", INTO - math.radians(20.0), 0.03)  # heads right, away from n
    assert away is not None and away.pushed == ("t",)


def test_the_finger_may_not_meet_another_object_on_its_way() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03), SceneObject("f", 0.31, 0.15, 0.03))
    assert predict(scene, "t", INTO, 0.03) is None


def test_an_object_in_the_hand_bodys_way_sends_the_hand_over_the_objects() -> None:
    # beside the finger's strip, in the palm's: the body passes over it
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03), SceneObject("f", 0.37, 0.15, 0.03))
    push = predict(scene, "t", INTO, 0.03)
    assert push is not None and push.over
    tall = replace(scene.objects[1], height=0.2)
    assert predict(replace(scene, objects=(scene.objects[0], tall)), "t", INTO, 0.03) is None


def test_a_push_into_the_back_wall_is_refused() -> None:
    assert predict(scene_of(SceneObject("t", 0.30, 0.44, 0.03)), "t", INTO, 0.03) is None


def test_the_candidates_are_the_pushes_the_prediction_vouches_for() -> None:
    scene = pair_scene()
    options = PushOptions()
    pushes = candidate_pushes(scene, options)
    assert pushes and all(isinstance(p, Push) for p in pushes)
    for push in pushes:
        again = predict(scene, push.object, push.phi, push.distance, options)
        assert again is not None and (again.pushed, again.over) == (push.pushed, push.over)
        assert np.allclose([xy for _, *xy in again.moved], [xy for _, *xy in push.moved])
    assert {p.distance for p in pushes} <= set(options.distances)


def test_bad_push_options_are_refused() -> None:
    with pytest.raises(ValueError):
        PushOptions(distances=())
    with pytest.raises(ValueError):
        PushOptions(pusher_half_width=0.0)


# ------------------------------------------------------------------ the choice
def test_the_pushers_sizes_are_the_jacos_measured_on_its_urdf_within_half_a_millimetre() -> None:
    jaco = get_robot("jaco6")
    measured = pusher_sizes(jaco, pusher_fingers(jaco))
    options = PushOptions()
    assert (options.pusher_half_width, options.palm_half_width, options.palm_setback) == (
        JACO_PUSHER.half_width, JACO_PUSHER.palm_half_width, JACO_PUSHER.palm_setback)
    # never narrower than the hand, never a longer setback: the prediction stays conservative
    for taken, real in ((JACO_PUSHER.half_width, measured.half_width),
                        (JACO_PUSHER.palm_half_width, measured.palm_half_width)):
        assert real - 1e-9 <= taken <= real + 5e-4
    assert measured.palm_setback - 5e-4 <= JACO_PUSHER.palm_setback <= measured.palm_setback


def test_a_pair_with_no_order_of_straight_grasps_has_pushes_that_leave_one() -> None:
    scene = pair_scene()
    assert hand_clearing(scene, "t", hand=STRAIGHT_ONLY) is None
    ranked = list(ranked_pushes(scene, "t", STRAIGHT_ONLY))
    assert ranked
    for push, picks in ranked:
        order = hand_clearing(push.apply(scene), "t", hand=STRAIGHT_ONLY)
        assert order is not None and len(order) == picks
    assert [p.over for p, _ in ranked] == sorted(p.over for p, _ in ranked), "low pushes first"


# ------------------------------------------------------------------ the rollout
def _planner(scene: Scene) -> tuple[World, PushPlanner]:
    world = World.build(scene)
    planner = PushPlanner(Arm(world, MotionSettings(), np.random.default_rng(0)))
    planner.observe(scene)
    return world, planner


def test_a_push_is_planned_in_full_and_its_rollout_ends_near_the_prediction() -> None:
    scene = scene_of(SceneObject("t", 0.30, 0.30, 0.03))
    world, planner = _planner(scene)
    try:
        before = world.object_pose("t")
        plan = planner.plan(PushAction(predict(scene, "t", INTO, 0.06)))
        assert not hasattr(plan, "stage"), plan
        # no way home is run: the next action's transit starts where the withdrawal ends
        assert [s.label for s in plan.segments] == ["transit", "approach", "push", "withdraw"]
        assert [s.contact for s in plan.segments] == [False, True, True, True]
        assert plan.rollout.error_m < 0.02 and plan.rollout.tilt_deg < 10.0
        assert world.object_pose("t") == before, "the planning world is put back"
    finally:
        world.close()


def _refusal(scene: Scene, push: Push) -> str:
    """The detail of the rollout's refusal of ``push`` (the test fails if it is planned)."""
    world, planner = _planner(scene)
    try:
        failure = planner.plan(PushAction(push))
    finally:
        world.close()
    assert getattr(failure, "stage", None) == Stage.ROLLOUT, failure
    return failure.detail


def test_a_push_whose_rollout_moves_a_neighbour_is_refused() -> None:
    # the prediction is bypassed: it leaves out the neighbour right behind, which the push
    # then shoves in the rollout (the finger stops 2 cm short of b: only t meets it)
    scene = scene_of(SceneObject("t", 0.30, 0.25, 0.03), SceneObject("b", 0.30, 0.33, 0.03))
    blind = Push("t", INTO, 0.06, (("t", 0.30, 0.31),))
    assert "moved another object" in _refusal(scene, blind)


def test_a_push_whose_rollout_tips_the_pushed_object_is_refused() -> None:
    # a row of three touching: pushed 9 cm, a's neighbour t stands in the hand body's way, so
    # the hand is carried over the objects and its finger meets a high up, which tips it
    scene = scene_of(SceneObject("a", 0.24, 0.35, 0.03), SceneObject("t", 0.30, 0.35, 0.03),
                     SceneObject("b", 0.36, 0.35, 0.03))
    push = predict(scene, "a", math.radians(-74.0), 0.09)
    assert push is not None and push.over
    assert "tipped the pushed object" in _refusal(scene, push)


# ------------------------------------------------------------------ the episode
def test_a_touching_pair_with_no_order_of_grasps_is_solved_by_a_push_in_physics() -> None:
    result = run_episode(pair_scene(), EpisodeOptions(physics=True, hand=STRAIGHT_ONLY))
    assert result.success, result.failure_reason
    assert result.pushes >= 1 and result.disturbed == () and result.push_errors == ()
    kinds = [s.kind for s in result.steps]
    assert kinds[0] == "push" and kinds[-1] == "pick"
    assert result.picks == kinds.count("pick"), "pushes are not picks"
    push = result.steps[0]
    assert push.pushed and push.push_distance > 0.0 and push.reason
    assert all(r.object != result.steps[-1].object for r in push.recoveries
               if r.kind == "push"), "a refused push names what it would push, not the target"
    record = result.to_json_dict()
    assert record["pushes"] == result.pushes and record["steps"][0]["kind"] == "push"
    assert record["steps"][0]["reason"] == push.reason


def test_without_pushes_the_same_pair_is_not_retrieved() -> None:
    result = run_episode(pair_scene(), EpisodeOptions(physics=False, hand=STRAIGHT_ONLY,
                                                      pushes=PushPolicyOptions(max_pushes=0)))
    assert not result.success and result.pushes == 0


def _without_times(record: dict) -> dict:
    record = {k: v for k, v in record.items() if k != "planning_time_s"}
    record["steps"] = [{k: v for k, v in s.items() if k != "plan_time_s"}
                       for s in record["steps"]]
    return record


def test_the_same_seed_gives_the_same_episode_pushes_included(tmp_path) -> None:
    # OMPL seeds once per process: each run gets its own, as `tamp run` does
    scene_file = tmp_path / "gen-10-0.json"
    generate(GeneratorOptions(n=10), 0).save(scene_file)
    first, second = (json.loads(subprocess.run(
        [sys.executable, "-m", "tamp.cli", "run", str(scene_file), "--kinematic", "--json",
         "--seed", "3"], capture_output=True, text=True, check=True).stdout) for _ in range(2))
    assert first["pushes"] >= 1
    assert _without_times(first) == _without_times(second)


def test_in_kinematic_mode_a_push_steps_physics_and_the_rest_teleports(monkeypatch) -> None:
    stepped: list[str] = []
    current: list[str] = [""]
    real_step = Controller._step_physics

    def counting_step(self, *args, **kwargs):
        stepped.append(current[0])
        return real_step(self, *args, **kwargs)

    import tamp.sim.interpreter as interpreter

    real_run = interpreter.SegmentInterpreter.run

    def labelled_run(self, segment):
        current[0] = f"{segment.label}:{segment.contact}" if segment.kind == SegmentKind.MOVE \
            else segment.label
        return real_run(self, segment)

    monkeypatch.setattr(Controller, "_step_physics", counting_step)
    monkeypatch.setattr(interpreter.SegmentInterpreter, "run", labelled_run)
    result = run_episode(pair_scene(), EpisodeOptions(physics=False, hand=STRAIGHT_ONLY))
    assert result.success and result.pushes >= 1
    # the rollouts on the planning world step physics too; every step is a contact move's
    assert stepped and all(label.endswith(":True") for label in stepped)
    assert {"approach:True", "push:True", "withdraw:True"} <= set(stepped)
    assert result.disturbed == ()


def test_tamp_show_draws_the_push_the_executor_would_make_first(tmp_path) -> None:
    from click.testing import CliRunner

    from tamp.cli import main

    scene_file, figure = tmp_path / "gen-10-0.json", tmp_path / "push.png"
    scene = generate(GeneratorOptions(n=10), 0)
    scene.save(scene_file)
    assert hand_clearing(scene, scene.target, hand=HAND) is None
    result = CliRunner().invoke(main, ["show", str(scene_file), "-o", str(figure),
                                       "--hand", "robot"])
    assert result.exit_code == 0, result.output
    assert "no order of grasps: the executor would first push" in result.output
    assert figure.stat().st_size > 0


def test_a_push_is_taken_over_a_pick_only_when_its_planned_time_is_shorter() -> None:
    import re

    result = run_episode(generate(GeneratorOptions(n=10), 0), EpisodeOptions(physics=False))
    assert result.success, result.failure_reason
    judged = [s.reason for s in result.steps if s.kind == "push"
              and s.reason.startswith("saves robot time")]
    assert judged, "this scene has a push that saves a pick"
    assert not any("saves robot time" in r.detail for s in result.steps for r in s.recoveries),\
        "a push chosen to save time is its step's reason, not a recovery"
    for detail in judged:
        push_s, picks, pick_s = re.search(
            r"push ([\d.]+) s planned against (\d+) pick\(s\) of ([\d.]+) s", detail).groups()
        assert float(push_s) < int(picks) * float(pick_s)


def test_a_plans_duration_is_its_trajectories_and_gripper_actions() -> None:
    from tamp.core.segment import Segment
    from tamp.core.trajectory import GRIPPER_CLOSE_S, GRIPPER_OPEN_S
    from tamp.executor.actions import ActionPlan

    arm = Arm(World.build(pair_scene()), MotionSettings(), np.random.default_rng(0))
    try:
        move = arm.timed(np.array([arm.home, arm.home + 0.3]))
        plan = ActionPlan(PushAction(Push("t", INTO, 0.03, (("t", 0.30, 0.43),))), (
            Segment(SegmentKind.MOVE, "transit", move, fingers=(0.0,) * 6),
            Segment(SegmentKind.CLOSE, "grasp", object_id="t"),
            Segment(SegmentKind.MOVE, "lift", move),
            Segment(SegmentKind.RELEASE, "release", object_id="t", place_at=(0.3, 0.4, 0.0))),
            "rrt")
        assert plan.duration_s == pytest.approx(2 * move.duration + GRIPPER_CLOSE_S
                                                + 2 * GRIPPER_OPEN_S)
    finally:
        arm.world.close()


def test_a_first_round_with_no_plan_pushes_with_the_round_s_own_order() -> None:
    # tamp gen --n 20 --seed 21: the task layer finds no plan at the start and the footprint
    # search no order; the push search must run in the arm's cone (it once ran in none)
    scene = generate(GeneratorOptions(n=20), 21)
    assert hand_clearing(scene, scene.target, hand=HAND) is None
    result = run_episode(scene, EpisodeOptions(physics=False, seed=21, max_picks=1,
                                               pushes=PushPolicyOptions(max_pushes=1)))
    assert result.steps and result.steps[0].kind in ("push", "pull")
    assert result.steps[0].reason == "the task layer finds no plan"
    # a pull is recorded as a push is, under its own names, and is no relocation
    record = result.to_json_dict()
    first = record["steps"][0]
    moved = "pulled" if first["kind"] == "pull" else "pushed"
    assert first[moved] and first[f"{first['kind']}_distance_m"] > 0.0
    assert isinstance(record["pulls"], int) and record["pulls"] + record["pushes"] == 1
    assert record["pull_errors"] == []
    assert record["relocations"] == [s["object"] for s in record["steps"]
                                     if s["kind"] == "pick" and not s["target"]]
