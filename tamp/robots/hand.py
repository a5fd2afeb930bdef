"""The hand opened to fit each object, and its planar footprint, from the URDF (numpy only).

Two questions about a side grasp of an upright cylinder of radius r, answered from the robot's
URDF (finger joints' origins, axes and limits; the hand's collision shapes) by forward
kinematics in numpy, never from a constant:

1. **The fitted opening** (:func:`fitted_opening`): the finger joint positions that leave a
   clearance ``c`` between the object's surface and every finger's inner surface while the
   object slides along the hand axis into the grasp frame (the approach). How a robot fits is
   its config's :class:`~tamp.robots.config.FingerFit`:

   - ``proximal_angle`` (the JACO): the proximal joints turn together, the tip joints stay as
     the preshape has them; the angle is found by bisection between the preshape and the
     closed state. The hand never opens wider than the preshape: where the preshape leaves
     less than ``c`` (the largest objects), the preshape is used and the clearance it leaves
     is recorded.
   - ``width`` (the Panda's parallel gripper): the fingers slide to ``r + c`` from the axis,
     at most half of ``max_width``; where that is not enough the gripper opens fully and the
     clearance it got is recorded.

2. **The footprint** (:func:`footprint`, :func:`hand_model`): for finger positions, the extent
   of the hand's collision shapes projected to the floor plane (the hand is horizontal, the
   object's axis vertical), in the grasp frame: ``half_width`` sideways of the object's axis
   along the closing direction, ``reach`` beyond the axis along the hand axis, for the fingers
   and for the hand body behind them (the palm). Each shape is grown by the 3D checks' collision
   margin the way the pybullet backend grows it (radii by the margin, box sizes by twice the
   margin), so the projected extent of the grown box is exact, corners included; a mesh is
   grown as the backend writes its grown copy (:func:`tamp.robots.grown_mesh.grow_hull`),
   plus the 1 mm pybullet adds to every mesh, so its extent is the checked shape's too.

:func:`hand_model` turns the footprint at the fitted opening into the task layer's
:class:`~tamp.core.hand.HandModel` (kind ``robot``), one row per object radius.

Frames: ``grasp`` is the robot's grasp frame (``robots/README.md``): the cylinder's axis along
``cylinder_axis_in_grasp_frame`` through its origin, the hand axis (palm out through the
fingers) along ``hand_axis_in_grasp_frame``; the closing direction is their cross product.
Lengths are in metres, angles in radians.
"""

from __future__ import annotations

import functools
import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.grasp import MAX_BACKOFF
from tamp.core.hand import HandKind, HandModel
from tamp.robots.config import FingerFit, RobotConfig
from tamp.robots.grown_mesh import PYBULLET_MESH_MARGIN, grow_hull, read_obj_vertices
from tamp.robots.hand_cache import cached_hand

__all__ = ["COLLISION_MARGIN", "FingerOpening", "HandFootprintAt", "HandGeometry",
           "PusherSizes", "fingertip_points", "fitted_opening", "footprint", "hand_geometry",
           "hand_model", "pusher_sizes", "table_radii", "widest_fit_radius"]

_log = logging.getLogger(__name__)

#: The 3D checks' collision margin (m); equal to :data:`tamp.sim.collision.DEFAULT_MARGIN`,
#: repeated here so this module needs no simulator (a test holds the two equal).
COLLISION_MARGIN = 0.003

#: Radii (m) :func:`hand_model` tabulates by default: the scene objects' range (6-7.5 cm
#: diameters generated, 5-9 cm allowed in files) in 2.5 mm steps.
DEFAULT_RADII = (0.025, 0.045, 0.0025)

_BISECTION_TOLERANCE = 1e-6  # rad: 0.1 um at the fingertips, far below any margin


# -- the URDF's hand ---------------------------------------------------------------------------


