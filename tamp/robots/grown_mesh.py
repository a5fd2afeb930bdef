"""A convex mesh grown by the collision margin, conservatively.

pybullet checks a URDF's ``.obj`` collision mesh as the convex hull of its vertices. The
checker's copy of the robot must be that hull grown by the margin ``d`` (its Minkowski sum with
a ball of radius ``d``), so that "closer than the margin" becomes "the grown copy penetrates"
(:mod:`tamp.sim.pybullet_backend`). That sum is not a polyhedron; this module writes one that
contains it and is close to it:

- every facet plane of the hull moved out by ``d``;
- and, for a fixed set of directions ``u`` spread over the sphere, the plane
  ``u . x <= h(u) + d``, where ``h`` is the hull's support function. Both kinds of plane
  bound the sum (its support function is ``h + d``), so their intersection contains it. The
  second kind trims the spikes that moving the facets alone leaves at sharp corners.

:func:`growth_excess` measures how much more than ``d`` the result adds (the Panda's meshes:
see ``robots/README.md``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["PYBULLET_MESH_MARGIN", "grow_hull", "growth_excess", "read_obj_vertices",
           "write_grown_obj"]

#: pybullet checks a URDF's collision mesh as its hull grown all round by this much (m), its
#: convex shapes' own collision margin: a cylinder's contact distance to a mesh cube is 1 mm
#: less than the true gap (tests/test_grown_mesh.py). The checked shape is that much larger
#: than the written hull, which any model of the checked shape must add
#: (:mod:`tamp.robots.hand`).
PYBULLET_MESH_MARGIN = 0.001

#: Directions of the trimming planes. On the Panda's meshes grown by 3 mm, 50 of them keep the
#: excess at most 1.41 mm (2.28 mm with none, 0.72 mm with 400). More planes mean more hull
#: vertices, and pybullet's convex checks cost in proportion: 50 keeps most links at 496-696
#: vertices (1,396 with 400) and a Panda check at 149 us (236 us with 100; 84 us ungrown).
_TRIM_DIRECTIONS = 50


def _sphere_directions(count: int) -> NDArray[np.float64]:
    """``count`` unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    azimuth = np.pi * (1.0 + 5.0 ** 0.5) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(azimuth), r * np.sin(azimuth), z])


def grow_hull(vertices: NDArray[np.float64], inflate: float) -> NDArray[np.float64]:
    """Vertices of a convex polyhedron containing ``hull(vertices)`` grown by ``inflate``.

    Parameters
    ----------
    vertices : ndarray, shape (V, 3)
        Points whose convex hull is the solid (m); it must have volume.
    inflate : float
        The growth all round (m), at least 0.

    Returns
    -------
    ndarray, shape (W, 3)
        The grown solid's vertices (m); their hull is the grown solid.
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    points = np.asarray(vertices, dtype=float)
    if inflate < 0.0:
        raise ValueError(f"inflate must be at least 0, got {inflate}")
    hull = ConvexHull(points)
    if inflate == 0.0:
        return points[hull.vertices]
    # scipy's halfspaces are rows (n, c) meaning n . x + c <= 0
    facets = hull.equations.copy()
    facets[:, 3] -= inflate
    directions = _sphere_directions(_TRIM_DIRECTIONS)
    support = (points[hull.vertices] @ directions.T).max(axis=0)
    trims = np.column_stack([directions, -(support + inflate)])
    interior = points[hull.vertices].mean(axis=0)
    grown = HalfspaceIntersection(np.vstack([facets, trims]), interior)
    return grown.intersections[ConvexHull(grown.intersections).vertices]


def growth_excess(vertices: NDArray[np.float64], grown: NDArray[np.float64], inflate: float,
                  directions: int = 2000) -> tuple[float, float]:
    """How far the grown solid's support exceeds the exact sum's, over many directions (m).

    Returns
    -------
    least, most : float
        The smallest and the largest of ``h_grown(u) - h(u) - inflate`` over ``directions``
        unit vectors other than the trimming ones: ``least`` is never below 0 (up to rounding)
        if the grown solid contains the exact sum, and ``most`` says how much more it adds.
    """
    u = _sphere_directions(directions)
    # turn the lattice so that no direction is a trimming plane's
    angle = 0.7
    turn = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0],
                     [0.0, 0.0, 1.0]])
    u = u @ turn.T
    excess = (np.asarray(grown) @ u.T).max(axis=0) - (np.asarray(vertices) @ u.T).max(axis=0)
    excess -= inflate
    return float(excess.min()), float(excess.max())


def read_obj_vertices(path: Path) -> NDArray[np.float64]:
    """The ``v`` lines of a Wavefront file (m), all the hull needs."""
    rows = [line.split()[1:4] for line in path.read_text(errors="replace").splitlines()
            if line.startswith("v ")]
    if len(rows) < 4:
        raise ValueError(f"{path}: fewer than 4 vertices")
    return np.array(rows, dtype=float)


def write_grown_obj(source: Path, target: Path, inflate: float,
                    scale: NDArray[np.float64] | None = None
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Write ``source``'s hull, scaled by ``scale`` and grown by ``inflate`` (m), to ``target``.

    The file holds the grown vertices and the triangles of their hull, in metres (the scale is
    applied, so the URDF that points at it must drop its ``scale``). Returns the vertices of the
    scaled source and the grown ones (m), for :func:`growth_excess`.
    """
    from scipy.spatial import ConvexHull

    vertices = read_obj_vertices(source)
    if scale is not None:
        vertices = vertices * np.asarray(scale, dtype=float)
    grown = grow_hull(vertices, inflate)
    faces = ConvexHull(grown).simplices
    lines = [f"# {source.name} grown by {inflate:.6g} m (tamp.robots.grown_mesh)"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in grown.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
    target.write_text("\n".join(lines) + "\n")
    return vertices, grown
