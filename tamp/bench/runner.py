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
a rerun skips every job whose key is already in the file. A job that raises (or whose worker
dies) is recorded as a failed episode with the exception as its reason. Every record has
``gaussian_threshold``: the threshold ``gaussian`` planned with (:func:`gaussian_threshold`),
``null`` for the other methods, which have none; the field is not part of the key.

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

import hashlib
import json
import logging
import time
from collections.abc import Generator, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tamp.scene import Scene

MODES = ("planar", "kinematic", "physics")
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
        scene = Scene.load(path)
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
    budget: str = "count"

    def __post_init__(self) -> None:
        if self.budget not in ("count", "wall"):
            raise ValueError(f"budget must be count or wall, got {self.budget!r}")
        if self.scene_file is not None and (self.n != len(self.scene_file.scene.objects)
                                            or self.min_gap):
            raise ValueError(f"job on {self.scene_file.name}: n must be its object count "
                             f"({len(self.scene_file.scene.objects)}) and min_gap 0")

    @classmethod
    def from_file(cls, scene_file: SceneFile, seed: int, method: str, mode: str,
                  budget: str = "count") -> Job:
        """The job running ``scene_file`` with episode seed ``seed``."""
        return cls(len(scene_file.scene.objects), seed, method, mode, scene_file=scene_file,
                   budget=budget)

    @property
    def scene_name(self) -> str:
        """The record's ``scene``: ``gen-n{N}-s{seed}`` or the scene file's stem."""
        if self.scene_file is not None:
            return self.scene_file.name
        return f"gen-n{self.n}-s{self.seed}"

    @property
    def key(self) -> str:
        if self.scene_file is not None:
            instance = f"{self.scene_file.name}#{self.scene_file.digest}-s{self.seed}"
        else:
            gap = f"-g{self.min_gap:g}" if self.min_gap else ""
            instance = f"gen-n{self.n}-s{self.seed}{gap}"
        budget = "|wall" if self.mode != "planar" and self.budget == "wall" else ""
        return f"{instance}|{self.method}|{self.mode}{budget}"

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
            "method": job.method, "mode": job.mode,
            "budget": None if job.mode == "planar" else job.budget,
            "gaussian_threshold": gaussian_threshold(job.method)}


def failed_record(job: Job, reason: str) -> dict[str, Any]:
    """The record of a job that produced no result (it raised, or its worker died)."""
    return {**_identity(job), "success": False, "failure_reason": reason, "relocations": None,
            "execution_time_s": None, "planning_time_s": None, "disturbed": None,
            "wall_time_s": None, "versions": versions()}


def _run(job: Job) -> dict[str, Any]:
    scene = job.scene()
    if job.mode == "planar":
        from tamp.task.methods import plan

        result = plan(scene, job.method)
        return {"success": result.feasible, "failure_reason": result.reason,
                "relocations": None if result.relocations is None else len(result.relocations),
                "execution_time_s": None,
                "planning_time_s": round(result.planning_time_ms / 1e3, 6), "disturbed": 0}
    from dataclasses import replace

    from tamp.executor.episode import EpisodeOptions, run_episode

    defaults = EpisodeOptions()
    motion = replace(defaults.motion, motion=replace(defaults.motion.motion, budget=job.budget))
    options = replace(defaults, method=job.method, seed=job.seed, physics=job.mode == "physics",
                      motion=motion)
    episode = run_episode(scene, options)
    return {"success": episode.success, "failure_reason": episode.failure_reason,
            "relocations": len(episode.relocations),
            "execution_time_s": round(episode.execution_time_s, 3),
            "planning_time_s": round(episode.planning_time_s, 4),
            "disturbed": len(episode.disturbed),
            "disturbed_detail": [f"{d.object}:{d.moved_m:.3f}m/{d.tilted_deg:.1f}deg"
                                 for d in episode.disturbed]}


def read_records(path: Path) -> list[dict[str, Any]]:
    """Records of a JSONL file; a torn last line (a killed writer) is ignored."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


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

    def run(self, jobs: Sequence[Job]) -> Generator[Outcome, None, None]:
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

    def run(self, jobs: Sequence[Job]) -> Generator[Outcome, None, None]:
        from tamp.bench.process import run_in_subprocess

        planar = [j for j in jobs if j.mode == "planar"]
        episodes = [j for j in jobs if j.mode != "planar"]
        if self.workers <= 1:
            for job in planar:
                yield job, run_job(job)
        elif planar:
            with ProcessPoolExecutor(max_workers=self.workers) as pool:
                futures = {pool.submit(run_job, j): j for j in planar}
                for future in as_completed(futures):
                    yield futures[future], _outcome(future)
        if episodes:
            with ThreadPoolExecutor(max_workers=self.workers) as threads:
                futures = {threads.submit(run_in_subprocess, j): j for j in episodes}
                for future in as_completed(futures):
                    yield futures[future], _outcome(future)


def _outcome(future: Future) -> dict[str, Any] | BaseException:
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - the worker died: record it, do not lose it
        return exc


def run_batch(jobs: Iterable[Job], out: Path, *, workers: int = 2, resume: bool = True,
              progress: bool = True, backend: Backend | None = None
              ) -> Iterator[dict[str, Any]]:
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
    """
    done = {r["key"] for r in read_records(out)} if resume else set()
    # One record per key: a key given twice (a repeated --n) would otherwise be run twice.
    todo = list({j.key: j for j in jobs if j.key not in done}.values())
    backend = LocalBackend(workers) if backend is None else backend
    with backend as runner:
        out.parent.mkdir(parents=True, exist_ok=True)
        if not resume:
            out.unlink(missing_ok=True)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), unit="episode", dynamic_ncols=True)
        outcomes = runner.run(todo)
        try:
            records = (failed_record(job, f"worker crashed: {type(outcome).__name__}: {outcome}")
                       if isinstance(outcome, BaseException) else outcome
                       for job, outcome in outcomes)
            yield from _append(records, out, bar)
        finally:
            outcomes.close()  # now, while the backend is still open (a cluster cancels the rest)
            if bar is not None:
                bar.close()


def _append(records: Iterable[dict[str, Any]], out: Path, bar) -> Iterator[dict[str, Any]]:
    if out.exists() and out.stat().st_size:
        with out.open("rb") as fh:
            fh.seek(-1, 2)
            torn = fh.read(1) != b"\n"
        if torn:  # a killed writer left half a line: end it, so the next record stands alone
            with out.open("a") as fh:
                fh.write("\n")
    with out.open("a") as fh:
        for record in records:
            fh.write(json.dumps(record, sort_keys=True) + "\n")
            fh.flush()
            if bar is not None:
                bar.update(1)
            yield record
