#!/usr/bin/env python
"""Benchmark of the motion layer: collision checks per second, then OMPL planners.

1. The collision-check table of ``scripts/bench_collision.py`` (both backends and the
   ``getClosestPoints`` reference, in a 20-object scene).
2. Per planner, ``--queries`` seeded queries from the home configuration to verified,
   collision-free pre-grasp configurations of front objects (y < 0.2 m) and deep objects
   (y > 0.3 m) of a 20-object generated scene (half each, cycling through the objects; a deep
   object's query is made once the blockers of its best direction are gone), with the arm's
   OMPL settings (``tamp.executor.arm.ARM_MOTION``): success
   rate, median and max plan time (whole adapter call: straight-segment check, search,
   simplification, fine re-check), the time-parameterised path duration (toppra, JACO
   velocity and acceleration limits), and the median number of validity checks per query
   (all queries, and the deep ones).

The searches stop on a count of validity checks by default (``--budget count``, the adapter's
``max_checks``); ``--budget wall`` stops them after ``--time-limit`` seconds. OMPL seeds once
per process (``seed_ompl``), so one run is one reproducible sequence (with ``--budget count``,
on any machine at any load).

``--ompl-log DIR`` also writes OMPL's benchmark log format (:mod:`tamp.bench.ompl_log`), one
experiment per query set (front, deep) and planner, ``DIR/<query set>-<planner>.log``; turn
them into a Planner Arena database with ``ompl_benchmark_statistics DIR/*.log -d bench.db``
(installed with ``ompl``).

Run: ``python scripts/bench_motion.py`` (a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import replace
from importlib.metadata import version
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_collision  # noqa: E402

from tamp.bench.ompl_log import Experiment, Run, write_log  # noqa: E402
from tamp.executor.arm import ARM_MOTION  # noqa: E402
from tamp.generator import GeneratorOptions, generate  # noqa: E402
from tamp.motion.grasps import grasp_poses  # noqa: E402
from tamp.motion.ompl_adapter import (  # noqa: E402
    WALL_ONLY_PLANNERS,
    MotionOptions,
    ompl_class_name,
    plan_motion,
    planner_status_names,
    seed_ompl,
)
from tamp.motion.timing import time_parameterize  # noqa: E402
from tamp.sim.collision import make_collision_fn  # noqa: E402
from tamp.sim.ik import solve_ik  # noqa: E402
from tamp.sim.world import World  # noqa: E402
from tamp.task.geometry import Layout  # noqa: E402
from tamp.task.sweep import min_blockers  # noqa: E402

PLANNERS = ("rrtconnect", "rrt", "bitstar", "aorrtc", "prm", "kpiece", "rrtstar")


def pre_grasp(world: World, obj, checker, rng: np.random.Generator) -> np.ndarray | None:
    """A verified pre-grasp of ``obj`` along the direction nearest the base that has one."""
    bx, by = world.scene.robot.base
    phi0 = math.atan2(by - obj.y, bx - obj.x)
    for offset_deg in sorted(range(-45, 46, 5), key=abs):
        phi = phi0 + math.radians(offset_deg)
        if math.sin(phi) >= 0:
            continue
        poses = grasp_poses((obj.x, obj.y), obj.radius, obj.height, phi, world.scene)
        ik = solve_ik(world, poses.pre_grasp, rng=rng, checker=checker)
        if ik is not None:
            return ik.q
    return None


def query_worlds(scene, rng: np.random.Generator):
    """(kind, world, checker, q_goal) for front and deep objects.

    A front object (y < 0.2 m) is queried in the full scene. A deep object (y > 0.3 m) has
    others standing in front of it, so, as in an episode, its query is made once the blockers of
    its best straight direction (the exact sweep) have been relocated.
    """
    layout = Layout.from_scene(scene)
    out = []
    full = World.build(scene)
    full.set_fingers("preshape")
    full_checker = make_collision_fn(full)
    for obj in sorted(scene.objects, key=lambda o: o.y):
        if obj.y < 0.2:
            q = pre_grasp(full, obj, full_checker, rng)
            if q is not None:
                out.append(("front", full, full_checker, q))
        elif obj.y > 0.3:
            i = layout.index(obj.id)
            sweep = min_blockers(layout, i, layout.all_present())
            if sweep.trapped:
                continue
            cleared = replace(scene, target=obj.id).without(layout.ids[j] for j in sweep.blockers)
            world = World.build(cleared)
            world.set_fingers("preshape")
            checker = make_collision_fn(world)
            q = pre_grasp(world, obj, checker, rng)
            if q is not None:
                out.append(("deep", world, checker, q))
            else:
                checker.close()
                world.close()
    return out


def budget_label(options: MotionOptions) -> str:
    """The search budget in words, e.g. ``20000 checks`` or ``2 s``."""
    if options.budget == "count":
        return f"{options.max_checks} checks"
    return f"{options.time_limit_s:g} s"


def experiment(kind: str, name: str, scene, options: MotionOptions, runs: list[Run],
               seed: int, total_s: float) -> Experiment:
    """The OMPL benchmark experiment of one planner on one query set."""
    settings = {"budget": options.budget, "max checks": str(options.max_checks),
                "time limit s": f"{options.time_limit_s:g}",
                "resolution rad": f"{options.resolution:g}",
                "fine factor": str(options.fine_factor), "range rad": f"{options.range}",
                "goal bias": f"{options.goal_bias}", "simplify": str(options.simplify),
                "first solution": str(options.first_solution)}
    setup = (f"{kind} queries: home to verified pre-grasps of the {kind} objects of "
             f"{scene.name} ({len(scene.objects)} objects, JACO arm, 6 joints)\n"
             "tamp.motion.ompl_adapter.plan_motion: straight segment first, the search grown "
             "from the more constrained end, in the focus box then the full bounds, "
             "simplification, fine re-check; time is the whole call\n")
    return Experiment(
        name=f"{scene.name}-{kind}".replace(" ", "_"),
        planner=f"geometric_{ompl_class_name(name)}", runs=tuple(runs), seed=seed, setup=setup,
        settings=settings, parameters={"objects": len(scene.objects)},
        time_limit_s=options.time_limit_s if options.budget == "wall" else math.inf,
        total_s=total_s, version=version("ompl"))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=50)
    parser.add_argument("--budget", choices=("count", "wall"), default="count",
                        help="what stops a search: validity checks (default) or wall time")
    parser.add_argument("--max-checks", type=int, default=ARM_MOTION.max_checks,
                        help="checks per search with --budget count")
    parser.add_argument("--time-limit", type=float, default=ARM_MOTION.time_limit_s,
                        help="seconds per search with --budget wall")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--planners", nargs="+",
                        help=f"default: {' '.join(PLANNERS)} (without "
                             f"{' and '.join(sorted(WALL_ONLY_PLANNERS))} under --budget count)")
    parser.add_argument("--skip-collision", action="store_true")
    parser.add_argument("--ompl-log", type=Path, metavar="DIR",
                        help="also write OMPL benchmark logs here, one per query set and planner")
    args = parser.parse_args(argv)
    left_out = []
    if args.planners is None:
        args.planners = [p for p in PLANNERS
                         if args.budget == "wall" or p not in WALL_ONLY_PLANNERS]
        left_out = [p for p in PLANNERS if p not in args.planners]
    try:  # a planner that cannot honour the budget is refused before any world is built
        options_of = {name: replace(ARM_MOTION, planner=name, budget=args.budget,
                                    max_checks=args.max_checks, time_limit_s=args.time_limit)
                      for name in args.planners}
    except ValueError as exc:
        parser.error(str(exc))
    if not args.skip_collision:
        print("## Collision checks\n")
        bench_collision.main(["--samples", "2000", "--repeats", "5"])
        print()
    seed_ompl(args.seed)
    scene = generate(GeneratorOptions(n=20), args.seed)
    print(f"## Planners: home to pre-grasp in {scene.name} ({len(scene.objects)} objects), "
          f"{args.queries} queries each, budget {budget_label(options_of[args.planners[0]])} "
          "per search\n")
    if left_out:
        print(f"left out: {', '.join(left_out)} (no count budget; run them with --budget "
              "wall)\n")
    targets = query_worlds(scene, np.random.default_rng(args.seed))
    front = [t for t in targets if t[0] == "front"]
    deep = [t for t in targets if t[0] == "deep"]
    pools = (front, deep)
    queries = [pools[k % 2][(k // 2) % len(pools[k % 2])] for k in range(args.queries)]
    robot = targets[0][1].robot
    lower, upper = robot.lower_limits_array, robot.upper_limits_array
    print(f"goals: {len(front)} front and {len(deep)} deep objects with a verified pre-grasp\n")
    print("| planner | success | median ms (front) | median ms (deep) | max ms "
          "| median path s | checks (median) | checks (median, deep) |")
    print("|---|---|---|---|---|---|---|---|")
    statuses = planner_status_names()
    for name in args.planners:
        options = options_of[name]
        times = {"front": [], "deep": []}
        runs = {"front": [], "deep": []}
        spent = {"front": 0.0, "deep": 0.0}
        durations, checks, deep_checks, ok = [], [], [], 0
        for kind, _, checker, q_goal in queries:
            t0 = time.perf_counter()
            result = plan_motion(robot.home_array, q_goal, checker.is_valid, lower, upper,
                                 options)
            times[kind].append(result.plan_time_s * 1e3)
            checks.append(result.n_checks)
            if kind == "deep":
                deep_checks.append(result.n_checks)
            duration = length = segments = None
            if result.success:
                ok += 1
                path = np.asarray(result.path)
                duration = time_parameterize(path, robot.max_velocity_array,
                                             robot.max_acceleration_array).duration
                durations.append(duration)
                length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
                segments = len(path) - 1
            runs[kind].append(Run(result.plan_time_s, result.reason, result.n_checks, length,
                                  segments, duration))
            spent[kind] += time.perf_counter() - t0
        if args.ompl_log is not None:
            for kind in ("front", "deep"):
                if runs[kind]:
                    write_log(args.ompl_log / f"{kind}-{name}.log",
                              experiment(kind, name, scene, options, runs[kind], args.seed,
                                         spent[kind]), statuses)
        every = times["front"] + times["deep"]
        print(f"| {name} | {ok / len(queries):.0%} | {statistics.median(times['front']):.1f} "
              f"| {statistics.median(times['deep']):.1f} | {max(every):.0f} | "
              f"{statistics.median(durations) if durations else float('nan'):.2f} | "
              f"{statistics.median(checks):.0f} | {statistics.median(deep_checks):.0f} |")
    for _, world, checker, _ in targets:
        checker.close()
        world.close()


if __name__ == "__main__":
    main()
