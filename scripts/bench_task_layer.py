#!/usr/bin/env python
"""Benchmark of the planar task layer: plan quality against the exact optimum, and speed.

Prints two Markdown tables:

1. Per N, over ``--scenes`` generated scenes (the paper's distribution, blocked target), the
   mean (std) number of relocations of every method and its ratio to ``optimal``'s mean.
2. Per N, the median ``vfh`` decision time (one Decision: all of the method's work for one pick)
   and the median ``optimal`` plan time. Beyond N = 20 the object area grows with N to keep
   the density of N = 20 (0.5 x 0.5 m holds about 20 cylinders comfortably, not 500).

Run: ``python scripts/bench_task_layer.py`` (about a minute on 2 cores); ``--hand robot`` plans
for the robot's fitted hand instead of the paper's disc (the layouts' footprint half-angles are
then part of each plan's time).
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import time

import numpy as np

from tamp.core.hand import HandModel
from tamp.executor.hand import hand_for
from tamp.generator import GeneratorOptions, generate
from tamp.task.hand import DISC
from tamp.task.methods import METHODS, plan

QUALITY_N = (4, 6, 8, 10, 15, 20)
SPEED_N = (10, 20, 50, 100, 500)


def options_for(n: int) -> GeneratorOptions:
    """The paper's instances up to N = 20, then an area scaled to keep N = 20's density."""
    scale = math.sqrt(max(1.0, n / 20.0))
    return GeneratorOptions(n=n, area=(0.5 * scale, 0.5 * scale))


def quality(n_values: tuple[int, ...], count: int, hand: HandModel = DISC) -> list[str]:
    methods = list(METHODS)
    rows = ["| N | " + " | ".join(f"{m} mean (std)" for m in methods) + " | "
            + " | ".join(f"{m}/optimal" for m in methods if m != "optimal") + " |",
            "|---" * (2 * len(methods)) + "|"]
    for n in n_values:
        counts: dict[str, list[int]] = {m: [] for m in methods}
        infeasible = dict.fromkeys(methods, 0)
        for seed in range(count):
            scene = generate(GeneratorOptions(n=n), seed)
            for m in methods:
                result = plan(scene, m, hand=hand)
                counts[m].append(len(result.relocations) if result.feasible else 0)
                infeasible[m] += not result.feasible
        best = float(np.mean(counts["optimal"]))
        cells = [f"{np.mean(counts[m]):.2f} ({np.std(counts[m]):.2f})" for m in methods]
        ratios = [f"{np.mean(counts[m]) / best:.2f}" for m in methods if m != "optimal"]
        rows.append(f"| {n} | " + " | ".join(cells) + " | " + " | ".join(ratios) + " |"
                    + (f" infeasible: {infeasible['optimal']}" if infeasible["optimal"] else ""))
    return rows


def speed(n_values: tuple[int, ...], count: int, hand: HandModel = DISC) -> list[str]:
    rows = ["| N | scenes | vfh decisions | vfh median decision (ms) | vfh median plan (ms) "
            "| optimal median plan (ms) | optimal max plan (ms) |",
            "|---|---|---|---|---|---|---|"]
    for n in n_values:
        scenes_here = max(3, count if n <= 20 else count // (n // 20))
        decisions, vfh_plans, optimal_plans = [], [], []
        for seed in range(scenes_here):
            scene = generate(options_for(n), 10_000 + seed)
            result = plan(scene, "vfh", hand=hand)
            decisions += [d.time_ms for d in result.decisions]
            vfh_plans.append(result.planning_time_ms)
            t0 = time.perf_counter()
            plan(scene, "optimal", hand=hand)
            optimal_plans.append((time.perf_counter() - t0) * 1e3)
        rows.append(f"| {n} | {scenes_here} | {len(decisions)} | "
                    f"{statistics.median(decisions):.3f} | {statistics.median(vfh_plans):.2f} | "
                    f"{statistics.median(optimal_plans):.2f} | {max(optimal_plans):.1f} |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=200, help="scenes per N (quality)")
    parser.add_argument("--speed-scenes", type=int, default=40, help="scenes per N (speed)")
    parser.add_argument("--hand", choices=("disc", "robot"), default="disc",
                        help="the hand the task layer plans for")
    parser.add_argument("--speed-n", type=int, nargs="+", default=list(SPEED_N))
    parser.add_argument("--quality-n", type=int, nargs="+", default=list(QUALITY_N))
    args = parser.parse_args()
    hand = hand_for(args.hand, generate(GeneratorOptions(n=4), 0))  # the benches' shelf
    print(f"# Task-layer benchmark ({platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()})\n")
    print(f"Hand: {args.hand}. Relocations over {args.scenes} generated scenes per N (blocked "
          f"target; an infeasible plan counts 0):\n")
    print("\n".join(quality(tuple(args.quality_n), args.scenes, hand)))
    print("\nSpeed (medians; wall time on this machine):\n")
    print("\n".join(speed(tuple(args.speed_n), args.speed_scenes, hand)))


if __name__ == "__main__":
    main()