def _rpy_matrix(rpy: ArrayLike) -> NDArray[np.float64]:
    """URDF's fixed-axis roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _axis_rotation(axis: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


def _transform(xyz: ArrayLike, rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = np.asarray(xyz, dtype=float)
    return out


def _floats(text: str | None, default: tuple[float, ...]) -> NDArray[np.float64]:
    return np.array([float(v) for v in text.split()] if text else default, dtype=float)


@dataclass(frozen=True)
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    parent_from_joint: NDArray[np.float64]  # (4, 4) the joint's <origin>
    axis: NDArray[np.float64]  # (3,) unit, in the joint frame
    lower: float
    upper: float

    def parent_from_child(self, value: float) -> NDArray[np.float64]:
        if self.kind in ("revolute", "continuous"):
            motion = _transform((0.0, 0.0, 0.0), _axis_rotation(self.axis, value))
        elif self.kind == "prismatic":
            motion = _transform(self.axis * value, np.eye(3))
        else:
            motion = np.eye(4)
        return self.parent_from_joint @ motion


@dataclass(frozen=True)
class Shape:
    """One collision shape of the hand, in its link's frame.

    Attributes
    ----------
    kind : {"box", "cylinder", "sphere", "mesh"}
    link_from_shape : ndarray, shape (4, 4)
        The shape's ``<origin>`` in its link.
    size : ndarray
        Box: half extents (3,); cylinder: radius and half-length (2,); sphere: radius (1,);
        mesh: empty.
    vertices : ndarray, shape (V, 3)
        Mesh vertices in the shape frame (scaled); empty for primitives.
    """

    kind: str
    link_from_shape: NDArray[np.float64]
    size: NDArray[np.float64]
    vertices: NDArray[np.float64]

    def extent(self, grasp_from_shape: NDArray[np.float64], direction: NDArray[np.float64],
               grow: float) -> float:
        """Largest ``direction . p`` over the shape grown by ``grow`` (m), in the grasp frame.

        Exact for the grown shapes as the pybullet backend builds them: radii + grow, box half
        extents and cylinder half-lengths + grow, and a mesh's hull grown by
        :func:`~tamp.robots.grown_mesh.grow_hull` (which the backend writes for its meshes)
        and by pybullet's own mesh margin (:data:`~tamp.robots.grown_mesh.PYBULLET_MESH_MARGIN`).
        """
        rotation, centre = grasp_from_shape[:3, :3], grasp_from_shape[:3, 3]
        local = rotation.T @ direction  # the direction in the shape frame
        base = float(direction @ centre)
        if self.kind == "box":
            return base + float(np.abs(local) @ (self.size + grow))
        if self.kind == "cylinder":
            radius, half_length = self.size + grow
            along = abs(float(local[2]))
            return base + half_length * along + radius * math.sqrt(max(0.0, 1.0 - along ** 2))
        if self.kind == "sphere":
            return base + float(self.size[0]) + grow
        return (base + float(np.max(_grown(self.vertices, grow) @ local))
                + PYBULLET_MESH_MARGIN)

    def closest_to_line(self, grasp_from_shape: NDArray[np.float64],
                        line_axis: NDArray[np.float64], start: NDArray[np.float64],
                        end: NDArray[np.float64]) -> float:
        """Distance (m) between the shape and a line swept from ``start`` to ``end``.

        The line (an object's axis) runs along ``line_axis``; its trace in the plane normal to
        it moves straight from ``start`` to ``end`` (points in the grasp frame). The shape must
        have an edge (box) or its axis (cylinder) parallel to the line: the distance is then
        that of the swept segment to the shape's cross-section, in the plane. A mesh uses its
        vertices' convex hull in the plane.
        """
        rotation, centre = grasp_from_shape[:3, :3], grasp_from_shape[:3, 3]
        plane = _plane_basis(line_axis)
        a, b = plane @ (start - centre), plane @ (end - centre)
        if self.kind == "box":
            local_axis = rotation.T @ line_axis
            k = int(np.argmax(np.abs(local_axis)))
            if abs(local_axis[k]) < 1.0 - 1e-6:
                raise ValueError("a box must have an edge along the object's axis")
            others = [i for i in range(3) if i != k]
            corners = np.array([(sx, sy) for sx in (-1, 1) for sy in (-1, 1)], dtype=float)
            local = np.zeros((4, 3))
            local[:, others] = corners * self.size[others]
            polygon = _convex_hull((rotation @ local.T).T @ plane.T)
            return _segment_polygon_distance(a, b, polygon)
        if self.kind in ("cylinder", "sphere"):
            local_axis = rotation.T @ line_axis
            if self.kind == "cylinder" and abs(local_axis[2]) < 1.0 - 1e-6:
                raise ValueError("a cylinder must be parallel to the object's axis")
            return max(0.0, _point_segment_distance(np.zeros(2), a, b) - float(self.size[0]))
        points = (rotation @ self.vertices.T).T @ plane.T
        return _segment_polygon_distance(a, b, _convex_hull(points))


def _plane_basis(axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """Two orthonormal rows spanning the plane normal to ``axis``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return np.array([e1, np.cross(axis, e1)])


def _convex_hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Counter-clockwise hull of 2D points (monotone chain)."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _point_segment_distance(p: NDArray[np.float64], a: NDArray[np.float64],
                            b: NDArray[np.float64]) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - p))


