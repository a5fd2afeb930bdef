"""One benchmark episode as a flat, JSON-ready record, and the batch that appends them.

A job is (instance, seed, method, mode). The instance is either generated,
``generate(GeneratorOptions(n=N, min_gap=...), seed)`` (the seed draws the scene and seeds the
episode), or a scene file (:class:`SceneFile`, ``tamp bench --scenes DIR``: the seed only seeds
the episode). Every method runs on the very same instances. Modes:

``planar``
    The task layer only: the plan's relocations, with the exact accessibility test standing in
    for motion (every pick is free when its turn comes). No robot time.
``kinematic`` / ``physics``
    A full episode (:func:`tamp.executor.episode.run_episode`) in its own worker process: OMPL
    seeds once per process, so that is the only way a seed means the same run twice.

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
its reason. Every record has ``gaussian_threshold``: the threshold ``gaussian`` planned with
(:func:`gaussian_threshold`), ``null`` for the other methods, which have none; the field is not
part of the key.

Where jobs run is a :class:`Backend`: :class:`LocalBackend` (this machine's processes, the
default) or :class:`tamp.bench.cluster.DaskBackend` (a Dask ``distributed`` scheduler). Both
only yield ``(job, record or exception)`` as jobs finish; skipping, appending, the progress bar
and failed records are :func:`run_batch`'s alone, so the two cannot drift apart.

Every record has ``budget``: what stopped the episode's OMPL searches, ``count`` (a number of
collision checks, the default: the same job gives the same record on any machine, timings
apart) or ``wall`` (wall-clock seconds), from :attr:`Job.budget`; ``null`` for planar jobs,
which plan no motion. Records written before that column existed ran with ``wall``.

Keys (what resume compares):

- generated: ``gen-n{N}-s{seed}[-g{min_gap}]|{method}|{mode}``;
- scene file: ``{stem}#{digest}-s{seed}|{method}|{mode}``, ``digest`` the first 12 hex digits
  of the SHA-256 of the scene's canonical JSON. Renaming or moving the folder keeps the key;
  editing the scene changes it, so an edited scene is run again rather than silently skipped
  (its old records stay in the file: use a fresh ``--out`` or ``--no-resume`` to drop them);
- an episode with the ``wall`` budget adds ``|wall``, so the two budgets never resume each
  other's records.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tamp.bench.lock import exclusive
from tamp.bench.records import MODES, load_records, read_records, repair_tail
from tamp.scenario import load_scene
from tamp.scene import Scene

__all__ = ["MODES", "BatchInterrupted", "Job", "NotRun", "Stop", "read_records", "run_batch",
           "run_job"]
_log = logging.getLogger(__name__)
#: Fields that change from run to run of the same job (excluded when comparing runs).
TIMING_FIELDS = ("planning_time_s", "wall_time_s", "versions")

#: What a backend yields per job: its record, or the exception that stopped it producing one.
Outcome = tuple["Job", "dict[str, Any] | BaseException"]


@dataclass(frozen=True)
class SceneFile:
    """A scene read from a file, carried whole (workers need not see the file).

    Attributes
    ----------
    name : str
        The file's stem: the record's ``scene``.
    scene : Scene
        The validated scene (a scenario file gives its scene; its events are not run).
    digest : str
        First 12 hex digits of the SHA-256 of the scene's canonical JSON (part of the key).
    """

    name: str
    scene: Scene
    digest: str

    @classmethod
    def load(cls, path: str | Path) -> SceneFile:
        """Read and validate ``path``; raise :class:`~tamp.scene.SceneError` naming it."""
        path = Path(path)
        scene = load_scene(path)
        digest = hashlib.sha256(scene.to_json(indent=None).encode()).hexdigest()[:12]
        return cls(name=path.stem, scene=scene, digest=digest)


def scene_files(directory: str | Path) -> list[SceneFile]:
    """Every ``*.json`` scene in ``directory``, sorted by file name, all validated first.

    Raises
    ------
    ValueError
        ``directory`` is not a folder or holds no ``*.json`` file.
    tamp.scene.SceneError
        A file is not a valid scene (the message names it); nothing has run yet.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise ValueError(f"--scenes {directory}: not a directory")
    paths = sorted(p for p in directory.glob("*.json") if p.is_file())
    if not paths:
        raise ValueError(f"--scenes {directory}: no *.json scene files")
    return [SceneFile.load(p) for p in paths]


