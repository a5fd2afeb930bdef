"""OMPL's benchmark log format: what ``ompl_benchmark_statistics`` turns into the database that
Planner Arena (``plannerarena``) reads.

The logs come from real adapter queries on the 2-D toy world (a wall with one gap; the goal
also enclosed, so some searches run out of checks), one experiment per query set and planner.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tamp.bench.ompl_log import STATUS_OF_REASON, Experiment, Run, log_text, write_log
from tamp.motion.ompl_adapter import (
    REASONS,
    MotionOptions,
    ompl_class_name,
    plan_motion,
    planner_status_names,
)

PLANNERS = ("rrt", "rrtconnect")


def wall(q: np.ndarray) -> bool:
    return not (0.45 <= q[0] <= 0.55) or (0.155 <= q[1] <= 0.245)


def enclosed(q: np.ndarray) -> bool:
    ring = (0.7 <= q[0] <= 0.9 and 0.7 <= q[1] <= 0.9) and not (
        0.75 <= q[0] <= 0.85 and 0.75 <= q[1] <= 0.85)
    return wall(q) and not ring


QUERY_SETS = {"toy-wall": wall, "toy-enclosed": enclosed}
GOALS = ((0.8, 0.8), (0.9, 0.3), (0.8, 0.78))


def queries(planner: str, is_valid) -> list[Run]:
    options = MotionOptions(planner=planner, max_checks=2000)
    runs = []
    for goal in GOALS:
        r = plan_motion([0.2, 0.8], goal, is_valid, np.zeros(2), np.ones(2), options)
        length = segments = None
        if r.success:
            path = np.array(r.path)
            length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
            segments = len(path) - 1
        runs.append(Run(r.plan_time_s, r.reason, r.n_checks, length, segments))
    return runs


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> tuple[Path, dict]:
    folder = tmp_path_factory.mktemp("logs")
    written = {}
    for name, is_valid in QUERY_SETS.items():
        for planner in PLANNERS:
            runs = queries(planner, is_valid)
            experiment = Experiment(
                name=name, planner=f"geometric_{ompl_class_name(planner)}", runs=tuple(runs),
                seed=1, setup="2-D toy\nstart (0.2, 0.8)\n", settings={"budget": "count"},
                parameters={"max_checks": 2000}, total_s=sum(r.time_s for r in runs))
            write_log(folder / f"{name}-{planner}.log", experiment, planner_status_names())
            written[(name, planner)] = runs
    return folder, written


def test_planner_arena_reads_the_logs_through_ompl_benchmark_statistics(logs) -> None:
    from plannerarena.database import load_database

    folder, written = logs
    db = folder / "benchmark.db"
    files = sorted(str(p) for p in folder.glob("*.log"))
    # OMPL's own converter, as installed with the ompl wheel (the ompl_benchmark_statistics
    # command)
    proc = subprocess.run([sys.executable, "-m", "ompl.ompl_benchmark_statistics", "-d",
                           str(db), *files], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = load_database(db)
    assert sorted(data["problem_names"]) == sorted(QUERY_SETS)
    assert len(data["experiments"]) == len(QUERY_SETS) * len(PLANNERS)
    runs = data["runs"]
    assert sorted(set(runs["planner"].cast(str).to_list())) == ["RRT", "RRTConnect"]
    assert {"time", "solved", "status", "collision checks", "solution length"} <= set(
        data["attributes"])
    for (name, planner), expected in written.items():
        rows = runs.filter((runs["experiment"] == name)
                           & (runs["planner"].cast(str) == ompl_class_name(planner)))
        assert rows["collision checks"].to_list() == [r.checks for r in expected]
        assert rows["solved"].to_list() == [int(r.reason == "ok") for r in expected]
    statuses = planner_status_names()
    exhausted = runs.filter(runs["experiment"] == "toy-enclosed")["status"].to_list()
    assert statuses[exhausted[0]] == "Timeout"
    assert data["parameters"] == ["max checks"]  # Planner Arena shows "_" as a space


def test_the_log_follows_the_grammar_line_by_line(logs) -> None:
    folder, written = logs
    lines = (folder / "toy-wall-rrt.log").read_text().splitlines()
    assert lines[0] == "OMPL version 0.0.0"
    assert lines[1] == "Experiment toy-wall"
    assert lines[2:4] == ["1 experiment properties", "max_checks REAL = 2000.0"]
    assert lines[4].startswith("Running on ") and lines[5].startswith("Starting at ")
    assert lines[6:9] == ["<<<|", "2-D toy", "start (0.2, 0.8)"]
    start = lines.index("1 is the random seed")
    assert lines[start + 1:start + 5] == ["inf seconds per run", "inf MB per run",
                                          "3 runs per planner", lines[start + 4]]
    assert lines[start + 5] == "1 enum type"
    assert lines[start + 6] == "|".join(["status", *planner_status_names()])
    assert lines[start + 7:start + 9] == ["1 planners", "geometric_RRT"]
    runs = lines[lines.index("3 runs") + 1:-1]
    assert len(runs) == 3 and all(r.endswith("; ") and r.count("; ") == 8 for r in runs)
    assert lines[-1] == "."


def test_every_adapter_reason_has_an_ompl_status() -> None:
    assert set(STATUS_OF_REASON) == set(REASONS)
    names = planner_status_names()
    assert names[STATUS_OF_REASON["ok"]] == "Exact solution"
    assert names[STATUS_OF_REASON["timeout"]] == "Timeout"


@pytest.mark.parametrize(("field", "value", "message"), [
    ("name", "two words", "one word"),
    ("planner", "", "one word"),
    ("parameters", {"max checks": 1.0}, "letters, digits and underscores"),
    ("runs", (Run(0.1, "exploded", 3),), "unknown adapter reasons"),
])
def test_what_the_parser_cannot_read_is_refused(field, value, message) -> None:
    fields = {"name": "toy", "planner": "geometric_RRT", "runs": (), "seed": 1, "setup": "x"}
    fields[field] = value
    with pytest.raises(ValueError, match=message):
        Experiment(**fields)


def test_a_setup_that_would_end_the_block_early_is_refused() -> None:
    experiment = Experiment(name="toy", planner="geometric_RRT", runs=(), seed=1,
                            setup="a\n|>>>\n")
    with pytest.raises(ValueError, match=r"\|>>>"):
        log_text(experiment, planner_status_names())
    assert math.isinf(experiment.time_limit_s)


def test_the_motion_benchmark_names_one_experiment_per_query_set_and_planner(load_script):
    from dataclasses import replace

    from tamp.executor.arm import ARM_MOTION
    from tamp.generator import GeneratorOptions, generate

    bench_motion = load_script("bench_motion")
    scene = generate(GeneratorOptions(n=6), 1)
    runs = [Run(0.02, "ok", 900, 2.5, 3, 6.1), Run(0.9, "timeout", 40_012)]
    count = bench_motion.experiment("deep", "rrt", scene, ARM_MOTION, runs, 1, 1.0)
    assert (count.name, count.planner) == (f"{scene.name}-deep", "geometric_RRT")
    assert math.isinf(count.time_limit_s) and count.settings["budget"] == "count"
    assert count.settings["max checks"] == str(ARM_MOTION.max_checks)
    wall = bench_motion.experiment("deep", "kpiece", scene, replace(ARM_MOTION, budget="wall"),
                                   runs, 1, 1.0)
    assert wall.planner == "geometric_KPIECE1" and wall.time_limit_s == ARM_MOTION.time_limit_s
    text = log_text(count, planner_status_names())
    assert text.count("\nExperiment ") == 1 and text.startswith("OMPL version ")
    assert "\n2 runs\n0.02; 1; 6; 1; 900; 2.5; 3; 6.1; \n0.9; 0; 4; ; 40012; ; ; ; \n.\n" in text
