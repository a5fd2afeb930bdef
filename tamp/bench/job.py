"""One benchmark job (instance, seed, method, mode) and the flat, JSON-ready record it gives.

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

Every record has ``budget``: what stopped the episode's OMPL searches, ``count`` (a number of
collision checks, the default: the same job gives the same record on any machine, timings
apart) or ``wall`` (wall-clock seconds), from :attr:`Job.budget`; ``null`` for planar jobs,
which plan no motion. Records written before that column existed ran with ``wall``. Every
record has ``gaussian_threshold``: the threshold ``gaussian`` planned with
(:func:`gaussian_threshold`), ``null`` for the other methods, which have none; the field is not
part of the key.

Keys (what resume compares):

- generated: ``gen-n{N}-s{seed}[-g{min_gap}][-a{W}x{D}]|{method}|{mode}`` (``-a``: an object
  area other than the generator's default, ``tamp bench --area W D``);
- scene file: ``{stem}#{digest}-s{seed}|{method}|{mode}``, ``digest`` the first 12 hex digits
  of the SHA-256 of the scene's canonical JSON. Renaming or moving the folder keeps the key;
  editing the scene changes it, so an edited scene is run again rather than silently skipped
  (its old records stay in the file: use a fresh ``--out`` or ``--no-resume`` to drop them);
- an episode with the ``wall`` budget adds ``|wall``, so the two budgets never resume each
  other's records;
- a robot other than the instance's own (``tamp bench --robot``) adds ``|robot-{name}``.

Every record has ``robot``: the robot model the job ran with.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import threading
import time
from dataclasses import dataclass, field, replace
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from tamp.core.hand import EPISODE_HAND, HandKind
from tamp.executor.actions import RecoveryKind
from tamp.executor.hand import hand_for
from tamp.generator import GeneratorOptions, generate
from tamp.scenario import load_scene
from tamp.scene import Scene
from tamp.task.gaussian import GaussianOptions
from tamp.task.methods import plan

__all__ = ["TIMING_FIELDS", "Job", "NotRun", "SceneFile", "Stop", "failed_record",
           "gaussian_threshold", "run_job", "scene_files", "versions"]

#: Fields that change from run to run of the same job (excluded when comparing runs).
TIMING_FIELDS = ("planning_time_s", "wall_time_s", "versions")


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
    area : tuple[float, float] | None
        Generator option: the object area's width and depth (m); ``None`` is the generator's
        default (the paper's 0.5 x 0.5 m), and so is that area given (one key for both).
    scene_file : SceneFile | None
        The scene to run; ``None`` means the generated instance ``(n, seed, min_gap)``.
        Build file jobs with :meth:`from_file`, which fills ``n`` in.
    budget : {"count", "wall"}
        What stops the episode's OMPL searches (:attr:`MotionOptions.budget
        <tamp.motion.ompl_adapter.MotionOptions.budget>`); unused in ``planar`` mode.
    robot : str | None
        The robot model to run with (a registry name); ``None`` is the instance's own (the
        generator's default, or the scene file's).
    """

    n: int
    seed: int
    method: str
    mode: str
    min_gap: float = 0.0
    scene_file: SceneFile | None = None
    hand: str | None = None
    budget: str = "count"
    area: tuple[float, float] | None = None
    robot: str | None = None

    def __post_init__(self) -> None:
        if self.area is not None:
            area = (float(self.area[0]), float(self.area[1]))
            object.__setattr__(self, "area", None if area == GeneratorOptions.area else area)
        if self.hand is not None:
            HandKind.from_name(self.hand)
        if self.budget not in ("count", "wall"):
            raise ValueError(f"budget must be count or wall, got {self.budget!r}")
        if self.scene_file is not None and (self.n != len(self.scene_file.scene.objects)
                                            or self.min_gap or self.area is not None):
            raise ValueError(f"job on {self.scene_file.name}: n must be its object count "
                             f"({len(self.scene_file.scene.objects)}), min_gap 0 and no area")

    @classmethod
    def from_file(cls, scene_file: SceneFile, seed: int, method: str, mode: str,
                  hand: str | None = None, budget: str = "count",
                  robot: str | None = None) -> Job:
        """The job running ``scene_file`` with episode seed ``seed``."""
        return cls(len(scene_file.scene.objects), seed, method, mode, scene_file=scene_file,
                   hand=hand, budget=budget, robot=robot)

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
        return HandKind.DISC if self.mode == "planar" else EPISODE_HAND

    @property
    def key(self) -> str:
        if self.scene_file is not None:
            instance = f"{self.scene_file.name}#{self.scene_file.digest}-s{self.seed}"
        else:
            gap = f"-g{self.min_gap:g}" if self.min_gap else ""
            area = "" if self.area is None else f"-a{self.area[0]:g}x{self.area[1]:g}"
            instance = f"gen-n{self.n}-s{self.seed}{gap}{area}"
        # A hand other than the mode's default is part of the key; the default keeps the keys
        # that files written before the hand model have. So is a wall-clock budget.
        default = Job(self.n, self.seed, self.method, self.mode).plan_hand
        hand = "" if self.plan_hand == default else f"|hand-{self.plan_hand}"
        budget = "|wall" if self.mode != "planar" and self.budget == "wall" else ""
        robot = "" if self.robot is None else f"|robot-{self.robot}"
        return f"{instance}|{self.method}|{self.mode}{budget}{hand}{robot}"

    def scene(self) -> Scene:
        """The instance this job runs (with :attr:`robot` when given)."""
        if self.scene_file is None:
            return generate(self.generator_options(), self.seed)
        scene = self.scene_file.scene
        if self.robot is None:
            return scene
        return scene.with_robot(self.robot)

    def generator_options(self) -> GeneratorOptions:
        """What a generated instance is drawn with (:func:`tamp.generator.generate`)."""
        area = {} if self.area is None else {"area": self.area}
        robot = {} if self.robot is None else {"robot": self.robot}
        return GeneratorOptions(n=self.n, min_gap=self.min_gap, **area,  # type: ignore[arg-type]
                                **robot)