@dataclass(frozen=True)
class Job:
    """One episode to run: instance, seed, method and mode.

    Attributes
    ----------
    n : int
        Object count (target included): the generator's ``n``, or the scene file's count.
    seed : int
        Episode seed; for a generated instance it also draws the scene.
    method, mode : str
        Task-layer method and one of :data:`MODES`.
    min_gap : float
        Generator option (m); 0 for a scene file.
    scene_file : SceneFile | None
        The scene to run; ``None`` means the generated instance ``(n, seed, min_gap)``.
        Build file jobs with :meth:`from_file`, which fills ``n`` in.
    budget : {"count", "wall"}
        What stops the episode's OMPL searches (:attr:`MotionOptions.budget
        <tamp.motion.ompl_adapter.MotionOptions.budget>`); unused in ``planar`` mode.
    """

    n: int
    seed: int
    method: str
    mode: str
    min_gap: float = 0.0
    scene_file: SceneFile | None = None
    hand: str | None = None
    budget: str = "count"

    def __post_init__(self) -> None:
        if self.hand not in (None, "disc", "robot"):
            raise ValueError(f"unknown hand {self.hand!r} (known: disc, robot)")
        if self.budget not in ("count", "wall"):
            raise ValueError(f"budget must be count or wall, got {self.budget!r}")
        if self.scene_file is not None and (self.n != len(self.scene_file.scene.objects)
                                            or self.min_gap):
            raise ValueError(f"job on {self.scene_file.name}: n must be its object count "
                             f"({len(self.scene_file.scene.objects)}) and min_gap 0")

    @classmethod
    def from_file(cls, scene_file: SceneFile, seed: int, method: str, mode: str,
                  hand: str | None = None, budget: str = "count") -> Job:
        """The job running ``scene_file`` with episode seed ``seed``."""
        return cls(len(scene_file.scene.objects), seed, method, mode, scene_file=scene_file,
                   hand=hand, budget=budget)

    @property
    def scene_name(self) -> str:
        """The record's ``scene``: ``gen-n{N}-s{seed}`` or the scene file's stem."""
        if self.scene_file is not None:
            return self.scene_file.name
        return f"gen-n{self.n}-s{self.seed}"

    @property
    def plan_hand(self) -> str:
        """The hand the task layer plans for: ``hand``, or the mode's default (``disc`` for
        planar jobs, the episodes' default hand otherwise)."""
        if self.hand is not None:
            return self.hand
        from tamp.executor.hand import EPISODE_HAND

        return "disc" if self.mode == "planar" else EPISODE_HAND

    @property
    def key(self) -> str:
        if self.scene_file is not None:
            instance = f"{self.scene_file.name}#{self.scene_file.digest}-s{self.seed}"
        else:
            gap = f"-g{self.min_gap:g}" if self.min_gap else ""
            instance = f"gen-n{self.n}-s{self.seed}{gap}"
        # A hand other than the mode's default is part of the key; the default keeps the keys
        # that files written before the hand model have. So is a wall-clock budget.
        default = Job(self.n, self.seed, self.method, self.mode).plan_hand
        hand = "" if self.plan_hand == default else f"|hand-{self.plan_hand}"
        budget = "|wall" if self.mode != "planar" and self.budget == "wall" else ""
        return f"{instance}|{self.method}|{self.mode}{budget}{hand}"

    def scene(self) -> Scene:
        """The instance this job runs."""
        if self.scene_file is not None:
            return self.scene_file.scene
        from tamp.generator import GeneratorOptions, generate

        return generate(GeneratorOptions(n=self.n, min_gap=self.min_gap), self.seed)


