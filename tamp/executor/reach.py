"""The arm's reach over the shelf floor, measured with the pick's own 3D checks.

:func:`measure_reach` asks, for a lone cylinder at each point of a grid over the shelf floor
and each pull-out direction of the arm's cone that the side walls leave open, for the grasp
the executor's pick plans (:func:`tamp.executor.pick.closable_grasp`: the hand opened to fit
it, the pick's checkers and back-wall steps, verified collision-free IK of pre-grasp, grasp
and retreat). The answers are a :class:`~tamp.core.reach.ReachModel`, which the task layer
reads through the hand it plans with (docs/design.md, "Reach").

A lone cylinder has no neighbour to pass, so its pick would retreat only
:attr:`~tamp.motion.grasps.GraspOptions.min_retreat`; in clutter a retreat runs until the held
object has passed its neighbours (:func:`tamp.motion.grasps.clear_travel`). The measurement
therefore retreats as far as the rule can ask for the paper's objects
(:func:`reach_settings`), or all the way out where that is shorter: the longest retreat a pick
can have there, so the model stays conservative.

The model depends on the robot (its config and URDF), where it stands (the mount, the base's
place in the scene) and the shelf; :func:`reach_key` is a digest of all of them.
:func:`reach_for` finds the model for a scene: the one shipped beside the robot's URDF
(``reach.json``, written by ``python scripts/reach_model.py``) when its key matches, else one
kept in the cache folder (:func:`tamp.robots.hand_cache.cache_dir`), else it is measured now
(minutes) and kept there.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tamp.core.hand import HandModel
from tamp.core.reach import FIRST_DEG, MISSED, REACHED, UNMEASURED, ReachModel
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.checkers import Checkers
from tamp.executor.pick import closable_grasp
from tamp.motion.grasps import GraspOptions, longest_clear_travel
from tamp.outputs import write_text
from tamp.paths import robots_dir
from tamp.robots import get_robot
from tamp.robots.hand_cache import cache_dir
from tamp.scene import Scene, SceneObject
from tamp.sim.world import RobotMount, World, mount_for, staging_bearing
from tamp.task.angles import SEARCH_CONE_DEG, bearing_to_base, wrap
from tamp.task.geometry import Layout, free_intervals, in_intervals

__all__ = ["GRID", "MEASURE_ENV", "MEASURE_LIMIT", "RADIUS", "ReachCase", "measure_reach",
           "cached_path", "reach_cases", "reach_for", "reach_key", "reach_settings",
           "shipped_path"]

_log = logging.getLogger(__name__)

#: Spacing of the positions measured (m).
GRID = 0.02
#: Spacing of the directions measured (deg).
STEP_DEG = 5.0
#: The cylinder measured: the largest of the paper's distribution (m), whose fingers open
#: widest; its height (m).
RADIUS, HEIGHT = 0.0375, 0.12
#: The gap (m) the outermost measured positions keep from the walls. A grasp touching the
#: back wall fails whatever the direction (the fingertips would have to stop short beyond the
#: side grasp's 30 mm), and one 8 mm off it often succeeds, far finer than the grid; objects
#: nearer the walls than this read the outermost cells. Measured on 1,500 random grasps
#: (docs/benchmarks.md, "The reach model"): 1 cm let 1.6 % false reach through, 5 mm 0.65 %,
#: none 0.08 %, and they gave away 5 %, 7.5 % and 8.9 % of the grasps that have IK.
WALL_GAP = 0.005
#: Name of the model file shipped beside a robot's URDF.
SHIPPED = "reach.json"
#: Bumped when what is measured changes: a new key for every scene.
_VERSION = 3
#: The environment variable that turns measuring a missing model off (``0``).
MEASURE_ENV = "TAMP_MEASURE_REACH"
#: Largest measurement made unasked (grasps): about twice the default shelf's.
MEASURE_LIMIT = 20_000
_TARGET = "t"
_SEED = 2024


@dataclass(frozen=True)
class ReachCase:
    """One grasp measured: grid cell (row, column), direction index, position (m), phi (rad)."""

    row: int
    column: int
    k: int
    x: float
    y: float
    phi: float


def _grasp_constants() -> str:
    """The grasp's constants as the key reads them: :class:`GraspOptions`' repr without the
    hand and cylinder axes, which are the robot config's (hashed with it)."""
    grasp = GraspOptions()
    return "GraspOptions(" + ", ".join(
        f"{f.name}={getattr(grasp, f.name)!r}" for f in dataclasses.fields(grasp)
        if f.name not in ("hand_axis", "cylinder_axis")) + ")"


#: Config fields the reach does not depend on: where the URDF is installed, the mount (the
#: mount in use is keyed above), how the hand pushes, and the Cartesian speed.
_NOT_REACH = ("urdf_path", "mount", "pusher", "max_cartesian_speed")


