"""Loading and planning a very large scene: wall time and peak memory, as a table.

Writes a scene of N cylinders (default 10,000) on a jittered grid in a square shelf (8 x 8 m
for 10,000: one 3 cm object per 8 cm cell), then measures, each in a fresh Python process so
that peaks do not mix:

- ``load``: ``load_scene`` (read, parse, validate, overlap check);
- ``load + plan vfh``: the same, then ``plan(scene, "vfh")``.

Peak memory is the process's peak resident set (``ru_maxrss``), and beside it the increase
over the same process after its imports (the interpreter, numpy and tamp take ~40 MB before
any scene exists). The target (docs/benchmarks.md, "Large scenes"): loading 10,000 objects in
under 2 s and 300 MB.

Usage::

    python scripts/bench_large_scene.py [--objects 10000 20000] [--skip-plan]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

#: What one measuring process runs: imports, baseline, the stage, then one JSON line.
_MEASURE = """
import json, resource, sys, time
from tamp.scene import Scene
from tamp.scenario import load_scene
from tamp.task.methods import plan
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
scene = load_scene(sys.argv[1])
load_s = time.perf_counter() - t0
plan_s = None
if sys.argv[2] == "plan":
    t1 = time.perf_counter()
    result = plan(scene, "vfh")
    plan_s = time.perf_counter() - t1
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"load_s": load_s, "plan_s": plan_s, "peak_kb": peak, "base_kb": base}))
"""


def large_scene(n: int, seed: int = 0) -> dict:
    """A valid scene dict: n cylinders of radius 3 cm, one per 8 cm cell, jittered 1 cm."""
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(n))
    cell, radius = 0.08, 0.03
    k = np.arange(n)
    jitter = rng.uniform(-0.01, 0.01, (n, 2))
    x = cell * (k % side + 0.5) + jitter[:, 0]
    y = cell * (k // side + 0.5) + jitter[:, 1]
    objects = [{"id": f"o{i}", "x": float(x[i]), "y": float(y[i]), "radius": radius,
                "height": 0.12} for i in range(n)]
    width = cell * side
    return {"name": f"large-{n}", "shelf": {"width": width, "depth": width, "height": 0.3,
                                            "wall_thickness": 0.02},
            "robot": {"base": [width / 2, -0.2], "gripper_radius": 0.035,
                      "approach_half_angle_deg": 45.0},
            "safety_margin": 0.002, "target": f"o{int(rng.integers(n))}", "objects": objects}


def measure(path: Path, stage: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _MEASURE, str(path), stage],
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, nargs="+", default=[10_000])
    parser.add_argument("--skip-plan", action="store_true", help="Measure loading only.")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.objects:
            path = Path(tmp) / f"large-{n}.json"
            path.write_text(json.dumps(large_scene(n)))
            size_kb = path.stat().st_size / 1e3
            stages = ["load"] if args.skip_plan else ["load", "plan"]
            for stage in stages:
                m = measure(path, stage)
                rows.append((n, size_kb, "load" if stage == "load" else "load + plan vfh",
                             m["load_s"], m["plan_s"], m["peak_kb"] / 1e3,
                             (m["peak_kb"] - m["base_kb"]) / 1e3))
    print("| objects | file KB | stage | load wall s | plan wall s | peak RSS MB | "
          "over imports MB |")
    print("|---|---|---|---|---|---|---|")
    for n, size_kb, stage, load_s, plan_s, peak, over in rows:
        plan_cell = "-" if plan_s is None else f"{plan_s:.2f}"
        print(f"| {n:,} | {size_kb:,.0f} | {stage} | {load_s:.2f} | {plan_cell} | {peak:,.0f} | "
              f"{over:,.0f} |")


if __name__ == "__main__":
    main()
