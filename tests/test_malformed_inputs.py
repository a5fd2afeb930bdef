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
}

MESH_CASES: dict[str, str | None] = {
    "mesh-empty": "",
    "mesh-text": "hello, not a mesh\n",
    "mesh-flat": "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0.02 0.02 0\nf 1 2 3\nf 2 3 4\n",
    "mesh-wider-than-radius": ("v -0.2 -0.2 0\nv 0.2 -0.2 0\nv 0 0.2 0\nv 0 0 0.1\n"
                               "f 1 2 3\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"),
    "mesh-missing": None,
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
}


def files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


def assert_one_line_error(result: Result, *fragments: str) -> str:
    """Exit 2, exactly one ``tamp: ...`` line on stderr naming ``fragments``, no traceback."""
    assert result.exit_code == 2, (result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("tamp: "), result.stderr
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
