"""Malformed input of every kind is one line ``tamp: ...`` on stderr and exit code 2.

Scenes, scenarios, meshes and output paths: no traceback, nothing written, and the check comes
before any work (no episode runs, no figure is drawn). Click's own usage errors keep click's
format and are not listed here.
"""

from __future__ import annotations

import copy
import importlib.util
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner, Result

from tamp.cli import main
from tamp.paths import DEFAULT_SCENE, SCENES_DIR

BASE: dict[str, Any] = json.loads(DEFAULT_SCENE.read_text())
#: An obstacle of the default scene, and a free spot inside its shelf.
OBSTACLE = "o1"
TARGET = BASE["target"]


def scene_with(edit: Callable[[dict[str, Any]], object]) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    edit(data)
    return data


def first_object(**changes: Any) -> dict[str, Any]:
    return scene_with(lambda d: d["objects"][0].update(changes))


def scenario(*events: dict[str, Any]) -> dict[str, Any]:
    return {"scene": copy.deepcopy(BASE), "events": list(events)}


def target_xy() -> list[float]:
    target = next(o for o in BASE["objects"] if o["id"] == TARGET)
    return [target["x"], target["y"]]


#: name -> file content: bytes, or JSON data.
SCENE_CASES: dict[str, Any] = {
    "not-utf8": b'{"name": "\xff\xfe"}',
    "deep-nesting": ("[" * 100_000 + "]" * 100_000).encode(),
    "400-digit-number": json.dumps(first_object(radius=0.03)).replace(
        '"radius": 0.03', '"radius": ' + "1" * 400).encode(),
    "5000-digit-number": json.dumps(first_object(radius=0.03)).replace(
        '"radius": 0.03', '"radius": ' + "1" * 5000).encode(),
    "empty-file": b"",
    "not-an-object": b"42",
    "truncated": json.dumps(BASE)[:-10].encode(),
    "radius-5e-324": first_object(radius=5e-324),
    "radius-1e308": first_object(radius=1e308),
    "height-1e-9": first_object(height=1e-9),
    "half-extent-1e-9": first_object(shape="box", half_extents=[0.02, 1e-9, 0.05]),
    "shelf-width-1e308": scene_with(lambda d: d["shelf"].update(width=1e308)),
    "wall-thickness-1e308": scene_with(lambda d: d["shelf"].update(wall_thickness=1e308)),
    "gripper-radius-1e308": scene_with(lambda d: d["robot"].update(gripper_radius=1e308)),
    "safety-margin-1e308": scene_with(lambda d: d.update(safety_margin=1e308)),
    "robot-base-1e6": scene_with(lambda d: d["robot"].update(base=[0.3, -1e6])),
    "yaw-1e9": first_object(yaw_deg=1e9),
    "name-too-long": scene_with(lambda d: d.update(name="n" * 10_000)),
    "id-too-long": first_object(id="o" * 1000),
    "id-with-newline": first_object(id="o\nx"),
    "shape-not-a-string": first_object(shape=["cylinder"]),
    "too-many-objects": scene_with(lambda d: d.update(
        objects=[{"id": f"o{k}", "x": 0.1, "y": 0.1, "radius": 0.01} for k in range(20_001)])),
    # a box stands as tall as its own half_extents say, whatever its "height"
    "box-1-m-tall-by-its-half-extents": first_object(shape="box",
                                                     half_extents=[0.02, 0.02, 0.5]),
    "mesh-key-on-a-cylinder": first_object(mesh="can.obj"),
    "mesh-key-on-a-box": first_object(shape="box", half_extents=[0.02, 0.02, 0.05],
                                      mesh="can.obj"),
    "unknown-robot-model": scene_with(lambda d: d["robot"].update(model="robot9")),
    "unknown-key-of-200000-characters": first_object(**{"k" * 200_000: 1}),
    "unknown-top-key-of-200000-characters": scene_with(lambda d: d.update({"k" * 200_000: 1})),
}

MESH_CASES: dict[str, str | None] = {
    "mesh-empty": "",
    "mesh-text": "hello, not a mesh\n",
    "mesh-flat": "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0.02 0.02 0\nf 1 2 3\nf 2 3 4\n",
    "mesh-wider-than-radius": ("v -0.2 -0.2 0\nv 0.2 -0.2 0\nv 0 0.2 0\nv 0 0 0.1\n"
                               "f 1 2 3\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"),
    "mesh-missing": None,
    # trimesh drops a non-finite vertex and its faces when it processes a mesh: refused first
    "mesh-nan-vertex": ("v -0.02 -0.02 0\nv 0.02 -0.02 0\nv 0 0.02 0\nv 0 0 0.1\n"
                        "v nan 0 0.05\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 3 1 4\nf 1 2 5\n"),
}

