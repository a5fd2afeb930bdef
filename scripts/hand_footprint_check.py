#!/usr/bin/env python
"""The fitted hand's planar footprint against the 3D collision checks, on random placements.

For each object radius the hand is opened to fit it (``tamp.robots.hand.fitted_opening``) and
its footprint is the task layer's :class:`~tamp.core.hand.HandModel`
(``tamp.robots.hand.hand_model``). A lone object ``t`` stands in the shelf; the arm is solved
(IK, fitted fingers) along the straight approach from the pre-grasp into the grasp, and along
the first centimetres of the retreat with the fingers closed. A neighbour cylinder is then put
at random places around ``t``, given in the grasp frame (``a`` along the hand axis, positive
beyond t's axis; ``b`` sideways), and two verdicts are compared:

- the footprint's: the neighbour is hit when its centre lies in either rectangle (preshaped
  strip with the palm, closed fingers) grown by its radius with rounded corners, by the
  executor's own computation (``tamp.task.hand.needed_backoff``); with the stop-short allowed,
  only when no stop-short of at most ``stop_short`` clears it (the grasp then stops short by
  the least that does);
- the 3D checks' (``make_collision_fn``, 3 mm margin): any contact with the neighbour at any
  approach waypoint (fitted fingers), at the grasp and along the retreat (fingers closed), with
  the hand stopped short as the footprint chose.

The footprint must never call clear what the 3D checks find hit. How conservative it is:
along rays through the footprint's boundary (sideways at a random depth, and from behind at a
random sideways offset), how far the neighbour can move inwards from the boundary before the
3D checks find a hit (bisection to 0.25 mm).

Run: ``python scripts/hand_footprint_check.py [--robot panda --target 0.30 0.15]`` (4 radii x
2 directions, 400 placements with and without the stop-short and 40 rays each: about 10 s).
Lengths in the table include the 3 mm margin; "half-width" is the strip's (the fingers', or
the palm's where wider).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tamp.executor.arm import MAX_JOINT_STEP
from tamp.motion.grasps import GraspOptions, cartesian_waypoints, grasp_poses
from tamp.robots import get_robot
from tamp.robots.hand import fitted_opening, hand_model
from tamp.scenario import load_scene
from tamp.scene import Scene, SceneObject
from tamp.sim.collision import DEFAULT_MARGIN, make_collision_fn
from tamp.sim.ik import solve_grasp_ik, solve_ik_path
from tamp.sim.world import World
from tamp.task.hand import needed_backoff

ROOT = Path(__file__).resolve().parents[1]
TARGET_XY = (0.30, 0.22)
NEIGHBOUR_RADII = (0.030, 0.0375)
_PARKED = ((0.05, 0.44), (0.55, 0.44))  # back corners, far from the hand and the arm


def footprint_needs(model, scene: Scene, radius: float, a: float, b: float, r_n: float,
                    phi: float) -> float:
    """Stop-short (m) the footprint needs to clear a neighbour at grasp-frame (a, b); ``-inf``
    for none: the executor's own computation (:func:`tamp.task.hand.needed_backoff`) on the
    target and that neighbour alone."""
    t = scene.object("t")
    x = t.x - a * math.cos(phi) + b * math.sin(phi)
    y = t.y - a * math.sin(phi) - b * math.cos(phi)
    pair = replace(scene, objects=(SceneObject("t", t.x, t.y, radius, 0.12),
                                   SceneObject("n", x, y, r_n, 0.12)))
    return float(needed_backoff(pair, "t", [phi], model)[0, 0])


@dataclass
class Rig:
    """A world with the target, two parked neighbours, and the arm solved along the grasp."""

    world: World
    fitted: object
    closed: object
    approach: np.ndarray  # (K, 6) approach waypoints, pre-grasp to grasp
    retreat: np.ndarray  # (M, 6) grasp and the first retreat waypoints
    phi: float
    scene: Scene

    def hits(self, neighbour: str, a: float, b: float) -> bool:
        """Whether the 3D checks find the neighbour at grasp-frame (a, b) hit."""
        phi = self.phi
        t = self.scene.object("t")
        x = t.x - a * math.cos(phi) + b * math.sin(phi)
        y = t.y - a * math.sin(phi) - b * math.cos(phi)
        w = self.world
        w.set_object_pose(neighbour, w.standing_pose(neighbour, x, y))
        try:
            self.fitted.sync()
            self.closed.sync()
            if any(neighbour in c for q in self.approach for c in self.fitted.colliding(q)):
                return True
            return any(neighbour in c for q in self.retreat for c in self.closed.colliding(q))
        finally:
            park = _PARKED[int(neighbour[1:]) % len(_PARKED)]
            w.set_object_pose(neighbour, w.standing_pose(neighbour, *park))

    def close(self) -> None:
        self.fitted.close()
        self.closed.close()
        self.world.close()


def make_rig(radius: float, phi: float, seed: int = 0, robot_name: str = "jaco6",
             target_xy: tuple[float, float] = TARGET_XY) -> Rig:
    """Solve robot ``robot_name`` for a lone object of ``radius`` at ``target_xy`` (m) pulled
    out along ``phi`` (rad)."""
    base = load_scene(ROOT / "scenes" / "default.json").with_robot(robot_name)
    objects = (SceneObject("t", *target_xy, radius, 0.12),
               *(SceneObject(f"n{k}", *_PARKED[k], r, 0.12)
                 for k, r in enumerate(NEIGHBOUR_RADII)))
    scene = replace(base, objects=objects, target="t")
    world = World.build(scene)
    robot = world.robot
    opening = fitted_opening(robot, radius)
    fitted = make_collision_fn(world, margin=DEFAULT_MARGIN, fingers=opening.array,
                               ignore=(("hand", "t"),))
    closed = make_collision_fn(world, margin=DEFAULT_MARGIN,
                               fingers=robot.finger_positions("closed"), ignore=("t",))
    # the side grasp's frame is turned by the robot's own axes, as the executor's arm does
    grasp = GraspOptions(hand_axis=robot.hand_axis_in_grasp_frame,
                         cylinder_axis=robot.cylinder_axis_in_grasp_frame)
    poses = grasp_poses(target_xy, radius, 0.12, phi, options=grasp)
    # solved as the executor solves a grasp: the grasp first, from home
    ik = solve_grasp_ik(world, poses, "t", approach_checker=fitted, grasp_checker=fitted,
                        retreat_checker=None, rng=np.random.default_rng(seed))
    line = cartesian_waypoints(poses.pre_grasp, poses.grasp, step=0.005)
    approach = None if ik is None else solve_ik_path(world, line, ik.pre_grasp.q, fitted,
                                                     max_joint_step=MAX_JOINT_STEP)
    out = poses.grasp.copy()
    out[:3, 3] += 0.03 * np.array([math.cos(phi), math.sin(phi), 0.0])
    # the hand is what is compared: the held object (and its contact with the floor) is not
    retreat = None if approach is None else solve_ik_path(
        world, cartesian_waypoints(poses.grasp, out, step=0.01), approach[-1], closed,
        max_joint_step=MAX_JOINT_STEP)
    if approach is None or retreat is None:
        raise RuntimeError(f"no IK along the approach and the retreat at "
                           f"{math.degrees(phi):.0f} deg; try another --target")
    return Rig(world, fitted, closed, approach, retreat, phi, scene)


def compare(rig: Rig, model, radius: float, placements: int, stop_short: bool,
            rng: np.random.Generator) -> dict[str, int]:
    """Random neighbour placements: counts of (footprint, 3D) verdicts."""
    counts = {"both_hit": 0, "both_clear": 0, "footprint_only": 0, "missed": 0}
    limit = model.stop_short if stop_short else 0.0
    for _ in range(placements):
        k = int(rng.integers(len(NEIGHBOUR_RADII)))
        r_n = NEIGHBOUR_RADII[k]
        while True:
            a, b = rng.uniform(-0.12, 0.13), rng.uniform(-0.14, 0.14)
            if math.hypot(a, b) >= radius + r_n + 1e-4:
                break
        need = footprint_needs(model, rig.scene, radius, a, b, r_n, rig.phi)
        clear = need <= limit
        # the grasp stops short by what the footprint needs: the neighbour is that much
        # further beyond the hand's grasp frame
        shift = max(need, 0.0) if clear else 0.0
        hit_3d = rig.hits(f"n{k}", a + shift, b)
        key = ("both_hit" if hit_3d else "footprint_only") if not clear else \
            ("missed" if hit_3d else "both_clear")
        counts[key] += 1
    return counts


def slack(rig: Rig, model, radius: float, rays: int, rng: np.random.Generator
          ) -> list[float]:
    """Per ray, how far (m) inside the footprint's boundary the 3D checks first find a hit.

    Full-depth grasp. Sideways rays fix a depth ``a`` in front of the fingertips and move the
    neighbour in along ``b``; rays from behind fix ``b`` within the strip and move it along -a.
    -1: the 3D checks already find a hit on the boundary (the footprint missed it). A ray from
    behind is skipped where the object's own far side lies beyond the fingers.
    """
    out = []
    for j in range(rays):
        k = int(rng.integers(len(NEIGHBOUR_RADII)))
        r_n = NEIGHBOUR_RADII[k]
        (reach, strip), (closed_reach, closed_hw) = model.rectangles(radius)
        reach, strip = float(reach), float(strip)
        if j % 2 == 0:
            a = rng.uniform(-0.06, reach)
            boundary = strip + r_n
            sign = rng.choice([-1.0, 1.0])

            def at(d: float, a=a, sign=sign, boundary=boundary) -> tuple[float, float]:
                return a, sign * (boundary - d)
        else:
            b = rng.uniform(-0.8, 0.8) * float(closed_hw)
            boundary = max(reach, float(closed_reach)) + r_n
            if boundary < math.hypot(radius + r_n, b):
                # the fingers end short of the object's far side (the Panda's pads): there the
                # object itself, not the footprint, keeps a neighbour off
                continue

            def at(d: float, b=b, boundary=boundary) -> tuple[float, float]:
                return boundary - d, b
        if rig.hits(f"n{k}", *at(0.0)):
            out.append(-1.0)  # hit on the footprint's own boundary: it was not conservative
            continue
        lo, hi = 0.0, 0.06
        while not rig.hits(f"n{k}", *at(hi)) and hi < 0.12:
            lo, hi = hi, hi + 0.03
        while hi - lo > 0.00025:
            mid = 0.5 * (lo + hi)
            if rig.hits(f"n{k}", *at(mid)):
                hi = mid
            else:
                lo = mid
        out.append(lo)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radii", type=float, nargs="+", default=[0.030, 0.0325, 0.035,
                                                                   0.0375])
    parser.add_argument("--directions", type=float, nargs="+", default=[-90.0, -65.0],
                        help="pull-out directions (deg)")
    parser.add_argument("--placements", type=int, default=400)
    parser.add_argument("--rays", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robot", default="jaco6", help="a registry name (tamp robots)")
    parser.add_argument("--target", type=float, nargs=2, default=TARGET_XY,
                        metavar=("X", "Y"), help="the lone object's centre (m)")
    args = parser.parse_args()
    robot = get_robot(args.robot)
    model = hand_model(robot)
    rng = np.random.default_rng(args.seed)
    print(f"clearance {model.clearance * 1e3:.1f} mm, stop-short up to "
          f"{model.stop_short * 1e3:.0f} mm, margin {DEFAULT_MARGIN * 1e3:.0f} mm, palm "
          f"half-width {model.palm_half_width * 1e3:.1f} mm; "
          f"neighbours r = {', '.join(f'{r * 1e3:.1f}' for r in NEIGHBOUR_RADII)} mm")
    print("| r (mm) | angle (rad) | clearance (mm) | half-width (mm) | reach (mm) | closed "
          "half-width / reach (mm) | dir (deg) | placements: both hit / both clear / "
          "footprint only / **missed** (full depth; stop-short) | slack (mm): min / median / max |")
    print("|---|---|---|---|---|---|---|---|---|")
    for radius in args.radii:
        opening = fitted_opening(robot, radius)
        (reach, strip), (closed_reach, closed_hw) = model.rectangles(radius)
        for phi_deg in args.directions:
            rig = make_rig(radius, math.radians(phi_deg), args.seed, args.robot,
                           tuple(args.target))
            try:
                full = compare(rig, model, radius, args.placements, False, rng)
                short = compare(rig, model, radius, args.placements, True, rng)
                slacks = np.array(slack(rig, model, radius, args.rays, rng)) * 1e3
            finally:
                rig.close()

            def fmt(c: dict[str, int]) -> str:
                return (f"{c['both_hit']} / {c['both_clear']} / {c['footprint_only']} / "
                        f"**{c['missed']}**")
            print(f"| {radius * 1e3:.2f} | {opening.positions[0]:.3f} | "
                  f"{opening.clearance * 1e3:.1f} | {float(strip) * 1e3:.1f} | "
                  f"{float(reach) * 1e3:.1f} | {float(closed_hw) * 1e3:.1f} / "
                  f"{float(closed_reach) * 1e3:.1f} | {phi_deg:.0f} | {fmt(full)}; "
                  f"{fmt(short)} | {slacks.min():.1f} / {np.median(slacks):.1f} / "
                  f"{slacks.max():.1f} |",
                  flush=True)


if __name__ == "__main__":
    main()
