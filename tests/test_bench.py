"""Batch evaluation: records are appended as they finish, a rerun resumes, reports are pure."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from tamp.bench.job import TIMING_FIELDS, Job, run_job
from tamp.bench.report import write_reports
from tamp.bench.runner import read_records, run_batch
from tamp.cli import main

METHODS = ("vfh", "baseline", "gaussian", "optimal")


def jobs(seeds: range, n_values=(4, 8)) -> list[Job]:
    return [Job(n, s, m, "planar") for n in n_values for s in seeds for m in METHODS]


def run(out: Path, batch: list[Job]) -> list[dict]:
    return list(run_batch(batch, out, workers=1, progress=False))


def without_timing(records: list[dict]) -> list[dict]:
    return sorted(({k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in records),
                  key=lambda r: r["key"])


def test_every_record_is_flat_and_complete(tmp_path: Path) -> None:
    out = tmp_path / "episodes.jsonl"
    records = run(out, jobs(range(3)))
    assert len(records) == len(read_records(out)) == 24
    for r in records:
        assert {"scene", "n", "seed", "method", "mode", "budget", "success", "relocations",
                "execution_time_s", "planning_time_s", "failure_reason", "versions"} <= set(r)
        assert set(r["versions"]) == {"vfh-tamp", "pybullet", "ompl", "numpy"}
        assert all(not isinstance(v, dict) for k, v in r.items() if k != "versions")


def test_a_rerun_resumes_without_duplicating_or_losing_an_episode(tmp_path: Path) -> None:
    out = tmp_path / "episodes.jsonl"
    full = jobs(range(6))
    run(out, full[:10])
    # A writer killed mid-line leaves a torn last line behind.
    with out.open("a") as fh:
        fh.write('{"key": "gen-n4-s5|vfh|pla')
    second = run(out, full)
    assert len(second) == len(full) - 10
    keys = [r["key"] for r in read_records(out)]
    assert sorted(keys) == sorted(j.key for j in full)
    assert run(out, full) == [], "a finished batch has nothing left to do"


def test_the_same_seeds_give_the_same_records_apart_from_timing(tmp_path: Path) -> None:
    a = run(tmp_path / "a.jsonl", jobs(range(4)))
    b = run(tmp_path / "b.jsonl", jobs(range(4)))
    assert without_timing(a) == without_timing(b)


def test_a_failing_episode_is_recorded_not_dropped() -> None:
    # 600 cylinders cannot fit in the paper's 0.5 m x 0.5 m area: the generator refuses.
    record = run_job(Job(600, 0, "vfh", "planar"))
    assert record["success"] is False
    assert record["failure_reason"].startswith("exception: SceneError")
    assert record["key"] == "gen-n600-s0|vfh|planar"


def test_the_report_is_reproduced_exactly_from_the_jsonl(tmp_path: Path) -> None:
    run(tmp_path / "episodes.jsonl", jobs(range(5)))
    md, table = write_reports(tmp_path)
    first = md.read_text(), table.read_text()
    md.unlink()
    table.unlink()
    result = CliRunner().invoke(main, ["report", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (md.read_text(), table.read_text()) == first
    assert "vfh (paper)" in first[0] and "improvement" in first[0]
    rows = first[1].splitlines()
    assert rows[0].startswith("mode,method,n,episodes,success_rate")
    assert len(rows) == 1 + 2 * len(METHODS)
    for suffix in ("png", "svg"):  # the paper's Fig. 7 style bar charts
        assert (tmp_path / f"fig_relocations_planar.{suffix}").stat().st_size > 5_000


def test_bench_command_runs_the_very_same_instances_for_every_method(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["bench", "--n", "6", "--seed-range", "10:13",
                                       "--out", str(tmp_path), "--workers", "1"])
    assert result.exit_code == 0, result.output
    records = read_records(tmp_path / "episodes.jsonl")
    by_method = {m: sorted(r["scene"] for r in records if r["method"] == m) for m in METHODS}
    assert all(scenes == ["gen-n6-s10", "gen-n6-s11", "gen-n6-s12"]
               for scenes in by_method.values())
    summary = json.dumps(sorted(r["key"] for r in records))
    assert "optimal" in summary


def test_list_options_take_several_values_after_one_flag_or_the_flag_repeated(
        tmp_path: Path) -> None:
    def keys(*args: str) -> list[str]:
        out = tmp_path / "-".join(args).replace("-", "")
        result = CliRunner().invoke(main, ["bench", *args, "--seeds", "1", "--out", str(out),
                                           "--workers", "1"])
        assert result.exit_code == 0, result.output
        return sorted(r["key"] for r in read_records(out / "episodes.jsonl"))

    spaced = keys("--n", "4", "6", "--methods", "vfh", "baseline")
    assert spaced == keys("--n", "4", "--n", "6", "--methods", "vfh", "--methods", "baseline")
    assert spaced == sorted(f"gen-n{n}-s0|{m}|planar" for n in (4, 6) for m in ("vfh",
                                                                                "baseline"))
    missing = CliRunner().invoke(main, ["bench", "--out", str(tmp_path), "--n"])
    assert missing.exit_code == 2 and "requires an argument" in missing.output


def test_a_bad_seed_range_is_a_one_line_error(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["bench", "--seed-range", "5:2", "--out",
                                       str(tmp_path)])
    assert result.exit_code == 2
    assert "B must be larger than A" in result.output


def test_a_killed_bench_resumes_where_it_stopped(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "episodes.jsonl"
    args = [sys.executable, "-m", "tamp.cli", "bench", "--n", "6", "--seed-range", "0:1000",
            "--out", str(tmp_path), "--workers", "2"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(read_records(out)) < 200:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole worker pool, mid-way
    proc.wait()
    before = len(read_records(out))
    assert 200 <= before < 4000, "killed mid-way"
    resumed = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    keys = [r["key"] for r in read_records(out)]
    assert len(keys) == len(set(keys)) == 4000


def test_every_record_names_the_gaussian_threshold_it_used(tmp_path: Path) -> None:
    from tamp.task.gaussian import TUNED_THRESHOLD

    records = run(tmp_path / "episodes.jsonl", jobs(range(2)))
    for r in records:
        expected = TUNED_THRESHOLD if r["method"] == "gaussian" else None
        assert r["gaussian_threshold"] == expected, r["key"]
    crashed = run_job(Job(600, 0, "gaussian", "planar"))
    assert crashed["gaussian_threshold"] == TUNED_THRESHOLD


# ------------------------------------------------------------------ --scenes DIR
@pytest.fixture
def scene_dir(tmp_path: Path) -> Path:
    """Three scene files (not written in name order) and a file that is not a scene."""
    from tamp.generator import GeneratorOptions, generate

    folder = tmp_path / "scenes"
    folder.mkdir()
    for name, n, seed in (("shelf-b", 6, 1), ("shelf-a", 4, 2), ("shelf-c", 8, 3)):
        generate(GeneratorOptions(n=n), seed).save(folder / f"{name}.json")
    (folder / "notes.txt").write_text("not a scene")
    return folder


def bench_scenes(scene_dir: Path, out: Path, *extra: str):
    return CliRunner().invoke(main, ["bench", "--scenes", str(scene_dir), "--out", str(out),
                                     "--workers", "1", *extra])


def test_scenes_runs_every_method_on_every_scene_file_in_name_order(scene_dir: Path,
                                                                     tmp_path: Path) -> None:
    from tamp.scenario import load_scene
    from tamp.task.methods import plan

    out = tmp_path / "out"
    result = bench_scenes(scene_dir, out, "--seeds", "2")
    assert result.exit_code == 0, result.output
    records = read_records(out / "episodes.jsonl")
    assert len(records) == 3 * 2 * len(METHODS)
    assert [r["scene"] for r in records[::2 * len(METHODS)]] == ["shelf-a", "shelf-b", "shelf-c"]
    assert len({r["key"] for r in records}) == len(records)
    for r in records:
        scene = load_scene(scene_dir / f"{r['scene']}.json")
        assert r["n"] == len(scene.objects) and r["seed"] in (0, 1)
        expected = plan(scene, r["method"]).relocations
        assert r["relocations"] == (None if expected is None else len(expected))
    again = bench_scenes(scene_dir, out, "--seeds", "2")
    assert again.exit_code == 0 and again.stdout.startswith("0 new episodes"), again.output


def test_scenes_default_to_one_episode_per_file_and_resume_by_content(scene_dir: Path,
                                                                      tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert bench_scenes(scene_dir, out, "--methods", "vfh").exit_code == 0
    records = read_records(out / "episodes.jsonl")
    assert [(r["scene"], r["seed"]) for r in records] == [("shelf-a", 0), ("shelf-b", 0),
                                                           ("shelf-c", 0)]
    # Renaming the folder keeps the keys; editing a scene makes it a new instance.
    moved = scene_dir.rename(tmp_path / "elsewhere")
    assert bench_scenes(moved, out, "--methods", "vfh").stdout.startswith("0 new episodes")
    edited = json.loads((moved / "shelf-b.json").read_text())
    edited["name"] = "shelf-b-edited"
    (moved / "shelf-b.json").write_text(json.dumps(edited))
    result = bench_scenes(moved, out, "--methods", "vfh")
    assert result.stdout.startswith("1 new episodes"), result.output
    assert read_records(out / "episodes.jsonl")[-1]["scene"] == "shelf-b"


@pytest.mark.parametrize(("setup", "extra", "message"), [
    ("bad-json", (), "bad.json: malformed JSON"),
    ("bad-scene", (), "bad.json: "),
    ("empty", (), "no *.json scene files"),
    ("missing", (), "not a directory"),
    ("ok", ("--n", "4"), "--n and --scenes exclude each other"),
])
def test_a_bad_scenes_folder_is_a_one_line_error_before_anything_runs(
        scene_dir: Path, tmp_path: Path, setup: str, extra: tuple[str, ...],
        message: str) -> None:
    folder = scene_dir
    if setup == "bad-json":
        (folder / "bad.json").write_text('{"target": "o1", "objects": [')
    elif setup == "bad-scene":
        (folder / "bad.json").write_text('{"target": "o1", "objects": []}')
    elif setup == "empty":
        folder = tmp_path / "empty"
        folder.mkdir()
    elif setup == "missing":
        folder = tmp_path / "missing"
    out = tmp_path / "out"
    result = bench_scenes(folder, out, *extra)
    assert result.exit_code == 2
    assert result.stderr.startswith("tamp: ") and result.stderr.count("\n") == 1, result.output
    assert message in result.stderr and not result.stdout
    assert not (out / "episodes.jsonl").exists(), "nothing ran"


def test_a_scene_file_job_carries_its_object_count(scene_dir: Path) -> None:
    from tamp.bench.job import SceneFile

    scene_file = SceneFile.load(scene_dir / "shelf-a.json")
    job = Job.from_file(scene_file, 3, "vfh", "planar")
    assert (job.n, job.scene_name) == (4, "shelf-a")
    assert job.key == f"shelf-a#{scene_file.digest}-s3|vfh|planar"
    with pytest.raises(ValueError, match="object count"):
        Job(5, 3, "vfh", "planar", scene_file=scene_file)


def test_an_episode_process_of_its_own_hands_back_the_local_record() -> None:
    from tamp.bench import process

    planar = Job(6, 3, "gaussian", "planar")
    assert without_timing([process.run_in_subprocess(planar)]) == without_timing(
        [run_job(planar)])
    job = Job(6, 3, "gaussian", "kinematic")
    original = process.CHILD_ARGS
    try:  # a process that dies is an exception for run_batch to record, not a hang
        process.CHILD_ARGS = ("-c", "import os, signal; os.kill(os.getpid(), 9)")
        with pytest.raises(process.EpisodeProcessDied, match="signal 9"):
            process.run_in_subprocess(job)
        process.CHILD_ARGS = ("-c", "import sys; sys.exit('out of memory')")
        with pytest.raises(process.EpisodeProcessDied, match="exit code 1 .*: out of memory"):
            process.run_in_subprocess(job)
    finally:
        process.CHILD_ARGS = original


#: An episode process that dies on seed 1 and runs every other job in planar mode (fast).
_DIES_ON_SEED_1 = (
    "import os, pickle, sys\n"
    "from dataclasses import replace\n"
    "from tamp.bench.job import run_job\n"
    "job = pickle.load(sys.stdin.buffer)\n"
    "if job.seed == 1:\n"
    "    os.kill(os.getpid(), 9)\n"
    "pickle.dump(run_job(replace(job, mode='planar')), sys.stdout.buffer)\n")


def test_an_episode_process_that_dies_fails_its_own_episode_only(tmp_path: Path,
                                                                  monkeypatch) -> None:
    from tamp.bench import process

    monkeypatch.setattr(process, "CHILD_ARGS", ("-c", _DIES_ON_SEED_1))
    out = tmp_path / "episodes.jsonl"
    episodes = [Job(6, seed, "vfh", "kinematic") for seed in range(4)]
    records = {r["seed"]: r for r in run_batch(episodes, out, workers=2, progress=False)}
    assert sorted(records) == [0, 1, 2, 3]
    assert records[1]["success"] is False
    assert "EpisodeProcessDied" in records[1]["failure_reason"]
    assert all("EpisodeProcessDied" not in (records[s]["failure_reason"] or "")
               for s in (0, 2, 3))


def test_the_paired_improvement_compares_only_instances_both_methods_solved() -> None:
    from tamp.bench.report import markdown

    def record(scene: str, method: str, success: bool, relocations: int) -> dict:
        return {"key": f"{scene}|{method}|kinematic", "scene": scene, "n": 6, "seed": 0,
                "method": method, "mode": "kinematic", "success": success,
                "relocations": relocations, "execution_time_s": 10.0 * relocations,
                "planning_time_s": 1.0}

    records = [record("a", "vfh", True, 1), record("a", "baseline", True, 2),
               # vfh alone solves a hard instance with many relocations: the table's means
               # penalise it for that, the paired figure does not see it.
               record("b", "vfh", True, 9), record("b", "baseline", False, 0)]
    improvement = markdown(records).split("## vfh's improvement")[1]
    line = next(row for row in improvement.splitlines() if row.startswith("| baseline |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1] == "-150 %"  # means: vfh 5.0 against baseline 2.0
    assert cells[3] == "50 % (1)"  # paired on instance a: 1 against 2
    assert cells[4] == "50 % (1)"


def test_records_say_who_chose_each_move(tmp_path: Path) -> None:
    from tamp.executor.actions import RecoveryKind

    planar = run_job(Job(6, 3, "vfh", "planar"))
    assert planar["picks"] == planar["relocations"] + 1
    assert planar["picks_substituted"] == 0 and planar["recoveries"] == 0
    episode = run_job(Job(4, 0, "vfh", "kinematic"))
    assert episode["success"], episode["failure_reason"]
    assert episode["picks"] == episode["relocations"] + 1
    columns = {f"recovery_{kind.value}" for kind in RecoveryKind}
    assert columns <= set(episode) and columns <= set(planar)
    assert episode["recoveries"] == sum(episode[c] for c in columns)
    assert all(isinstance(episode[c], int) for c in columns)


def test_the_report_shows_the_share_of_substituted_picks() -> None:
    from tamp.bench.report import markdown

    def record(seed: int, picks: int, substituted: int) -> dict:
        return {"key": f"s{seed}|vfh|kinematic", "scene": f"s{seed}", "n": 6, "seed": seed,
                "method": "vfh", "mode": "kinematic", "success": True, "relocations": picks - 1,
                "execution_time_s": 10.0, "planning_time_s": 1.0, "picks": picks,
                "picks_substituted": substituted}

    table = markdown([record(0, 3, 1), record(1, 5, 0)]).split("## Picks substituted")[1]
    row = next(line for line in table.splitlines() if line.startswith("| vfh |"))
    assert row == "| vfh | 12 % (8) |"  # 1 of 8 picks
    # older records without the count leave the cell empty rather than claiming 0 %
    old = record(2, 3, 0)
    del old["picks"], old["picks_substituted"]
    table = markdown([old]).split("## Picks substituted")[1]
    assert "| vfh | - |" in table
