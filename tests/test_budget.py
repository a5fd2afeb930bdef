"""The deterministic budget: searches stop on a count of checks, so a seed is the same run at
any load; ``--budget wall`` keeps wall-clock budgets; every record names its budget.

Loaded runs keep both cores busy with CPU-bound processes of their own (started and ended by
the test). OMPL seeds once per process, so every run is a process of its own.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner

from tamp.bench.job import Job, run_job
from tamp.cli import main
from tamp.generator import GeneratorOptions, generate
from tamp.motion.ompl_adapter import (
    BUDGETS,
    WALL_ONLY_PLANNERS,
    MotionOptions,
    available_planners,
    plan_motion,
)

#: CPU-bound processes that keep the two cores busy (more than cores: the runs get less CPU).
BUSY_PROCESSES = 3


@contextlib.contextmanager
def busy_cores() -> Iterator[None]:
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
             for _ in range(BUSY_PROCESSES)]
    try:
        yield
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait()


def enclosed_goal(q: np.ndarray) -> bool:
    """A wall x in [0.45, 0.55] with a gap, and a closed ring around the goal (0.8, 0.8)."""
    wall = 0.45 <= q[0] <= 0.55 and not 0.15 <= q[1] <= 0.25
    ring = (0.7 <= q[0] <= 0.9 and 0.7 <= q[1] <= 0.9) and not (
        0.75 <= q[0] <= 0.85 and 0.75 <= q[1] <= 0.85)
    return not (wall or ring)


# --- the adapter -------------------------------------------------------------------------------


def test_the_count_budget_is_the_default_and_wall_is_the_alternative() -> None:
    assert MotionOptions().budget == "count"
    assert BUDGETS == ("count", "wall")
    with pytest.raises(ValueError, match="budget"):
        MotionOptions(budget="cpu")


@pytest.mark.parametrize("planner", sorted(WALL_ONLY_PLANNERS))
def test_planners_that_cannot_stop_on_a_count_are_refused_with_the_way_out(planner) -> None:
    with pytest.raises(ValueError, match=f"planner {planner} cannot stop on a count.*"
                                         "--budget wall"):
        MotionOptions(planner=planner)
    assert MotionOptions(planner=planner, budget="wall").budget == "wall"


def test_the_count_budget_ignores_wall_time() -> None:
    # 3,000 checks take far longer than 1 ms: only the count stops this search
    options = MotionOptions(max_checks=3000, time_limit_s=0.001, retry_fine=False)
    result = plan_motion([0.2, 0.8], [0.8, 0.8], enclosed_goal, np.zeros(2), np.ones(2),
                         options)
    assert result.reason == "timeout"
    assert 3000 <= result.n_checks < 3100
    assert result.plan_time_s > 0.001


def test_the_wall_budget_stops_on_time_not_on_the_count() -> None:
    options = MotionOptions(budget="wall", max_checks=1, time_limit_s=0.2, retry_fine=False)
    result = plan_motion([0.2, 0.8], [0.8, 0.8], enclosed_goal, np.zeros(2), np.ones(2),
                         options)
    assert result.reason == "timeout"
    assert result.n_checks > 100
    assert result.plan_time_s >= 0.2


_SEARCHES = textwrap.dedent("""
    import json
    import numpy as np
    from tamp.motion.ompl_adapter import MotionOptions, plan_motion

    def wall(q):
        return not (0.45 <= q[0] <= 0.55) or (0.155 <= q[1] <= 0.245)

    def enclosed(q):
        ring = (0.7 <= q[0] <= 0.9 and 0.7 <= q[1] <= 0.9) and not (
            0.75 <= q[0] <= 0.85 and 0.75 <= q[1] <= 0.85)
        return wall(q) and not ring

    out = []
    for planner in {planners!r}:
        for is_valid, checks in ((wall, 20000), (enclosed, 1500)):
            options = MotionOptions(planner=planner, seed=97, max_checks=checks)
            r = plan_motion([0.2, 0.8], [0.8, 0.8], is_valid, np.zeros(2), np.ones(2), options)
            path = None if r.path is None else np.round(np.array(r.path), 12).tolist()
            out.append([planner, r.reason, r.n_checks, path])
    print(json.dumps(out))
