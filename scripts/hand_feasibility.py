#!/usr/bin/env python
"""How many generated instances any sequence of side grasps could solve, under the hand model.

The episode success rate is bounded by the hand, not only by the planner: the preshaped JACO
fingers spread about 7.4 cm to either side of the grasped object's axis, so a neighbour a few
centimetres beside it is hit (``tamp.executor.hand``). This script searches, breadth-first
over removal sets, for *any* order of picks in which every pick has a direction of the
executor's search cone (70 deg around the direction to the robot base, and leaving between the
side walls unless ``--no-walls``) where the hand's planar footprint meets no remaining object,
ending with the target. Instances with no such order cannot succeed with side grasps whatever
the task layer chooses (the footprint is what the executor searches with; its 3D checks
decide, and rarely find more).

Run: ``python scripts/hand_feasibility.py`` (N = 4, 6, 8, 10, 20; seeds 0-29; about a minute).
"""

from __future__ import annotations

import argparse
import math
from collections import deque

from tamp.executor.hand import HandFootprint, hand_hits, leaves_between_walls
from tamp.generator import GeneratorOptions, generate
from tamp.scene import Scene


def pickable(scene: Scene, object_id: str, half_deg: int, walls: bool,
             footprint: HandFootprint) -> bool:
    """True if some direction of the cone lets the hand reach ``object_id`` clear of others."""
    obj = scene.object(object_id)
    base_x, base_y = scene.robot.base
    phi0 = math.atan2(base_y - obj.y, base_x - obj.x)
    for k in range(-half_deg, half_deg + 1):
        phi = phi0 + math.radians(k)
        if math.sin(phi) >= 0.0:
            continue
        if walls and not leaves_between_walls(scene, object_id, phi):
            continue
        if not hand_hits(scene, object_id, phi, footprint):
            return True
    return False


def fewest_picks(scene: Scene, half_deg: int, walls: bool, footprint: HandFootprint,
                 max_relocations: int) -> int | None:
    """Fewest relocations before the target is pickable, or None within ``max_relocations``."""
    queue: deque[frozenset[str]] = deque([frozenset()])
    depth = {frozenset(): 0}
    while queue:
        removed = queue.popleft()
        current = scene.without(removed)
        if pickable(current, scene.target, half_deg, walls, footprint):
            return depth[removed]
        if depth[removed] >= max_relocations:
            continue
        for obj in current.objects:
            after = removed | {obj.id}
            if obj.id == scene.target or after in depth:
                continue
            if pickable(current, obj.id, half_deg, walls, footprint):
                depth[after] = depth[removed] + 1
                queue.append(after)
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[4, 6, 8, 10, 20])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--half-angle", type=int, default=70, help="search cone (deg)")
    parser.add_argument("--no-walls", action="store_true",
                        help="let directions whose straight corridor meets a side wall count")
    parser.add_argument("--half-width", type=float, default=HandFootprint().half_width,
                        help="the fingers' sideways reach incl. margin (m)")
    parser.add_argument("--max-relocations", type=int, default=6)
    parser.add_argument("--min-gap", type=float, default=0.0)
    args = parser.parse_args()
    footprint = HandFootprint(half_width=args.half_width)
    print(f"cone +-{args.half_angle} deg, walls {'off' if args.no_walls else 'on'}, finger "
          f"half-width {args.half_width:.3f} m, min gap {args.min_gap:.3f} m, seeds 0-"
          f"{args.seeds - 1}\n")
    print("| N | instances | solvable by side grasps | fewest relocations, mean |")
    print("|---|---|---|---|")
    for n in args.n:
        found = []
        for seed in range(args.seeds):
            scene = generate(GeneratorOptions(n=n, min_gap=args.min_gap), seed)
            found.append(fewest_picks(scene, args.half_angle, not args.no_walls, footprint,
                                      args.max_relocations))
        ok = [k for k in found if k is not None]
        mean = f"{sum(ok) / len(ok):.2f}" if ok else "-"
        print(f"| {n} | {len(found)} | {len(ok)} ({100.0 * len(ok) / len(found):.0f} %) "
              f"| {mean} |")


if __name__ == "__main__":
    main()