SCENARIO_CASES: dict[str, dict[str, Any]] = {
    "move-outside-the-shelf": scenario({"after_relocation": 1, "move": OBSTACLE, "to": [5, 5]}),
    "move-to-nan": scenario({"after_relocation": 1, "move": OBSTACLE, "to": [float("nan"), 0.2]}),
    "move-onto-the-target": scenario({"after_relocation": 1, "move": OBSTACLE,
                                      "to": target_xy()}),
    "move-onto-an-object-at-time-0": scenario({"at_time_s": 0, "move": OBSTACLE,
                                               "to": [BASE["objects"][0]["x"],
                                                      BASE["objects"][0]["y"]]}),
    "move-unknown-object": scenario({"after_relocation": 1, "move": "nope", "to": [0.3, 0.3]}),
    "appear-at-nan": scenario({"after_relocation": 1, "appear": {
        "id": "n1", "x": float("nan"), "y": 0.3, "radius": 0.03}}),
    "appear-outside-the-shelf": scenario({"after_relocation": 1, "appear": {
        "id": "n1", "x": 2.0, "y": 0.3, "radius": 0.03}}),
    "appear-5-m-tall": scenario({"after_relocation": 1, "appear": {
        "id": "n1", "x": 0.05, "y": 0.45, "radius": 0.03, "height": 5.0}}),
    "appear-negative-radius": scenario({"after_relocation": 1, "appear": {
        "id": "n1", "x": 0.05, "y": 0.45, "radius": -0.03}}),
    "appear-duplicate-of-a-scene-id": scenario({"after_relocation": 1, "appear": {
        "id": OBSTACLE, "x": 0.05, "y": 0.45, "radius": 0.03}}),
    "appear-duplicate-of-an-appearance": scenario(
        {"after_relocation": 1, "appear": {"id": "n1", "x": 0.05, "y": 0.45, "radius": 0.01}},
        {"after_relocation": 2, "appear": {"id": "n1", "x": 0.55, "y": 0.45, "radius": 0.01}}),
    "never-fires": scenario({"after_relocation": 50, "remove": OBSTACLE}),
    "at-time-1e300": scenario({"at_time_s": 1e300, "remove": OBSTACLE}),
    "too-many-events": scenario(*[{"at_time_s": 1.0, "remove": OBSTACLE}] * 10_001),
    "remove-the-same-object-twice": scenario({"after_relocation": 1, "remove": OBSTACLE},
                                             {"at_time_s": 30.0, "remove": OBSTACLE}),
    "move-after-remove": scenario({"after_relocation": 1, "remove": OBSTACLE},
                                  {"after_relocation": 2, "move": OBSTACLE, "to": [0.05, 0.45]}),
    "appear-a-string": scenario({"after_relocation": 1, "appear": "n1"}),
}


def files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


#: The longest one-line error (characters), ``tamp: `` included.
MAX_LINE = 500


def assert_one_line_error(result: Result, *fragments: str) -> str:
    """Exit 2, exactly one ``tamp: ...`` line of at most :data:`MAX_LINE` characters on stderr
    naming ``fragments``, no traceback."""
    assert result.exit_code == 2, (result.output[:2000], result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("tamp: "), result.stderr[:2000]
    assert len(lines[0]) <= MAX_LINE, f"{len(lines[0]):,} characters: {lines[0][:200]}..."
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def write_case(folder: Path, name: str, content: Any) -> Path:
    path = folder / f"{name}.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(json.dumps(content))
    return path


@pytest.mark.parametrize("name", sorted(SCENE_CASES))
def test_a_malformed_scene_is_one_line_in_plan_and_show(tmp_path: Path, name: str) -> None:
    path = write_case(tmp_path, name, SCENE_CASES[name])
    before = files_under(tmp_path)
    assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]), f"{name}.json")
    figure = tmp_path / "figure.png"
    assert_one_line_error(CliRunner().invoke(main, ["show", str(path), "-o", str(figure)]))
    assert files_under(tmp_path) == before, "nothing written"


@pytest.mark.parametrize("name", sorted(MESH_CASES))
def test_a_bad_mesh_is_one_line_resolved_from_the_scene_folder(tmp_path: Path,
                                                                name: str) -> None:
    folder = tmp_path / "scenes"
    folder.mkdir()
    text = MESH_CASES[name]
    if text is not None:
        (folder / "thing.obj").write_text(text)
    path = write_case(folder, name, first_object(shape="mesh", mesh="thing.obj"))
    before = files_under(tmp_path)
    message = assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]),
                                    "object 'o0'", str(folder / "thing.obj"))
    assert "mesh" in message
    assert files_under(tmp_path) == before


