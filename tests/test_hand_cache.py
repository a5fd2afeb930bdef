"""Specification of the fitted hand's cache on disk: the same model, computed once."""

from __future__ import annotations

from pathlib import Path

from tamp.robots import get_robot
from tamp.robots.hand import _fit_hand_model, _hand_model, hand_model
from tamp.robots.hand_cache import CACHE_ENV, cache_dir, cached_hand

JACO = get_robot("jaco6")
#: Three radii keep each fit short.
RADII = (0.03, 0.035, 0.04)
INPUTS = (JACO, 0.006, RADII, 0.03, 0.003)


def fit() -> object:
    return _fit_hand_model(JACO, 0.006, RADII, 0.03, 0.003)


def test_the_model_read_back_is_the_one_computed_to_the_last_digit(tmp_path: Path,
                                                                  monkeypatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    computed = cached_hand(INPUTS, JACO.urdf_path, fit)
    assert len(list(tmp_path.glob("hand-*.json"))) == 1

    def never() -> object:
        raise AssertionError("the second call must read the file")

    assert cached_hand(INPUTS, JACO.urdf_path, never) == computed == fit()


def test_other_inputs_or_another_urdf_are_another_file(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    cached_hand(INPUTS, JACO.urdf_path, fit)
    cached_hand((*INPUTS[:-1], 0.004), JACO.urdf_path, fit)
    edited = tmp_path / "edited.urdf"
    edited.write_bytes(JACO.urdf_path.read_bytes() + b"\n<!-- edited -->\n")
    cached_hand(INPUTS, edited, fit)
    assert len(list((tmp_path / "cache").glob("hand-*.json"))) == 3


def test_a_damaged_file_is_computed_again_and_replaced(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    cached_hand(INPUTS, JACO.urdf_path, fit)
    (path,) = tmp_path.glob("hand-*.json")
    path.write_text("{not json")
    assert cached_hand(INPUTS, JACO.urdf_path, fit) == fit()
    assert path.read_text().startswith("{\"kind\"")


def test_off_computes_every_time_and_writes_nothing(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(CACHE_ENV, "off")
    assert cache_dir() is None
    calls = []
    for _ in range(2):
        cached_hand(INPUTS, JACO.urdf_path, lambda: calls.append(1) or fit())
    assert len(calls) == 2


def test_an_unwritable_folder_costs_only_the_time(tmp_path: Path, monkeypatch) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv(CACHE_ENV, str(blocker / "below-a-file"))
    assert cached_hand(INPUTS, JACO.urdf_path, fit) == fit()


def test_the_default_folder_follows_xdg(monkeypatch) -> None:
    monkeypatch.delenv(CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "/somewhere")
    assert cache_dir() == Path("/somewhere/vfh-tamp")


def test_the_robot_hand_of_a_new_process_is_the_one_computed(tmp_path: Path,
                                                           monkeypatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    _hand_model.cache_clear()  # as a new process: nothing fitted yet
    first = hand_model(JACO)
    _hand_model.cache_clear()
    read = hand_model(JACO)
    monkeypatch.setenv(CACHE_ENV, "off")
    _hand_model.cache_clear()
    assert first == read == hand_model(JACO)