def _segments_cross(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64],
                    d: NDArray[np.float64]) -> bool:
    def side(p, q, r) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))
    return (side(a, b, c) * side(a, b, d) <= 0.0) and (side(c, d, a) * side(c, d, b) <= 0.0)


def _inside(p: NDArray[np.float64], polygon: NDArray[np.float64]) -> bool:
    edges = np.roll(polygon, -1, axis=0) - polygon
    rel = p - polygon
    return bool(np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= 0.0))


def _segment_polygon_distance(a: NDArray[np.float64], b: NDArray[np.float64],
                              polygon: NDArray[np.float64]) -> float:
    """Exact distance between segment ``a-b`` and a convex polygon (0 if they meet)."""
    if _inside(a, polygon) or _inside(b, polygon):
        return 0.0
    edges = list(zip(polygon, np.roll(polygon, -1, axis=0), strict=True))
    if any(_segments_cross(a, b, c, d) for c, d in edges):
        return 0.0
    return min(min(_point_segment_distance(a, c, d), _point_segment_distance(b, c, d),
                   _point_segment_distance(c, a, b)) for c, d in edges)


def _shapes(link: ET.Element, folder: Path) -> list[Shape]:
    out = []
    for collision in link.findall("collision"):
        origin = collision.find("origin")
        link_from_shape = _transform(
            _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0)),
            _rpy_matrix(_floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0))))
        geometry = collision.find("geometry")
        for shape in [] if geometry is None else list(geometry):
            if shape.tag == "box":
                size = _floats(shape.get("size"), ()) / 2.0
            elif shape.tag == "cylinder":
                size = np.array([float(shape.get("radius")), float(shape.get("length")) / 2.0])
            elif shape.tag == "sphere":
                size = np.array([float(shape.get("radius"))])
            elif shape.tag == "mesh":
                vertices = _obj_vertices(folder, shape.get("filename", ""))
                scale = _floats(shape.get("scale"), (1.0, 1.0, 1.0))
                out.append(Shape("mesh", link_from_shape, np.zeros(0), vertices * scale))
                continue
            else:
                raise ValueError(f"collision shape {shape.tag!r} is not supported")
            out.append(Shape(shape.tag, link_from_shape, size, np.zeros((0, 3))))
    return out


def _obj_vertices(folder: Path, filename: str) -> NDArray[np.float64]:
    name = filename[len("package://"):] if filename.startswith("package://") else filename
    path = Path(name) if Path(name).is_absolute() else folder / name
    if path.suffix.lower() != ".obj":
        raise ValueError(f"{path}: only Wavefront OBJ meshes are read")
    return read_obj_vertices(path)


def _grown(vertices: NDArray[np.float64], grow: float) -> NDArray[np.float64]:
    """The vertices of ``vertices``' hull grown by ``grow`` (m), as the checker's copy."""
    return _grown_cached(vertices.tobytes(), vertices.shape, float(grow))


@functools.lru_cache(maxsize=256)
def _grown_cached(data: bytes, shape: tuple[int, ...], grow: float) -> NDArray[np.float64]:
    vertices = np.frombuffer(data, dtype=np.float64).reshape(shape)
    if grow <= 0.0:
        return vertices
    return grow_hull(vertices, grow)


