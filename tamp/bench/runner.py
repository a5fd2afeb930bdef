"""The batch: benchmark jobs (:mod:`tamp.bench.job`) run on a backend, their records appended.

Records are appended to the JSONL file as they finish, so an interrupted batch loses nothing;
a rerun skips every job whose key is already in the file (how a damaged file is read, and which
of two records with one key counts: :mod:`tamp.bench.records`). One batch at a time writes a
file: a second one is refused (:mod:`tamp.bench.lock`). A torn last line, left by a killed
writer, is repaired before anything is appended.

Interrupts (SIGINT, Ctrl-C, in the main thread): the first stops launching jobs and lets the
running ones finish and be recorded; the second ends the running episodes, which are then not
recorded; either way :func:`run_batch` raises :class:`BatchInterrupted` once the backend is
closed, with every finished record in the file, and a rerun resumes.

A job that raises (or whose worker dies) is recorded as a failed episode with the exception as
its reason (:func:`tamp.bench.job.failed_record`).

Where jobs run is a :class:`Backend`: :class:`LocalBackend` (this machine's processes, the
default) or :class:`tamp.bench.cluster.DaskBackend` (a Dask ``distributed`` scheduler). Both
only yield ``(job, record or exception)`` as jobs finish; skipping, appending, the progress bar
and failed records are :func:`run_batch`'s alone, so the two cannot drift apart.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from tamp.bench.job import Job, NotRun, Stop, failed_record, run_job
from tamp.bench.lock import exclusive
from tamp.bench.process import die_with_parent, run_in_subprocess
from tamp.bench.records import MODES, load_records, read_records, repair_tail

__all__ = ["MODES", "Backend", "BatchInterrupted", "LocalBackend", "Outcome", "read_records",
           "run_batch"]

_log = logging.getLogger(__name__)

#: What a backend yields per job: its record, or the exception that stopped it producing one.
Outcome = tuple["Job", "dict[str, Any] | BaseException"]


class BatchInterrupted(Exception):  # noqa: N818 - the user's Ctrl-C, not a fault
    """A batch stopped by SIGINT, after everything finished was recorded.

    Attributes
    ----------
    kept : int
        Valid records in the file now.
    new : int
        Of those, recorded by this batch.
    left : int
        Jobs of this batch not recorded (a rerun runs them).
    out : Path
    """

    def __init__(self, kept: int, new: int, left: int, out: Path) -> None:
        super().__init__(f"interrupted: {kept} records kept in {out} ({new} new), {left} "
                         "episodes left")
        self.kept, self.new, self.left, self.out = kept, new, left, out


class Backend:
    """Where jobs run.

    ``with backend:`` acquires what it needs (a cluster backend connects there, so a bad
    address fails before anything is written); :meth:`run` then yields one :data:`Outcome`
    per job, in completion order (a generator: closing it stops the rest). A backend never
    builds records of its own: turning an exception into a failed record is
    :func:`run_batch`'s job, the same for every backend.
    """

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc_info: object) -> None:
        return None

    def run(self, jobs: Sequence[Job], stop: Stop | None = None
            ) -> Generator[Outcome, None, None]:
        """Yield an outcome per job; once ``stop.launching`` is set, jobs not started yet may
        be yielded with a :class:`NotRun` (or not at all)."""
        raise NotImplementedError


@dataclass(frozen=True)
class LocalBackend(Backend):
    """This machine: ``workers`` jobs at a time.

    Episodes (``kinematic``, ``physics``) each run in a fresh process of their own
    (:mod:`tamp.bench.process`), waited on by a thread; one that dies fails its own job only.
    Planar jobs run in a pool of ``workers`` processes, or in this process when ``workers``
    is 1.
    """

    workers: int = 2

    def run(self, jobs: Sequence[Job], stop: Stop | None = None
            ) -> Generator[Outcome, None, None]:
        stop = stop if stop is not None else Stop()
        planar = [j for j in jobs if j.mode == "planar"]
        episodes = [j for j in jobs if j.mode != "planar"]
        if self.workers <= 1:
            for job in planar:
                yield job, (NotRun(job.key) if stop.launching.is_set() else run_job(job))
        elif planar:
            with ProcessPoolExecutor(max_workers=self.workers,
                                     initializer=_planar_worker_init,
                                     initargs=(os.getpid(),)) as pool:
                futures = {pool.submit(run_job, j): j for j in planar}
                cancelled = False
                for future in as_completed(futures):
                    if stop.launching.is_set() and not cancelled:
                        cancelled = True
                        for other in futures:
                            other.cancel()
                    yield futures[future], _outcome(future)
        if episodes:
            with ThreadPoolExecutor(max_workers=self.workers) as threads:
                futures = {threads.submit(run_in_subprocess, j, stop): j for j in episodes}
                for future in as_completed(futures):
                    yield futures[future], _outcome(future)


def _planar_worker_init(parent_pid: int) -> None:
    """Planar pool workers leave Ctrl-C to the bench and die with it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)