def reach_key(scene: Scene, mount: RobotMount | None = None) -> str:
    """Digest of everything the reach depends on: the robot's config and URDF bytes, the
    mount (default the scene's, :func:`~tamp.sim.world.mount_for`), the staging table's
    bearing where the scene sets its own, the base's place, the shelf, the grasp's constants
    and the grid."""
    robot = get_robot(scene.robot.model)
    mount = mount if mount is not None else mount_for(scene, robot)
    h = hashlib.sha256()
    h.update(json.dumps([_VERSION, scene.robot.model, list(scene.robot.base),
                         [mount.height, mount.yaw_deg],
                         [scene.shelf.width, scene.shelf.depth, scene.shelf.height],
                         GRID, STEP_DEG, RADIUS, HEIGHT, WALL_GAP, SEARCH_CONE_DEG,
                         _grasp_constants()]).encode())
    # the config by value (not where it is installed), and the URDF by its bytes
    config = {f.name: getattr(robot, f.name) for f in dataclasses.fields(robot)
              if f.name not in _NOT_REACH}
    h.update(json.dumps(config, default=str).encode())
    bearing = staging_bearing(scene, robot)
    if bearing != robot.staging_bearing_deg:  # a scene's own table (the config's is above)
        h.update(json.dumps(["staging_bearing_deg", bearing]).encode())
    h.update(Path(robot.urdf_path).read_bytes())
    return h.hexdigest()[:24]


def reach_settings() -> MotionSettings:
    """The motion settings a reach grasp is measured (and checked) with: the pick's, but the
    straight retreat at least as long as the longest a pick of an object up to
    :data:`RADIUS` among neighbours up to that size can have
    (:func:`~tamp.motion.grasps.longest_clear_travel`, 23 cm for the JACO), the full way out
    where that is shorter."""
    settings = MotionSettings()
    grasp = settings.grasp
    return replace(settings, grasp=replace(grasp, min_retreat=max(
        grasp.min_retreat, longest_clear_travel(RADIUS, grasp))))


def _grid(length: float) -> list[float]:
    """Positions from RADIUS + WALL_GAP to ``length`` - RADIUS - WALL_GAP, at most GRID apart,
    evenly spaced."""
    lo, hi = RADIUS + WALL_GAP, length - RADIUS - WALL_GAP
    n = max(int(math.ceil((hi - lo) / GRID - 1e-9)), 1) + 1
    return np.linspace(lo, hi, n).tolist()


def _lone(scene: Scene, x: float, y: float) -> Scene:
    return replace(scene, objects=(SceneObject(_TARGET, x, y, RADIUS, HEIGHT),),
                   target=_TARGET, name="reach")


def reach_cases(scene: Scene, hand: HandModel) -> tuple[list[float], list[float], list[ReachCase]]:
    """The grid (xs, ys) and every grasp to measure, in a fixed order.

    A direction is measured when it lies in the arm's cone (:data:`SEARCH_CONE_DEG` about the
    direction to the base) and the side walls leave the robot hand's straight pull-out open
    there (:func:`tamp.task.geometry.free_intervals` of a lone object). The others are
    :data:`~tamp.core.reach.UNMEASURED`: the first leg of a slide-and-pull, along a
    direction the walls close, is the 3D checks' to decide.
    """
    xs, ys = _grid(scene.shelf.width), _grid(scene.shelf.depth)
    phis = np.radians(FIRST_DEG + STEP_DEG * np.arange(round(180.0 / STEP_DEG) + 1))
    cases = []
    for row, y in enumerate(ys):
        for column, x in enumerate(xs):
            layout = Layout.from_scene(_lone(scene, x, y), hand)
            free = free_intervals(layout, 0, layout.all_present())
            phi0 = bearing_to_base(x, y, scene.robot.base)
            for k, phi in enumerate(phis.tolist()):
                theta = float(wrap(phi - phi0))
                if abs(theta) <= math.radians(SEARCH_CONE_DEG) + 1e-9 and in_intervals(
                        free, theta) and math.sin(phi) < -1e-9:
                    cases.append(ReachCase(row, column, k, x, y, phi))
    return xs, ys, cases


def _solve(args: tuple[Scene, HandModel, RobotMount, Sequence[ReachCase], int]) -> list[bool]:
    """Whether each case has a closable grasp (one world for all of them)."""
    scene, hand, mount, cases, seed = args
    settings = reach_settings()
    out = []
    with World.build(_lone(scene, 0.3, 0.25), mount=mount) as world:
        arm = Arm(world, settings, np.random.default_rng(seed))
        checkers = Checkers(world, _TARGET, settings.margin, preshape=arm.opening(RADIUS))
        try:
            for case in cases:
                world.set_object_pose(_TARGET, world.standing_pose(_TARGET, case.x, case.y))
                checkers.sync()
                lone = _lone(scene, case.x, case.y)
                # each case its own generator: a subset gives the same answers as the whole
                arm.rng = np.random.default_rng([seed, case.row, case.column, case.k])
                _, found = closable_grasp(arm, lone, lone.object(_TARGET), case.phi, arm.home,
                                          checkers, hand)
                out.append(found is not None)
        finally:
            checkers.close()
    return out


