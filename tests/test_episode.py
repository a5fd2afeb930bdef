"""Specifications of whole episodes: retrieve the target, replan on events, recover, fail cleanly.

Kinematic where the rule does not need contact; one physics episode checks that executing the
plan disturbs nothing. OMPL seeds once per process, so the determinism check runs two
subprocesses.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from tamp.executor.episode import run_episode
from tamp.executor.options import EpisodeOptions
from tamp.generator import GeneratorOptions, generate
from tamp.scenario import Scenario, load_scene
from tamp.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
KINEMATIC = EpisodeOptions(physics=False)


def single() -> Scene:
    return load_scene(ROOT / "scenes" / "single.json")


def small_scene() -> Scene:
    return generate(GeneratorOptions(n=4, min_gap=0.045), 0)


def test_a_small_scene_is_retrieved_in_physics_without_disturbing_anything() -> None:
    result = run_episode(small_scene(), replace(EpisodeOptions(), physics=True))
    assert result.success, result.failure_reason
    assert result.relocations and result.steps[-1].is_target
    assert result.disturbed == ()
    assert result.execution_time_s > 0.0 and result.planning_time_s > 0.0
    assert set(result.placements) == set(result.relocations)
    # the same moves at the arm's limits take less time, yet not nothing
    assert 0.0 < result.robot_time_bound_s < result.execution_time_s
    assert all(0.0 < s.time_bound_s < s.duration_s for s in result.steps)
    # where the relocated objects went is recorded with where the table stood
    assert result.staging_bearing_deg == 270.0
    assert result.to_json_dict()["staging_bearing_deg"] == 270.0


def test_an_event_that_unblocks_the_target_shortens_the_plan() -> None:
    scenario = Scenario.load(ROOT / "scenes" / "scenarios" / "unblocked-mid-episode.json")
    result = run_episode(scenario, KINEMATIC)
    assert result.success, result.failure_reason
    assert result.events_applied == ("after relocation 1: o6 is removed",)
    assert len(result.relocations) < len(result.initial_plan)
    assert "o6" not in result.relocations


def test_a_forced_ik_failure_is_recovered_by_another_direction() -> None:
    result = run_episode(single(), replace(KINEMATIC, faults=(1, 0)))
    assert result.success, result.failure_reason
    kinds = [r.kind for r in result.recoveries]
    assert "ik_direction" in kinds
    assert result.steps[0].approach_deg != pytest.approx(result.steps[0].planned_deg)


def test_a_forced_planner_failure_is_recovered_by_a_bigger_budget() -> None:
    result = run_episode(single(), replace(KINEMATIC, faults=(0, 1)))
    assert result.success, result.failure_reason
    assert any(r.kind == "planner_budget" and "timeout" in r.detail for r in result.recoveries)


def test_a_shelf_out_of_the_arms_reach_ends_unsuccessfully_with_a_reason() -> None:
    far = single()
    far = replace(far, robot=replace(far.robot, base=(0.30, -1.40)))
    result = run_episode(far, KINEMATIC)
    assert not result.success
    assert result.failure_reason.split(":")[0].endswith("_failed")
    assert result.relocations == () and result.steps == ()


def test_a_target_the_walls_trap_is_reported_infeasible_without_moving() -> None:
    result = run_episode(load_scene(ROOT / "scenes" / "trapped-by-walls.json"), KINEMATIC)
    assert not result.success
    assert result.failure_reason.startswith("task_infeasible")


_RUN = """
import json, logging, sys
logging.disable(logging.WARNING)
from tamp.executor.episode import run_episode
from tamp.executor.options import EpisodeOptions
from tamp.generator import GeneratorOptions, generate
scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
result = run_episode(scene, EpisodeOptions(physics=False, seed=3))
sys.stdout.write(json.dumps(result.to_json_dict()))
"""


def _without_timing(data: dict) -> dict:
    data = {k: v for k, v in data.items() if k != "planning_time_s"}
    data["steps"] = [{k: v for k, v in s.items() if k != "plan_time_s"} for s in data["steps"]]
    return data


def test_the_same_seed_gives_the_same_episode_in_two_processes() -> None:
    runs = [subprocess.run([sys.executable, "-c", _RUN], capture_output=True, text=True,
                           check=True, timeout=300) for _ in range(2)]
    first, second = (_without_timing(json.loads(r.stdout)) for r in runs)
    assert first["success"]
    assert first == second


def test_a_target_pushed_before_its_pick_is_reported_disturbed() -> None:
    nudged = []

    def push_target_once(world, time_s: float) -> None:
        # Something (not the plan) shoves the target 3 cm sideways while the arm travels.
        if not nudged and time_s > 1.0:
            pose = world.object_pose("t")
            x, y, _ = pose.position
            world.set_object_pose("t", world.standing_pose("t", x + 0.03, y))
            nudged.append(time_s)

    result = run_episode(single(), KINEMATIC, on_frame=push_target_once)
    assert nudged
    assert [d.object for d in result.disturbed] == ["t"]
    assert result.disturbed[0].moved_m == pytest.approx(0.03, abs=1e-3)


def test_an_object_against_the_back_wall_is_grasped_clear_of_it_once_the_fingers_close() -> None:
    # Seed 3 puts the target o5 deep enough that the closed fingertips reached the back wall:
    # the grasp must back off until the closed hand is clear, or the lift has no valid start.
    scene = generate(GeneratorOptions(n=6, min_gap=0.045), 3)
    assert scene.target == "o5"
    result = run_episode(scene, replace(KINEMATIC, seed=3))
    assert result.success, result.failure_reason
    assert result.steps[-1].object == "o5"