@dataclass(frozen=True)
class HandGeometry:
    """The hand's kinematics and collision shapes, read once from a robot's URDF.

    Attributes
    ----------
    robot : str
    finger_joints : tuple of str
        The robot's finger joints, in the config's order.
    lower, upper : ndarray, shape (F,)
        Their limits (rad or m).
    finger_links : tuple of str
        Links moved by the finger joints.
    palm_links : tuple of str
        The other links fixed to the grasp frame's parent (the hand body).
    cylinder_axis, hand_axis, closing : ndarray, shape (3,)
        Unit vectors in the grasp frame: the object's axis, palm out through the fingers, and
        their cross product.
    """

    robot: str
    finger_joints: tuple[str, ...]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    finger_links: tuple[str, ...]
    palm_links: tuple[str, ...]
    cylinder_axis: NDArray[np.float64]
    hand_axis: NDArray[np.float64]
    closing: NDArray[np.float64]
    _joints: Mapping[str, _Joint]  # by child link
    _shapes: Mapping[str, tuple[Shape, ...]]
    _grasp_link: str
    _hand_link: str

    def grasp_from_link(self, link: str, positions: ArrayLike) -> NDArray[np.float64]:
        """Pose (4x4) of ``link`` in the grasp frame with the fingers at ``positions``."""
        value = dict(zip(self.finger_joints, np.asarray(positions, dtype=float), strict=True))
        hand_from_link = self._hand_from(link, value)
        hand_from_grasp = self._hand_from(self._grasp_link, value)
        return np.linalg.solve(hand_from_grasp, hand_from_link)

    def _hand_from(self, link: str, value: Mapping[str, float]) -> NDArray[np.float64]:
        # Up to the grasp frame's parent (the hand link), which every hand link hangs from;
        # the arm's joints above it are common to all and cancel in grasp_from_link.
        out = np.eye(4)
        while link != self._hand_link and link in self._joints:
            joint = self._joints[link]
            out = joint.parent_from_child(value.get(joint.name, 0.0)) @ out
            link = joint.parent
        return out

    def shapes(self, links: Iterable[str], positions: ArrayLike
               ) -> list[tuple[Shape, NDArray[np.float64]]]:
        """Each collision shape of ``links`` with its pose in the grasp frame."""
        out = []
        for link in links:
            grasp_from_link = self.grasp_from_link(link, positions)
            out += [(s, grasp_from_link @ s.link_from_shape) for s in self._shapes.get(link, ())]
        return out

    def extents(self, links: Iterable[str], positions: ArrayLike, grow: float
                ) -> tuple[float, float]:
        """``(half_width, reach)`` (m) of ``links``' shapes grown by ``grow``, projected.

        ``half_width`` is the largest distance from the object's axis along the closing
        direction (either side), ``reach`` the largest extent beyond it along the hand axis.
        """
        placed = self.shapes(links, positions)
        if not placed:
            return 0.0, -math.inf
        side = max(max(s.extent(g, self.closing, grow), s.extent(g, -self.closing, grow))
                   for s, g in placed)
        reach = max(s.extent(g, self.hand_axis, grow) for s, g in placed)
        return float(side), float(reach)

    def slide_clearance(self, radius: float, positions: ArrayLike) -> float:
        """Least clearance (m) between the fingers and a cylinder slid into the grasp frame.

        The cylinder of ``radius`` has its axis along :attr:`cylinder_axis`; it slides along
        the hand axis from beyond the fingertips into the grasp frame (the approach, and any
        stop-short grasp on the way). Negative: the fingers cut into it. The cylinder is taken
        as long enough to span the fingers along its axis (the JACO's span 7 cm; the scene
        objects are 12 cm tall, grasped at mid-height).
        """
        positions = np.asarray(positions, dtype=float)
        placed = self.shapes(self.finger_links, positions)
        _, reach = self.extents(self.finger_links, positions, 0.0)
        start = np.zeros(3)
        end = self.hand_axis * (max(reach, 0.0) + radius + 0.01)
        return min(s.closest_to_line(g, self.cylinder_axis, start, end)
                   for s, g in placed) - radius


def _links_below(joints_by_child: Mapping[str, _Joint], top: str) -> set[str]:
    out = {top}
    grew = True
    while grew:
        grew = False
        for child, joint in joints_by_child.items():
            if joint.parent in out and child not in out:
                out.add(child)
                grew = True
    return out


