"""Batches on a Dask cluster: the local records, resume, crashes kept, one-line errors.

The cluster is a real ``distributed.LocalCluster`` on loopback with worker processes (as
``dask worker`` starts them: daemonic, behind a nanny), shared by the tests of this module.
"""

from __future__ import annotations

import json
import logging
import re
import shutil
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import dask
import pytest
from click.testing import CliRunner
from distributed import LocalCluster

from tamp.bench.cluster import (
    MISSING_DASK,
    ClusterError,
    DaskBackend,
    run_on_worker,
)
from tamp.bench.job import TIMING_FIELDS, Job, run_job
from tamp.bench.runner import read_records, run_batch
from tamp.cli import main
from tamp.paths import SCENES_DIR

METHODS = ("vfh", "baseline", "gaussian", "optimal")


def _cluster(n_workers: int) -> LocalCluster:
    # The scheduler's HTTP server always starts: on loopback and a free port, like the rest.
    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address="127.0.0.1:0")


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    with _cluster(2) as local_cluster:
        yield local_cluster.scheduler_address


def planar_jobs(seeds: range, n_values=(4, 8)) -> list[Job]:
    return [Job(n, s, m, "planar") for n in n_values for s in seeds for m in METHODS]


def without_timing(records: list[dict]) -> list[dict]:
    return sorted(({k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in records),
                  key=lambda r: r["key"])


def bench(*args: str):
    return CliRunner().invoke(main, ["bench", *args])


def test_a_planar_batch_on_the_cluster_gives_the_local_records(cluster: str,
                                                                tmp_path: Path) -> None:
    common = ["--n", "4", "--n", "8", "--seeds", "3"]
    remote = bench(*common, "--cluster", cluster, "--out", str(tmp_path / "cluster"))
    assert remote.exit_code == 0, remote.output
    local = bench(*common, "--workers", "1", "--out", str(tmp_path / "local"))
    assert local.exit_code == 0, local.output
    on_cluster = read_records(tmp_path / "cluster" / "episodes.jsonl")
    assert len(on_cluster) == 2 * 3 * len(METHODS)
    assert without_timing(on_cluster) == without_timing(
        read_records(tmp_path / "local" / "episodes.jsonl"))
    assert (tmp_path / "cluster" / "summary.md").exists()


def test_a_batch_on_the_cluster_resumes_without_duplicating_or_losing(cluster: str,
                                                                       tmp_path: Path) -> None:
    out = tmp_path / "episodes.jsonl"
    full = planar_jobs(range(4))
    first = list(run_batch(full[:10], out, backend=DaskBackend(cluster), progress=False))
    assert len(first) == 10
    with out.open("a") as fh:  # a client killed mid-line
        fh.write('{"key": "gen-n4-s3|vfh|pla')
    second = list(run_batch(full, out, backend=DaskBackend(cluster), progress=False))
    assert sorted(r["key"] for r in second) == sorted(j.key for j in full[10:])
    keys = [r["key"] for r in read_records(out)]
    assert sorted(keys) == sorted(j.key for j in full)
    assert list(run_batch(full, out, backend=DaskBackend(cluster), progress=False)) == []


def test_an_episode_on_the_cluster_is_the_same_run_as_locally(cluster: str,
                                                              tmp_path: Path) -> None:
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(SCENES_DIR / "single.json", scenes)
    common = ["--scenes", str(scenes), "--mode", "kinematic", "--methods", "vfh"]
    remote = bench(*common, "--cluster", cluster, "--out", str(tmp_path / "cluster"))
    assert remote.exit_code == 0, remote.output
    local = bench(*common, "--workers", "1", "--out", str(tmp_path / "local"))
    assert local.exit_code == 0, local.output
    on_cluster = read_records(tmp_path / "cluster" / "episodes.jsonl")
    assert [(r["scene"], r["mode"], r["success"]) for r in on_cluster] == [
        ("single", "kinematic", True)], on_cluster
    assert on_cluster[0]["execution_time_s"] > 0
    assert without_timing(on_cluster) == without_timing(
        read_records(tmp_path / "local" / "episodes.jsonl"))


def test_a_job_that_crashes_on_the_cluster_is_recorded_failed(tmp_path: Path) -> None:
    doomed = Job(4, 1, "vfh", "planar")

    def task(job: Job) -> dict:  # pickled by value: the workers cannot import this module
        import os

        if job == doomed:
            os._exit(1)  # the worker process dies mid-task
        return run_on_worker(job)

    impossible = Job(600, 0, "vfh", "planar")  # raises inside the episode (SceneError)
    batch = [Job(4, 0, "vfh", "planar"), doomed, impossible, Job(4, 2, "vfh", "planar")]
    # The first death is the task's last (no retries), and the worker holds one task at a
    # time, so the death is blamed on that task alone.
    config = {"distributed.scheduler.allowed-failures": 0,
              "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(config), _cluster(1) as small:
        backend = DaskBackend(small.scheduler_address, task=task)
        records = {r["key"]: r for r in run_batch(batch, tmp_path / "e.jsonl", backend=backend,
                                                  progress=False)}
    assert set(records) == {j.key for j in batch}, "no episode is lost"
    assert records[doomed.key]["success"] is False
    assert records[doomed.key]["failure_reason"].startswith("worker crashed: KilledWorker")
    assert records[impossible.key]["failure_reason"].startswith("exception: SceneError")
    for job in (batch[0], batch[3]):
        assert without_timing([records[job.key]]) == without_timing([run_job(job)])
    assert len(read_records(tmp_path / "e.jsonl")) == 4


def test_a_lost_scheduler_ends_the_batch_without_blaming_the_episodes(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    out = tmp_path / "e.jsonl"
    out.write_text("")
    logging.disable(logging.NOTSET)  # serial batches of other tests muted this process
    with _cluster(0) as empty, caplog.at_level(logging.WARNING, logger="tamp"):
        records = run_batch(planar_jobs(range(1)), out, backend=DaskBackend(
            empty.scheduler_address), progress=False)
        threading.Timer(0.5, empty.close).start()  # while the jobs wait for a worker
        with pytest.raises(ClusterError, match="8 episodes not recorded: rerun to resume"):
            next(records)
    assert "has no workers yet" in caplog.text
    assert out.read_text() == "", "a lost scheduler is no failed episode"


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_an_unreachable_scheduler_is_one_line_and_exit_2_and_touches_nothing(
        tmp_path: Path) -> None:
    out = tmp_path / "episodes.jsonl"
    out.write_text('{"key": "kept"}\n')
    address = f"tcp://127.0.0.1:{_free_port()}"
    proc = subprocess.run([sys.executable, "-m", "tamp.cli", "bench", "--cluster", address,
                           "--n", "4", "--seeds", "1", "--no-resume", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"tamp: cannot reach a Dask scheduler at {address}")
    assert proc.stderr.count("\n") == 1 and not proc.stdout, proc.stderr
    assert out.read_text() == '{"key": "kept"}\n', "--no-resume waits for a scheduler"


@pytest.mark.parametrize(("address", "message"), [
    ("", "--cluster needs a scheduler address"),
    ("foo://host:8786", "unknown address scheme 'foo'"),
    ("127.0.0.1", "missing port number"),
])
def test_a_malformed_address_is_a_one_line_error(tmp_path: Path, address: str,
                                                 message: str) -> None:
    result = bench("--cluster", address, "--n", "4", "--seeds", "1", "--out", str(tmp_path))
    assert result.exit_code == 2
    assert result.stderr.startswith("tamp: ") and result.stderr.count("\n") == 1
    assert message in result.stderr
    assert not (tmp_path / "episodes.jsonl").exists()


def test_without_the_cluster_extra_cluster_says_what_to_install(tmp_path: Path,
                                                                 monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    result = bench("--cluster", "tcp://127.0.0.1:8786", "--n", "4", "--seeds", "1", "--out",
                   str(tmp_path))
    assert result.exit_code == 2
    assert result.stderr == f"tamp: {MISSING_DASK}\n"
    assert "pip install 'vfh-tamp[cluster]'" in MISSING_DASK
    assert not (tmp_path / "episodes.jsonl").exists()


def test_a_cluster_batch_prints_nothing_but_progress_and_its_summary(cluster: str,
                                                                    tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "tamp.cli", "bench", "--cluster", cluster,
                           "--n", "4", "--seeds", "2", "--methods", "vfh", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("2 new episodes (2 requested)")
    noise = [line for line in re.split(r"[\r\n]", proc.stderr)
             if line.strip() and "episode" not in line]  # tqdm's bar lines name the unit
    assert noise == [], proc.stderr
    assert [json.loads(line)["seed"] for line in (tmp_path / "episodes.jsonl").open()] in (
        [0, 1], [1, 0])