def versions() -> dict[str, str]:
    """Package versions that decide a result."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("vfh-tamp", "pybullet", "ompl", "numpy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return out


def gaussian_threshold(method: str) -> float | None:
    """The density threshold ``method`` plans with: gaussian's default, ``None`` for the rest.

    The default is :data:`tamp.task.gaussian.TUNED_THRESHOLD`, read when that module is
    imported from ``tamp/task/gaussian_tuned.json`` (written by ``scripts/tune_gaussian.py``).
    It is read in the process that runs the job, so a record tells what that install used.
    """
    if method != "gaussian":
        return None
    from tamp.task.gaussian import GaussianOptions

    return GaussianOptions().threshold


def run_job(job: Job, *, quiet: bool = True) -> dict[str, Any]:
    """Run one job and return its flat record; never raises.

    Parameters
    ----------
    job : Job
        The episode.
    quiet : bool
        Disable library logging below ERROR in this process first (worker processes share the
        terminal with the progress bar). A Dask worker runs planar jobs with ``False``: the
        switch is process-wide and would also mute the worker's own warnings.
    """
    if quiet:
        logging.disable(logging.WARNING)
    t0 = time.perf_counter()
    try:
        record = {**_identity(job), **_run(job)}
    except Exception as exc:  # noqa: BLE001 - a crash is a result to record, not to lose
        record = failed_record(job, f"exception: {type(exc).__name__}: {exc}")
    record["wall_time_s"] = round(time.perf_counter() - t0, 4)
    record["versions"] = versions()
    return record


def _identity(job: Job) -> dict[str, Any]:
    return {"key": job.key, "scene": job.scene_name, "n": job.n, "seed": job.seed,
            "method": job.method, "mode": job.mode, "hand": job.plan_hand,
            "budget": None if job.mode == "planar" else job.budget,
            "gaussian_threshold": gaussian_threshold(job.method)}


def failed_record(job: Job, reason: str) -> dict[str, Any]:
    """The record of a job that produced no result (it raised, or its worker died)."""
    return {**_identity(job), "success": False, "failure_reason": reason, "relocations": None,
            "proven_optimal": None, "execution_time_s": None, "planning_time_s": None,
            "disturbed": None, "wall_time_s": None, "versions": versions()}


def _run(job: Job) -> dict[str, Any]:
    scene = job.scene()
    if job.mode == "planar":
        from tamp.executor.hand import hand_for
        from tamp.task.methods import plan

        result = plan(scene, job.method, hand=hand_for(job.plan_hand, scene.robot.model))
        relocations = None if result.relocations is None else len(result.relocations)
        return {"success": result.feasible, "failure_reason": result.reason,
                "relocations": relocations,
                "execution_time_s": None,
                "planning_time_s": round(result.planning_time_ms / 1e3, 6), "disturbed": 0,
                "proven_optimal": result.proven_optimal,
                **pick_fields(0 if relocations is None else relocations + 1, 0, {})}
    from dataclasses import replace

    from tamp.executor.episode import EpisodeOptions, run_episode

    defaults = EpisodeOptions()
    motion = replace(defaults.motion, motion=replace(defaults.motion.motion, budget=job.budget))
    options = replace(defaults, method=job.method, seed=job.seed, physics=job.mode == "physics",
                      motion=motion, plan_hand=job.plan_hand)
    episode = run_episode(scene, options)
    return {"success": episode.success, "failure_reason": episode.failure_reason,
            "proven_optimal": None,  # the executor replans after every pick; see the README
            "relocations": len(episode.relocations),
            "execution_time_s": round(episode.execution_time_s, 3),
            "planning_time_s": round(episode.planning_time_s, 4),
            "disturbed": len(episode.disturbed),
            "disturbed_detail": [f"{d.object}:{d.moved_m:.3f}m/{d.tilted_deg:.1f}deg"
                                 for d in episode.disturbed],
            "pushes": episode.pushes,
            "push_errors": [f"{e.object}:{e.error_m:.3f}m/{e.tilted_deg:.1f}deg"
                            for e in episode.push_errors],
            **pick_fields(episode.picks, episode.picks_substituted, episode.recovery_counts,
                          episode.slides)}


def pick_fields(picks: int, substituted: int, recoveries: dict[str, int], slides: int = 0
                ) -> dict[str, int]:
    """The record's columns of who chose each move: picks, substitutions, recoveries, and
    how many picks left by a slide-and-pull.

    ``recoveries`` is the total; one ``recovery_<kind>`` column per kind of
    :class:`~tamp.executor.actions.RecoveryKind`, zero where none happened.
    """
    from tamp.executor.actions import RecoveryKind

    per_kind = {f"recovery_{kind.value}": int(recoveries.get(kind.value, 0))
                for kind in RecoveryKind}
    return {"picks": picks, "picks_substituted": substituted, "slides": slides,
            "recoveries": sum(per_kind.values()), **per_kind}


class NotRun(Exception):  # noqa: N818 - an outcome, not an error
    """A job the backend did not run to the end because the batch is stopping: not recorded."""


@dataclass(frozen=True)
class Stop:
    """How far a batch is asked to stop (set by :func:`run_batch` on SIGINT).

    Attributes
    ----------
    launching : threading.Event
        Set: start no new job.
    ending : threading.Event
        Set: end the running episodes now (they are not recorded).
    """

    launching: threading.Event = field(default_factory=threading.Event)
    ending: threading.Event = field(default_factory=threading.Event)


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
        from tamp.bench.process import run_in_subprocess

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
    from tamp.bench.process import die_with_parent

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
        Gets one line when ``out`` has lines that are skipped (default: the log).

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
        if found is not None and found.warning(out):
            (warn or _log.warning)(found.warning(out))
        done = {r["key"] for r in found.records} if found is not None else set()
        # One record per key: a key given twice (a repeated --n) would otherwise be run twice.
        todo = list({j.key: j for j in jobs if j.key not in done}.values())
        new = 0
        with backend as runner:
            if not resume:
                out.unlink(missing_ok=True)
            else:
                repair_tail(out)
            bar = None
            if progress:
                from tqdm import tqdm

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
