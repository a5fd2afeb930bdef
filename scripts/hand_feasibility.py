#!/usr/bin/env python
"""How many generated instances any sequence of side grasps could solve, under the hand model.

The episode success rate is bounded by the hand, not only by the planner: the preshaped JACO
fingers spread about 7.4 cm to either side of the grasped object's axis, so a neighbour a few
centimetres beside it is hit (``tamp.executor.hand``). This script searches, breadth-first
over removal sets, for *any* order of picks in which every pick has a direction of the
executor's search cone (70 deg around the direction to the robot base, and leaving between the
side walls unless ``--no-walls``) where the hand's planar footprint meets no remaining object,
ending with the target (``tamp.task.clearing``, the executor's own recovery search). The
grasp may stop up to 3 cm short of the object's axis to clear a neighbour behind it;
``--max-backoff 0`` shows the full-depth grasp alone. Instances with no such order cannot
succeed with side grasps whatever the task layer chooses (the footprint is what the executor
searches with; its 3D checks decide, and rarely find more).

The bound is printed for four hands side by side: the fixed 0.5 rad preshape
(``--half-width`` and ``--max-backoff`` change it), the fingers fitted to each object
(``tamp.robots.hand``) with straight pull-outs only, the fitted fingers with the
slide-and-pull as well (``tamp.task.slide``: where a side wall closes a straight pull, slide,
turn and pull out), and those knowing the arm's reach (``tamp.core.reach``, the shipped
model: what the executor uses).

Beside them, the bound with the moves that do not grasp as well (the planar predictions of
``tamp.task.push`` and ``tamp.task.pull``; what the executor does where no order of grasps
exists): an instance counts when the hand finds an order, or after the one or two pushes, or
pushes and pulls (``tamp.task.push_search.ranked_pushes``) that leave one; the last column
with the arm's reach. The prediction is only a proposal; the executor rolls every move out in
physics, so this is an upper bound too.

Run: ``python scripts/hand_feasibility.py`` (N = 4, 6, 8, 10, 20; seeds 0-29; a few seconds).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from tamp.executor.hand import robot_hand, with_reach
from tamp.generator import GeneratorOptions, generate
from tamp.task.clearing import hand_clearing
from tamp.task.hand import PRESHAPED
from tamp.task.push_search import ranked_pushes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[4, 6, 8, 10, 20])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--half-angle", type=int, default=70, help="search cone (deg)")
    parser.add_argument("--no-walls", action="store_true",
                        help="let directions whose straight corridor meets a side wall count")
    parser.add_argument("--half-width", type=float, default=PRESHAPED.half_width[0],
                        help="the fingers' sideways reach incl. margin (m)")
    parser.add_argument("--max-backoff", type=float, default=PRESHAPED.stop_short,
                        help="how far the grasp may stop short of the object's axis (m)")
    parser.add_argument("--max-relocations", type=int, default=11)
    parser.add_argument("--min-gap", type=float, default=0.0)
    args = parser.parse_args()
    fitted = replace(robot_hand("jaco6"), stop_short=args.max_backoff)
    # every generated scene has the benches' shelf, base and mount: one reach model
    reached = with_reach(fitted, generate(GeneratorOptions(n=4), 0))
    hands = {"preshaped": replace(PRESHAPED, half_width=(args.half_width,),
                                  stop_short=args.max_backoff),
             "fitted": replace(fitted, slide=False),
             "fitted + slide": fitted,
             "fitted + slide + reach": reached}
    # the moves that do not grasp, before the order of grasps: (hand, pulls too)
    moves = {"pushes": (fitted, False), "pushes + pulls": (fitted, True),
             "reach + pushes + pulls": (reached, True)}
    print(f"cone +-{args.half_angle} deg, walls {'off' if args.no_walls else 'on'}, preshaped "
          f"half-width {args.half_width:.3f} m, stop-short up to {args.max_backoff:.3f} m, "
          f"min gap {args.min_gap:.3f} m, seeds 0-{args.seeds - 1}\n")
    print("| N | instances | " + " | ".join(f"solvable, {k} hand | fewest relocations, {k}"
                                            for k in hands)
          + " | " + " | ".join(f"solvable, {k} | moves needed (1 / 2), {k}" for k in moves)
          + " |")
    print("|---|---|" + "---|---|" * (len(hands) + len(moves)))
    for n in args.n:
        scenes = [generate(GeneratorOptions(n=n, min_gap=args.min_gap), seed)
                  for seed in range(args.seeds)]
        cells, bare = [], {}
        for name, hand in hands.items():
            found = []
            for scene in scenes:
                picks = hand_clearing(scene, scene.target, half_angle_deg=args.half_angle,
                                      walls=not args.no_walls, hand=hand,
                                      max_picks=args.max_relocations + 1)
                found.append(None if picks is None else len(picks) - 1)
            ok = [k for k in found if k is not None]
            mean = f"{sum(ok) / len(ok):.2f}" if ok else "-"
            cells += [f"{len(ok)} ({100.0 * len(ok) / len(found):.0f} %)", mean]
            bare[name] = found
        for hand, pulls in moves.values():
            grasps_alone = bare["fitted + slide + reach" if hand is reached else "fitted + slide"]
            needed = [_moves_needed(scene, hand, args.half_angle, pulls) if k is None else 0
                      for scene, k in zip(scenes, grasps_alone, strict=True)]
            solved = sum(p is not None for p in needed)
            cells += [f"{solved} ({100.0 * solved / len(scenes):.0f} %)",
                      f"{needed.count(1)} / {needed.count(2)}"]
        print(f"| {n} | {len(scenes)} | " + " | ".join(cells) + " |")


def _moves_needed(scene, hand, half_angle: int, pulls: bool) -> int | None:
    """1 or 2 when that many pushes (and pulls, with ``pulls``) leave the target an order of
    grasps, else None."""
    first, _ = next(ranked_pushes(scene, scene.target, hand, half_angle_deg=half_angle,
                                  pulls=pulls), (None, 0))
    if first is None:
        return None
    return 1 if hand_clearing(first.apply(scene), scene.target, half_angle_deg=half_angle,
                              hand=hand) is not None else 2


if __name__ == "__main__":
    main()
