"""Record, or compare against a recording, episodes on generated scenes.

Checks that a change to the executor leaves behaviour unchanged. Each episode runs as
``tamp run SCENE --json --seed 0`` (``--kinematic`` unless ``--physics``) in a process of its
own (OMPL seeds once per process), on the bench's scenes (``tamp gen --n N --seed S``).

    python scripts/compare_episodes.py record before.jsonl      # on the old commit
    python scripts/compare_episodes.py record after.jsonl       # on the new one
    python scripts/compare_episodes.py compare before.jsonl after.jsonl

A record keeps the fields that must match: success, relocation ids in order, the pushes (each
push step's pushed ids and distance, in order), the failure's kind (the part of
``failure_reason`` before the first colon) and ``execution_time_s`` as printed. Planning times
may differ and are not compared. Records are appended as episodes finish, and a rerun skips
the episodes already recorded. ``compare`` prints one row per episode and exits 1 if any
differs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

FIELDS = ("success", "relocations", "pushes", "push_steps", "failure_kind", "execution_time_s")


def _episode(scene: Path, n: int, seed: int, method: str, physics: bool) -> dict:
    command = ["tamp", "run", str(scene), "--json", "--seed", "0", "--method", method]
    if not physics:
        command.append("--kinematic")
    run = subprocess.run(command, capture_output=True, text=True)
    result = json.loads(run.stdout)
    reason = result["failure_reason"]
    return {"n": n, "seed": seed, "method": method,
            "mode": "physics" if physics else "kinematic",
            "success": result["success"],
            "relocations": result["relocations"],
            "pushes": result["pushes"],
            "push_steps": [[s["pushed"], s["push_distance_m"]] for s in result["steps"]
                           if s["kind"] == "push"],
            "failure_kind": None if reason is None else reason.split(":")[0],
            "execution_time_s": result["execution_time_s"],
            "planning_time_s": result["planning_time_s"]}


def _record(out: Path, ns: list[int], seeds: int, methods: list[str], physics: bool,
            jobs: int) -> None:
    done = set()
    if out.exists():
        done = {(r["n"], r["seed"], r["method"], r["mode"]) for r in map(json.loads, out.open())}
    with tempfile.TemporaryDirectory() as tmp:
        todo = []
        for n in ns:
            for seed in range(seeds):
                scene = Path(tmp) / f"n{n}-s{seed}.json"
                subprocess.run(["tamp", "gen", "--n", str(n), "--seed", str(seed), "-o",
                                str(scene)], check=True, capture_output=True)
                mode = "physics" if physics else "kinematic"
                todo += [(scene, n, seed, m, physics) for m in methods
                         if (n, seed, m, mode) not in done]
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            for row in pool.map(lambda args: _episode(*args), todo):
                with out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                print(json.dumps(row), flush=True)


def _compare(before: Path, after: Path) -> int:
    def load(path: Path) -> dict:
        return {(r["n"], r["seed"], r["method"]): r for r in map(json.loads, path.open())}

    a, b = load(before), load(after)
    differing = 0
    print(f"{'n':>3} {'seed':>4} {'method':<9} {'same':<5} before -> after")
    for key in sorted(a.keys() | b.keys()):
        ra, rb = a.get(key), b.get(key)
        same = ra is not None and rb is not None and all(ra[f] == rb[f] for f in FIELDS)
        differing += not same

        def show(r: dict | None) -> str:
            if r is None:
                return "missing"
            return (f"{'ok' if r['success'] else r['failure_kind']} "
                    f"{','.join(r['relocations'])} pushes {r['pushes']} "
                    f"{r['execution_time_s']}")

        print(f"{key[0]:>3} {key[1]:>4} {key[2]:<9} {'yes' if same else 'NO':<5} "
              f"{show(ra)}" + ("" if same else f" -> {show(rb)}"))
    print(f"{len(a.keys() | b.keys()) - differing} of {len(a.keys() | b.keys())} episodes match")
    return 1 if differing else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out", type=Path)
    rec.add_argument("--n", type=int, nargs="+", default=[4, 6, 8, 10, 20])
    rec.add_argument("--seeds", type=int, default=10)
    rec.add_argument("--methods", nargs="+", default=["vfh", "baseline"])
    rec.add_argument("--physics", action="store_true", help="step physics (default kinematic)")
    rec.add_argument("--jobs", type=int, default=1, help="episodes run at once")
    cmp = sub.add_parser("compare")
    cmp.add_argument("before", type=Path)
    cmp.add_argument("after", type=Path)
    args = parser.parse_args()
    if args.cmd == "record":
        _record(args.out, args.n, args.seeds, args.methods, args.physics, args.jobs)
        return 0
    return _compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