@functools.cache
def hand_geometry(robot: RobotConfig) -> HandGeometry:
    """Read the hand of ``robot`` from its URDF (cached per robot).

    Raises
    ------
    ValueError
        If a finger joint is missing from the URDF or a collision shape is not supported.
    """
    root = ET.parse(robot.urdf_path).getroot()
    joints: dict[str, _Joint] = {}
    for element in root.iter("joint"):
        origin = element.find("origin")
        axis_element = element.find("axis")
        limit = element.find("limit")
        axis = _floats(None if axis_element is None else axis_element.get("xyz"),
                       (1.0, 0.0, 0.0))
        joint = _Joint(
            name=element.get("name", ""), kind=element.get("type", "fixed"),
            parent=element.find("parent").get("link"), child=element.find("child").get("link"),
            parent_from_joint=_transform(
                _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0)),
                _rpy_matrix(_floats(None if origin is None else origin.get("rpy"),
                                    (0.0, 0.0, 0.0)))),
            axis=axis / (np.linalg.norm(axis) or 1.0),
            lower=float(limit.get("lower", "nan")) if limit is not None else math.nan,
            upper=float(limit.get("upper", "nan")) if limit is not None else math.nan)
        joints[joint.child] = joint
    by_name = {j.name: j for j in joints.values()}
    missing = [n for n in robot.finger_joint_names if n not in by_name]
    if missing:
        raise ValueError(f"{robot.urdf_path.name}: no finger joints {missing}")
    grasp_link = robot.grasp_frame_link
    if grasp_link not in joints:
        raise ValueError(f"{robot.urdf_path.name}: no joint leads to {grasp_link!r}")
    hand_link = joints[grasp_link].parent
    finger_links: set[str] = set()
    for name in robot.finger_joint_names:
        finger_links |= _links_below(joints, by_name[name].child)
    palm = _links_below(joints, hand_link) - finger_links
    folder = robot.urdf_path.parent
    # only the hand's shapes are read: the arm's (capsules) never enter the footprint
    shapes = {link.get("name"): tuple(_shapes(link, folder)) for link in root.iter("link")
              if link.get("name") in finger_links | palm}
    cylinder_axis, hand_axis = robot.cylinder_axis, robot.hand_axis
    return HandGeometry(
        robot=robot.name, finger_joints=robot.finger_joint_names,
        lower=np.array([by_name[n].lower for n in robot.finger_joint_names]),
        upper=np.array([by_name[n].upper for n in robot.finger_joint_names]),
        finger_links=tuple(sorted(finger_links)),
        palm_links=tuple(sorted(palm)),
        cylinder_axis=np.array(cylinder_axis), hand_axis=np.array(hand_axis),
        closing=np.cross(cylinder_axis, hand_axis),
        _joints=joints, _shapes=shapes, _grasp_link=grasp_link,
        _hand_link=hand_link)


# -- the fitted opening --------------------------------------------------------------------------


@dataclass(frozen=True)
class FingerOpening:
    """Finger joint positions that fit one object size.

    Attributes
    ----------
    positions : tuple of float
        One per finger joint (rad, or m for prismatic fingers), in the config's order.
    clearance : float
        Least clearance (m) the fingers leave the object as it slides into the grasp frame;
        below the asked clearance when the hand could not open far enough.
    fitted : bool
        Whether the asked clearance was reached (False: opened as wide as allowed).
    radius : float
        The object's radius (m).
    """

    positions: tuple[float, ...]
    clearance: float
    fitted: bool
    radius: float

    @property
    def array(self) -> NDArray[np.float64]:
        out = np.array(self.positions, dtype=float)
        out.flags.writeable = False
        return out


def _fit_of(robot: RobotConfig) -> FingerFit:
    if robot.finger_fit is None:
        raise ValueError(f"robot {robot.name!r} has no finger_fit in its config")
    return robot.finger_fit


def fitted_opening(robot: RobotConfig, radius: float, clearance: float | None = None
                   ) -> FingerOpening:
    """The finger positions that leave ``clearance`` around an object of ``radius``.

    Parameters
    ----------
    robot : RobotConfig
        Its ``finger_fit`` says how (:class:`~tamp.robots.config.FingerFit`).
    radius : float
        The object's radius (m), its axis on the grasp frame's cylinder axis.
    clearance : float, optional
        Clearance (m) wanted between the object's surface and each finger's inner surface
        while it slides into the grasp frame; default the config's ``finger_fit.clearance``.

    Returns
    -------
    FingerOpening
        Cached per (robot, radius, clearance).
    """
    fit = _fit_of(robot)
    c = fit.clearance if clearance is None else float(clearance)
    if not (radius > 0.0 and math.isfinite(c)):
        raise ValueError(f"radius must be positive and clearance finite, got {radius}, {c}")
    return _fitted(robot, float(radius), c)


@functools.cache
def _fitted(robot: RobotConfig, radius: float, clearance: float) -> FingerOpening:
    fit = _fit_of(robot)
    geometry = hand_geometry(robot)
    if fit.kind == "width":
        return _fit_width(robot, geometry, fit, radius, clearance)
    return _fit_proximal(robot, geometry, fit, radius, clearance)