def measure_reach(scene: Scene, hand: HandModel, *, mount: RobotMount | None = None,
                  jobs: int = 1,
                  seed: int = _SEED, progress: Callable[[int, int], None] | None = None
                  ) -> ReachModel:
    """Measure the reach model of ``scene``'s robot, mount and shelf (minutes: about 25 ms a
    grasp, some ten thousand grasps on the default shelf).

    Parameters
    ----------
    scene : Scene
        Its robot, base and shelf are measured; its objects are ignored.
    hand : HandModel
        The robot's fitted hand (:func:`tamp.executor.hand.robot_hand`): the grasps' stop-short
        and the side walls' rule for its corridor.
    mount : RobotMount, optional
        Default the scene's (:func:`~tamp.sim.world.mount_for`).
    jobs : int
        Worker processes.
    seed : int
        Seeds every case's IK restarts.
    progress : callable, optional
        Called with (grasps done, grasps in all) after each batch.
    """
    xs, ys, cases = reach_cases(scene, hand)
    batches = [cases[i::max(jobs, 1) * 8] for i in range(max(jobs, 1) * 8)]
    table = np.full((len(ys), len(xs), round(180.0 / STEP_DEG) + 1), UNMEASURED, dtype=np.int8)
    done = 0
    start = time.perf_counter()

    def record(batch: Sequence[ReachCase], answers: list[bool]) -> None:
        nonlocal done
        for case, ok in zip(batch, answers, strict=True):
            table[case.row, case.column, case.k] = REACHED if ok else MISSED
        done += len(batch)
        if progress is not None:
            progress(done, len(cases))

    work = [(scene, hand, mount, batch, seed) for batch in batches if batch]
    if jobs <= 1:
        for item in work:
            record(item[3], _solve(item))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for item, answers in zip(work, pool.map(_solve, work), strict=True):
                record(item[3], answers)
    _log.info("reach measured: %d grasps in %.0f s", len(cases), time.perf_counter() - start)
    return ReachModel(xs=tuple(xs), ys=tuple(ys), step_deg=STEP_DEG,
                      samples=tuple(table.ravel().tolist()), key=reach_key(scene, mount),
                      radius=RADIUS, width=scene.shelf.width, depth=scene.shelf.depth)


def shipped_path(model: str) -> Path:
    """Where the model of robot ``model`` is shipped: ``<robots>/<model>/reach.json``.

    The folder of the robots (:func:`tamp.paths.robots_dir`): a folder robot's own folder,
    beside its URDF; a built-in robot (the Panda, whose URDF is pybullet_data's) gets a
    folder there too, without a ``robot.json``, so the registry does not list it twice.
    """
    return robots_dir() / model / SHIPPED


def cached_path(key: str) -> Path | None:
    """Where the cache keeps the model of ``key`` (``None``: the cache is off)."""
    folder = cache_dir()
    return None if folder is None else folder / f"reach-{key}.json"


def _read(path: Path, key: str) -> ReachModel | None:
    try:
        found = ReachModel.from_json(json.loads(path.read_text(encoding="utf-8")))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        _log.warning("reach model %s unreadable (%s): not used", path, exc)
        return None
    return found if found.key == key else None


def reach_for(scene: Scene, hand: HandModel, mount: RobotMount | None = None, *,
              measure: bool | None = None) -> ReachModel | None:
    """The reach model of ``scene``'s robot, mount and shelf (``hand``: the robot's fitted
    hand, which a measurement grasps with).

    The shipped model when its key matches; else the cache's; else, with ``measure``, one
    measured now (on every core but one) and kept in the cache; else ``None`` (planned
    without the arm's reach, with a warning). ``measure=None`` reads
    ``$TAMP_MEASURE_REACH`` (``0``: never measure; the test suite sets it), else measures
    a shelf of up to :data:`MEASURE_LIMIT` grasps.
    """
    key = reach_key(scene, mount)
    found = _read(shipped_path(scene.robot.model), key)
    if found is not None:
        return found
    folder = cache_dir()
    path = cached_path(key)
    if path is not None:
        found = _read(path, key)
        if found is not None:
            return found
    if measure is None:
        measure = os.environ.get(MEASURE_ENV, "1").strip() not in ("0", "off", "")
    # the grid's size bounds the count before the cases are listed (a large shelf's are many)
    cells = len(_grid(scene.shelf.width)) * len(_grid(scene.shelf.depth))
    count = (len(reach_cases(scene, hand)[2]) if measure and cells <= MEASURE_LIMIT // 10
             else cells * 10)
    if not measure or count > MEASURE_LIMIT:
        why = (f"{count} grasps to measure, more than {MEASURE_LIMIT}" if measure
               else f"${MEASURE_ENV} is off")
        _log.warning("no reach model for this robot, mount and shelf (%s): planning without "
                     "the arm's reach", why)
        return None
    _log.warning("measuring the arm's reach for this robot, mount and shelf: %d grasps, once "
                 "(minutes); %s", count,
                 f"kept in {folder}" if folder is not None else "not kept: the cache is off")
    model = measure_reach(scene, hand, mount=mount, jobs=max((os.cpu_count() or 2) - 1, 1))
    if path is not None:
        try:
            write_text(path, json.dumps(model.to_json()))
        except OSError as exc:
            _log.debug("reach model %s not written: %s", path, exc)
    return model
