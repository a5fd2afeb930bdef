"""Specifications of the random scene generator (docs/design.md, "Benchmark protocol")."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from tamp.generator import GeneratorOptions, blocked_objects, generate
from tamp.scenario import load_scene
from tamp.scene import Scene, SceneError
from tamp.task.geometry import Layout, is_accessible
from tamp.task.sweep import min_blockers

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
SEEDS = range(12)
COUNTS = (2, 4, 10, 20)


def gaps(scene: Scene) -> np.ndarray:
    """Free gaps between every pair of footprints (m)."""
    xy = np.array([(o.x, o.y) for o in scene.objects])
    r = np.array([o.radius for o in scene.objects])
    i, j = np.triu_indices(len(r), k=1)
    return np.hypot(*(xy[i] - xy[j]).T) - r[i] - r[j]


# ------------------------------------------------------------ determinism
def test_same_seed_gives_the_same_scene() -> None:
    options = GeneratorOptions(n=10)
    assert generate(options, 3) == generate(options, 3)
    assert generate(options, 3).to_json() == generate(options, 3).to_json()


def test_different_seeds_give_different_scenes() -> None:
    options = GeneratorOptions(n=10)
    assert generate(options, 3).objects != generate(options, 4).objects


def test_a_generator_and_its_seed_give_the_same_layout() -> None:
    options = GeneratorOptions(n=8)
    from_seed = generate(options, 11)
    from_rng = generate(options, np.random.default_rng(11))
    assert from_rng.objects == from_seed.objects and from_rng.target == from_seed.target


def test_a_generator_is_advanced_so_successive_scenes_differ() -> None:
    rng = np.random.default_rng(5)
    options = GeneratorOptions(n=6)
    assert generate(options, rng).objects != generate(options, rng).objects


def test_name_and_ids_follow_the_convention() -> None:
    scene = generate(GeneratorOptions(n=10), 3)
    assert scene.name == "gen-n10-s3"
    assert scene.ids == tuple(f"o{k}" for k in range(10))
    assert generate(GeneratorOptions(n=4), np.random.default_rng(0)).name == "gen-n4"
    assert generate(GeneratorOptions(n=4), 0, name="mine").name == "mine"


# -------------------------------------------------------------- geometry
@pytest.mark.parametrize("n", COUNTS)
def test_objects_lie_fully_inside_the_area_centred_in_the_shelf(n: int) -> None:
    for seed in SEEDS:
        scene = generate(GeneratorOptions(n=n), seed)
        assert (scene.shelf.width, scene.shelf.depth) == (0.6, 0.5)
        for o in scene.objects:
            assert o.x - o.radius >= 0.05 and o.x + o.radius <= 0.55
            assert o.y - o.radius >= 0.0 and o.y + o.radius <= 0.5


@pytest.mark.parametrize("n", COUNTS)
def test_objects_never_overlap(n: int) -> None:
    for seed in SEEDS:
        assert gaps(generate(GeneratorOptions(n=n), seed)).min() >= 0.0


def test_min_gap_is_honoured() -> None:
    for seed in SEEDS:
        assert gaps(generate(GeneratorOptions(n=12, min_gap=0.01), seed)).min() >= 0.01 - 1e-12


@pytest.mark.parametrize("n", COUNTS)
def test_diameters_are_drawn_in_range(n: int) -> None:
    diameters = [2 * o.radius for seed in SEEDS
                 for o in generate(GeneratorOptions(n=n), seed).objects]
    assert min(diameters) >= 0.06 and max(diameters) <= 0.075
    if n >= 10:
        assert max(diameters) - min(diameters) > 0.01, "the whole range is used"


def test_scene_constants_follow_the_options() -> None:
    options = GeneratorOptions(n=5, object_height=0.10, shelf_height=0.25, gripper_radius=0.04,
                               safety_margin=0.005, approach_half_angle_deg=60.0)
    scene = generate(options, 1)
    assert scene.robot.base == (0.30, -0.20)
    assert (scene.robot.gripper_radius, scene.safety_margin) == (0.04, 0.005)
    assert scene.robot.approach_half_angle_deg == 60.0 and scene.shelf.height == 0.25
    assert {o.height for o in scene.objects} == {0.10}


def test_larger_area_gets_a_shelf_sized_to_fit_and_a_centred_base() -> None:
    options = GeneratorOptions(n=30, area=(1.0, 0.8))
    scene = generate(options, 2)
    assert scene.shelf.width == pytest.approx(1.1) and scene.shelf.depth == 0.8
    assert scene.robot.base == pytest.approx((0.55, -0.20))
    assert all(o.x - o.radius >= 0.05 and o.x + o.radius <= 1.05 for o in scene.objects)


def test_explicit_base_is_kept() -> None:
    assert generate(GeneratorOptions(n=4, base=(0.1, -0.3)), 0).robot.base == (0.1, -0.3)


def test_for_count_sizes_the_area_for_five_hundred_objects() -> None:
    options = GeneratorOptions.for_count(500, target_rule="random")
    scene = generate(options, 0)
    assert len(scene.objects) == 500
    assert options.area[0] > 2.0 and scene.shelf.width == pytest.approx(options.area[0] + 0.1)
    assert gaps(scene).min() >= 0.0


def test_for_count_never_shrinks_below_the_paper_area() -> None:
    assert GeneratorOptions.for_count(4).area == (0.5, 0.5)


# ----------------------------------------------------------- target rules
@pytest.mark.parametrize("n", (4, 6, 10, 20))
def test_blocked_target_is_inaccessible_and_not_trapped(n: int) -> None:
    for seed in SEEDS:
        scene = generate(GeneratorOptions(n=n), seed)
        layout = Layout.from_scene(scene)
        present = layout.all_present()
        assert not is_accessible(layout, layout.target, present)
        assert not min_blockers(layout, layout.target, present).trapped


def test_blocked_target_is_drawn_among_all_blocked_objects() -> None:
    chosen = set()
    for seed in range(40):
        scene = generate(GeneratorOptions(n=10), seed)
        assert scene.target in blocked_objects(scene)
        chosen.add(scene.target)
    assert len(chosen) > 3


def test_blocked_objects_excludes_wall_trapped_ones() -> None:
    scene = load_scene(SCENES_DIR / "trapped-by-walls.json")
    layout = Layout.from_scene(scene)
    assert not any(is_accessible(layout, i, layout.all_present()) for i in range(layout.n))
    assert blocked_objects(scene) == ()


def test_deepest_target_is_the_one_farthest_into_the_shelf() -> None:
    for seed in SEEDS:
        scene = generate(GeneratorOptions(n=8, target_rule="deepest"), seed)
        assert scene.object(scene.target).y == max(o.y for o in scene.objects)


def test_random_target_can_be_any_object_even_an_accessible_one() -> None:
    scenes = [generate(GeneratorOptions(n=6, target_rule="random"), s) for s in range(40)]
    assert len({s.target for s in scenes}) == 6
    assert any(s.target not in blocked_objects(s) for s in scenes)


def test_target_rule_does_not_change_the_first_layout() -> None:
    by_rule = [generate(GeneratorOptions(n=10, target_rule=r), 9)
               for r in ("blocked", "deepest", "random")]
    assert by_rule[0].objects == by_rule[1].objects == by_rule[2].objects


# ------------------------------------------------------------ failures
def test_too_many_objects_for_the_area_fail_at_once_with_a_clear_message() -> None:
    with pytest.raises(SceneError, match=r"500 objects .* cannot fit in 0.5 x 0.5 m"):
        generate(GeneratorOptions(n=500), 0)


def test_exhausted_placement_budget_fails_with_a_clear_message() -> None:
    with pytest.raises(SceneError, match=r"could not place object \d+ of 50 in 2000 tries"):
        generate(GeneratorOptions(n=50), 0)


def test_blocked_rule_with_a_single_object_fails() -> None:
    with pytest.raises(SceneError, match="needs at least 2 objects"):
        generate(GeneratorOptions(n=1), 0)


def test_blocked_rule_gives_up_after_the_layout_budget() -> None:
    sparse = GeneratorOptions(n=2, area=(3.0, 3.0), max_layouts=3)
    with pytest.raises(SceneError, match="no blocked, retrievable object in 3 random layouts"):
        generate(sparse, 0)


def test_sparse_scene_with_random_rule_succeeds() -> None:
    assert len(generate(GeneratorOptions(n=2, area=(3.0, 3.0), target_rule="random"), 0)
               .objects) == 2


@pytest.mark.parametrize(("changes", "fragment"), [
    ({"target_rule": "nearest"}, "unknown target_rule 'nearest'"),
    ({"n": 0}, "n must be at least 1"),
    ({"diameter_range": (0.08, 0.06)}, "diameter_range"),
    ({"area": (0.05, 0.5)}, "does not fit in the area"),
    ({"area": (0.5, -1.0)}, "area must be positive"),
    ({"min_gap": -0.01}, "must not be negative"),
    ({"object_height": 0.4}, "object_height exceeds shelf_height"),
    ({"max_layouts": 0}, "at least 1"),
])
def test_invalid_options_are_rejected(changes: dict, fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        GeneratorOptions(**changes)


def test_for_count_rejects_a_coverage_rejection_sampling_cannot_reach() -> None:
    with pytest.raises(ValueError, match="coverage"):
        GeneratorOptions.for_count(100, coverage=0.7)


def test_paper_counts_pass_the_fit_check_with_room() -> None:
    options = GeneratorOptions(n=20)
    covered = sum(math.pi * o.radius ** 2 for o in generate(options, 0).objects)
    assert covered / (options.area[0] * options.area[1]) < 0.4


#: Scenes drawn before the neighbour grid and the near-first accessibility test (sha256 of
#: Scene.to_json, first 16 hex digits): a speed-up must never change a scene already in use.
_SCENE_DIGESTS = {
    (4, 0, None): "3c94baab4ce56805",
    (10, 3, None): "c134d0a348a8eaa0",
    (20, 29, None): "f136e8ce6f65f0e7",
    (60, 1, (1.2, 1.2)): "560e5486967f8ed0",
    (2500, 2, (5.0, 5.0)): "adaaca65e6e3e4bd",
}


@pytest.mark.parametrize("case", list(_SCENE_DIGESTS))
def test_scenes_stay_byte_for_byte_those_drawn_before(case: tuple) -> None:
    n, seed, area = case
    options = GeneratorOptions(n=n, **({"area": area} if area else {}))
    digest = hashlib.sha256(generate(options, seed).to_json().encode()).hexdigest()[:16]
    assert digest == _SCENE_DIGESTS[case]