def _fit_width(robot: RobotConfig, geometry: HandGeometry, fit: FingerFit, radius: float,
               clearance: float) -> FingerOpening:
    closed = np.array(robot.finger_closed)
    # each finger slides its inner face away from the axis; measure where it is when closed
    inner = geometry.slide_clearance(0.0, closed)
    widest = min(fit.max_width / 2.0, *geometry.upper)
    wanted = radius + clearance - inner
    value = min(max(wanted, float(np.max(closed))), widest)
    got = geometry.slide_clearance(radius, np.full(len(closed), value))
    # the pads' faces may stand a little off the joint's zero: correct once by what was missed
    wanted = value + clearance - got
    value = min(max(wanted, float(np.max(closed))), widest)
    positions = np.full(len(closed), value)
    got = geometry.slide_clearance(radius, positions)
    fitted = wanted <= widest + 1e-12
    if not fitted:
        _log.debug("%s: a %.1f mm object leaves %.1f mm at the widest opening", robot.name,
                   2e3 * radius, 1e3 * got)
    return FingerOpening(tuple(float(v) for v in positions), got, fitted, radius)


def _fit_proximal(robot: RobotConfig, geometry: HandGeometry, fit: FingerFit, radius: float,
                  clearance: float) -> FingerOpening:
    preshape = np.array(robot.finger_preshape)
    closed = np.array(robot.finger_closed)
    moving = np.array([n in fit.joints for n in robot.finger_joint_names])

    def at(angle: float) -> NDArray[np.float64]:
        out = preshape.copy()
        out[moving] = angle
        return out

    lo, hi = float(np.max(preshape[moving])), float(np.min(closed[moving]))
    widest = geometry.slide_clearance(radius, at(lo))
    if widest <= clearance:
        # never wider than the preshape: record what it leaves
        return FingerOpening(tuple(float(v) for v in at(lo)), widest, widest >= clearance,
                             radius)
    if geometry.slide_clearance(radius, at(hi)) >= clearance:
        return FingerOpening(tuple(float(v) for v in at(hi)),
                             geometry.slide_clearance(radius, at(hi)), True, radius)
    # Clearance falls as the fingers close. Bracketed regula falsi (Illinois): the bracket
    # [lo, hi] always has lo on the clear side, so the answer never leaves less than asked.
    f_lo, f_hi = widest - clearance, geometry.slide_clearance(radius, at(hi)) - clearance
    side = 0
    while hi - lo > _BISECTION_TOLERANCE:
        mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        f_mid = geometry.slide_clearance(radius, at(mid)) - clearance
        if f_mid >= 0.0:
            lo, f_lo = mid, f_mid
            if side == 1:
                f_hi /= 2.0
            side = 1
        else:
            hi, f_hi = mid, f_mid
            if side == -1:
                f_lo /= 2.0
            side = -1
        if 0.0 <= f_lo < 1e-7:  # within 0.1 um of the asked clearance
            break
    return FingerOpening(tuple(float(v) for v in at(lo)), f_lo + clearance, True, radius)


# -- the footprint -------------------------------------------------------------------------------


@dataclass(frozen=True)
class HandFootprintAt:
    """The hand's planar extent at one opening, margin included (m).

    Attributes
    ----------
    half_width, reach : float
        The preshaped fingers: sideways of the object's axis, and beyond it along the hand
        axis (a full-depth grasp).
    closed_half_width, closed_reach : float
        The same for the closed fingers (the config's ``finger_closed``).
    palm_half_width : float
        The hand body behind the fingers, sideways.
    """

    half_width: float
    reach: float
    closed_half_width: float
    closed_reach: float
    palm_half_width: float


def footprint(robot: RobotConfig, positions: ArrayLike,
              margin: float = COLLISION_MARGIN) -> HandFootprintAt:
    """The hand's footprint with the fingers preshaped at ``positions``, then closed.

    Parameters
    ----------
    robot : RobotConfig
    positions : array_like, shape (F,)
        Finger joint positions of the approach (e.g. :attr:`FingerOpening.positions`).
    margin : float
        The 3D checks' collision margin (m): shapes are grown by it as the checker grows them.
    """
    geometry = hand_geometry(robot)
    half_width, reach = geometry.extents(geometry.finger_links, positions, margin)
    closed_half_width, closed_reach = geometry.extents(geometry.finger_links,
                                                       robot.finger_closed, margin)
    palm_half_width, _ = geometry.extents(geometry.palm_links, positions, margin)
    return HandFootprintAt(half_width, reach, closed_half_width, closed_reach, palm_half_width)


