"""The push and pull search with the incremental clearing table against the whole one.

For each generated scene whose target has no order of grasps (where the episode's push policy
searches), ranks every push and pull (``tamp.task.push_search.ranked_pushes``, the robot hand
with the arm's reach, pulls on) twice, alternating: scoring each move on the footprint
search's table of the scene with only the moved objects computed again
(``incremental=True``, ``tamp.task.clearing.ClearingTables``), and computing every table
whole (``incremental=False``). It checks that both yield the very same moves, and prints the
median wall time of each and their ratio, per scene and over all::

    python scripts/bench_push_search.py                 # N = 10 and 20, seeds 0-29
    python scripts/bench_push_search.py --n 20 --seeds 10 --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import time

from tamp.executor.hand import hand_for
from tamp.generator import GeneratorOptions, generate
from tamp.task.clearing import hand_clearing
from tamp.task.push_search import ranked_pushes


def _timed(scene, hand, incremental: bool) -> tuple[float, list]:
    start = time.perf_counter()
    found = [(type(m).__name__, m, n)
             for m, n in ranked_pushes(scene, scene.target, hand, incremental=incremental)]
    return time.perf_counter() - start, found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print("| N | seed | moves found | incremental s (median) | whole s (median) | ratio | same |")
    print("|---|---|---|---|---|---|---|")
    ratios, all_fast, all_slow = [], [], []
    for n in args.n:
        for seed in range(args.seeds):
            scene = generate(GeneratorOptions(n=n), seed)
            hand = hand_for("robot", scene)
            if hand_clearing(scene, scene.target, hand=hand) is not None:
                continue  # an order of grasps exists: the policy searches no push
            fast, slow, same = [], [], True
            for _ in range(args.repeats):
                t_fast, found_fast = _timed(scene, hand, True)
                t_slow, found_slow = _timed(scene, hand, False)
                fast.append(t_fast)
                slow.append(t_slow)
                same &= found_fast == found_slow
            f, s = statistics.median(fast), statistics.median(slow)
            ratios.append(f / s)
            all_fast.append(f)
            all_slow.append(s)
            print(f"| {n} | {seed} | {len(found_fast)} | {f:.2f} | {s:.2f} | {f / s:.2f} "
                  f"| {'yes' if same else 'NO'} |", flush=True)
    if ratios:
        print(f"\n{len(ratios)} scenes: median {statistics.median(all_fast):.2f} s incremental "
              f"against {statistics.median(all_slow):.2f} s whole; median ratio "
              f"{statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
