"""An interrupted or damaged bench loses nothing: Ctrl-C, SIGKILL, concurrent writers, bad lines.

Episodes here run in processes of their own, as always, but the process body is a stand-in
(:data:`FAKE_CHILD`): it notes when it starts, sleeps, and hands back the planar record of its
job under the job's own key, so the runner's process handling is tested in seconds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from click.testing import CliRunner

from tamp.bench.job import Job
from tamp.bench.records import load_records
from tamp.bench.report import write_reports
from tamp.bench.runner import read_records, run_batch
from tamp.cli import main

#: An episode process: appends "time pid key" to $STARTED (the time it was launched, read before
#: its imports), sleeps $SLEEP s, returns a record.
FAKE_CHILD = textwrap.dedent("""
    import time
    launched = time.time()
    import os, pickle, sys
    from dataclasses import replace
    from tamp.bench.process import PARENT_ENV, die_with_parent
    from tamp.bench.job import run_job
    die_with_parent(int(os.environ[PARENT_ENV]))
    job = pickle.load(sys.stdin.buffer)
    with open(os.environ["STARTED"], "a") as fh:
        fh.write(f"{launched} {os.getpid()} {job.key}\\n")
    time.sleep(float(os.environ["SLEEP"]))
    record = run_job(replace(job, mode="planar"))
    record.update(key=job.key, mode=job.mode)
    pickle.dump(record, sys.stdout.buffer)
""")

#: The bench command line, run with the fake episode process.
BENCH = textwrap.dedent("""
    import sys
    from tamp.bench import process
    process.CHILD_ARGS = ("-c", {child!r})
    from tamp.cli import main
    main(["bench", "--mode", "kinematic", "--n", "4", "--seeds", "{seeds}", "--methods", "vfh",
          "--workers", "2", "--out", {out!r}])