@dataclass(frozen=True)
class PusherSizes:
    """The pusher's sizes (m): the hand rolled a quarter turn about its axis, the first finger
    (the thumb) open and pointing down, the others closed (:mod:`tamp.executor.push`).

    Attributes
    ----------
    thumb_down, thumb_ahead : float
        How far the thumb reaches from the grasp frame, no margin: down (along the closing
        direction) and ahead (along the hand axis).
    half_width : float
        The thumb's extent to its wider side, sideways of the hand axis, margin included.
    palm_half_width : float
        The hand body's extent from the hand axis, either way it is rolled, margin included.
    palm_setback : float
        How far the hand body's front, grown by the margin, stays behind the thumb's tip.
    """

    thumb_down: float
    thumb_ahead: float
    half_width: float
    palm_half_width: float
    palm_setback: float


def pusher_sizes(robot: RobotConfig, fingers: ArrayLike,
                 margin: float = COLLISION_MARGIN) -> PusherSizes:
    """The pusher's sizes with the fingers at ``fingers``, measured on the URDF.

    The task layer's push prediction carries the JACO's as plain numbers
    (:class:`tamp.task.push.PushOptions`); a test holds them against these.
    """
    geometry = hand_geometry(robot)
    thumb = [name for name in geometry.finger_links if name.startswith("finger_1")]
    thumb = thumb or list(geometry.finger_links)
    down, ahead = geometry.extents(thumb, fingers, 0.0)
    sideways = geometry.cylinder_axis  # horizontal once the hand is rolled, thumb down
    placed = geometry.shapes(thumb, fingers)
    half_width = max(s.extent(g, d, margin) for s, g in placed for d in (sideways, -sideways))
    palm = geometry.shapes(geometry.palm_links, fingers)
    palm_half_width = max(s.extent(g, d, margin) for s, g in palm
                          for d in (sideways, -sideways, geometry.closing, -geometry.closing))
    palm_front = max(s.extent(g, geometry.hand_axis, margin) for s, g in palm)
    return PusherSizes(down, ahead, float(half_width), float(palm_half_width),
                       float(ahead - palm_front))


def fingertip_points(robot: RobotConfig, positions: ArrayLike
                     ) -> tuple[tuple[float, float], ...]:
    """The fingers' outermost points at ``positions``, for the side grasp's back-wall rule.

    Returns
    -------
    tuple of (float, float)
        ``(reach, side)`` pairs (m): reach beyond the grasp frame along the hand axis and
        distance to the side of it along the closing direction, of the finger shapes' corners
        (no margin), keeping only those no other corner exceeds in both
        (:attr:`tamp.motion.grasps.GraspOptions.fingertips`).
    """
    geometry = hand_geometry(robot)
    points = []
    for shape, grasp_from_shape in geometry.shapes(geometry.finger_links, positions):
        if shape.kind == "box":
            signs = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            local = signs * shape.size
        elif shape.kind == "mesh":
            local = shape.vertices
        else:
            raise ValueError(f"fingertip points of a {shape.kind} are not supported")
        corners = (grasp_from_shape[:3, :3] @ local.T).T + grasp_from_shape[:3, 3]
        points += [(float(c @ geometry.hand_axis), abs(float(c @ geometry.closing)))
                   for c in corners]
    frontier = [p for p in points
                if not any(q[0] >= p[0] and q[1] >= p[1] and q != p for q in points)]
    return tuple(sorted(set(frontier), reverse=True))


def table_radii(lo: float, hi: float, step: float) -> tuple[float, ...]:
    """Radii from ``lo`` to ``hi`` (both included) every ``step`` (m)."""
    count = int(round((hi - lo) / step)) + 1
    return tuple(round(lo + k * step, 9) for k in range(count))


