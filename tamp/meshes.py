"""Mesh files of ``mesh`` objects: read once, checked before any planning or simulation.

A mesh is usable when trimesh reads it as triangles (at least 4 vertices, 1 face), every
vertex is finite, it has volume to take a convex hull of (each extent at least
:data:`tamp.limits.MIN_SIZE_M`) and it stays within the physical range. In a scene it must also
fit the object's declared disc (its footprint's circumscribed radius about the mesh's own z
axis is at most ``radius``: the task layer plans with that disc) and stand under the ceiling.
Relative paths resolve against the scene file's folder (:meth:`tamp.scene.Scene.mesh_path`).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from tamp import limits
from tamp.scene import Scene, SceneError, SceneObject

_log = logging.getLogger(__name__)

#: Slack (relative, and m) on the declared radius: vertices exported at exactly ``radius``
#: come back a few ulps larger.
_RADIUS_SLACK = 1e-6


def load_mesh(path: Path, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Read and check a mesh file.

    Parameters
    ----------
    path : Path
        Any file trimesh reads as triangles, in metres.
    where : str
        What to name in an error (e.g. ``object 'm0'``).

    Returns
    -------
    vertices : ndarray, shape (V, 3)
        In metres, in the mesh's own frame.
    faces : ndarray, shape (F, 3)
        Vertex indices.

    Raises
    ------
    tamp.scene.SceneError
        One line naming ``where`` and the file.
    """
    def refuse(why: str) -> SceneError:
        return SceneError(f"{where}: mesh {path}: {why}")

    if not path.is_file():
        raise refuse("cannot read mesh: " + ("no such file" if not path.exists()
                                             else "not a file"))
    if path.stat().st_size > limits.MAX_FILE_BYTES:
        raise refuse(f"file larger than the limit of {limits.MAX_FILE_BYTES:,} bytes")
    import trimesh  # only mesh scenes pay for it

    try:
        # unprocessed first: processing drops non-finite vertices (and their faces) silently
        mesh = trimesh.load(path, force="mesh", process=False)
        raw = np.asarray(mesh.vertices, dtype=float).reshape(-1, 3)
        finite = np.isfinite(raw).all(axis=1)
        if not finite.all():
            raise refuse(f"holds non-finite vertices (the first is vertex "
                         f"{int(np.flatnonzero(~finite)[0]) + 1})")
        mesh.process()  # what trimesh.load does by default: merge duplicate vertices
        vertices = np.asarray(mesh.vertices, dtype=float).reshape(-1, 3)
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    except SceneError:
        raise
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for unreadable files
        raise refuse(f"cannot read mesh: {type(exc).__name__}: {str(exc)[:80]}") from None
    if len(vertices) < 4 or len(faces) < 1:
        raise refuse(f"cannot read mesh: no solid in it ({len(vertices)} vertices, "
                     f"{len(faces)} faces)")
    if (faces < 0).any() or (faces >= len(vertices)).any():
        raise refuse("has faces that index no vertex")
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    if extent.min() < limits.MIN_SIZE_M:
        raise refuse(f"is flat (extent {extent.min():g} m, below {limits.MIN_SIZE_M:g} m): no "
                     "volume for a collision hull")
    if np.abs(vertices).max() > limits.MAX_SIZE_M:
        raise refuse(f"reaches beyond {limits.MAX_SIZE_M:g} m from its origin")
    return vertices, faces


def check_meshes(scene: Scene, objects: Iterable[SceneObject] | None = None) -> None:
    """Check the mesh of every ``mesh`` object of ``scene`` (or of ``objects``, in it).

    Raises
    ------
    tamp.scene.SceneError
        A mesh is unreadable, degenerate, wider than its object's ``radius`` or taller than
        the shelf.
    """
    loaded: dict[Path, tuple[float, float]] = {}
    for o in scene.objects if objects is None else objects:
        path = scene.mesh_path(o)
        if path is None or o.shape != "mesh":
            continue
        where = f"object {o.id!r}"
        if path not in loaded:
            vertices, _ = load_mesh(path, where)
            loaded[path] = (float(np.hypot(vertices[:, 0], vertices[:, 1]).max()),
                            float(vertices[:, 2].max() - vertices[:, 2].min()))
        footprint, tall = loaded[path]
        if footprint > o.radius * (1 + _RADIUS_SLACK) + _RADIUS_SLACK:
            raise SceneError(f"{where}: mesh {path} reaches {footprint:.4f} m from its axis, "
                             f"beyond the object's radius {o.radius}")
        if tall > scene.shelf.height:
            raise SceneError(f"{where}: mesh {path} is {tall:.3f} m tall, above the shelf "
                             f"ceiling ({scene.shelf.height} m)")
    _log.debug("checked %d mesh files", len(loaded))


def mesh_footprint_radius(mesh_path: str | Path) -> float:
    """Circumscribed radius (m) of a mesh's footprint about its own z axis.

    Parameters
    ----------
    mesh_path : str or Path
        Any file trimesh can read, in metres, with the object's axis along z.
    """
    vertices, _ = load_mesh(Path(mesh_path), "mesh")
    return float(np.max(np.hypot(vertices[:, 0], vertices[:, 1])))
