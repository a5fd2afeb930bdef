#!/usr/bin/env python
"""Where an episode's planning time goes: a profile of whole episodes, by part of the stack.

Runs ``--scenes`` generated scenes per ``--n`` (``tamp.generator``'s seeds 0, 1, ...) as the
episode bench does (``vfh``, kinematic by default: the planning is the same code as in physics,
only the executed world differs), under :mod:`cProfile`, and prints a Markdown table per N:
the seconds spent inside each part, entered from outside it, and their share of the episodes'
planning time (``planning_time_s``, measured under the profiler too). Parts nest: IK and OMPL
include the collision checks they make, and a push search includes the task layer's tests it
calls, so the shares do not add up to 100 %.

Run: ``python scripts/profile_planning.py --n 10 20 --scenes 8`` (about 10 minutes on one
core).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
from collections.abc import Callable

from tamp.executor.episode import run_episode
from tamp.executor.options import EpisodeOptions
from tamp.generator import GeneratorOptions, generate

Key = tuple[str, int, str]

_PUSH_SEARCH = ("tamp/task/push_search.py", "tamp/task/push.py", "tamp/task/pull.py",
                "tamp/task/clearing.py")


def _in_files(*files: str) -> Callable[[Key], bool]:
    return lambda key: key[0].replace("\\", "/").endswith(files)


def _task(key: Key) -> bool:
    path = key[0].replace("\\", "/")
    return "tamp/task/" in path and not path.endswith(_PUSH_SEARCH)


def _named(file: str, *names: str) -> Callable[[Key], bool]:
    return lambda key: key[0].replace("\\", "/").endswith(file) and key[2] in names


#: (part, which profiled functions belong to it); a part named with a leading space counts
#: the calls OMPL's C code makes too
PARTS: tuple[tuple[str, Callable[[Key], bool]], ...] = (
    ("task layer (plans, layouts, footprints)", _task),
    ("push and pull search", _in_files(*_PUSH_SEARCH)),
    ("push and pull rollouts (physics)", _named("tamp/executor/push.py", "_roll_out")),
    ("IK (with its checks)", _in_files("tamp/sim/ik.py")),
    ("OMPL (with its checks)", _in_files("tamp/motion/ompl_adapter.py")),
    ("collision checks", _named("tamp/sim/pybullet_backend.py", "is_valid", "colliding")),
    (" of them, OMPL's", _named("tamp/motion/ompl_adapter.py", "__call__")),
    ("collision checkers built", _named("tamp/sim/collision.py", "make_collision_fn")),
    ("time parameterisation", _in_files("tamp/motion/timing.py")),
    ("clearance of Cartesian lines", _named("tamp/executor/arm.py", "_near_objects")),
)


def entered(stats: pstats.Stats, member: Callable[[Key], bool], from_c: bool = False
            ) -> tuple[float, int]:
    """Seconds spent in the functions ``member`` selects, counted where they are called from
    outside them (so nested calls count once), and the number of such calls; ``from_c``:
    calls from C count too (else they are inside the Python call that entered the C code)."""
    seconds, calls = 0.0, 0
    for key, (_, _, _, _, callers) in stats.stats.items():  # type: ignore[attr-defined]
        if not member(key):
            continue
        for caller, edge in callers.items():
            # a call back from C (OMPL's validity callbacks, under its solve()) is inside the
            # Python call that started the C code, and counted there
            if not member(caller) and (from_c or caller[0] != "~"):
                seconds += edge[3]
                calls += edge[1]
    return seconds, calls


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--method", default="vfh")
    parser.add_argument("--physics", action="store_true", help="step physics while executing")
    args = parser.parse_args(argv)
    for n in args.n:
        profile = cProfile.Profile()
        planning, episodes = 0.0, []
        for seed in range(args.scenes):
            scene = generate(GeneratorOptions(n=n), seed)
            profile.enable()
            result = run_episode(scene, EpisodeOptions(method=args.method, seed=seed,
                                                       physics=args.physics))
            profile.disable()
            planning += result.planning_time_s
            episodes.append(result.planning_time_s)
        stats = pstats.Stats(profile)
        print(f"\nN = {n}: {args.scenes} scenes, {args.method}, "
              f"{'physics' if args.physics else 'kinematic'}; planning {planning:.1f} s in all "
              f"(under the profiler), median {sorted(episodes)[len(episodes) // 2]:.1f} s\n")
        print("| part | s | share of planning | calls |")
        print("|---|---|---|---|")
        for name, member in PARTS:
            seconds, calls = entered(stats, member, from_c=name.startswith(" "))
            print(f"| {name} | {seconds:.1f} | {100 * seconds / planning:.0f} % | {calls:,} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