""")


def start_bench(out: Path, started: Path, sleep: float, seeds: int) -> subprocess.Popen:
    env = {**os.environ, "STARTED": str(started), "SLEEP": str(sleep)}
    code = BENCH.format(child=FAKE_CHILD, seeds=seeds, out=str(out))
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def starts(started: Path) -> list[tuple[float, int, str]]:
    if not started.exists():
        return []
    rows = [line.split() for line in started.read_text().splitlines()]
    return [(float(t), int(pid), key) for t, pid, key in rows]


def wait_for(condition, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead for our purpose: it is only waiting for its parent to collect it.
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().split(")")[-1].split()[0] != "Z"


def test_ctrl_c_stops_launching_keeps_every_finished_record_and_a_rerun_completes(
        tmp_path: Path) -> None:
    out, started = tmp_path / "bench", tmp_path / "started.txt"
    proc = start_bench(out, started, sleep=1.0, seeds=8)
    wait_for(lambda: len(read_records(out / "episodes.jsonl")) >= 1)
    signalled = time.time()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("tamp: interrupted: ") and "run the same command again" in last
    kept = [r["key"] for r in read_records(out / "episodes.jsonl")]
    launched = starts(started)
    assert sorted(kept) == sorted(key for _, _, key in launched), "every started one recorded"
    assert all(t <= signalled + 0.5 for t, _, _ in launched), "nothing launched after Ctrl-C"
    assert f"{len(kept)} finished episodes kept" in last and len(kept) < 8

    again = start_bench(out, started, sleep=0.0, seeds=8)
    _, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    keys = [r["key"] for r in read_records(out / "episodes.jsonl")]
    assert len(keys) == len(set(keys)) == 8


def test_a_second_ctrl_c_ends_the_running_episodes_unrecorded(tmp_path: Path) -> None:
    out, started = tmp_path / "bench", tmp_path / "started.txt"
    proc = start_bench(out, started, sleep=60.0, seeds=4)
    wait_for(lambda: len(starts(started)) == 2)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    assert "0 finished episodes kept" in err.strip().splitlines()[-1]
    assert read_records(out / "episodes.jsonl") == []
    wait_for(lambda: not any(alive(pid) for _, pid, _ in starts(started)), timeout=5)


def test_episode_processes_die_with_a_sigkilled_bench(tmp_path: Path) -> None:
    out, started = tmp_path / "bench", tmp_path / "started.txt"
    proc = start_bench(out, started, sleep=60.0, seeds=4)
    wait_for(lambda: len(starts(started)) == 2)
    proc.kill()
    proc.communicate()
    wait_for(lambda: not any(alive(pid) for _, pid, _ in starts(started)), timeout=5)


def test_a_second_bench_on_the_same_out_is_refused_until_the_first_is_gone(
        tmp_path: Path) -> None:
    out = tmp_path / "bench"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom pathlib import Path\n"
         "from tamp.bench.lock import exclusive\n"
         f"with exclusive(Path({str(out / 'episodes.jsonl.lock')!r}), 'x'):\n"
         "    print('locked', flush=True)\n    time.sleep(60)\n"],
        stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    args = ["bench", "--n", "4", "--seeds", "2", "--methods", "vfh", "--workers", "1",
            "--out", str(out)]
    refused = CliRunner().invoke(main, args)
    assert refused.exit_code == 2, refused.output
    assert refused.stderr.splitlines() == [
        f"tamp: {out / 'episodes.jsonl'} is being written by another tamp bench (pid "
        f"{holder.pid}); wait for it to finish or use another --out"]
    assert not (out / "episodes.jsonl").exists()
    holder.kill()  # a dead holder leaves the lock file behind, but not the lock
    holder.wait()
    assert (out / "episodes.jsonl.lock").exists()
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert len(read_records(out / "episodes.jsonl")) == 2


def clean_batch(folder: Path) -> Path:
    folder.mkdir()
    out = folder / "episodes.jsonl"
    jobs = [Job(n, s, m, "planar") for n in (4, 6) for s in range(3) for m in ("vfh", "optimal")]
    list(run_batch(jobs, out, workers=1, progress=False))
    return out


#: Lines that are not records: garbage, JSON that is no record, wrong types, a bad mode.
DAMAGE = [b"garbage", b"42", b"[1, 2]", b"null", b"{}", b'"text"', b"\xff\xfe not utf-8",
          b"[" * 5000, b'{"key": 5}', b"1" * 5000]


def damaged_copy(clean: Path, folder: Path) -> Path:
    folder.mkdir()
    lines = clean.read_bytes().splitlines()
    first = json.loads(lines[0])
    wrong_types = dict(first, n="4", key="other|vfh|planar")
    escaping = dict(first, mode="x/../../escaped", key="esc|vfh|x/../../escaped")
    # a different record under the first one's key, with possible values (n = 4: at most 3)
    duplicate = dict(first, relocations=3 - (first["relocations"] or 0),
                     success=not first["success"])
    damaged = [lines[0], *DAMAGE[:5], *lines[1:], *DAMAGE[5:],
               json.dumps(wrong_types).encode(), json.dumps(escaping).encode(),
               json.dumps(duplicate).encode()]
    out = folder / "episodes.jsonl"
    out.write_bytes(b"\n".join(damaged) + b"\n" + lines[1][:25])  # and a torn tail
    return out


def test_report_on_garbage_non_record_and_duplicate_lines_reproduces_the_clean_summary(
        tmp_path: Path) -> None:
    clean = clean_batch(tmp_path / "clean")
    md, csv = write_reports(clean.parent, plots=False)
    dirty = damaged_copy(clean, tmp_path / "dirty")
    result = CliRunner().invoke(main, ["report", str(dirty.parent)])
    assert result.exit_code == 0, result.output
    warning = result.stderr.splitlines()
    assert len(warning) == 1 and warning[0].startswith("tamp: warning: ")
    assert "skipped 14 of its lines (5 not JSON, 8 not a record, 1 a duplicate key)" in \
        warning[0]
    assert (dirty.parent / "summary.md").read_text() == md.read_text()
    assert (dirty.parent / "summary.csv").read_text() == csv.read_text()
    assert sorted(p.name for p in tmp_path.rglob("*escaped*")) == [], "no name from a record"


def test_a_resume_on_a_damaged_file_repairs_its_tail_and_runs_only_what_is_missing(
        tmp_path: Path) -> None:
    clean = clean_batch(tmp_path / "clean")
    dirty = damaged_copy(clean, tmp_path / "dirty")
    kept = load_records(dirty).records
    jobs = [Job(n, s, m, "planar") for n in (4, 6) for s in range(4) for m in ("vfh", "optimal")]
    new = list(run_batch(jobs, dirty, workers=1, progress=False))
    assert sorted(r["key"] for r in new) == sorted(j.key for j in jobs if j.seed == 3)
    after = load_records(dirty)
    assert len(after.records) == len(kept) + len(new) == len(jobs)
    assert not after.torn_tail and dirty.read_bytes().endswith(b"\n")
    assert after.records[:len(kept)] == kept, "the first record of a key still counts"


#: Hand-edited records (planar, n = 4) with impossible values: the field, and its value.
IMPOSSIBLE = [("relocations", 5), ("relocations", 4), ("relocations", -1), ("picks", 1e308),
              ("picks", -2), ("picks", 2.5), ("picks_substituted", True),
              ("recovery_push", float("nan")), ("execution_time_s", -3.0),
              ("planning_time_s", -0.1), ("pushes", "3")]


def test_report_skips_records_with_impossible_values_with_one_warning(tmp_path: Path) -> None:
    clean = clean_batch(tmp_path / "clean")
    md, csv = write_reports(clean.parent, plots=False)
    lines = clean.read_bytes().splitlines()
    first = json.loads(lines[0])
    assert first["n"] == 4 and first["mode"] == "planar"
    edited = [json.dumps(dict(first, key=f"edited-{k}|vfh|planar", **{name: value})).encode()
              for k, (name, value) in enumerate(IMPOSSIBLE)]
    dirty = tmp_path / "dirty"
    dirty.mkdir()
    (dirty / "episodes.jsonl").write_bytes(b"\n".join([*lines, *edited]) + b"\n")
    result = CliRunner().invoke(main, ["report", str(dirty)])
    assert result.exit_code == 0, result.output
    (warning,) = result.stderr.splitlines()
    assert warning.startswith("tamp: warning: ")
    assert f"skipped {len(IMPOSSIBLE)} of its lines ({len(IMPOSSIBLE)} impossible values)" \
        in warning
    assert (dirty / "summary.md").read_text() == md.read_text()
    assert (dirty / "summary.csv").read_text() == csv.read_text()


def test_every_record_of_the_committed_results_is_possible() -> None:
    results = Path(__file__).resolve().parents[1] / "docs" / "results"
    for path in sorted(results.rglob("episodes.jsonl")):
        found = load_records(path)
        assert found.records and found.skipped == 0, found.warning(path)


def test_an_episode_may_relocate_more_than_n_minus_1_but_not_more_than_it_picks() -> None:
    from tamp.bench.records import impossible

    record = {"key": "k|vfh|kinematic", "scene": "s", "n": 4, "seed": 0, "method": "vfh",
              "mode": "kinematic", "success": True, "failure_reason": None,
              "execution_time_s": 90.0, "planning_time_s": 3.0}
    assert impossible(dict(record, relocations=4, picks=5)) is None, \
        "an object put down inside the shelf may be picked again"
    assert impossible(dict(record, relocations=5, picks=4)) == "relocations 5 exceed the 4 picks"
    assert impossible(dict(record, mode="planar", relocations=4)) == \
        "relocations 4 exceed the 3 obstacles"


def test_a_resume_after_a_torn_line_warns_once_in_the_commands_format(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = ["bench", "--n", "4", "--seeds", "2", "--methods", "vfh", "--workers", "1",
            "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    jsonl = out / "episodes.jsonl"
    first = jsonl.read_bytes().splitlines()[0]
    jsonl.write_bytes(first + b"\n" + first[:30])  # a killed writer's half line
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.stderr.splitlines() if "warning" in line.lower()]
    assert warnings == [f"tamp: warning: {jsonl}: skipped 1 of its lines (1 not JSON); kept 1 "
                        "records; removed its torn last line"]
    assert len(read_records(jsonl)) == 2


def test_report_on_a_folder_whose_summary_is_a_directory_fails_before_any_work(
        tmp_path: Path, monkeypatch) -> None:
    import tamp.bench.report as report

    clean = clean_batch(tmp_path / "bench")
    (clean.parent / "summary.md").mkdir()

    def no_work(*args, **kwargs):
        raise AssertionError("the records were read before the outputs were checked")

    monkeypatch.setattr(report, "load_records", no_work)
    result = CliRunner().invoke(main, ["report", str(clean.parent)])
    assert result.exit_code == 2, result.output
    assert result.stderr.splitlines() == [f"tamp: {clean.parent / 'summary.md'}: is a directory"]
    assert not (clean.parent / "summary.csv").exists()


def test_report_help_names_every_file_it_rewrites() -> None:
    text = " ".join(CliRunner().invoke(main, ["report", "--help"]).output.split())
    for name in ("summary.md", "summary.csv", "fig_<metric>_<mode>.png", ".svg"):
        assert name in text, name


def test_report_never_writes_through_a_symbolic_link(tmp_path: Path) -> None:
    clean = clean_batch(tmp_path / "bench")
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (clean.parent / "summary.md").symlink_to(victim)
    result = CliRunner().invoke(main, ["report", str(clean.parent)])
    assert result.exit_code == 0, result.output
    assert victim.read_text() == "precious"
    summary = clean.parent / "summary.md"
    assert not summary.is_symlink() and summary.read_text().startswith("# Benchmark summary")


def test_a_symlinked_results_file_is_refused_not_followed(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    out.mkdir()
    victim = tmp_path / "victim.jsonl"
    victim.write_text("")
    (out / "episodes.jsonl").symlink_to(victim)
    result = CliRunner().invoke(main, ["bench", "--n", "4", "--seeds", "1", "--methods", "vfh",
                                       "--workers", "1", "--out", str(out)])
    assert result.exit_code == 2 and "symbolic link" in result.stderr, result.output
    assert victim.read_text() == ""


def test_a_bench_running_on_an_out_refuses_a_second_one(tmp_path: Path) -> None:
    out, started = tmp_path / "bench", tmp_path / "started.txt"
    first = start_bench(out, started, sleep=60.0, seeds=2)
    try:
        wait_for(lambda: len(starts(started)) == 2)
        second = CliRunner().invoke(main, ["bench", "--n", "4", "--seeds", "1", "--methods",
                                           "vfh", "--workers", "1", "--out", str(out)])
        assert second.exit_code == 2, second.output
        assert f"another tamp bench (pid {first.pid})" in second.stderr
        assert second.stderr.count("\n") == 1 and not read_records(out / "episodes.jsonl")
    finally:
        first.kill()
        first.communicate()
