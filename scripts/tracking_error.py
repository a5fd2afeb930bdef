"""Measure the tracking error of executed paths against planned ones, in physics.

Each scene (``N:SEED``, generated with the paper's distribution as ``tamp gen`` does) is run
as one physics episode with the options of ``tamp run`` (vfh, seed 0, count budget). A shadow
world kept at the planned state (:class:`tamp.sim.tracking.TrackingMonitor`) is compared with
the executed one 60 times per simulated second. Per segment label the table shows: segments;
the hand's deviation (the largest of its link frames and fingertips; median, 95th percentile
and max over samples); the held object's deviation; the smallest robot and held-object
clearance to another object, planned and executed; the largest clearance lost at one sample;
the objects neither picked nor pushed that moved more than 2 mm during such a segment, and
the most one moved::

    python scripts/tracking_error.py --scenes 20:2 20:11 20:18 10:1 10:2
    python scripts/tracking_error.py --scenes 20:18 --json /tmp/after.json
    python scripts/tracking_error.py --compare /tmp/before.json /tmp/after.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import tamp.executor.episode as episode_module
from tamp.cli import _episode_options
from tamp.executor.episode import run_episode
from tamp.generator import GeneratorOptions, generate
from tamp.sim.interpreter import SegmentInterpreter
from tamp.sim.tracking import SegmentTrack, TrackingMonitor

ORDER = ("transit", "approach", "grasp", "lift", "retreat", "slide", "turn-and-pull", "transfer",
         "carry", "lower", "release", "withdraw", "rise", "return", "push")


@contextmanager
def monitored(holder: dict):
    """Wire a :class:`TrackingMonitor` (made in ``holder`` once the world exists) into the
    executor: the observation, the segments, the physics steps."""
    originals = (episode_module.copy_state, SegmentInterpreter.run,
                 episode_module._Episode._execute)

    def copy_state(source, target):
        originals[0](source, target)
        if "monitor" in holder and source is holder["monitor"].world:
            holder["monitor"].observe()

    def run(self, segment):
        monitor = holder.get("monitor")
        if monitor is None or self.world is not monitor.world:
            return originals[1](self, segment)
        if segment.kind == "move":
            if segment.fingers is not None:
                # shape the hand first, as the interpreter would, so that the samples judge
                # the arm's motion and not the fingers still opening
                c = self.controller
                c.fingers(segment.fingers, seconds=c.reshape_seconds(segment.fingers))
            monitor.begin(segment.label, contact=segment.contact, fingers=segment.fingers)
            originals[1](self, segment)
            monitor.end_segment()
        elif segment.kind == "close":
            monitor.begin("grasp")
            monitor.grasped(segment.object_id, segment.grasp_from_object)
            originals[1](self, segment)
            monitor.end_segment()
        else:
            monitor.begin("release")
            originals[1](self, segment)
            monitor.released(segment.object_id, segment.place_at, segment.fingers)
            monitor.end_segment()

    def execute(self, found, policy, **kwargs):
        monitor = holder.get("monitor")
        if monitor is not None:
            action = found.action
            touched = tuple(m[0] for m in getattr(action, "moved", ()))
            monitor.action((action.object, *touched) if hasattr(action, "object") else touched)
            self.controller.on_setpoint = monitor.step
        return originals[2](self, found, policy, **kwargs)

    episode_module.copy_state = copy_state
    SegmentInterpreter.run = run
    episode_module._Episode._execute = execute
    try:
        yield
    finally:
        (episode_module.copy_state, SegmentInterpreter.run,
         episode_module._Episode._execute) = originals


def run_scene(n: int, seed: int) -> tuple[list[SegmentTrack], dict]:
    scene = generate(GeneratorOptions(n=n), seed)
    holder: dict = {}
    with monitored(holder):
        t0 = time.perf_counter()
        # the options of ``tamp run`` (a count budget: the same episode at any load)
        options = _episode_options("vfh", None, 0, False, None, "count")
        result = run_episode(scene, options,
                             world_ready=lambda w: holder.__setitem__("monitor",
                                                                      TrackingMonitor(w)))
        wall = time.perf_counter() - t0
    monitor = holder["monitor"]
    monitor.close()
    info = {"scene": f"{n}:{seed}", "success": result.success,
            "disturbed": [[d.object, d.moved_m, d.tilted_deg] for d in result.disturbed],
            "picks": sum(s.kind == "pick" for s in result.steps), "wall_s": round(wall, 1)}
    return monitor.tracks, info


def _mm(values) -> float:
    return round(1000.0 * float(values), 1)


def summarise(tracks: list[dict]) -> dict[str, dict]:
    """Per label: count, deviation median/p95/max (mm), clearances (mm), worst loss (mm)."""
    by: dict[str, list[dict]] = defaultdict(list)
    for t in tracks:
        by[t["label"]].append(t)
    rows = {}
    for label in sorted(by, key=lambda k: (ORDER.index(k) if k in ORDER else 99, k)):
        group = by[label]
        dev = np.concatenate([t["hand_deviation"] for t in group])
        held = np.concatenate([t["held_deviation"] for t in group] + [np.zeros(0)])
        judged = [t for t in group if not t["contact"]]
        rows[label] = {
            "count": len(group),
            "median": _mm(np.median(dev)), "p95": _mm(np.percentile(dev, 95)),
            "max": _mm(dev.max()),
            "held_max": _mm(held.max()) if held.size else None,
            "planned": _mm(min(t["planned_clearance"] for t in judged)) if judged else None,
            "executed": _mm(min(t["executed_clearance"] for t in judged)) if judged else None,
            "held_planned": (_mm(min(t["held_planned_clearance"] for t in judged))
                             if judged and held.size else None),
            "held_executed": (_mm(min(t["held_executed_clearance"] for t in judged))
                              if judged and held.size else None),
            "loss": _mm(max(t["worst_loss"] for t in judged)) if judged else None,
            "moved": sum(len(t["moved"]) for t in group),
            "moved_max": _mm(max((m for t in group for m in t["moved"].values()), default=0)),
        }
    return rows


def _cell(v) -> str:
    return "-" if v is None else f"{v:g}"


def table(rows: dict[str, dict], other: dict[str, dict] | None = None) -> str:
    keys = ("count", "median", "p95", "max", "held_max", "planned", "executed",
            "held_planned", "held_executed", "loss", "moved", "moved_max")
    head = ("segment | n | hand dev. median | p95 | max | held max | robot clearance planned "
            "| executed | held clearance planned | executed | worst loss | others moved "
            "| most moved")
    lines = ["| " + head + " |", "|" + "---|" * (len(keys) + 1)]
    for label in rows if other is None else list(dict.fromkeys([*rows, *other])):
        a = rows.get(label, {})
        b = None if other is None else other.get(label, {})
        cells = [_cell(a.get(k)) if b is None else f"{_cell(a.get(k))} / {_cell(b.get(k))}"
                 for k in keys]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", nargs="*", default=["20:2", "20:11", "20:18"],
                        help="N:SEED of generated scenes (default 20:2 20:11 20:18)")
    parser.add_argument("--json", help="also write the raw tracks and episode results here")
    parser.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"),
                        help="print two saved runs side by side (before / after) and stop")
    args = parser.parse_args(argv)
    if args.compare:
        runs = [json.loads(Path(f).read_text()) for f in args.compare]
        print(table(summarise(runs[0]["tracks"]), summarise(runs[1]["tracks"])))
        for a, b in zip(runs[0]["episodes"], runs[1]["episodes"], strict=False):
            print(f"{a['scene']}: disturbed {len(a['disturbed'])} -> {len(b['disturbed'])}"
                  f"  {a['disturbed']} -> {b['disturbed']}")
        return 0
    tracks, episodes = [], []
    for spec in args.scenes:
        n, seed = (int(v) for v in spec.split(":"))
        found, info = run_scene(n, seed)
        tracks += [{**t.__dict__, "scene": spec} for t in found]
        episodes.append(info)
        print(f"{info['scene']}: success {info['success']}, picks {info['picks']}, "
              f"disturbed {info['disturbed']}, {info['wall_s']} s", file=sys.stderr)
    print(table(summarise(tracks)))
    for t in tracks:
        if t["moved"]:
            print(f"{t['scene']} {t['label']} of {','.join(t['acting_on'])}: moved "
                  + ", ".join(f"{o} {m * 1000:.1f} mm" for o, m in t["moved"].items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"tracks": tracks, "episodes": episodes}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