@pytest.mark.parametrize("name", sorted(SCENARIO_CASES))
def test_a_bad_scenario_event_is_one_line_in_plan_and_run(tmp_path: Path, name: str,
                                                          monkeypatch) -> None:
    import tamp.executor.episode as episode

    def no_episode(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("an episode ran on a bad scenario")

    monkeypatch.setattr(episode, "run_episode", no_episode)
    path = write_case(tmp_path, name, SCENARIO_CASES[name])
    assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]), "events")
    assert_one_line_error(CliRunner().invoke(main, ["run", str(path), "--kinematic"]),
                          "events")


def _no_ffmpeg(monkeypatch) -> None:
    original = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "imageio_ffmpeg" else original(name, *a))


#: name -> (command line with {file} a regular file and {dir} a folder, message fragment).
OUTPUT_CASES: dict[str, tuple[list[str], str]] = {
    "record-under-a-file": (["run", "{scene}", "--record", "{file}/x.gif"], "not a directory"),
    "record-unknown-format": (["run", "{scene}", "--record", "{dir}/x.avi"], "unknown format"),
    "record-no-suffix": (["run", "{scene}", "--record", "{dir}/x"], "unknown format"),
    "record-mp4-without-ffmpeg": (["run", "{scene}", "--record", "{dir}/x.mp4"], "video"),
    "record-size-too-small": (["run", "{scene}", "--record", "{dir}/x.gif", "--size", "4", "4"],
                              "--size"),
    "record-mp4-odd-size": (["run", "{scene}", "--record", "{dir}/x.mp4", "--size", "641", "480"],
                            "even"),
    "show-under-a-file": (["show", "{scene}", "-o", "{file}/x.png"], "not a directory"),
    "show-unknown-format": (["show", "{scene}", "-o", "{dir}/x.jpg"], ".png, .svg, .pdf"),
    "bench-out-under-a-file": (["bench", "--n", "4", "--seeds", "1", "--out", "{file}/sub"],
                               "not a directory"),
    "gen-output-under-a-file": (["gen", "--n", "3", "--seed", "0", "-o", "{file}/x.json"],
                                "not a directory"),
    "demo-out-under-a-file": (["demo", "--out", "{file}/sub"], "not a directory"),
    "gui-without-a-display": (["run", "{scene}", "--gui", "--kinematic"], "--gui needs a display"),
    "demo-gui-without-a-display": (["demo", "--gui", "--out", "{dir}/demo"],
                                   "--gui needs a display"),
}


@pytest.mark.parametrize("name", sorted(OUTPUT_CASES))
def test_a_bad_output_path_is_one_line_before_any_work(tmp_path: Path, name: str,
                                                       monkeypatch) -> None:
    import tamp.executor.episode as episode
    import tamp.viz.topdown as topdown

    def no_work(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("work started before the output path was checked")

    monkeypatch.setattr(episode, "run_episode", no_work)
    monkeypatch.setattr(topdown, "draw_plan", no_work)
    monkeypatch.delenv("DISPLAY", raising=False)
    if "mp4" in name and "without" in name:
        _no_ffmpeg(monkeypatch)
    afile = tmp_path / "afile"
    afile.write_text("a file, not a folder")
    args, fragment = OUTPUT_CASES[name]
    args = [a.format(scene=SCENES_DIR / "single.json", file=afile, dir=tmp_path) for a in args]
    before = files_under(tmp_path)
    assert_one_line_error(CliRunner().invoke(main, args), fragment)
    assert files_under(tmp_path) == before, "nothing written"


def test_a_bad_file_in_a_batch_is_reported_and_the_rest_planned(tmp_path: Path) -> None:
    bad = write_case(tmp_path, "bad", SCENE_CASES["not-utf8"])
    good = SCENES_DIR / "single.json"
    result = CliRunner().invoke(main, ["plan", str(good), str(bad), str(good), "--json"])
    assert result.exit_code == 2
    assert [json.loads(line)["scene"] for line in result.stdout.splitlines()] == [str(good)] * 2
    assert result.stderr.splitlines() == [f"tamp: {bad}: not UTF-8 text (byte 0xff at offset 10)"]


def test_meshes_resolve_from_the_scene_files_folder_not_the_working_one(tmp_path: Path,
                                                                       monkeypatch) -> None:
    import trimesh

    from tamp.scenario import load_scene
    from tamp.sim.world import World

    folder = tmp_path / "scenes"
    folder.mkdir()
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(folder / "can.obj")
    path = write_case(folder, "mesh", first_object(shape="mesh", mesh="can.obj", radius=0.034))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    result = CliRunner().invoke(main, ["plan", str(path)])
    assert result.exit_code == 0, result.output
    with World.build(load_scene(path)) as world:  # no scene_dir given: the file's folder
        assert "o0" in world.object_ids


# -- what a newcomer hit (issue 22) ----------------------------------------------------------------

def test_an_unknown_robot_is_bad_input_at_load_naming_the_file_in_every_command(
        tmp_path: Path, monkeypatch) -> None:
    import tamp.executor.episode as episode

    def no_episode(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("an episode ran with an unknown robot")

    monkeypatch.setattr(episode, "run_episode", no_episode)
    path = write_case(tmp_path, "robot9", SCENE_CASES["unknown-robot-model"])
    for args in (["plan", str(path), "--hand", "robot"], ["plan", str(path)],
                 ["show", str(path), "-o", str(tmp_path / "f.png"), "--hand", "robot"],
                 ["run", str(path), "--kinematic"]):
        assert_one_line_error(CliRunner().invoke(main, args), str(path), "unknown robot",
                              "'robot9'", "jaco6")


def test_the_appear_of_a_string_is_refused_at_the_event_not_at_an_object(tmp_path: Path) -> None:
    path = write_case(tmp_path, "appear", SCENARIO_CASES["appear-a-string"])
    line = assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]),
                                 "events[0].appear must be a JSON object")
    assert "objects[0]" not in line


