"""Reachability map of side grasps over the default object area (the issue's requirement).

Over a 2 cm grid of positions of a 7.5 cm cylinder standing alone in the default shelf (the
whole footprint inside the 0.5 m x 0.5 m object area), take every pull-out direction on a 5 deg
step that the planar exact test allows (the cone intersected with the wall window), and ask
for verified, collision-free IK of the pre-grasp, the grasp and the retreat
(:func:`tamp.sim.ik.solve_grasp_ik`):

- pre-grasp: fingers preshaped, the arm against the shelf, the staging table and the cylinder;
- grasp: fingers preshaped, the hand may touch the cylinder (it is about to hold it);
- retreat: fingers closed, holding the cylinder, which is checked against everything too.

Each case draws its random IK seeds from its own generator, seeded by (seed, case index), so
a strided subset gives the same answers as the full map. ``tests/test_grasps_ik.py`` runs a
subset; run this script for the full map::

    python scripts/reachability_map.py            # full map, prints the rate and the misses
    python scripts/reachability_map.py --stride 7 # every 7th case
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from tamp.motion.grasps import grasp_poses
from tamp.paths import DEFAULT_SCENE
from tamp.scene import Scene, SceneObject
from tamp.sim.collision import make_collision_fn
from tamp.sim.ik import IKOptions, solve_grasp_ik, solve_ik
from tamp.sim.world import DEFAULT_MOUNT, RobotMount, StagingArea, World
from tamp.task.geometry import Layout, free_intervals, in_intervals

RADIUS = 0.0375
HEIGHT = 0.12
#: the default object area: x in [0.05, 0.55], y in [0, 0.5] (m)
AREA = ((0.05, 0.55), (0.0, 0.5))
GRID = 0.02
DIRECTION_STEP_DEG = 5.0
TARGET = "t"
SEED = 2024


@dataclass(frozen=True)
class Case:
    """One grasp of the map: position (m), approach-frame direction (deg), world phi (rad)."""

    index: int
    x: float
    y: float
    theta_deg: float
    phi: float


@dataclass(frozen=True)
class Miss:
    """A case without a verified solution, and the first pose that failed."""

    case: Case
    stage: str

    def __str__(self) -> str:
        c = self.case
        return f"({c.x:.4f}, {c.y:.4f}) theta {c.theta_deg:+.0f} deg: {self.stage}"


@dataclass(frozen=True)
class MapResult:
    cases: int
    misses: tuple[Miss, ...]
    seconds: float

    @property
    def rate(self) -> float:
        return 1.0 - len(self.misses) / self.cases if self.cases else 1.0


def lone_scene(base: Scene, x: float, y: float) -> Scene:
    return replace(base, objects=(SceneObject(TARGET, x, y, RADIUS, HEIGHT),), target=TARGET,
                   name="reachability")


def map_cases(base: Scene) -> list[Case]:
    """Every (position, direction) of the map, in a fixed order."""
    (x0, x1), (y0, y1) = AREA
    xs = np.arange(x0 + RADIUS, x1 - RADIUS + 1e-9, GRID)
    ys = np.arange(y0 + RADIUS, y1 - RADIUS + 1e-9, GRID)
    thetas = np.arange(-90.0, 90.0 + 1e-9, DIRECTION_STEP_DEG)
    cases = []
    for x in xs.tolist():
        for y in ys.tolist():
            layout = Layout.from_scene(lone_scene(base, x, y))
            free = free_intervals(layout, 0, layout.all_present())
            for theta in thetas.tolist():
                if in_intervals(free, math.radians(theta)):
                    cases.append(Case(len(cases), x, y, theta,
                                      float(layout.phi0[0]) + math.radians(theta)))
    return cases


def _first_failure(world, poses, checkers, rng, options) -> str:
    approach, grasp_checker, retreat = checkers
    grasp = solve_ik(world, poses.grasp, rng=rng, checker=grasp_checker, options=options)
    if grasp is None:
        return "grasp"
    if solve_ik(world, poses.pre_grasp, seeds=(grasp.q,), rng=rng, checker=approach,
                options=options) is None:
        return "pre-grasp"
    return "retreat"


def run_map(cases: list[Case], *, base: Scene | None = None, mount: RobotMount = DEFAULT_MOUNT,
            staging: StagingArea | None = None, seed: int = SEED,
            options: IKOptions | None = None) -> MapResult:
    """Solve every case; return the misses."""
    base = base if base is not None else Scene.load(DEFAULT_SCENE)
    start = time.perf_counter()
    misses = []
    with World.build(lone_scene(base, 0.3, 0.25), mount=mount, staging=staging) as world:
        world.set_fingers("preshape")
        approach = make_collision_fn(world)
        grasp_checker = make_collision_fn(world, ignore=(("hand", TARGET),))
        world.set_fingers("closed")
        retreat = make_collision_fn(world)
        world.set_fingers("open")
        checkers = (approach, grasp_checker, retreat)
        for case in cases:
            world.set_object_pose(TARGET, world.standing_pose(TARGET, case.x, case.y))
            for checker in checkers:
                checker.sync()
            poses = grasp_poses((case.x, case.y), RADIUS, HEIGHT, case.phi, base)
            rng = np.random.default_rng([seed, case.index])
            found = solve_grasp_ik(world, poses, TARGET, approach_checker=approach,
                                   grasp_checker=grasp_checker, retreat_checker=retreat,
                                   rng=rng, options=options)
            if found is None:
                rng = np.random.default_rng([seed, case.index])
                misses.append(Miss(case, _first_failure(world, poses, checkers, rng, options)))
        for checker in checkers:
            checker.close()
    return MapResult(len(cases), tuple(misses), time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stride", type=int, default=1, help="take every k-th case")
    parser.add_argument("--offset", type=int, default=0, help="first case of the stride")
    parser.add_argument("--mount-height", type=float, default=DEFAULT_MOUNT.height,
                        help="base plate z below the shelf floor (m)")
    parser.add_argument("--staging", type=float, nargs=5, metavar=("CX", "CY", "SX", "SY", "Z"),
                        help="staging table centre, size and top height (m)")
    parser.add_argument("--seed", type=int, default=SEED)
    args = parser.parse_args(argv)
    staging = None
    if args.staging:
        cx, cy, sx, sy, top = args.staging
        staging = StagingArea(centre=(cx, cy), size=(sx, sy), top_z=top)
    cases = map_cases(Scene.load(DEFAULT_SCENE))[args.offset::args.stride]
    result = run_map(cases, mount=replace(DEFAULT_MOUNT, height=args.mount_height),
                     staging=staging, seed=args.seed)
    print(f"mount height {args.mount_height:+.3f} m, {result.cases} grasps, "
          f"{len(result.misses)} misses, rate {result.rate:.2%}, "
          f"{1e3 * result.seconds / max(result.cases, 1):.1f} ms per grasp")
    stages: dict[str, int] = {}
    for miss in result.misses:
        stages[miss.stage] = stages.get(miss.stage, 0) + 1
    print("misses by first failing pose:", stages or "none")
    for miss in result.misses:
        print("  miss", miss)
    return 0


if __name__ == "__main__":
    sys.exit(main())
