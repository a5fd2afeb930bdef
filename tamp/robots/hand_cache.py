"""The fitted hand's model, kept on disk: fitting it to every radius costs seconds per process.

:func:`tamp.robots.hand.hand_model` fits the fingers to each object radius on the URDF's
geometry, about 4 s for the JACO, and every command and episode process that plans for the
robot hand needs it. Its inputs rarely change, so the result is kept in a file whose name is
a digest of everything the fit reads: the robot config, the URDF's bytes, the fit's options,
the source of the modules that compute it and the numpy and scipy versions. A changed input is a new
file; the value read back is the computed one, float for float (JSON keeps every digit).

The folder is ``$TAMP_CACHE_DIR``, else ``$XDG_CACHE_HOME/vfh-tamp``, else
``~/.cache/vfh-tamp``; ``TAMP_CACHE_DIR=off`` (or empty) computes every time. A folder that
cannot be read or written only costs the time: the model is computed and nothing fails.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import logging
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from tamp.core.hand import HandKind, HandModel
from tamp.outputs import write_text

__all__ = ["CACHE_ENV", "cache_dir", "cached_hand"]

_log = logging.getLogger(__name__)

#: The environment variable naming the cache folder (``off``: no cache).
CACHE_ENV = "TAMP_CACHE_DIR"
#: The modules whose code decides the fit: a change to any of them is a new cache file.
_SOURCES = ("robots/hand.py", "robots/config.py", "robots/hand_cache.py", "robots/grown_mesh.py",
            "core/hand.py")
_PACKAGE = Path(__file__).resolve().parents[1]


def cache_dir() -> Path | None:
    """The cache folder, or ``None`` when the cache is off."""
    chosen = os.environ.get(CACHE_ENV)
    if chosen is not None:
        return None if chosen.strip() in ("", "off") else Path(chosen)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vfh-tamp"


def _digest(inputs: Sequence[object], urdf: Path) -> str:
    h = hashlib.sha256()
    h.update(repr(tuple(inputs)).encode())
    h.update(urdf.read_bytes())
    for name in _SOURCES:
        h.update((_PACKAGE / name).read_bytes())
    h.update(np.__version__.encode())
    # a mesh hand's grown hulls come from scipy's qhull
    h.update(importlib.metadata.version("scipy").encode())
    return h.hexdigest()[:32]


def _to_json(model: HandModel) -> str:
    return json.dumps(dataclasses.asdict(model))


def _from_json(text: str) -> HandModel:
    fields = json.loads(text)
    for name, value in fields.items():
        if isinstance(value, list):
            fields[name] = tuple(float(v) for v in value)
    fields["kind"] = HandKind.from_name(fields["kind"])
    return HandModel(**fields)


def cached_hand(inputs: Sequence[object], urdf: Path, compute: Callable[[], HandModel]
                ) -> HandModel:
    """The model ``compute`` returns for ``inputs`` (everything it reads but the URDF's bytes
    and the fit's code), read from the cache when it holds it, else computed and kept.

    Parameters
    ----------
    inputs : sequence
        The fit's inputs, by value (their ``repr`` is part of the file's name).
    urdf : Path
        The robot's URDF, whose bytes are part of the name too.
    compute : callable
        Computes the model.
    """
    folder = cache_dir()
    if folder is None:
        return compute()
    try:
        path = folder / f"hand-{_digest(inputs, urdf)}.json"
    except OSError as exc:  # the URDF or the sources unreadable: nothing to key on
        _log.debug("hand cache not used: %s", exc)
        return compute()
    try:
        return _from_json(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        pass
    except (OSError, ValueError, TypeError, KeyError) as exc:
        _log.debug("hand cache %s unreadable (%s): computed again", path, exc)
    model = compute()
    try:
        write_text(path, _to_json(model))
    except OSError as exc:
        _log.debug("hand cache %s not written: %s", path, exc)
    return model
