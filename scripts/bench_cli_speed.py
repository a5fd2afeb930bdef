"""How long the commands a newcomer types take at scale: wall time of each, as a table.

Every command runs as its own process (``python -m tamp.cli ...``), so the figures include
the imports a user pays for. Each is run ``--runs`` times and the median is reported; a run
that exceeds ``--timeout`` seconds is stopped and reported as ``> T s``. The cases:

- ``gen --n 5000 --area 10 10``: drawing a large scene;
- ``plan --method M`` on that scene, for vfh, baseline and gaussian, with the robot hand (the
  default) and the disc;
- ``show`` on a 2-object scene (``scenes/trapped-by-walls.json``), with each hand.

``--pythonpath DIR`` measures another checkout (e.g. the commit before a change), so that
before and after can be measured side by side on the same machine, under the same load.

Usage::

    python scripts/bench_cli_speed.py [--runs 3] [--timeout 120] [--pythonpath DIR]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SMALL_SCENE = ROOT / "scenes" / "trapped-by-walls.json"


def timed(args: list[str], env: dict[str, str], timeout: float) -> float | None:
    """Wall time (s) of ``python -m tamp.cli *args``; None past ``timeout``."""
    t0 = time.perf_counter()
    try:
        subprocess.run([sys.executable, "-m", "tamp.cli", *args], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    return time.perf_counter() - t0


def median_text(times: list[float | None], timeout: float) -> str:
    if any(t is None for t in times):
        return f"> {timeout:.0f} s"
    return f"{statistics.median(t for t in times if t is not None):.2f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--timeout", type=float, default=120.0)
    parser.add_argument("--pythonpath", type=Path, default=ROOT)
    parser.add_argument("--n", type=int, default=5000)
    args = parser.parse_args()
    env = {**os.environ, "PYTHONPATH": str(args.pythonpath.resolve())}
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "large.json"
        cases: list[tuple[str, list[str]]] = [
            (f"gen --n {args.n} --area 10 10",
             ["gen", "--n", str(args.n), "--seed", "0", "--area", "10", "10", "-o", str(scene)])]
        for method in ("vfh", "baseline", "gaussian"):
            for hand in ("robot", "disc"):
                cases.append((f"plan --method {method} --hand {hand} (N = {args.n})",
                              ["plan", str(scene), "--method", method, "--hand", hand]))
        for hand in ("robot", "disc"):
            cases.append((f"show --hand {hand} (2 objects)",
                          ["show", str(SMALL_SCENE), "--hand", hand, "-o",
                           str(Path(tmp) / "show.png")]))
        print(f"| command | median of {args.runs} |")
        print("|---|---:|")
        for label, cli in cases:
            times: list[float | None] = []
            for _ in range(args.runs):
                times.append(timed(cli, env, args.timeout))
                if times[-1] is None:
                    break  # one timeout is enough to know
            print(f"| `{label}` | {median_text(times, args.timeout)} |", flush=True)


if __name__ == "__main__":
    main()
