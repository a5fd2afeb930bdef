"""Where the bundled data lives: the robot descriptions and the scenes, inside the package.

The data is package data of :mod:`tamp`, found with :mod:`importlib.resources`, so it is there
however the package is installed: from a wheel, editable, or run from a clone.

In the repository the data has one home, the top-level ``robots/`` and ``scenes/`` folders
where users see it; ``tamp/_bundled/robots`` and ``tamp/_bundled/scenes`` are symbolic links
to them, and the wheel build (``pyproject.toml``, package data) copies the files behind the
links into the wheel. There are no two copies to keep in step.

``TAMP_ROBOTS_DIR`` overrides the robots' folder (e.g. robots of one's own); the bundled
scenes have no override, since a scene path given on the command line is used as given.

This is the one place that knows where the data is: :mod:`tamp.robots.registry` and the
command line (``tamp demo``) both ask here.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

__all__ = ["BUNDLED_DIR", "DEFAULT_SCENE", "ROBOTS_DIR_ENV", "SCENES_DIR", "bundled_robots_dir",
           "robots_dir"]

#: Environment variable that overrides the folder of ``robot.json`` robots.
ROBOTS_DIR_ENV = "TAMP_ROBOTS_DIR"


def _package_folder() -> Path:
    root = files("tamp")
    # pybullet and the scene loader need real files; every pip install unpacks the wheel, so
    # this holds unless someone imports tamp from a zip archive.
    if not isinstance(root, Path):
        raise RuntimeError(f"the tamp package is not on the file system ({root}); install it "
                           "with pip so that its bundled robots and scenes are files")
    return root


#: The package's data folder: ``robots/`` and ``scenes/`` (see the module docstring).
BUNDLED_DIR = _package_folder() / "_bundled"
#: The bundled scenes (``scenes/`` in the repository), scripted scenarios in ``scenarios/``.
SCENES_DIR = BUNDLED_DIR / "scenes"
#: The scene ``tamp demo`` runs.
DEFAULT_SCENE = SCENES_DIR / "default.json"


def bundled_robots_dir() -> Path:
    """The robot descriptions shipped with the package (``robots/`` in the repository)."""
    return BUNDLED_DIR / "robots"


def robots_dir() -> Path:
    """The folder of ``robot.json`` robots.

    Returns
    -------
    Path
        ``$TAMP_ROBOTS_DIR`` if set (and not empty), else :func:`bundled_robots_dir`. The
        override may name a folder that does not exist.
    """
    override = os.environ.get(ROBOTS_DIR_ENV)
    if override:
        return Path(override).expanduser().resolve()
    return bundled_robots_dir()
