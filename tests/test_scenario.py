"""Specifications of scenario files: a scene plus events, parsed strictly, errors in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tamp.scenario import Scenario, load_scene
from tamp.scene import Scene, SceneError

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenes" / "scenarios").glob("*.json"))
SCENE = {"target": "o1", "safety_margin": 0.002,
         "robot": {"base": [0.3, -0.2], "gripper_radius": 0.035, "approach_half_angle_deg": 45},
         "objects": [{"id": "o0", "x": 0.3, "y": 0.1, "radius": 0.03},
                     {"id": "o1", "x": 0.3, "y": 0.3, "radius": 0.03}]}


def scenario(*events: dict) -> Scenario:
    return Scenario.from_dict({"scene": SCENE, "events": list(events)})


def test_bundled_scenarios_load_and_cover_moving_unblocking_and_twenty_objects() -> None:
    loaded = {p.stem: Scenario.load(p) for p in SCENARIOS}
    assert len(loaded) >= 3
    assert any(e.action == "move" for s in loaded.values() for e in s.events)
    assert any(len(s.scene.objects) == 20 for s in loaded.values())
    assert any(e.action == "remove" for s in loaded.values() for e in s.events)


def test_a_scenario_round_trips_through_json(tmp_path: Path) -> None:
    original = scenario({"after_relocation": 1, "move": "o0", "to": [0.1, 0.2]},
                        {"at_time_s": 5, "remove": "o0"},
                        {"after_relocation": 2, "appear": {"id": "o9", "x": 0.5, "y": 0.4,
                                                           "radius": 0.03}})
    path = tmp_path / "s.json"
    original.save(path)
    assert Scenario.load(path) == original


def test_a_plain_scene_file_loads_as_a_scenario_without_events(tmp_path: Path) -> None:
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(SCENE))
    loaded = Scenario.load(path)
    assert loaded.events == () and loaded.scene == Scene.from_dict(SCENE)


def test_events_are_due_by_relocation_count_or_by_simulated_time() -> None:
    (by_count,) = scenario({"after_relocation": 1, "remove": "o0"}).events
    (by_time,) = scenario({"at_time_s": 10.0, "remove": "o0"}).events
    assert not by_count.due(0, 100.0) and by_count.due(1, 0.0)
    assert not by_time.due(5, 9.9) and by_time.due(0, 10.0)


@pytest.mark.parametrize(("event", "message"), [
    ({"move": "o0", "to": [0.1, 0.1]}, "needs exactly one of after_relocation, at_time_s"),
    ({"after_relocation": 1, "at_time_s": 2, "remove": "o0"}, "needs exactly one of"),
    ({"after_relocation": 1}, "needs exactly one of move, remove, appear"),
    ({"after_relocation": 0, "remove": "o0"}, "after_relocation must be an integer >= 1"),
    ({"after_relocation": True, "remove": "o0"}, "after_relocation must be an integer"),
    ({"at_time_s": -1, "remove": "o0"}, "at_time_s must be a number >= 0"),
    ({"after_relocation": 1, "remove": "o5"}, "unknown object 'o5'"),
    ({"after_relocation": 1, "remove": "o1"}, "the target cannot be removed"),
    ({"after_relocation": 1, "move": "o0"}, "move needs \"to\": [x, y]"),
    ({"after_relocation": 1, "move": "o0", "to": [0.1]}, "move needs \"to\""),
    ({"after_relocation": 1, "remove": "o0", "colour": "red"}, "unknown key 'colour'"),
    ("remove o0", "events[0] must be a JSON object"),
])
def test_a_bad_event_is_refused_in_one_line_naming_it(event, message) -> None:
    with pytest.raises(SceneError, match="events\\[0\\]") as info:
        Scenario.from_dict({"scene": SCENE, "events": [event]})
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(("data", "message"), [
    ([], "scenario must be a JSON object"),
    ({"scene": SCENE, "events": {}}, "events must be a list"),
    ({"scene": SCENE, "extra": 1}, "unknown key 'extra'"),
])
def test_a_bad_scenario_is_refused_in_one_line(data, message) -> None:
    with pytest.raises(SceneError, match=message):
        Scenario.from_dict(data)


def test_an_unreadable_or_malformed_file_is_refused_with_its_path(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{nope")
    with pytest.raises(SceneError, match="bad.json: malformed JSON"):
        Scenario.load(bad)
    with pytest.raises(SceneError, match="cannot read"):
        Scenario.load(tmp_path / "missing.json")


def test_events_that_did_not_fire_are_named_one_for_one() -> None:
    from tamp.scenario import events_not_fired

    story = scenario({"after_relocation": 1, "move": "o0", "to": [0.1, 0.4]},
                     {"at_time_s": 10.0, "move": "o0", "to": [0.1, 0.4]},
                     {"at_time_s": 10.0, "move": "o0", "to": [0.1, 0.4]})
    applied = [story.events[1].describe()]
    assert events_not_fired(story, applied) == (story.events[0], story.events[2])
    assert events_not_fired(story, [e.describe() for e in story.events]) == ()


def test_a_due_event_that_meets_the_world_of_its_time_is_a_conflict() -> None:
    from tamp.scenario import Event, conflict
    from tamp.scene import SceneObject

    now = Scene.from_dict(SCENE)  # o0 at (0.3, 0.1), the target o1 at (0.3, 0.3)
    onto_o0 = Event("appear", "o9", after_relocation=1,
                    new_object=SceneObject("o9", 0.3, 0.12, 0.03))
    assert conflict(onto_o0, now) == "o9 would overlap o0 by 40.0 mm"
    assert conflict(onto_o0, now.without(["o0"])) is None, "o0 was relocated by then"
    move = Event("move", "o0", after_relocation=1, to=(0.1, 0.4))
    assert conflict(move, now) is None
    assert conflict(move, now.without(["o0"])) == "o0 is not on the shelf"


def test_an_episode_skips_a_due_event_the_world_no_longer_allows_and_says_it_did_not_fire() -> None:
    from tamp.executor.episode import run_episode
    from tamp.executor.options import EpisodeOptions
    from tamp.scenario import events_not_fired

    scene = load_scene(SCENARIOS[0].parents[1] / "default.json")
    stays = next(o for o in reversed(scene.objects) if o.id != scene.target)
    # o99 would appear right where `stays` stands once the first pick is done
    appear = {"at_time_s": 1.0, "appear": {"id": "o99", "x": stays.x, "y": stays.y,
                                           "radius": 0.03}}
    episode = Scenario.from_dict({"scene": scene.to_dict(), "events": [appear]})
    result = run_episode(episode, EpisodeOptions(physics=False))
    assert len(result.steps) >= 2, "the event comes due before a later round"
    assert stays.id not in result.relocations[:1], "still standing when the event is due"
    assert result.events_applied == ()
    assert [e.object_id for e in events_not_fired(episode, result.events_applied)] == ["o99"]