def test_an_object_that_appears_is_named_by_its_event_when_a_key_is_wrong(tmp_path: Path) -> None:
    bad = scenario({"after_relocation": 1, "appear": {"id": "n1", "x": 0.05, "y": 0.45}})
    line = assert_one_line_error(
        CliRunner().invoke(main, ["plan", str(write_case(tmp_path, "appear", bad))]),
        "events[0].appear: missing required key 'radius'")
    assert "objects[0]" not in line


def test_a_scenario_that_removes_an_object_twice_names_the_second_event(tmp_path: Path) -> None:
    path = write_case(tmp_path, "twice", SCENARIO_CASES["remove-the-same-object-twice"])
    assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]),
                          f"events[1]: '{OBSTACLE}' is removed by an earlier event")


def test_a_200000_character_key_is_cut_in_the_message_which_still_names_the_file(
        tmp_path: Path) -> None:
    path = write_case(tmp_path, "long-key", SCENE_CASES["unknown-key-of-200000-characters"])
    line = assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]), str(path),
                                 "unknown key 'kkkk")
    assert len(line) < 200, "the key itself is cut to a few dozen characters"


def test_any_error_line_is_cut_to_500_characters_keeping_its_head_and_tail() -> None:
    from tamp.cli import one_line

    message = "scene.json: " + "x" * 10_000 + " is wrong"
    line = one_line(message)
    assert len(line) <= 500 and line.startswith("scene.json: ") and line.endswith(" is wrong")
    assert one_line("short\nand  spaced") == "short and spaced"


def test_a_box_taller_than_the_shelf_by_its_half_extents_is_refused_naming_its_height(
        tmp_path: Path) -> None:
    path = write_case(tmp_path, "box", SCENE_CASES["box-1-m-tall-by-its-half-extents"])
    assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]),
                          "object 'o0' is 1 m tall, above the shelf ceiling (0.3 m)")


def test_a_mesh_key_on_another_shape_is_refused(tmp_path: Path) -> None:
    path = write_case(tmp_path, "cyl", SCENE_CASES["mesh-key-on-a-cylinder"])
    assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]),
                          "object 'o0': a cylinder has no mesh file")


def test_a_mesh_with_a_nan_vertex_is_refused_naming_the_vertex(tmp_path: Path) -> None:
    (tmp_path / "thing.obj").write_text(MESH_CASES["mesh-nan-vertex"])
    path = write_case(tmp_path, "nan", first_object(shape="mesh", mesh="thing.obj"))
    assert_one_line_error(CliRunner().invoke(main, ["plan", str(path)]),
                          "holds non-finite vertices (the first is vertex 5)")
    finite = MESH_CASES["mesh-nan-vertex"].replace("nan", "0.01")
    (tmp_path / "thing.obj").write_text(finite)
    assert CliRunner().invoke(main, ["plan", str(path)]).exit_code == 0, "the same mesh, finite"


