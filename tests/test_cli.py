"""The command line: output contracts and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from tamp.cli import main
from tamp.paths import SCENES_DIR
from tamp.scene import Scene
from tamp.task.methods import plan


def run(*args: str) -> subprocess.CompletedProcess[str]:
    """Run the real console entry point, as a user would."""
    return subprocess.run([sys.executable, "-m", "tamp.cli", *args], capture_output=True,
                          text=True, timeout=120)


@pytest.fixture
def scene_files(tmp_path: Path) -> list[Path]:
    paths = []
    for seed in range(3):
        path = tmp_path / f"s{seed}.json"
        assert CliRunner().invoke(main, ["gen", "--n", "8", "--seed", str(seed), "-o",
                                         str(path)]).exit_code == 0
        paths.append(path)
    return paths


def test_gen_is_deterministic_for_a_seed() -> None:
    first = CliRunner().invoke(main, ["gen", "--n", "10", "--seed", "4"]).output
    second = CliRunner().invoke(main, ["gen", "--n", "10", "--seed", "4"]).output
    assert first == second
    scene = Scene.from_json(first)
    assert len(scene.objects) == 10


@pytest.mark.parametrize("method", ["vfh", "optimal"])
def test_plan_json_prints_one_record_per_scene_in_input_order(scene_files: list[Path],
                                                              method: str) -> None:
    result = CliRunner().invoke(main, ["plan", *map(str, scene_files), "--json",
                                       "--method", method])
    assert result.exit_code == 0, result.output
    records = [json.loads(line) for line in result.output.splitlines()]
    assert [r["scene"] for r in records] == [str(p) for p in scene_files]
    # optimal alone says whether its search finished within budget (README contract).
    extra = {"proven_optimal"} if method == "optimal" else set()
    for record in records:
        assert set(record) == {"scene", "method", "hand", "target", "relocations", "decisions",
                               "planning_time_ms"} | extra
        assert record.get("proven_optimal", True) is True
        assert [d["object"] for d in record["decisions"]] == record["relocations"] + \
            [record["target"]]
        assert all(0.0 <= d["approach_deg"] < 360.0 for d in record["decisions"])


def test_an_unretrievable_target_gives_null_relocations_and_leaves_others_alone(
        scene_files: list[Path]) -> None:
    trapped = SCENES_DIR / "trapped-by-walls.json"
    result = CliRunner().invoke(main, ["plan", str(scene_files[0]), str(trapped),
                                       str(scene_files[1]), "--json"])
    assert result.exit_code == 0
    records = [json.loads(line) for line in result.output.splitlines()]
    assert records[1]["relocations"] is None and records[1]["reason"]
    assert records[0]["relocations"] is not None and records[2]["relocations"] is not None


def test_a_malformed_scene_is_one_line_on_stderr_and_exit_2(tmp_path: Path,
                                                           scene_files: list[Path]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"target": "o1", "objects": [')
    proc = run("plan", str(scene_files[0]), str(bad), "--json")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "malformed JSON" in proc.stderr and "bad.json" in proc.stderr
    assert len(proc.stdout.splitlines()) == 1, "the good scene is still planned"


def test_a_missing_file_is_a_one_line_error() -> None:
    proc = run("show", "no/such/scene.json", "-o", "x.png")
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("tamp:") and "Traceback" not in proc.stderr


def test_plan_table_lists_picks_in_order(scene_files: list[Path]) -> None:
    result = CliRunner().invoke(main, ["plan", str(scene_files[0]), "--method", "optimal"])
    assert result.exit_code == 0
    assert "relocations:" in result.output


def test_show_writes_a_figure(tmp_path: Path) -> None:
    out = tmp_path / "fig.png"
    result = CliRunner().invoke(main, ["show", str(SCENES_DIR / "fig6a-no-free-direction.json"),
                                       "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert out.stat().st_size > 10_000


def test_two_hundred_scenes_in_one_process(tmp_path: Path) -> None:
    paths = []
    for seed in range(200):
        path = tmp_path / f"{seed}.json"
        path.write_text(CliRunner().invoke(main, ["gen", "--n", "10", "--seed",
                                                  str(seed)]).output)
        paths.append(str(path))
    proc = run("plan", *paths, "--json")
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.splitlines()) == 200


def test_an_episode_prints_no_simulator_or_planner_noise_unless_verbose() -> None:
    single = str(SCENES_DIR / "single.json")
    quiet = run("run", single, "--kinematic")
    assert quiet.returncode == 0, quiet.stderr
    noise = ("pybullet build time", "RRT", "leaked", "Info:", "processing base_link",
             "merge ")
    assert not any(word in quiet.stdout + quiet.stderr for word in noise)
    loud = run("--verbose", "run", single, "--kinematic")
    assert "pybullet build time" in loud.stdout + loud.stderr
    assert "Info:    RRT: " in loud.stdout + loud.stderr  # OMPL's log, with the default planner


def test_run_json_says_who_chose_and_why_it_failed_in_typed_fields() -> None:
    proc = run("run", str(SCENES_DIR / "single.json"), "--kinematic", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["failure"] is None and result["failure_reason"] is None
    assert result["picks"] == len(result["relocations"]) + 1 == len(result["steps"])
    assert result["picks_substituted"] == 0
    assert set(result["recoveries"]) == {"ik_direction", "planner_budget", "other_object",
                                         "approach_blocked", "reach_blocked", "shelf_placement",
                                         "push"}
    step = result["steps"][0]
    assert step["kind"] == "pick" and step["planned_object"] == step["object"]
    assert isinstance(step["recoveries"], list)


def test_run_prints_each_step_before_the_next_one_is_planned() -> None:
    import subprocess
    import time

    scene = str(SCENES_DIR / "default.json")
    proc = subprocess.Popen([sys.executable, "-m", "tamp.cli", "run", scene, "--kinematic"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    assert proc.stdout is not None
    for line in proc.stdout:
        seen.append((time.monotonic(), line))
    proc.wait(timeout=120)
    steps = [t for t, line in seen if line.lstrip().startswith("step ")]
    summary = [t for t, line in seen if "relocations" in line and "success" in line]
    assert proc.returncode == 0, proc.stderr.read()
    assert len(steps) >= 2 and summary
    # a line per step as it happens: they arrive spread out, not all at the end
    assert steps[-1] - steps[0] > 0.5
    assert summary[0] - steps[0] > 0.5

def test_proven_optimal_is_false_when_the_budget_runs_out_and_true_otherwise() -> None:
    from tamp.generator import GeneratorOptions, generate
    from tamp.task.optimal import OptimalOptions, plan_optimal

    scene = generate(GeneratorOptions(n=10), 0)
    assert plan_optimal(scene).proven_optimal is True
    starved = plan_optimal(scene, OptimalOptions(max_expansions=1))
    assert starved.proven_optimal is False
    assert starved.to_json_dict()["proven_optimal"] is False
    assert plan(scene, "vfh").proven_optimal is None
    assert "proven_optimal" not in plan(scene, "vfh").to_json_dict()


def test_bench_records_carry_proven_optimal_for_optimal_only(tmp_path: Path) -> None:
    from tamp.bench.job import Job, run_job

    assert run_job(Job(6, 0, "optimal", "planar"))["proven_optimal"] is True
    assert run_job(Job(6, 0, "vfh", "planar"))["proven_optimal"] is None


def test_help_names_every_command_in_full_and_explains_the_plan_columns() -> None:
    top = CliRunner().invoke(main, ["--help"]).output
    commands = top.split("Commands:")[1]
    assert "..." not in commands
    assert {"bench", "demo", "gen", "plan", "report", "run", "show"} <= set(commands.split())
    plan_help = CliRunner().invoke(main, ["plan", "--help"]).output
    for column in ("theta", "for", "blockers", "approach"):
        assert f"  {column}" in plan_help
    assert ".png, .svg or .pdf" in CliRunner().invoke(main, ["show", "--help"]).output
    run_help = CliRunner().invoke(main, ["run", "--help"]).output
    assert "Episode seed" in run_help and "Task-layer method" in run_help


def test_verbose_is_accepted_after_the_subcommand_too() -> None:
    after = run("gen", "--n", "3", "--seed", "1", "--verbose")
    before = run("--verbose", "gen", "--n", "3", "--seed", "1")
    assert after.returncode == before.returncode == 0, after.stderr
    assert after.stdout == before.stdout


def test_gen_takes_fifty_objects_in_a_larger_area() -> None:
    refused = CliRunner().invoke(main, ["gen", "--n", "50", "--seed", "0"])
    assert refused.exit_code == 2 and "--area W D" in refused.stderr
    result = CliRunner().invoke(main, ["gen", "--n", "50", "--seed", "0", "--area", "1.2",
                                       "1.2"])
    assert result.exit_code == 0, result.output
    scene = Scene.from_json(result.stdout)
    assert len(scene.objects) == 50 and scene.shelf.depth == 1.2


def _push_step(reason: str, recoveries: tuple = ()) -> object:
    from tamp.executor.actions import ActionKind
    from tamp.executor.result import Step

    return Step(kind=ActionKind.PUSH, object="o7", is_target=False, approach_deg=100.0,
                planned_deg=100.0, planner="rrt", plan_time_s=0.5, duration_s=12.0,
                placed_at=None, recoveries=recoveries, pushed=("o7",), push_distance=0.03,
                reason=reason)


def test_a_push_chosen_to_save_time_is_printed_as_its_reason_not_as_a_recovery() -> None:
    from tamp.cli import _step_lines

    why = "saves robot time over the planned pick (push 9.0 s planned against 1 pick(s) of 20.0 s)"
    lines = _step_lines(3, _push_step(why)).splitlines()
    assert lines[0].startswith("  step 3: push o7")
    assert lines[1:] == [f"      reason: {why}"]
    assert "recovery" not in "\n".join(lines)


def test_a_push_refused_before_the_one_made_is_a_recovery_naming_the_object_it_would_push(
        ) -> None:
    from tamp.cli import _step_lines
    from tamp.executor.actions import Recovery, RecoveryKind

    refused = Recovery(RecoveryKind.PUSH, "o3", "the rollout tipped o4")
    lines = _step_lines(1, _push_step("no order of grasps", (refused,))).splitlines()
    assert lines[1:] == ["      reason: no order of grasps",
                         "      recovery push (o3): the rollout tipped o4"]


def test_library_warnings_have_the_commands_one_format(tmp_path: Path) -> None:
    import os

    env = {**os.environ, "TAMP_ROBOTS_DIR": str(tmp_path / "no-robots-here")}
    scene = SCENES_DIR / "single.json"
    result = subprocess.run([sys.executable, "-m", "tamp.cli", "plan", str(scene)],
                            capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert lines[0].startswith(f"tamp: warning: robot folder {tmp_path / 'no-robots-here'} "
                               "does not exist"), result.stderr
    assert all(line.startswith("tamp: ") for line in lines), result.stderr
    assert lines[-1] == f"tamp: {scene}: robot.model: unknown robot 'jaco6'; known robots: panda"


# ------------------------------------------------------------ one hand everywhere
def test_plan_show_run_and_demo_default_to_the_same_hand() -> None:
    from tamp.core.hand import EPISODE_HAND

    for command in ("plan", "show", "run", "demo"):
        option = next(p for p in main.commands[command].params if p.name == "hand")
        assert option.default == EPISODE_HAND.value == "robot", command


def test_plan_show_and_run_give_the_same_first_plan(tmp_path: Path) -> None:
    scene = tmp_path / "s.json"
    assert CliRunner().invoke(main, ["gen", "--n", "10", "--seed", "3", "-o",
                                     str(scene)]).exit_code == 0
    planned = CliRunner().invoke(main, ["plan", str(scene), "--json"])
    assert planned.exit_code == 0, planned.output
    first = json.loads(planned.output)["relocations"]
    assert first == ["o2", "o7", "o3"]  # the disc hand's plan was [o2, o3, o5]
    shown = CliRunner().invoke(main, ["show", str(scene), "-o", str(tmp_path / "s.png")])
    assert shown.exit_code == 0, shown.output
    assert f"robot hand: relocate {', '.join(first)}, then o0" in shown.output
    proc = run("run", str(scene), "--kinematic", "--json")
    assert json.loads(proc.stdout)["initial_plan"] == first, proc.stderr
    disc = CliRunner().invoke(main, ["plan", str(scene), "--json", "--hand", "disc"])
    assert json.loads(disc.output)["relocations"] == ["o2", "o3", "o5"]


def test_the_demo_plans_as_run_and_plan_do(monkeypatch, tmp_path: Path) -> None:
    import tamp.executor.episode as episode
    from tamp.executor.hand import hand_for
    from tamp.paths import DEFAULT_SCENE

    seen = {}

    class Stop(Exception):
        pass

    def record(scene, options, **kwargs):
        seen.update(scene=scene, options=options, label=kwargs["label"])
        raise Stop

    monkeypatch.setattr(episode, "run_episode", record)
    result = CliRunner().invoke(main, ["demo", "--kinematic", "--out", str(tmp_path)])
    assert isinstance(result.exception, Stop)
    assert "planning scenes/default.json with vfh" in result.output
    assert seen["label"] == "scenes/default.json"
    options = seen["options"]
    assert options.plan_hand == "robot"
    planned = CliRunner().invoke(main, ["plan", str(DEFAULT_SCENE), "--json"])
    hand = hand_for(options.plan_hand, seen["scene"])
    assert plan(seen["scene"], options.method, hand=hand).relocations == tuple(
        json.loads(planned.output)["relocations"])


def test_show_with_the_disc_builds_no_robot_hand(monkeypatch, tmp_path: Path) -> None:
    import tamp.cli as cli

    def refuse(*args, **kwargs):
        raise AssertionError("the disc needs no robot hand nor push order")

    monkeypatch.setattr(cli, "_first_push", refuse)
    monkeypatch.setattr("tamp.executor.hand.robot_hand", refuse)
    result = CliRunner().invoke(main, ["show", str(SCENES_DIR / "fig6a-no-free-direction.json"),
                                       "--hand", "disc", "-o", str(tmp_path / "f.png")])
    assert result.exit_code == 0, result.output
