"""Packaging: the bundled robots and scenes are package data, found through the package.

``.ci/run`` builds the real wheel and runs ``tamp demo`` and ``tamp plan`` from it; here the
installed package is copied alone into a folder (the layout a wheel installs: the files behind
``tamp/_bundled``'s links, no repository beside it) and imported from there.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib.resources import files
from pathlib import Path

import pytest

import tamp
from tamp.paths import DEFAULT_SCENE, ROBOTS_DIR_ENV, SCENES_DIR, bundled_robots_dir, robots_dir
from tamp.robots import available_robots, get_robot

REPO = Path(__file__).resolve().parents[1]

_PROBE = """
import json
import tamp
from tamp.paths import DEFAULT_SCENE
from tamp.robots import available_robots, get_robot
from tamp.scene import Scene
from tamp.scenario import load_scene

print(json.dumps({"package": tamp.__file__, "scene": str(DEFAULT_SCENE),
                  "scene_name": load_scene(DEFAULT_SCENE).name,
                  "robots": list(available_robots()),
                  "urdf": str(get_robot("jaco6").urdf_path)}))
"""


@pytest.fixture(scope="module")
def lone_package(tmp_path_factory) -> Path:
    """The installed ``tamp`` package copied alone, links followed, into a fresh folder."""
    site = tmp_path_factory.mktemp("site")
    shutil.copytree(Path(tamp.__file__).parent, site / "tamp",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return site


def test_the_data_loads_through_the_package_wherever_it_is_installed(lone_package: Path,
                                                                    tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != ROBOTS_DIR_ENV}
    env["PYTHONPATH"] = str(lone_package)
    # -P: the working folder is not on the path; it is an empty folder anyway
    proc = subprocess.run([sys.executable, "-P", "-c", _PROBE], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    package = lone_package / "tamp"
    assert Path(found["package"]).parent == package
    assert Path(found["scene"]).is_relative_to(package)
    assert Path(found["urdf"]).is_relative_to(package)
    assert found["scene_name"] == "default"
    assert found["robots"][0] == "jaco6"
    assert not (package / "_bundled" / "robots").is_symlink(), "the copy has the files"


def test_paths_and_the_registry_share_one_place_inside_the_package(monkeypatch) -> None:
    monkeypatch.delenv(ROBOTS_DIR_ENV, raising=False)
    package = Path(str(files("tamp")))
    assert robots_dir() == bundled_robots_dir() == package / "_bundled" / "robots"
    assert package / "_bundled" / "scenes" == SCENES_DIR
    assert DEFAULT_SCENE.is_file()
    # RobotConfig resolves its paths: in a clone, through the link to robots/
    urdf = get_robot("jaco6").urdf_path
    assert urdf.is_relative_to(bundled_robots_dir().resolve())
    assert "jaco6" in available_robots()


def test_the_repository_keeps_one_copy_the_package_links_to_it() -> None:
    for name in ("robots", "scenes"):
        link = REPO / "tamp" / "_bundled" / name
        assert link.is_symlink(), f"{link} must link to {name}/, not copy it"
        assert link.resolve() == (REPO / name).resolve()


def test_the_robots_folder_can_still_be_overridden(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(ROBOTS_DIR_ENV, str(tmp_path))
    assert robots_dir() == tmp_path.resolve()
    assert "jaco6" not in available_robots()
