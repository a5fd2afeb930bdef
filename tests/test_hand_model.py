"""The task layer's hand model: the paper's disc unchanged, the robot's footprint exact."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tamp.core.hand import HandModel
from tamp.generator import GeneratorOptions, generate
from tamp.scenario import load_scene
from tamp.scene import Scene, SceneObject
from tamp.task.geometry import Layout, free_intervals, obstacle_intervals
from tamp.task.hand import DISC, blocked_half_angle
from tamp.task.methods import plan

ROOT = Path(__file__).resolve().parents[1]
#: Plans of the disc model written by the task layer before the hand model existed.
GOLDEN = ROOT / "tests" / "data" / "disc_plans.json"
#: The preshaped JACO hand's footprint at 0.5 rad (as measured before the fitted opening).
HAND = HandModel("robot", radii=(0.0375,), half_width=(0.077,), reach=(0.039,),
                 closed_half_width=(0.051,), closed_reach=(0.047,), stop_short=0.03)
R = 0.0375


def scene_of(*objects: tuple[str, float, float], target: str = "t") -> Scene:
    base = load_scene(ROOT / "scenes" / "default.json")
    return replace(base, objects=tuple(SceneObject(i, x, y, R, 0.12) for i, x, y in objects),
                   target=target)


def footprint_hits(hand: HandModel, radius: float, other: float, d: float,
                   phi: np.ndarray) -> np.ndarray:
    """Brute force: is a disc at distance d, bearing phi from the pull-out direction, hit?"""
    a = -d * np.cos(phi)  # beyond the object's axis, into the shelf
    b = np.abs(d * np.sin(phi))
    hit = np.zeros(phi.shape, dtype=bool)
    for reach, half_width in hand.rectangles(radius):
        side = b - half_width
        depth = np.sqrt(np.clip(other ** 2 - np.clip(side, 0.0, None) ** 2, 0.0, None))
        hit |= (side < other) & (a < reach - hand.stop_short + depth)
    return hit


def test_the_disc_reproduces_the_plans_made_before_the_hand_model_existed() -> None:
    for record in json.loads(GOLDEN.read_text()):
        scene = generate(GeneratorOptions(n=record["n"]), record["seed"])
        result = plan(scene, record["method"], hand=DISC)
        got = [[d.object, round(d.approach_deg, 9), list(d.blockers)] for d in result.decisions]
        assert result.feasible == record["feasible"]
        assert got == record["decisions"], (record["n"], record["seed"], record["method"])
        assert result.hand == "disc"


@pytest.mark.parametrize("d", [0.06, 0.075, 0.09, 0.1, 0.112, 0.116, 0.12, 0.14, 0.2, 0.6])
def test_the_blocked_half_angle_bounds_a_brute_force_sweep_of_the_footprint(d: float) -> None:
    phi = np.linspace(0.0, math.pi, 200_001)
    hit = footprint_hits(HAND, R, R, d, phi)
    gamma = max(float(blocked_half_angle(d, R, reach - HAND.stop_short, half))
                for reach, half in HAND.rectangles(R))
    # never clearer than the footprint ...
    assert not np.any(hit & (phi >= gamma))
    # ... and tight: the last hit direction of the sweep is the bound (to the sweep's step)
    assert phi[hit].max() == pytest.approx(gamma, abs=2e-5)


def test_the_layouts_intervals_block_exactly_where_the_footprint_hits() -> None:
    rng = np.random.default_rng(7)
    for seed in range(6):
        scene = generate(GeneratorOptions(n=10), seed)
        layout = Layout.from_scene(scene, HAND)
        present = layout.all_present()
        thetas = np.radians(np.linspace(-44.0, 44.0, 177)) + rng.uniform(-1e-3, 1e-3)
        for i in range(layout.n):
            owners, beta, gamma, _ = obstacle_intervals(layout, i, present)
            blocked = (np.abs(thetas[:, None] - beta[None, :]) < gamma[None, :]).any(axis=1)
            truth = np.zeros(thetas.shape, dtype=bool)
            for j in set(owners.tolist()):
                phi = np.abs((thetas - layout.beta[i, j] + math.pi) % (2 * math.pi) - math.pi)
                truth |= footprint_hits(HAND, layout.radius[i], layout.radius[j],
                                        layout.distance[i, j], phi)
            assert not np.any(truth & ~blocked), (seed, i)  # never clearer
            # stricter only inside the gap a merged two-arc set leaves (rare)
            assert np.mean(blocked & ~truth) < 0.05, (seed, i)


def test_the_real_hand_closes_more_than_the_half_plane_facing_a_touching_neighbour() -> None:
    # a neighbour touching on the right: the disc leaves t every direction up to 90 deg from it
    scene = scene_of(("t", 0.30, 0.25), ("n", 0.30 + 2 * R + 0.001, 0.25))
    disc = Layout.from_scene(scene)
    robot = Layout.from_scene(scene, HAND)
    assert disc.gamma[0, 1] == pytest.approx(math.pi / 2)  # the paper's clamp
    assert robot.gamma[0, 1] > math.radians(130.0)  # the fingers reach round it
    assert free_intervals(disc, 0, disc.all_present()).shape[0] == 1
    # so within the 45 deg cone the real hand has no way out at all
    assert free_intervals(robot, 0, robot.all_present()).shape[0] == 0


def test_a_neighbour_just_behind_is_cleared_by_the_stop_short() -> None:
    scene = scene_of(("t", 0.30, 0.25), ("n", 0.30, 0.25 + 2 * R + 0.001))
    layout = Layout.from_scene(scene, HAND)
    free = free_intervals(layout, 0, layout.all_present())
    assert free.shape[0] == 1 and free[0, 0] < 0.0 < free[0, 1]  # straight out stays open
    no_stop_short = Layout.from_scene(scene, replace(HAND, stop_short=0.0))
    assert free_intervals(no_stop_short, 0, no_stop_short.all_present()).shape[0] == 0


def test_a_robot_hand_needs_consistent_tables() -> None:
    with pytest.raises(ValueError, match="per radius"):
        HandModel("robot", radii=(0.03, 0.04), half_width=(0.07,), reach=(0.04, 0.04),
                  closed_half_width=(0.05, 0.05), closed_reach=(0.05, 0.05))
    with pytest.raises(ValueError, match="increase"):
        replace(HAND, radii=(0.04, 0.03), half_width=(0.07, 0.07), reach=(0.04, 0.04),
                closed_half_width=(0.05, 0.05), closed_reach=(0.05, 0.05))
    with pytest.raises(ValueError, match="kind"):
        HandModel("claw")
