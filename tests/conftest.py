"""Shared test helpers."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_script() -> Callable[[str], ModuleType]:
    """Import a file of ``scripts/`` by name (they are not a package)."""
    return _load


@pytest.fixture(scope="session", autouse=True)
def _no_reach_measured_unasked():
    """A scene whose robot, mount or shelf has no shipped reach model plans without one in
    the suite: measuring it takes minutes (tests of the measurement call it themselves)."""
    import os

    from tamp.executor.reach import MEASURE_ENV

    before = os.environ.get(MEASURE_ENV)
    os.environ[MEASURE_ENV] = "0"
    yield
    if before is None:
        os.environ.pop(MEASURE_ENV, None)
    else:
        os.environ[MEASURE_ENV] = before


@pytest.fixture(scope="session", autouse=True)
def _hand_cache_of_the_session(tmp_path_factory: pytest.TempPathFactory):
    """The suite keeps the fitted hand in a folder of its own, never the user's cache (the
    commands the tests run inherit it)."""
    import os

    from tamp.robots.hand_cache import CACHE_ENV

    folder = tmp_path_factory.mktemp("hand-cache")
    before = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(folder)
    yield folder
    if before is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = before
