"""Specifications of the scene contract (JSON round trip, defaults, one message per violation)
and of the bundled scenes' claimed properties, checked with the exact accessibility test."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tamp.generator import GeneratorOptions, generate
from tamp.scenario import load_scene
from tamp.scene import DEFAULT_OBJECT_HEIGHT, RobotSpec, Scene, SceneError, SceneObject, Shelf
from tamp.task.geometry import Layout, free_intervals, is_accessible
from tamp.task.sweep import min_blockers

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
BUNDLED = sorted(SCENES_DIR.glob("*.json"))


def minimal() -> dict[str, Any]:
    """A valid scene with only the required keys."""
    return {
        "robot": {"base": [0.30, -0.20], "gripper_radius": 0.035,
                  "approach_half_angle_deg": 45.0},
        "safety_margin": 0.002,
        "target": "t",
        "objects": [{"id": "t", "x": 0.30, "y": 0.30, "radius": 0.034},
                    {"id": "o1", "x": 0.15, "y": 0.15, "radius": 0.034}],
    }


def rejects(data: Any, *fragments: str) -> str:
    """Assert that ``data`` fails validation with a message containing every fragment."""
    with pytest.raises(SceneError) as info:
        Scene.from_dict(data)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message
    return message


def with_object(**changes: Any) -> dict[str, Any]:
    data = minimal()
    data["objects"][1].update(changes)
    return data


# ------------------------------------------------------------ round trip
def test_bundled_scenes_exist() -> None:
    assert {p.stem for p in BUNDLED} >= {"default", "single", "front-row"}


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_canonical_json_survives_load_and_save_byte_for_byte(path: Path) -> None:
    text = path.read_text()
    assert Scene.from_json(text).to_json() == text


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_scene_to_json_to_scene_is_identity(path: Path) -> None:
    scene = load_scene(path)
    assert Scene.from_json(scene.to_json()) == scene
    assert Scene.from_json(scene.to_json(indent=None)) == scene


def test_generated_scene_round_trips_with_full_float_precision() -> None:
    scene = generate(GeneratorOptions(n=12), 7)
    again = Scene.from_json(scene.to_json())
    assert again == scene
    assert again.to_json() == scene.to_json()


def test_save_then_load_is_identity(tmp_path: Path) -> None:
    scene = load_scene(SCENES_DIR / "box-and-cylinders.json")
    scene.save(tmp_path / "copy.json")
    assert load_scene(tmp_path / "copy.json") == scene


def test_box_yaw_and_half_extents_round_trip() -> None:
    scene = load_scene(SCENES_DIR / "box-and-cylinders.json")
    box = scene.object("box")
    assert box.half_extents is not None and box.yaw_deg != 0.0
    assert Scene.from_dict(scene.to_dict()).object("box") == box


def test_scenario_file_loads_its_scene(tmp_path: Path) -> None:
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps({"scene": minimal(), "events": []}))
    assert load_scene(path) == Scene.from_dict(minimal())


# --------------------------------------------------------------- defaults
def test_optional_keys_take_their_documented_defaults() -> None:
    scene = Scene.from_dict(minimal())
    assert scene.name == "unnamed"
    assert scene.shelf == Shelf(width=0.6, depth=0.5, height=0.30, wall_thickness=0.02)
    assert scene.robot == RobotSpec(base=(0.30, -0.20), gripper_radius=0.035,
                                    approach_half_angle_deg=45.0, model="jaco6")
    obj = scene.object("t")
    assert (obj.shape, obj.height, obj.yaw_deg, obj.half_extents, obj.mesh) == \
        ("cylinder", DEFAULT_OBJECT_HEIGHT, 0.0, None, None)


def test_integers_are_accepted_as_numbers() -> None:
    data = minimal()
    data["robot"]["approach_half_angle_deg"] = 45
    data["safety_margin"] = 0
    scene = Scene.from_dict(data)
    assert scene.robot.approach_half_angle_deg == 45.0 and scene.safety_margin == 0.0


def test_touching_objects_do_not_overlap() -> None:
    data = with_object(x=0.30 - 0.068, y=0.30)
    assert len(Scene.from_dict(data).objects) == 2


def test_object_touching_the_walls_is_inside() -> None:
    assert Scene.from_dict(with_object(x=0.034, y=0.034)).object("o1").x == 0.034


# ------------------------------------------------------- bad input: one each
def test_malformed_json_is_reported_with_its_position() -> None:
    with pytest.raises(SceneError, match=r"malformed JSON: .* at line 1 column \d+"):
        Scene.from_json('{"target": "t",')


def test_malformed_json_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(SceneError, match=r"broken\.json: malformed JSON"):
        load_scene(path)


def test_missing_file_is_reported() -> None:
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(SCENES_DIR / "no-such-scene.json")


def test_invalid_scene_file_message_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    data = minimal()
    data["target"] = "ghost"
    path.write_text(json.dumps(data))
    with pytest.raises(SceneError, match=r"bad\.json: unknown target 'ghost'"):
        load_scene(path)


@pytest.mark.parametrize("key", ["target", "objects", "robot", "safety_margin"])
def test_missing_top_level_key_is_named(key: str) -> None:
    data = minimal()
    del data[key]
    rejects(data, f"scene: missing required key {key!r}")


@pytest.mark.parametrize("key", ["base", "gripper_radius", "approach_half_angle_deg"])
def test_missing_robot_key_is_named(key: str) -> None:
    data = minimal()
    del data["robot"][key]
    rejects(data, f"robot: missing required key {key!r}")


@pytest.mark.parametrize("key", ["id", "x", "y", "radius"])
def test_missing_object_key_is_named(key: str) -> None:
    data = minimal()
    del data["objects"][1][key]
    rejects(data, "objects[1]", f"missing required key {key!r}")


@pytest.mark.parametrize("where", ["scene", "shelf", "robot", "object"])
def test_unknown_key_fails_and_is_named(where: str) -> None:
    data = minimal()
    section = {"scene": data, "robot": data["robot"], "object": data["objects"][0]}
    if where == "shelf":
        data["shelf"] = {}
        section["shelf"] = data["shelf"]
    section[where]["colour"] = "red"
    rejects(data, "unknown key 'colour'")


def test_a_scene_may_set_the_robots_mount_height_and_round_trips_it() -> None:
    data = minimal()
    assert Scene.from_dict(data).robot.mount_height is None
    assert "mount_height" not in Scene.from_dict(data).to_dict()["robot"]
    data["robot"]["mount_height"] = -0.35
    scene = Scene.from_dict(data)
    assert scene.robot.mount_height == -0.35
    assert Scene.from_dict(json.loads(scene.to_json())) == scene


@pytest.mark.parametrize(("key", "value", "message"), [
    ("mount_height", "low", "robot.mount_height must be a number"),
    ("mount_height", -2.5, "robot.mount_height must be between"),
    ("staging_bearing_deg", 45, "robot.staging_bearing_deg must be a multiple of 90"),
    ("staging_bearing_deg", "left", "robot.staging_bearing_deg must be a number")])
def test_a_bad_mount_height_or_staging_bearing_is_named(key: str, value, message: str) -> None:
    data = minimal()
    data["robot"][key] = value
    rejects(data, message)


def test_a_scene_may_say_where_the_staging_table_stands_and_round_trips_it() -> None:
    from tamp.robots import get_robot
    from tamp.sim.world import staging_bearing

    data = minimal()
    scene = Scene.from_dict(data)
    assert scene.robot.staging_bearing_deg is None
    assert staging_bearing(scene) == get_robot("jaco6").staging_bearing_deg == 270.0
    assert "staging_bearing_deg" not in scene.to_dict()["robot"]
    data["robot"]["staging_bearing_deg"] = 0
    scene = Scene.from_dict(data)
    assert staging_bearing(scene) == 0.0
    assert Scene.from_dict(json.loads(scene.to_json())) == scene


def test_a_scene_with_its_own_staging_table_gets_its_own_reach_key() -> None:
    from tamp.executor.reach import reach_key

    data = minimal()
    same = dict(data, robot=dict(data["robot"], staging_bearing_deg=270))
    beside = dict(data, robot=dict(data["robot"], staging_bearing_deg=0))
    key = reach_key(Scene.from_dict(data))
    assert reach_key(Scene.from_dict(same)) == key, "the config's own bearing: the same model"
    assert reach_key(Scene.from_dict(beside)) != key


def test_unknown_target_is_named() -> None:
    data = minimal()
    data["target"] = "o9"
    rejects(data, "unknown target 'o9'")


def test_duplicate_ids_are_named() -> None:
    data = with_object(id="t")
    rejects(data, "duplicate object id 't'")


@pytest.mark.parametrize(("key", "literal"), [("radius", "NaN"), ("radius", "Infinity"),
                                              ("height", "NaN"), ("x", "-Infinity"),
                                              ("y", "NaN")])
def test_non_finite_object_number_in_json_text_is_rejected(key: str, literal: str) -> None:
    data = with_object(**{key: "@"})
    text = json.dumps(data).replace('"@"', literal)
    with pytest.raises(SceneError, match=rf"object 'o1': {key} must be finite"):
        Scene.from_json(text)


@pytest.mark.parametrize(("section", "key"), [("shelf", "width"), ("shelf", "depth"),
                                              ("robot", "gripper_radius")])
def test_non_finite_shelf_or_robot_size_is_rejected(section: str, key: str) -> None:
    data = minimal()
    data.setdefault(section, {})[key] = "@"
    text = json.dumps(data).replace('"@"', "Infinity")
    with pytest.raises(SceneError, match=rf"{section}\.{key} must be finite"):
        Scene.from_json(text)


def test_non_finite_half_extent_is_rejected() -> None:
    data = with_object(shape="box", half_extents=[0.02, "@", 0.05])
    text = json.dumps(data).replace('"@"', "NaN")
    with pytest.raises(SceneError, match=r"half_extents\.y must be finite"):
        Scene.from_json(text)


def test_non_finite_robot_base_is_rejected() -> None:
    data = minimal()
    data["robot"]["base"] = [0.3, "@"]
    with pytest.raises(SceneError, match=r"robot\.base\[1\] must be finite"):
        Scene.from_json(json.dumps(data).replace('"@"', "NaN"))


@pytest.mark.parametrize("value", [0.0, -0.01])
def test_non_positive_radius_is_rejected(value: float) -> None:
    rejects(with_object(radius=value), "object 'o1': radius must be positive")


def test_non_positive_height_is_rejected() -> None:
    rejects(with_object(height=0.0), "object 'o1': height must be positive")


@pytest.mark.parametrize("key", ["width", "depth", "height", "wall_thickness"])
def test_non_positive_shelf_size_is_rejected(key: str) -> None:
    data = minimal()
    data["shelf"] = {key: 0.0}
    rejects(data, f"shelf.{key} must be positive")


def test_non_positive_gripper_radius_is_rejected() -> None:
    data = minimal()
    data["robot"]["gripper_radius"] = -0.01
    rejects(data, "robot.gripper_radius must be positive")


def test_non_positive_half_extent_is_rejected() -> None:
    rejects(with_object(shape="box", half_extents=[0.02, 0.0, 0.05]),
            "half_extents.y must be positive")


def test_negative_safety_margin_is_rejected() -> None:
    data = minimal()
    data["safety_margin"] = -0.001
    rejects(data, "safety_margin must not be negative")


def test_overlapping_objects_are_named_with_the_overlap() -> None:
    message = rejects(with_object(x=0.30 - 0.060, y=0.30), "objects 't' and 'o1' overlap by")
    assert "8.0 mm" in message


@pytest.mark.parametrize(("x", "y"), [(0.02, 0.2), (0.59, 0.2), (0.3, 0.02), (0.3, 0.48),
                                      (-0.1, 0.2), (0.3, 0.7)])
def test_object_outside_the_shelf_is_rejected(x: float, y: float) -> None:
    rejects(with_object(x=x, y=y), "object 'o1'", "lies outside the shelf")


def test_object_taller_than_the_shelf_is_rejected() -> None:
    rejects(with_object(height=0.5), "above the shelf ceiling")


@pytest.mark.parametrize("base", [[0.30, 0.20], [0.0, 0.0], [0.6, 0.5]])
def test_robot_base_inside_the_shelf_is_rejected(base: list[float]) -> None:
    data = minimal()
    data["robot"]["base"] = base
    rejects(data, "robot base", "is inside the shelf: it needs y < 0")


def test_robot_base_beside_the_shelf_is_rejected() -> None:
    data = minimal()
    data["robot"]["base"] = [-0.5, 0.2]
    rejects(data, "not in front of the shelf opening")


@pytest.mark.parametrize("angle", [0.0, 90.0, -5.0, 120.0])
def test_approach_half_angle_outside_open_interval_is_rejected(angle: float) -> None:
    data = minimal()
    data["robot"]["approach_half_angle_deg"] = angle
    rejects(data, "robot.approach_half_angle_deg must be in (0, 90)", f"got {angle}")


def test_non_finite_approach_half_angle_is_rejected() -> None:
    data = minimal()
    data["robot"]["approach_half_angle_deg"] = math.nan
    rejects(data, "must be in (0, 90)")


def test_box_without_half_extents_is_rejected() -> None:
    rejects(with_object(shape="box"), "object 'o1': a box needs half_extents")


def test_mesh_without_a_path_is_rejected() -> None:
    rejects(with_object(shape="mesh"), "object 'o1': a mesh needs a mesh file path")


def test_unknown_shape_is_rejected_with_the_known_ones() -> None:
    rejects(with_object(shape="sphere"), "unknown shape 'sphere'", "cylinder, box, mesh")


@pytest.mark.parametrize(("edit", "fragment"), [
    (lambda d: d["objects"][1].update(x="0.1"), "object 'o1'.x must be a number, got '0.1'"),
    (lambda d: d["objects"][1].update(radius=True), "radius must be a number, got True"),
    (lambda d: d["objects"][1].update(id=7), "objects[1].id must be a non-empty string"),
    (lambda d: d["objects"][1].update(id=""), "objects[1].id must be a non-empty string"),
    (lambda d: d["objects"][1].update(half_extents=[0.1, 0.1]),
     "half_extents must be a list of 3 numbers"),
    (lambda d: d.update(objects={"t": {}}), "objects must be a list"),
    (lambda d: d["objects"].__setitem__(1, [0.1, 0.2]), "objects[1] must be a JSON object"),
    (lambda d: d.update(target=["t"]), "target must be a string object id"),
    (lambda d: d.update(name=5), "name must be a string"),
    (lambda d: d.update(safety_margin="small"), "safety_margin must be a number"),
    (lambda d: d.update(shelf=[0.6, 0.5]), "shelf must be a JSON object"),
    (lambda d: d.update(robot="jaco6"), "robot must be a JSON object"),
    (lambda d: d["robot"].update(model=6), "robot.model must be a string"),
    (lambda d: d["robot"].update(base=[0.3]), "robot.base must be a list of 2 numbers"),
    (lambda d: d["robot"].update(base="front"), "robot.base must be a list of 2 numbers"),
], ids=["x-str", "radius-bool", "id-int", "id-empty", "half-extents-len", "objects-dict",
        "object-list", "target-list", "name-int", "margin-str", "shelf-list", "robot-str",
        "model-int", "base-len", "base-str"])
def test_bad_types_are_named(edit: Any, fragment: str) -> None:
    data = copy.deepcopy(minimal())
    edit(data)
    rejects(data, fragment)


def test_top_level_must_be_an_object() -> None:
    rejects([minimal()], "scene must be a JSON object")


# ------------------------------------------------------- value operations
def test_without_removes_objects_but_never_the_target() -> None:
    scene = Scene.from_dict(minimal())
    assert scene.without(["o1"]).ids == ("t",)
    with pytest.raises(SceneError, match="cannot remove the target"):
        scene.without(["t"])


def test_with_objects_validates_the_new_objects() -> None:
    scene = Scene.from_dict(minimal())
    moved = scene.object("o1").moved(0.30, 0.31)
    with pytest.raises(SceneError, match="overlap"):
        scene.with_objects([scene.object("t"), moved])


def test_object_lookup_of_absent_id_raises_key_error() -> None:
    with pytest.raises(KeyError):
        Scene.from_dict(minimal()).object("nope")


def test_validated_rejects_directly_built_bad_values() -> None:
    scene = Scene(target="t", objects=(SceneObject("t", 0.3, 0.3, -0.02),))
    with pytest.raises(SceneError, match="radius must be positive"):
        scene.validated()


# A Scene built in Python (e.g. from perception output) obeys the same contract as a file.
def test_validated_rejects_unknown_shape_built_directly() -> None:
    scene = Scene(target="t", objects=(SceneObject("t", 0.3, 0.3, 0.03, shape="sphere"),))
    with pytest.raises(SceneError, match="unknown shape"):
        scene.validated()


def test_validated_rejects_box_without_half_extents_built_directly() -> None:
    scene = Scene(target="t", objects=(SceneObject("t", 0.3, 0.3, 0.03, shape="box"),))
    with pytest.raises(SceneError, match="a box needs half_extents"):
        scene.validated()


def test_non_string_mesh_path_is_rejected_on_any_shape() -> None:
    rejects(with_object(mesh=5), "mesh")


def test_a_box_radius_below_its_footprint_corner_is_rejected() -> None:
    scene = Scene(target="t", objects=(SceneObject("t", 0.3, 0.3, 0.04, shape="box",
                                                   half_extents=(0.04, 0.025, 0.05)),))
    with pytest.raises(SceneError, match="circumscribed radius"):
        scene.validated()


# ------------------------------------------- bundled scenes keep their claims
def bundled(name: str) -> tuple[Scene, Layout, np.ndarray]:
    scene = load_scene(SCENES_DIR / f"{name}.json")
    layout = Layout.from_scene(scene)
    return scene, layout, layout.all_present()


def test_default_scene_has_ten_objects_and_a_blocked_retrievable_target() -> None:
    scene, layout, present = bundled("default")
    assert len(scene.objects) == 10
    assert not is_accessible(layout, layout.target, present)
    sweep = min_blockers(layout, layout.target, present)
    assert not sweep.trapped and sweep.count >= 2
    radii = [o.radius for o in scene.objects]
    assert min(radii) >= 0.030 and max(radii) <= 0.0375  # 6 to 7.5 cm cans and bottles


def test_default_scene_objects_stand_apart_like_real_ones() -> None:
    scene, layout, _ = bundled("default")
    gaps = [layout.distance[i, j] - layout.radius[i] - layout.radius[j]
            for i in range(layout.n) for j in range(i + 1, layout.n)]
    assert min(gaps) >= 0.005


def test_fig6a_target_has_no_free_direction_and_every_direction_has_two_blockers() -> None:
    _, layout, present = bundled("fig6a-no-free-direction")
    assert free_intervals(layout, layout.target, present).shape[0] == 0
    sweep = min_blockers(layout, layout.target, present)
    assert not sweep.trapped and sweep.count >= 2


def test_fig6b_target_is_free_through_one_gap_among_obstacles() -> None:
    _, layout, present = bundled("fig6b-free-area2")
    free = np.degrees(free_intervals(layout, layout.target, present))
    assert free.shape == (1, 2), "exactly one free gap, Area 2"
    lo, hi = free[0]
    assert hi - lo >= 8.0, "wide enough for a hand"
    cone = layout.window[layout.target]
    assert math.degrees(cone[0]) < lo and hi < math.degrees(cone[1]), \
        "obstacles close the cone on both sides of the gap"


def test_single_scene_holds_only_an_accessible_target() -> None:
    scene, layout, present = bundled("single")
    assert scene.ids == (scene.target,)
    assert is_accessible(layout, layout.target, present)


def test_front_row_blocks_the_target_and_each_row_object_is_free() -> None:
    scene, layout, present = bundled("front-row")
    target = scene.object(scene.target)
    row = [o for o in scene.objects if o.id != scene.target]
    assert len(row) >= 4 and all(o.y < target.y for o in row)
    assert len({o.y for o in row}) == 1, "one straight row"
    assert not is_accessible(layout, layout.target, present)
    assert all(is_accessible(layout, layout.index(o.id), present) for o in row)


def test_trapped_scene_validates_but_the_walls_alone_trap_its_target() -> None:
    scene, layout, present = bundled("trapped-by-walls")
    alone = present.copy()
    alone[:] = False
    alone[layout.target] = True
    assert min_blockers(layout, layout.target, present).trapped
    assert min_blockers(layout, layout.target, alone).trapped
    assert not is_accessible(layout, layout.target, alone)
    assert scene.shelf.width < 2 * (scene.object(scene.target).radius + scene.safety_margin
                                    + scene.robot.gripper_radius)


def test_box_scene_box_carries_its_circumscribed_footprint_radius() -> None:
    scene, _, _ = bundled("box-and-cylinders")
    boxes = [o for o in scene.objects if o.shape == "box"]
    assert len(boxes) == 1 and len(scene.objects) > 1
    box = boxes[0]
    assert box.half_extents is not None and box.yaw_deg != 0.0
    circumscribed = math.hypot(box.half_extents[0], box.half_extents[1])
    assert circumscribed <= box.radius <= circumscribed + 1e-4
    assert box.height == pytest.approx(2 * box.half_extents[2])
    assert all(o.shape == "cylinder" for o in scene.objects if o is not box)