""")


def test_every_count_planner_repeats_its_searches_exactly_on_busy_cores() -> None:
    planners = [p for p in available_planners() if p not in WALL_ONLY_PLANNERS]
    code = _SEARCHES.format(planners=planners)

    def searches() -> list:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)

    quiet = searches()
    with busy_cores():
        loaded = searches()
    assert loaded == quiet
    assert {r[1] for r in quiet} >= {"ok", "timeout"}, "both solved and exhausted searches"


# --- episodes ----------------------------------------------------------------------------------

#: Timing fields of ``tamp run --json``: wall time, which no budget fixes.
EPISODE_TIMINGS = ("planning_time_s", "plan_time_s")


def without_timings(record: dict) -> dict:
    record = {k: v for k, v in record.items() if k not in EPISODE_TIMINGS}
    record["steps"] = [{k: v for k, v in s.items() if k not in EPISODE_TIMINGS}
                       for s in record["steps"]]
    return record


def run_episode_process(scene: Path, seed: int, *extra: str) -> dict:
    proc = subprocess.run([sys.executable, "-P", "-m", "tamp.cli", "run", str(scene),
                           "--kinematic", "--json", "--seed", str(seed), *extra],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode in (0, 1), proc.stderr
    return json.loads(proc.stdout)


def test_the_same_episodes_on_busy_cores_are_identical_apart_from_timings(tmp_path) -> None:
    episodes = []
    for seed in (0, 3):
        path = tmp_path / f"n6-s{seed}.json"
        generate(GeneratorOptions(n=6), seed).save(path)
        episodes.append((path, seed))
    quiet = [run_episode_process(path, seed) for path, seed in episodes]
    with busy_cores():
        loaded = [run_episode_process(path, seed) for path, seed in episodes]
    assert [without_timings(r) for r in loaded] == [without_timings(r) for r in quiet]
    assert all(r["budget"] == "count" for r in quiet)
    assert sum(len(r["steps"]) for r in quiet) >= 4, "episodes with several picks"


# --- the command line and the records ----------------------------------------------------------


def test_a_wall_only_planner_under_the_count_budget_is_a_one_line_error(tmp_path) -> None:
    scene = tmp_path / "scene.json"
    generate(GeneratorOptions(n=4), 0).save(scene)
    result = CliRunner().invoke(main, ["run", str(scene), "--planner", "prm", "--kinematic"])
    assert result.exit_code == 2
    assert result.stderr.startswith("tamp: planner prm cannot stop on a count")
    assert "--budget wall" in result.stderr and result.stderr.count("\n") == 1


def test_a_time_limit_needs_the_wall_budget(tmp_path) -> None:
    scene = tmp_path / "scene.json"
    generate(GeneratorOptions(n=4), 0).save(scene)
    result = CliRunner().invoke(main, ["run", str(scene), "--time-limit", "3"])
    assert result.exit_code == 2
    assert result.stderr == "tamp: --time-limit is a wall-clock budget: it needs --budget wall\n"


def test_bench_records_name_their_budget_and_the_budgets_never_share_a_key() -> None:
    count, wall = Job(6, 1, "vfh", "kinematic"), Job(6, 1, "vfh", "kinematic", budget="wall")
    assert count.key == "gen-n6-s1|vfh|kinematic"
    assert wall.key == "gen-n6-s1|vfh|kinematic|wall"
    assert Job(6, 1, "vfh", "planar", budget="wall").key == "gen-n6-s1|vfh|planar"
    assert run_job(Job(4, 0, "vfh", "planar"))["budget"] is None, "planar plans no motion"
    with pytest.raises(ValueError, match="budget"):
        Job(6, 1, "vfh", "kinematic", budget="cpu")


def test_an_episode_job_runs_with_its_budget_and_records_it(monkeypatch) -> None:
    import tamp.executor.episode as episode

    seen = []

    def fake_episode(scene, options):  # the episode itself is tested above
        seen.append(options.motion.motion)
        return SimpleNamespace(success=True, failure_reason=None, relocations=("o1",),
                               execution_time_s=1.0, robot_time_bound_s=0.5,
                               staging_bearing_deg=270.0,
                               planning_time_s=0.1, disturbed=(),
                               picks=2, picks_substituted=0, recovery_counts={}, slides=0,
                               pushes=0, push_errors=(), pulls=0, pull_errors=())

    monkeypatch.setattr(episode, "run_episode", fake_episode)
    for budget in BUDGETS:
        record = run_job(Job(4, 1, "vfh", "kinematic", budget=budget))
        assert record["budget"] == budget and record["success"] is True, record
        assert seen[-1].budget == budget
        assert seen[-1].resolution == 0.04, "the arm's other settings are kept"