#: name -> (a bench command line with {dir} a folder, message fragment): refused before any work.
BENCH_CASES: dict[str, tuple[list[str], str]] = {
    "negative-seed-range": (["--n", "4", "--seed-range", "-5:2"],
                            "--seed-range -5:2: seeds must not be negative"),
    "seeds-and-seed-range": (["--n", "4", "--seeds", "2", "--seed-range", "0:5"],
                             "--seeds and --seed-range exclude each other"),
    "n-10000-in-the-default-area": (["--n", "4", "10000", "--seeds", "1"],
                                    "--n 10000: 10000 objects"),
    "n-50-in-a-small-area": (["--n", "50", "--area", "0.3", "0.3", "--seeds", "1"],
                             "cannot fit in 0.3 x 0.3 m"),
    "area-with-scenes": (["--scenes", "{scenes}", "--area", "1", "1"],
                         "--area and --scenes exclude each other"),
    "summary-md-is-a-directory": (["--n", "4", "--seeds", "1"], "summary.md: is a directory"),
}


@pytest.mark.parametrize("name", sorted(BENCH_CASES))
def test_a_bench_that_cannot_run_as_asked_is_refused_before_any_work(
        tmp_path: Path, name: str, monkeypatch) -> None:
    import tamp.bench.runner as runner

    def no_batch(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the batch started")

    monkeypatch.setattr(runner, "run_batch", no_batch)
    out = tmp_path / "bench"
    if name == "summary-md-is-a-directory":
        (out / "summary.md").mkdir(parents=True)
    args, fragment = BENCH_CASES[name]
    args = ["bench", *(a.format(scenes=SCENES_DIR) for a in args), "--out", str(out)]
    before = files_under(tmp_path)
    line = assert_one_line_error(CliRunner().invoke(main, args), fragment)
    assert files_under(tmp_path) == before, "nothing written"
    if name.startswith("n-"):
        assert "--area W D" in line, "the option that makes room, as tamp gen says"
        assert "GeneratorOptions" not in line, "no library names in a command's message"


def test_bench_refuses_more_objects_than_a_scene_may_hold_as_gen_does(tmp_path: Path) -> None:
    for command in (["gen", "--seed", "0"], ["bench", "--out", str(tmp_path / "b")]):
        result = CliRunner().invoke(main, [*command, "--n", "25000"])
        assert result.exit_code == 2 and "25000 is not in the range" in result.stderr, \
            result.output
    assert not (tmp_path / "b").exists()


def test_bench_area_has_gen_s_meaning_and_its_own_keys(tmp_path: Path) -> None:
    from tamp.bench.job import Job
    from tamp.generator import GeneratorOptions, generate

    assert Job(30, 0, "vfh", "planar", area=(0.5, 0.5)).key == Job(30, 0, "vfh", "planar").key
    out = tmp_path / "bench"
    result = CliRunner().invoke(main, ["bench", "--n", "30", "--area", "1", "1", "--seeds", "1",
                                       "--methods", "vfh", "--workers", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    (record,) = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert record["key"] == "gen-n30-s0-a1x1|vfh|planar" and record["success"] is not None
    scene = generate(GeneratorOptions(n=30, area=(1.0, 1.0)), 0)
    assert scene.shelf.width == pytest.approx(1.1), "the same instance tamp gen --area draws"
    assert Job(30, 0, "vfh", "planar", area=(1.0, 1.0)).scene() == scene


def test_a_non_finite_time_limit_names_the_option(monkeypatch) -> None:
    import tamp.executor.episode as episode

    monkeypatch.setattr(episode, "run_episode", lambda *a, **k: None)
    for value in ("nan", "inf"):
        result = CliRunner().invoke(main, ["run", str(SCENES_DIR / "single.json"), "--budget",
                                           "wall", "--time-limit", value])
        assert result.exit_code == 2, result.output
        assert "--time-limit" in result.stderr and "time_limit_s" not in result.stderr


def test_an_unwritable_output_names_the_path_asked_for_not_a_temporary_file(
        tmp_path: Path, monkeypatch) -> None:
    import tempfile

    def refuse(*args: Any, dir: str = "", **kwargs: Any) -> None:
        raise PermissionError(13, "Permission denied", f"{dir}/.x.c7j4ap13.json")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    asked = tmp_path / "x.json"
    line = assert_one_line_error(CliRunner().invoke(main, ["gen", "--n", "3", "--seed", "0",
                                                           "-o", str(asked)]),
                                 f"{asked}: Permission denied")
    assert ".x.c7j4ap13" not in line
