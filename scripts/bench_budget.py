#!/usr/bin/env python
"""Benchmark of the two budget modes on the very same episodes: count (default) against wall.

Per N and budget, over seeded scenes of the paper's distribution, prints a Markdown table of:
episodes, success rate, mean relocations and execution time (simulated robot time, successful
episodes), the median and 90th percentile of the planning wall time per episode (numpy's
linear percentile), and, on the count row, in how many episodes the two budgets ended alike
(same success, same relocations).

Every episode runs in a process of its own (``tamp.bench.runner``, the engine of
``tamp bench``), the budgets one after the other on the same jobs. Both budgets' records go to
one JSONL (their keys differ), so ``--jsonl OUT`` resumes, and a finished run prints its table
again without running anything.

Run: ``python scripts/bench_budget.py`` (N = 10, seeds 0-9, vfh, kinematic: 20 episodes, about
2 minutes on 2 workers), or e.g. ``--n 10 20 --seeds 10``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from tamp.bench.job import Job
from tamp.bench.runner import read_records, run_batch

BUDGETS = ("count", "wall")


def _mean(values: list[float]) -> str:
    return f"{statistics.fmean(values):.2f}" if values else "-"


def table(records: list[dict[str, Any]]) -> list[str]:
    """The Markdown table of ``records`` (both budgets, any N)."""
    rows = ["| N | budget | episodes | success | relocations mean | execution time s mean "
            "| planning wall s median | planning wall s p90 | same outcome in both |",
            "|---|---|---|---|---|---|---|---|---|"]
    by = {(r["n"], r["budget"], r["seed"]): r for r in records}
    for n in sorted({r["n"] for r in records}):
        for budget in BUDGETS:
            group = [r for (m, b, _), r in sorted(by.items()) if m == n and b == budget]
            if not group:
                continue
            ok = [r for r in group if r["success"]]
            planning = [r["planning_time_s"] for r in group if r["planning_time_s"] is not None]
            same = "-"
            if budget == "count":
                pairs = [(r, by.get((n, "wall", r["seed"]))) for r in group]
                pairs = [(a, b) for a, b in pairs if b is not None]
                alike = sum((a["success"], a["relocations"]) == (b["success"], b["relocations"])
                            for a, b in pairs)
                same = f"{alike} of {len(pairs)}" if pairs else "-"
            median = f"{np.median(planning):.2f}" if planning else "-"
            p90 = f"{np.percentile(planning, 90):.2f}" if planning else "-"
            rows.append(f"| {n} | {budget} | {len(group)} | {100.0 * len(ok) / len(group):.0f} % "
                        f"| {_mean([r['relocations'] for r in ok])} "
                        f"| {_mean([r['execution_time_s'] for r in ok])} "
                        f"| {median} | {p90} | {same} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[10])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..K-1 per N")
    parser.add_argument("--method", default="vfh")
    parser.add_argument("--mode", choices=("kinematic", "physics"), default="kinematic")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--jsonl", default=None, help="append the records here and resume")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as scratch:
        out = Path(args.jsonl) if args.jsonl else Path(scratch) / "episodes.jsonl"
        keys = set()
        for budget in BUDGETS:  # one budget after the other: each batch has the machine alike
            jobs = [Job(n, seed, args.method, args.mode, budget=budget) for n in args.n
                    for seed in range(args.seeds)]
            keys |= {j.key for j in jobs}
            for _ in run_batch(jobs, out, workers=args.workers, resume=True):
                pass
        records = [r for r in read_records(out) if r["key"] in keys]
    sys.stdout.write(f"{args.method}, {args.mode}, seeds 0-{args.seeds - 1}\n\n"
                     + "\n".join(table(records)) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