def _outcome(future: Future) -> dict[str, Any] | BaseException:
    if future.cancelled():
        return NotRun("cancelled")
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - the worker died: record it, do not lose it
        return exc


def run_batch(jobs: Iterable[Job], out: Path, *, workers: int = 2, resume: bool = True,
              progress: bool = True, backend: Backend | None = None,
              warn: Callable[[str], None] | None = None) -> Iterator[dict[str, Any]]:
    """Run the jobs not yet in ``out`` and append each record as it finishes; yield them.

    Parameters
    ----------
    jobs : iterable of Job
        Jobs with the same key are run once.
    out : Path
        The JSONL file (created with its folder if needed).
    workers : int
        Processes of the default :class:`LocalBackend`; unused when ``backend`` is given.
    resume : bool
        Skip jobs whose key is already in ``out``; ``False`` starts ``out`` afresh, once the
        backend is ready (a cluster that cannot be reached leaves the file as it was).
    progress : bool
        Show a tqdm bar on stderr.
    backend : Backend, optional
        Where to run the jobs, e.g. :class:`tamp.bench.cluster.DaskBackend`.
    warn : callable, optional
        Gets one line when ``out`` has lines that are skipped, or a torn last line that is
        repaired (default: the log): one warning about the file, in one format.

    Raises
    ------
    tamp.bench.lock.LockedError
        Another live batch writes ``out``; nothing has run.
    BatchInterrupted
        SIGINT stopped the batch; every finished record is in ``out``.
    """
    backend = LocalBackend(workers) if backend is None else backend
    stop = Stop()
    out.parent.mkdir(parents=True, exist_ok=True)
    with exclusive(out.with_name(out.name + ".lock"), str(out)):
        found = load_records(out) if resume else None
        done = {r["key"] for r in found.records} if found is not None else set()
        # One record per key: a key given twice (a repeated --n) would otherwise be run twice.
        todo = list({j.key: j for j in jobs if j.key not in done}.values())
        new = 0
        with backend as runner:
            if not resume:
                out.unlink(missing_ok=True)
            else:
                _warn_once(found.warning(out) if found is not None else None,
                           repair_tail(out), out, warn or _log.warning)
            bar = None
            if progress:
                bar = tqdm(total=len(todo), unit="episode", dynamic_ncols=True)
            outcomes = runner.run(todo, stop)
            try:
                with _sigint_stops(stop, bar):
                    records = (failed_record(job, f"worker crashed: {type(outcome).__name__}: "
                                                  f"{outcome}")
                               if isinstance(outcome, BaseException) else outcome
                               for job, outcome in outcomes
                               if not isinstance(outcome, NotRun))
                    for record in _append(records, out, bar):
                        new += 1
                        yield record
                        if stop.launching.is_set() and not isinstance(runner, LocalBackend):
                            break  # a cluster backend cancels the rest when closed
            finally:
                outcomes.close()  # now, while the backend is still open (a cluster cancels)
                if bar is not None:
                    bar.close()
        if stop.launching.is_set():
            raise BatchInterrupted(len(load_records(out).records), new, len(todo) - new, out)


def _warn_once(skipped: str | None, repaired: str | None, out: Path,
               warn: Callable[[str], None]) -> None:
    """One line about a damaged ``out``: its skipped lines, then its repaired tail."""
    if skipped and repaired:
        warn(f"{skipped}; {repaired}")
    elif skipped or repaired:
        warn(skipped or f"{out}: {repaired}")


@contextlib.contextmanager
def _sigint_stops(stop: Stop, bar: Any) -> Iterator[None]:
    """While inside, SIGINT sets ``stop.launching``, then ``stop.ending`` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def say(message: str) -> None:
        if bar is not None:
            bar.write(message, file=sys.stderr)
        else:
            _log.warning("%s", message)

    def handler(signum: int, frame: object) -> None:
        if not stop.launching.is_set():
            stop.launching.set()
            say("tamp: stopping: no new episodes; the running ones finish and are recorded "
                "(Ctrl-C again to end them)")
        elif not stop.ending.is_set():
            stop.ending.set()
            say("tamp: ending the running episodes (not recorded; a rerun runs them)")

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _open_append(out: Path) -> Any:
    """``out`` opened for appending; an existing symbolic link there is refused, not followed."""
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(out, flags, 0o644)
    except OSError as exc:
        raise ValueError(f"cannot append to {out} ({exc.strerror}"
                         + ("; it is a symbolic link" if out.is_symlink() else "") + ")") from None
    return os.fdopen(fd, "a")


def _append(records: Iterable[dict[str, Any]], out: Path, bar) -> Iterator[dict[str, Any]]:
    with _open_append(out) as fh:
        for record in records:
            fh.write(json.dumps(record, sort_keys=True) + "\n")
            fh.flush()
            if bar is not None:
                bar.update(1)
            yield record