def hand_model(robot: RobotConfig, clearance: float | None = None,
               radii: Iterable[float] | None = None, stop_short: float | None = None,
               margin: float = COLLISION_MARGIN) -> HandModel:
    """The task layer's hand model of ``robot``: its footprint at the fitted opening per radius.

    The rows are the footprint (:func:`footprint`) at each radius's fitted opening. The task
    layer interpolates linearly between rows, and the footprint is not linear in the radius
    (the widest point of the fingers moves as they turn), so the rows of each interval are
    raised by the most the interpolation falls short of the footprint inside it (sampled at
    eighths of each step; 0.1 mm at most on the JACO's 2.5 mm table, with a row where the
    fitted opening reaches the preshape; what remains between samples was below 0.01 mm):
    between rows the model is not narrower or shorter than the hand.

    Parameters
    ----------
    robot : RobotConfig
    clearance : float, optional
        Clearance of the fitted opening (m); default the config's.
    radii : iterable of float, optional
        Object radii (m) to tabulate, increasing; default 2.5 to 4.5 cm every 2.5 mm.
    stop_short : float, optional
        Largest stop-short of the grasp (m); default :data:`tamp.core.grasp.MAX_BACKOFF`, the
        side grasp's own default (:attr:`tamp.motion.grasps.GraspOptions.max_backoff`).
    margin : float
        The 3D checks' collision margin (m), included in every length.

    Returns
    -------
    HandModel
        Kind ``robot``; ``palm_half_width`` the widest palm over the radii. Cached.
    """
    if stop_short is None:
        stop_short = MAX_BACKOFF
    radii = tuple(float(r) for r in (table_radii(*DEFAULT_RADII) if radii is None else radii))
    used = _fit_of(robot).clearance if clearance is None else float(clearance)
    # The footprint has a kink where the fitted opening reaches the widest one: a row there
    # keeps the interpolation tight.
    kink = widest_fit_radius(robot, used)
    if radii[0] < kink < radii[-1] and min(abs(kink - r) for r in radii) > 1e-5:
        radii = tuple(sorted((*radii, round(kink, 6))))
    return _hand_model(robot, used, radii, float(stop_short), float(margin))


def widest_fit_radius(robot: RobotConfig, clearance: float | None = None) -> float:
    """The largest object radius (m) the hand still opens far enough for (``clearance``).

    Larger objects get the widest opening (the preshape, or the gripper fully open) and less
    clearance.
    """
    fit = _fit_of(robot)
    c = fit.clearance if clearance is None else float(clearance)
    geometry = hand_geometry(robot)
    widest = (np.array(robot.finger_preshape) if fit.kind == "proximal_angle"
              else fitted_opening(robot, 1.0, c).array)
    # the clearance of a cylinder on the hand axis falls one for one with its radius
    probe = 0.01
    return probe + geometry.slide_clearance(probe, widest) - c


#: Radii sampled inside each interval of the table to raise its rows (see hand_model).
_INTERIOR_SAMPLES = 7

_ROW_FIELDS = ("half_width", "reach", "closed_half_width", "closed_reach", "palm_half_width")


@functools.cache
def _hand_model(robot: RobotConfig, clearance: float, radii: tuple[float, ...],
                stop_short: float, margin: float) -> HandModel:
    """:func:`_fit_hand_model`, once per process and kept on disk (:mod:`hand_cache`)."""
    return cached_hand((robot, clearance, radii, stop_short, margin), robot.urdf_path,
                       lambda: _fit_hand_model(robot, clearance, radii, stop_short, margin))


def _fit_hand_model(robot: RobotConfig, clearance: float, radii: tuple[float, ...],
                    stop_short: float, margin: float) -> HandModel:
    def row(radius: float) -> NDArray[np.float64]:
        f = footprint(robot, fitted_opening(robot, radius, clearance).positions, margin)
        return np.array([getattr(f, k) for k in _ROW_FIELDS])

    table = np.array([row(r) for r in radii])
    raise_by = np.zeros_like(table)
    for k in range(len(radii) - 1):
        for t in np.arange(1, _INTERIOR_SAMPLES + 1) / (_INTERIOR_SAMPLES + 1):
            inside = row((1.0 - t) * radii[k] + t * radii[k + 1])
            short = np.maximum(inside - ((1.0 - t) * table[k] + t * table[k + 1]), 0.0)
            raise_by[k] = np.maximum(raise_by[k], short)
            raise_by[k + 1] = np.maximum(raise_by[k + 1], short)
    if raise_by.any():
        _log.debug("%s hand model: rows raised by up to %.2f mm for the interpolation",
                   robot.name, 1e3 * float(raise_by.max()))
    table = table + raise_by
    columns = {k: tuple(float(v) for v in table[:, i]) for i, k in enumerate(_ROW_FIELDS)}
    return HandModel(
        kind=HandKind.ROBOT, radii=radii, half_width=columns["half_width"], reach=columns["reach"],
        closed_half_width=columns["closed_half_width"], closed_reach=columns["closed_reach"],
        palm_half_width=max(columns["palm_half_width"]), stop_short=stop_short,
        clearance=clearance)
