"""Slide-and-pull: the task layer's test, its plans, and the move in physics."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from tamp.core.hand import HandModel
from tamp.executor.episode import run_episode
from tamp.executor.hand import robot_hand
from tamp.executor.options import EpisodeOptions
from tamp.executor.push_policy import PushPolicyOptions
from tamp.motion.grasps import grasp_poses, slide_poses
from tamp.scene import RobotSpec, Scene, SceneObject, Shelf
from tamp.task.geometry import Layout, is_accessible
from tamp.task.hand import DISC, hand_hits_along
from tamp.task.methods import METHODS, plan
from tamp.task.slide import free_slide

HAND = robot_hand("jaco6")
STRAIGHT_ONLY = replace(HAND, slide=False)


def pair_scene(*extra: SceneObject) -> Scene:
    """The target against the back wall half, a neighbour touching it on the left."""
    return Scene(target="t",
                 objects=(SceneObject(id="t", x=0.30, y=0.40, radius=0.0375),
                          SceneObject(id="n", x=0.2285, y=0.40, radius=0.034), *extra),
                 robot=RobotSpec(base=(0.30, -0.20), approach_half_angle_deg=45.0),
                 shelf=Shelf(width=0.6, depth=0.5), name="touching-pair").validated()


# ------------------------------------------------------------------ the task layer
@pytest.mark.parametrize("method", sorted(METHODS))
def test_a_touching_pair_has_no_order_of_straight_grasps(method: str) -> None:
    result = plan(pair_scene(), method, STRAIGHT_ONLY)
    assert not result.feasible


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_takes_the_target_out_by_a_slide_and_pull(method: str) -> None:
    result = plan(pair_scene(), method, HAND)
    assert result.feasible, result.reason
    (decision,) = result.decisions
    assert decision.object == "t" and decision.slide is not None
    # it slides away from the neighbour (rightwards and out), then turns towards the front
    phi = math.radians(decision.approach_deg)
    assert math.cos(phi) > 0.0 and math.sin(phi) < 0.0
    exit_phi = decision.slide.exit_phi
    assert math.sin(exit_phi) < math.sin(phi)


def test_the_plan_json_records_the_slide() -> None:
    record = json.loads(json.dumps(plan(pair_scene(), "vfh", HAND).to_json_dict()))
    slide = record["decisions"][0]["slide"]
    assert slide["distance_m"] > 0.0 and 180.0 < slide["exit_deg"] < 360.0


def test_an_object_in_the_turn_and_exit_blocks_the_slide_so_the_neighbour_slides_first() -> None:
    scene = pair_scene(SceneObject(id="o", x=0.40, y=0.30, radius=0.0375))
    layout = Layout.from_scene(scene, HAND)
    assert free_slide(layout, 0, layout.all_present()) is None
    assert not is_accessible(layout, 0, layout.all_present())
    result = plan(scene, "vfh", HAND)
    assert [d.object for d in result.decisions] == ["n", "t"]
    assert result.decisions[0].slide is not None and result.decisions[1].slide is None


def test_the_disc_never_slides() -> None:
    with pytest.raises(ValueError, match="does not slide"):
        HandModel(slide=True)
    layout = Layout.from_scene(pair_scene(), DISC)
    assert layout.slide_table(0).empty
    assert all(d.slide is None for d in plan(pair_scene(), "vfh", DISC).decisions)


def test_a_layout_computes_each_slide_table_once_and_only_when_asked(monkeypatch) -> None:
    import tamp.task.geometry as geometry

    swept: list[list[int]] = []
    compute = geometry.compute_tables
    monkeypatch.setattr(geometry, "compute_tables",
                        lambda layout, objects: swept.append(list(objects))
                        or compute(layout, objects))
    layout = Layout.from_scene(pair_scene(), HAND)
    assert swept == []  # nothing before it is asked for
    table = layout.slide_table(0)
    assert swept == [[0]] and not table.empty
    assert layout.slide_table(0) is table
    layout.build_slide_tables([0, 1])  # one sweep for the ones not kept yet
    assert swept == [[0], [1]]
    assert layout.slide_table(1) is layout.slide_table(1) and swept == [[0], [1]]


def test_a_layout_keeps_its_scene_laid_out_for_another_hand() -> None:
    scene = pair_scene()
    layout = Layout.from_scene(scene, DISC)
    assert layout.for_hand(scene, DISC) is layout
    other = layout.for_hand(scene, HAND)
    assert other.hand == HAND and layout.for_hand(scene, HAND) is other
    fresh = Layout.from_scene(scene, HAND)
    assert np.array_equal(other.window, fresh.window) and np.array_equal(other.gamma, fresh.gamma)


def _brute_force_blockers(scene: Scene, i: int, phi: float, distance: float,
                          exit_phi: float) -> set[str]:
    """The footprint swept directly: the straight corridor along phi at p0, then the hand at
    full depth turned through phi..exit at the turning point, on a 0.05 deg grid."""
    obj = scene.objects[i]
    hits = set(hand_hits_along(scene, obj.id, [phi], HAND)[0])
    x1, y1 = obj.x + distance * math.cos(phi), obj.y + distance * math.sin(phi)
    moved = replace(scene, objects=tuple(replace(o, x=x1, y=y1) if o.id == obj.id else o
                                         for o in scene.objects))
    turn = (exit_phi - phi + math.pi) % (2 * math.pi) - math.pi
    arc = phi + np.linspace(0.0, turn, max(2, int(abs(math.degrees(turn)) / 0.05) + 1))
    for found in hand_hits_along(moved, obj.id, arc, replace(HAND, stop_short=0.0)):
        hits |= set(found)
    return hits


def test_the_slide_table_matches_a_brute_force_sweep_of_the_footprint() -> None:
    rng = np.random.default_rng(7)
    checked, differ = 0, 0
    for _ in range(6):
        objects = [SceneObject(id="t", x=float(rng.uniform(0.08, 0.52)),
                               y=float(rng.uniform(0.25, 0.45)), radius=0.0375)]
        while len(objects) < 7:
            x, y = rng.uniform(0.05, 0.55), rng.uniform(0.05, 0.46)
            if all(math.hypot(x - o.x, y - o.y) > 0.076 for o in objects):
                objects.append(SceneObject(id=f"o{len(objects)}", x=float(x), y=float(y),
                                           radius=0.035))
        scene = Scene(target="t", objects=tuple(objects)).validated()
        layout = Layout.from_scene(scene, HAND)
        table = layout.slide_table(0)
        for k in range(0, len(table.slides), 7):
            slide = table.slides[k]
            table_hits = {layout.ids[j] for j in np.flatnonzero(table.blocked[k])}
            brute = _brute_force_blockers(scene, 0, float(table.phis[k]), slide.distance,
                                          slide.exit_phi)
            # never clearer than the swept footprint
            assert brute <= table_hits
            checked += 1
            differ += brute != table_hits
    assert checked > 100
    # the rare extra blockers are the footprint intervals' own conservatism (where the exact
    # hit set is two arcs, the gap between them counts as hit: blocked_half_angle)
    assert differ <= checked // 20


def test_the_slide_poses_keep_the_object_held_the_same_way() -> None:
    poses = grasp_poses((0.30, 0.40), 0.0375, 0.12, math.radians(-44.0), min_backoff=0.01)
    keys = slide_poses(poses, 0.0375, 0.05, math.radians(-65.0))
    object_from_grasp = np.linalg.inv(poses.grasp_from_object)
    # every key pose puts the object's axis at the turning point (after the slide), upright
    for pose in keys[1:-1]:
        world_from_object = pose @ np.linalg.inv(object_from_grasp)
        assert world_from_object[:2, 3] == pytest.approx(
            (0.30 + 0.05 * math.cos(math.radians(-44.0)),
             0.40 + 0.05 * math.sin(math.radians(-44.0))), abs=1e-9)
        assert world_from_object[2, 2] == pytest.approx(1.0)
    # the last pose has the object in front of the shelf, the hand axis along -exit
    world_from_object = keys[-1] @ np.linalg.inv(object_from_grasp)
    assert world_from_object[1, 3] + 0.0375 < 0.0
    assert keys[-1][:2, 2] == pytest.approx((-math.cos(math.radians(-65.0)),
                                            -math.sin(math.radians(-65.0))))


# ------------------------------------------------------------------ the move in physics
def test_a_touching_pair_near_the_back_wall_is_solved_by_a_slide_and_pull_in_physics() -> None:
    result = run_episode(pair_scene(), EpisodeOptions(physics=True, seed=0))
    assert result.success, result.failure_reason
    assert result.relocations == () and result.slides == 1
    assert result.disturbed == ()
    assert [s.slide is not None for s in result.steps] == [True]


def test_without_the_slide_the_same_pair_cannot_be_retrieved_by_grasps() -> None:
    result = run_episode(pair_scene(), EpisodeOptions(physics=False, hand=STRAIGHT_ONLY,
                                                      pushes=PushPolicyOptions(max_pushes=0)))
    assert not result.success
    assert result.slides == 0


def test_tamp_show_labels_a_planned_slide_and_pull(tmp_path) -> None:
    import matplotlib

    from tamp.viz import draw_plan

    scene = pair_scene()
    result = plan(scene, "vfh", HAND)
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        text = draw_plan(scene, result, tmp_path / "slide.svg", hand=HAND).read_text()
    assert "slide-and-pull (plan)" in text
    straight = plan(pair_scene(), "vfh", DISC)
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        text = draw_plan(scene, straight, tmp_path / "disc.svg").read_text()
    assert "slide-and-pull" not in text


def test_a_planned_slide_is_tried_first_and_when_out_of_reach_the_neighbour_moves() -> None:
    # gen n=4 seed 18: the target against the back wall, a neighbour in front of it; the task
    # layer plans a slide-and-pull at a steep slant the arm does not reach, so the footprint
    # search, slides of the target left out, relocates the neighbour and the target goes
    # straight out
    from tamp.generator import GeneratorOptions, generate

    scene = generate(GeneratorOptions(n=4), 18)
    first = plan(scene, "vfh", HAND).decisions[0]
    assert first.object == scene.target and first.slide is not None
    result = run_episode(scene, EpisodeOptions(physics=False, seed=18))
    assert result.success, result.failure_reason
    assert result.relocations == ("o1",) and result.slides == 0
    assert any(r.kind == "reach_blocked" for r in result.recoveries)
