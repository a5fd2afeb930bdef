"""Specifications of the in-shelf placement fallback (used once the staging area is full)."""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from pathlib import Path

import pytest

from tamp.executor.episode import run_episode
from tamp.executor.hand import robot_hand
from tamp.executor.options import EpisodeOptions
from tamp.executor.policy import PolicyOptions
from tamp.executor.push_policy import PushPolicyOptions
from tamp.generator import GeneratorOptions, generate
from tamp.scenario import load_scene
from tamp.scene import Scene, SceneObject
from tamp.task.geometry import Layout, free_intervals, in_intervals, wrap
from tamp.task.hand import hand_hits
from tamp.task.methods import get_method
from tamp.task.placement import shelf_spots

ROOT = Path(__file__).resolve().parents[1]
VFH = get_method("vfh")

#: The bundled JACO's hand, its fingers fitted to each object.
HAND = robot_hand("jaco6")


def default_scene() -> Scene:
    return load_scene(ROOT / "scenes" / "default.json")


@pytest.mark.parametrize("seed", range(6))
def test_every_spot_obeys_the_three_rules(seed: int) -> None:
    scene = generate(GeneratorOptions(n=8), seed)
    plan = VFH(scene)
    assert plan.relocations, "the generator draws blocked targets"
    obstacle = plan.relocations[0]
    obj = scene.object(obstacle)
    rest = scene.without([obstacle])
    budget = len(VFH(rest).relocations)
    spots = shelf_spots(scene, obstacle, VFH, limit=3, hand=HAND)
    assert len(spots) == 3, "eight objects leave room for three spots"
    for spot in spots:
        # 1. it overlaps nothing (the scene contract validates it) ...
        placed = rest.with_objects((*rest.objects, obj.moved(spot.x, spot.y)))
        # 2. ... the object is accessible there, along the direction returned ...
        layout = Layout.from_scene(placed)
        i = layout.index(obstacle)
        theta = float(wrap(spot.phi - layout.phi0[i]))
        assert in_intervals(free_intervals(layout, i, layout.all_present()), theta)
        # 3. ... and it blocks neither the target nor the rest of the plan.
        after = VFH(placed)
        assert after.feasible
        assert obstacle not in after.relocations
        assert len(after.relocations) <= budget


def test_spots_far_from_the_target_come_first_among_equals() -> None:
    scene = default_scene()
    spots = shelf_spots(scene, "o2", VFH, limit=6, hand=HAND)
    assert spots
    target = scene.object(scene.target)
    assert all(math.hypot(s.x - target.x, s.y - target.y) > 0.1 for s in spots)


def test_a_full_shelf_offers_no_spot() -> None:
    # A row of objects across the whole front: any other place is behind them (blocked), and
    # a place in the row would overlap.
    shelf = default_scene().shelf
    row = [SceneObject(id=f"f{k}", x=0.06 + 0.08 * k, y=0.06, radius=0.035, height=0.12)
           for k in range(7)]
    back = SceneObject(id="t", x=0.30, y=0.40, radius=0.035, height=0.12)
    scene = replace(default_scene(), shelf=shelf, objects=(*row, back), target="t").validated()
    assert shelf_spots(scene, "f3", VFH, hand=HAND) == ()


def test_with_no_staging_slot_the_obstacle_goes_into_the_shelf_and_the_target_comes_out() -> None:
    scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
    result = run_episode(scene, EpisodeOptions(physics=False, staging_slots=0))
    assert result.success, result.failure_reason
    moved = [s for s in result.steps if s.kind == "pick" and not s.is_target]
    assert moved and all(s.placed_in == "shelf" for s in moved)
    assert any(r.kind == "shelf_placement" for s in moved for r in s.recoveries)
    for step in moved:  # each put-down spot is inside the shelf
        x, y = step.placed_at
        assert 0.0 < x < scene.shelf.width and 0.0 < y < scene.shelf.depth
    assert result.to_json_dict()["steps"][0]["placed_in"] == "shelf"


def test_when_neither_staging_nor_shelf_takes_the_obstacle_the_episode_says_placement() -> None:
    scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
    options = EpisodeOptions(physics=False, staging_slots=0, policy=PolicyOptions(shelf_spots=0),
                             pushes=PushPolicyOptions(max_pushes=0))
    result = run_episode(scene, options)
    assert not result.success
    assert result.failure_reason.startswith("placement_failed: no staging slot or free spot")


def test_a_limit_of_no_spots_offers_none() -> None:
    scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
    obstacle = next(o.id for o in scene.objects if o.id != scene.target)
    assert shelf_spots(scene, obstacle, get_method("vfh"), limit=0, hand=HAND) == ()
    assert len(shelf_spots(scene, obstacle, get_method("vfh"), limit=1, hand=HAND)) <= 1


@pytest.mark.parametrize(("n", "seed"), [(8, 3), (12, 0), (12, 2), (12, 4)])
def test_spots_the_held_grasp_clears_at_full_depth_come_first(n: int, seed: int) -> None:
    # The object keeps its place in the hand: a put-down cannot stop short of the axis to
    # clear a neighbour. In these scenes the best spot by a stop-short footprint is not clear
    # at full depth, and a spot that is exists.
    hand = robot_hand("jaco6")
    method = functools.partial(VFH, hand=hand)
    scene = generate(GeneratorOptions(n=n), seed)
    obstacle = method(scene).relocations[0]
    spots = shelf_spots(scene, obstacle, method, limit=3, hand=hand)
    assert spots
    rest = scene.without([obstacle])
    first = spots[0]
    placed = rest.with_objects((*rest.objects, scene.object(obstacle).moved(first.x, first.y)))
    assert hand_hits(placed, obstacle, first.phi, replace(hand, stop_short=0.0)) == ()


@pytest.mark.parametrize("seed", [1, 9])
def test_a_small_episode_without_staging_slots_never_fails_for_want_of_a_place(seed: int) -> None:
    # N = 6 with the staging table withheld: a spot inside the shelf that obeys the three rules
    # exists for the first obstacle, so the episode must not end for want of a place.
    scene = generate(GeneratorOptions(n=6), seed)
    obstacle = VFH(scene).relocations[0]
    assert shelf_spots(scene, obstacle, VFH, limit=1, hand=HAND)
    result = run_episode(scene, EpisodeOptions(physics=False, staging_slots=0))
    assert result.success, result.failure_reason
    moved = [s for s in result.steps if s.kind == "pick" and not s.is_target]
    assert moved and all(s.placed_in == "shelf" for s in moved)


def test_at_n20_the_obstacles_beyond_the_staging_slots_go_into_the_shelf() -> None:
    # tamp gen --n 20 --seed 9: ten relocations; with nine staging slots the last goes into
    # the shelf (before the staging area grew with the scene and the put-downs were fixed,
    # this episode failed for want of a place after seven relocations). Grasps only: pushes
    # save picks here, and then the nine slots are enough.
    scene = generate(GeneratorOptions(n=20), 9)
    result = run_episode(scene, EpisodeOptions(physics=False, staging_slots=9,
                                               pushes=PushPolicyOptions(max_pushes=0)))
    assert result.success, result.failure_reason
    placed_in = [s.placed_in for s in result.steps if s.kind == "pick" and not s.is_target]
    assert placed_in.count("staging") == 9
    assert "shelf" in placed_in
    assert not result.disturbed
