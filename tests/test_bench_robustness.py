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

#: An episode process: appends "time pid key" to $STARTED, sleeps $SLEEP s, returns a record.
FAKE_CHILD = textwrap.dedent("""
    import os, pickle, sys, time
    from dataclasses import replace
    from tamp.bench.process import PARENT_ENV, die_with_parent
    from tamp.bench.job import run_job
    die_with_parent(int(os.environ[PARENT_ENV]))
    job = pickle.load(sys.stdin.buffer)
    with open(os.environ["STARTED"], "a") as fh:
        fh.write(f"{time.time()} {os.getpid()} {job.key}\\n")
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
    duplicate = dict(first, relocations=99, success=not first["success"])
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