def versions() -> dict[str, str]:
    """Package versions that decide a result (read once per process)."""
    return dict(_versions())


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    out = []
    for name in ("vfh-tamp", "pybullet", "ompl", "numpy"):
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            out.append((name, "unknown"))
    return tuple(out)


def gaussian_threshold(method: str) -> float | None:
    """The density threshold ``method`` plans with: gaussian's default, ``None`` for the rest.

    The default is :data:`tamp.task.gaussian.TUNED_THRESHOLD`, read when that module is
    imported from ``tamp/task/gaussian_tuned.json`` (written by ``scripts/tune_gaussian.py``).
    It is read in the process that runs the job, so a record tells what that install used.
    """
    if method != "gaussian":
        return None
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
            "gaussian_threshold": gaussian_threshold(job.method),
            "robot": job.robot or (job.scene_file.scene.robot.model if job.scene_file is not None
                                   else GeneratorOptions.robot)}


def failed_record(job: Job, reason: str) -> dict[str, Any]:
    """The record of a job that produced no result (it raised, or its worker died)."""
    return {**_identity(job), "success": False, "failure_reason": reason, "relocations": None,
            "proven_optimal": None, "execution_time_s": None, "planning_time_s": None,
            "disturbed": None, "wall_time_s": None, "versions": versions()}


def _run(job: Job) -> dict[str, Any]:
    scene = job.scene()
    if job.mode == "planar":
        result = plan(scene, job.method, hand=hand_for(job.plan_hand, scene))
        relocations = None if result.relocations is None else len(result.relocations)
        return {"success": result.feasible, "failure_reason": result.reason,
                "relocations": relocations,
                "execution_time_s": None,
                "planning_time_s": round(result.planning_time_ms / 1e3, 6), "disturbed": 0,
                "proven_optimal": result.proven_optimal,
                **pick_fields(0 if relocations is None else relocations + 1, 0, {})}
    # OMPL, pybullet and fcl come with the executor: only an episode's own process loads them
    from tamp.executor.episode import run_episode
    from tamp.executor.options import EpisodeOptions

    defaults = EpisodeOptions()
    motion = replace(defaults.motion, motion=replace(defaults.motion.motion, budget=job.budget))
    options = replace(defaults, method=job.method, seed=job.seed, physics=job.mode == "physics",
                      motion=motion, plan_hand=job.plan_hand)
    episode = run_episode(scene, options)
    return {"success": episode.success, "failure_reason": episode.failure_reason,
            "proven_optimal": None,  # the executor replans after every pick; see the README
            "relocations": len(episode.relocations),
            "execution_time_s": round(episode.execution_time_s, 3),
            "robot_time_bound_s": round(episode.robot_time_bound_s, 3),
            "staging_bearing_deg": episode.staging_bearing_deg,
            "planning_time_s": round(episode.planning_time_s, 4),
            "disturbed": len(episode.disturbed),
            "disturbed_detail": [f"{d.object}:{d.moved_m:.3f}m/{d.tilted_deg:.1f}deg"
                                 for d in episode.disturbed],
            "pushes": episode.pushes,
            "push_errors": move_errors(episode.push_errors),
            "pulls": episode.pulls,
            "pull_errors": move_errors(episode.pull_errors),
            **pick_fields(episode.picks, episode.picks_substituted, episode.recovery_counts,
                          episode.slides)}


def move_errors(errors: Any) -> list[str]:
    """A record's ``push_errors`` or ``pull_errors``: ``object:error m/tilt deg`` each."""
    return [f"{e.object}:{e.error_m:.3f}m/{e.tilted_deg:.1f}deg" for e in errors]


def pick_fields(picks: int, substituted: int, recoveries: dict[str, int], slides: int = 0
                ) -> dict[str, int]:
    """The record's columns of who chose each move: picks, substitutions, recoveries, and
    how many picks left by a slide-and-pull.

    ``recoveries`` is the total; one ``recovery_<kind>`` column per kind of
    :class:`~tamp.executor.actions.RecoveryKind`, zero where none happened.
    """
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
