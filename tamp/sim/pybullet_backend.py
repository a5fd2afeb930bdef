"""The pybullet collision backend (the default): an inflated, rigid copy of the robot.

A private DIRECT client holds a copy of the robot and of every obstacle as a static body.
Static copies matter: with the objects' real mass in the world, pybullet would also compute
every object-floor and object-object contact on each query. Pairs that are not checked are
switched off in the broadphase (``setCollisionFilterPair``), and a query is one
``resetJointStatesMultiDof``, one ``performCollisionDetection`` and one ``getContactPoints`` of
the robot (and of the held object). Pair rules, names and snapshot semantics are those of
:mod:`tamp.sim.collision`.

The robot's copy
----------------
*Inflated*: a URDF written with every collision radius grown by the margin, lengths and box
sizes by twice the margin, so "closer than the margin" becomes "the inflated copy penetrates",
which ``performCollisionDetection`` reports reliably (a robot-robot or robot-held pair, both
inflated, counts when it penetrates by more than the margin). Asking pybullet for
positive-distance contacts instead does not work: its contact threshold is relative to each
shape's size, and with a threshold large enough for the 3 cm finger boxes the persistent
manifolds keep stale points after each teleport of the arm (measured: wrong pairs at 5-10 mm).
Capsules and spheres inflate exactly; an inflated cylinder or box is slightly larger than the
true margin shell at its rims and corners (by at most 0.41 and 0.73 margin), so the JACO's hand
cylinder and finger boxes are checked up to 1.2 and 2.2 mm conservatively there against
obstacles, and up to twice that between two such robot parts.
A collision mesh (pybullet checks it as its convex hull) is replaced by a hull that contains
that hull grown by the margin (:mod:`tamp.robots.grown_mesh`): the Panda's links are checked up to
1.4 mm conservatively at their sharpest edges, and 1 mm everywhere more, since pybullet grows
every mesh by its own collision margin (:data:`~tamp.robots.grown_mesh.PYBULLET_MESH_MARGIN`).

*Rigid*: the finger joints are part of the checked geometry and fixed for a checker's life, so
the copy's URDF makes them fixed joints at the checker's finger positions (every other
non-arm joint at 0, where the copy always kept it), and pybullet merges the links joined by
fixed joints (``URDF_MERGE_FIXED_LINKS``): the JACO's copy has 6 links instead of 14. Most of a
query's time is the joint reset, which grows with the number of links (measured here: about
10.7 us with 14 links, 4.6 us with 6; a whole check 23 -> 17 us on planning configurations).

Merging is used only when it checks exactly what the unmerged copy would:

- every merged link (a link and the links fixed to it) lies inside one part (``hand``, a link);
- for every pair of merged links, either all their member pairs are checked or none is. The
  one exception allowed is a parent and child joined by one revolute joint (pybullet never
  checks those): the member pairs that *are* checked (the JACO's ``link_5`` against its
  fingers) must be provably unable to come closer than the margin at any angle of that joint.
  The proof sweeps the joint's range (one turn at most) on the inflated copy by
  conservative advancement: a clearance ``d`` measured at one angle holds for every angle
  within ``d / radius`` of it (``radius`` bounds the child's shapes about the joint), so the
  sweep steps by that much, and fails below 1 mm of clearance. For the JACO the fingers stay
  more than 5 cm from ``link_5`` at every angle (about 30 samples).

Otherwise the copy keeps every link (fixed fingers only). Both are cached per robot, margin
and finger state, as measuring takes a scratch client.
"""

from __future__ import annotations

import itertools
import logging
import math
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.contact import Contact
from tamp.core.grasp import HeldObject
from tamp.core.pose import matrix_to_quaternion, pose_matrix
from tamp.robots.grown_mesh import growth_excess, write_grown_obj
from tamp.sim.collision_base import (
    HAND,
    CollisionSetup,
    PrivateClientChecker,
    collision_setup,
)
from tamp.sim.quiet import quiet_c_output
from tamp.sim.world import World

__all__ = ["PybulletChecker", "inflated_urdf", "rigid_urdf"]

_log = logging.getLogger(__name__)

#: Where unused proxies wait (m): far from everything.
_PARKED = (0.0, 0.0, -100.0)
#: pybullet's (relative) contact threshold in the checking client: near zero, so only true
#: penetrations of the inflated shapes are reported and no stale manifold point survives a
#: teleport of the arm.
_CONTACT_THRESHOLD = 1e-4
#: The proof that a parent-child pair of merged links cannot collide (see
#: _never_within_margin): distances are measured up to the horizon (m), a clearance below the
#: minimum (m) or more samples than the maximum fail it.
_PROOF_HORIZON = 0.05
_PROOF_MIN_CLEARANCE = 1e-3
_PROOF_MAX_SAMPLES = 2000


# -- URDF copies -----------------------------------------------------------------------------------


def _copy_shape(p, src_client: int, body: int, dst_client: int, inflate: float = 0.0
                ) -> tuple[int, list]:
    """A collision shape in ``dst_client`` equal to a single-shape body's base in ``src``,
    grown by ``inflate`` (m) all round (meshes are copied as they are)."""
    data = p.getCollisionShapeData(body, -1, physicsClientId=src_client)
    if len(data) != 1:
        raise ValueError(f"body {body} has {len(data)} collision shapes; expected one")
    _, _, geom, dims, filename, local_pos, local_orn = data[0]
    if geom == p.GEOM_BOX:
        shape = p.createCollisionShape(p.GEOM_BOX,
                                       halfExtents=[d / 2 + inflate for d in dims],
                                       collisionFramePosition=local_pos,
                                       collisionFrameOrientation=local_orn,
                                       physicsClientId=dst_client)
    elif geom == p.GEOM_CYLINDER:
        shape = p.createCollisionShape(p.GEOM_CYLINDER, height=dims[0] + 2 * inflate,
                                       radius=dims[1] + inflate,
                                       collisionFramePosition=local_pos,
                                       collisionFrameOrientation=local_orn,
                                       physicsClientId=dst_client)
    elif geom == p.GEOM_SPHERE:
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=dims[0] + inflate,
                                       collisionFramePosition=local_pos,
                                       physicsClientId=dst_client)
    elif geom == p.GEOM_MESH:
        shape = -1  # filled in by the caller, which knows the vertices
    else:
        raise ValueError(f"unsupported collision geometry {geom} of body {body}")
    return shape, [geom, dims, filename, local_pos, local_orn]


_URDF_DIR: tempfile.TemporaryDirectory | None = None
_INFLATED: dict[tuple[str, float], Path] = {}
_RIGID: dict[tuple, Path] = {}


def _write_path(stem: str, suffix: str) -> Path:
    global _URDF_DIR
    if _URDF_DIR is None:
        _URDF_DIR = tempfile.TemporaryDirectory(prefix="tamp-inflated-")
    folder = Path(_URDF_DIR.name)
    return folder / f"{stem}-{sum(1 for _ in folder.iterdir())}{suffix}"


def _write_urdf(root: ET.Element, stem: str) -> Path:
    target = _write_path(stem, ".urdf")
    ET.ElementTree(root).write(target)
    return target


def inflated_urdf(urdf_path: str | Path, inflate: float) -> Path:
    """A copy of a URDF with every collision shape grown by ``inflate`` (m) all round.

    Radii grow by ``inflate``; cylinder lengths and box sizes by ``2 inflate`` (a capsule's
    length is its straight part and stays). A collision mesh, which pybullet checks as its
    convex hull, is replaced by a written hull that contains the hull grown by ``inflate``
    (:mod:`tamp.robots.grown_mesh`; its ``scale`` is applied to the written vertices). Other mesh
    references are made absolute. Written once per process into a temporary folder.
    """
    source = Path(urdf_path).resolve()
    key = (str(source), float(inflate))
    if key in _INFLATED:
        return _INFLATED[key]
    root = ET.parse(source).getroot()
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith("package://") and (source.parent / filename[10:]).exists():
            filename = filename[10:]  # pybullet looks package:// paths up beside the URDF
        if filename and "://" not in filename and not Path(filename).is_absolute():
            mesh.set("filename", str(source.parent / filename))
    grown, excess = 0, 0.0
    for collision in root.iter("collision"):
        for geometry in collision.iter("geometry"):
            for shape in geometry:
                if shape.tag in ("cylinder", "capsule", "sphere"):
                    shape.set("radius", repr(float(shape.get("radius")) + inflate))
                if shape.tag == "cylinder":
                    shape.set("length", repr(float(shape.get("length")) + 2 * inflate))
                elif shape.tag == "box":
                    sizes = [float(v) + 2 * inflate for v in shape.get("size").split()]
                    shape.set("size", " ".join(repr(v) for v in sizes))
                elif shape.tag == "mesh" and inflate > 0.0:
                    excess = max(excess, _grow_mesh(shape, source, inflate))
                grown += 1
    target = _write_urdf(root, source.stem)
    _log.debug("inflated %d collision shapes of %s by %.4f m (meshes by up to %.2f mm more)",
               grown, source.name, inflate, excess * 1e3)
    _INFLATED[key] = target
    return target


def _grow_mesh(shape: ET.Element, source: Path, inflate: float) -> float:
    """Point a URDF ``<mesh>`` at its hull grown by ``inflate`` (m); returns the excess (m)."""
    filename = Path(shape.get("filename", ""))
    if filename.suffix.lower() != ".obj" or not filename.is_file():
        raise ValueError(f"{source.name}: cannot grow collision mesh {filename} by the margin "
                         "(only .obj files beside the URDF are read)")
    scale = shape.get("scale")
    written = _write_path(source.stem + "-" + filename.stem, ".obj")
    vertices, grown = write_grown_obj(filename, written, inflate,
                                      None if scale is None else _floats(scale, (1.0, 1.0, 1.0)))
    shape.set("filename", str(written))
    shape.attrib.pop("scale", None)
    _, most = growth_excess(vertices, grown, inflate)
    return most


def _rpy_matrix(rpy: ArrayLike) -> NDArray[np.float64]:
    """URDF's fixed-axis roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _matrix_rpy(rotation: NDArray[np.float64]) -> tuple[float, float, float]:
    """Inverse of :func:`_rpy_matrix` (roll = 0 at gimbal lock)."""
    sp = -float(rotation[2, 0])
    if abs(sp) > 1.0 - 1e-12:
        pitch = math.copysign(math.pi / 2, sp)
        return 0.0, pitch, math.atan2(-float(rotation[0, 1]), float(rotation[1, 1]))
    return (math.atan2(float(rotation[2, 1]), float(rotation[2, 2])), math.asin(sp),
            math.atan2(float(rotation[1, 0]), float(rotation[0, 0])))


def _axis_rotation(axis: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _floats(text: str | None, default: tuple[float, ...]) -> NDArray[np.float64]:
    return np.array([float(v) for v in text.split()]) if text else np.array(default)


def rigid_urdf(urdf_path: str | Path, inflate: float, fixed: Mapping[str, float]) -> Path:
    """:func:`inflated_urdf`, with the named joints made fixed at the given positions.

    A revolute or continuous joint at angle ``v`` becomes a fixed joint whose origin is turned
    by ``v`` about its axis; a prismatic one at ``v`` (m) a fixed joint moved by ``v`` along its
    axis. Written once per process and set of positions.
    """
    key = (str(Path(urdf_path).resolve()), float(inflate),
           tuple(sorted((str(k), float(v)) for k, v in fixed.items())))
    if key in _RIGID:
        return _RIGID[key]
    root = ET.parse(inflated_urdf(urdf_path, inflate)).getroot()
    remaining = dict(fixed)
    for joint in root.iter("joint"):
        name = joint.get("name")
        if name not in remaining:
            continue
        value = float(remaining.pop(name))
        kind = joint.get("type")
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = _floats(origin.get("xyz"), (0.0, 0.0, 0.0))
        rotation = _rpy_matrix(_floats(origin.get("rpy"), (0.0, 0.0, 0.0)))
        axis_element = joint.find("axis")
        axis = _floats(None if axis_element is None else axis_element.get("xyz"),
                       (1.0, 0.0, 0.0))
        axis = axis / np.linalg.norm(axis)
        if kind in ("revolute", "continuous"):
            rotation = rotation @ _axis_rotation(axis, value)
        elif kind == "prismatic":
            xyz = xyz + rotation @ axis * value
        else:
            raise ValueError(f"joint {name!r} of type {kind!r} cannot be fixed at a position")
        joint.set("type", "fixed")
        origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        origin.set("rpy", " ".join(repr(v) for v in _matrix_rpy(rotation)))
        for tag in ("axis", "limit", "mimic", "dynamics", "safety_controller", "calibration"):
            for child in joint.findall(tag):
                joint.remove(child)
    if remaining:
        raise ValueError(f"joints not in {Path(urdf_path).name}: {sorted(remaining)}")
    target = _write_urdf(root, Path(urdf_path).stem + "-rigid")
    _RIGID[key] = target
    return target


# -- the merged copy -------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Copy:
    """How the checker's copy of the robot relates to the world's robot.

    Attributes
    ----------
    merged : bool
        Loaded with ``URDF_MERGE_FIXED_LINKS``.
    link_of : dict[int, int]
        World link index -> copy link index (-1 the base).
    offset : dict[int, ndarray]
        World link index -> 4x4 ``copy_link_from_world_link`` (identity unless merged).
    checked_pairs : frozenset of (int, int)
        Copy link pairs (a < b) checked for self-collision.
    proven : tuple of str
        Member pairs dropped because they provably never come within the margin.
    """

    merged: bool
    link_of: dict[int, int]
    offset: dict[int, NDArray[np.float64]]
    checked_pairs: frozenset[tuple[int, int]]
    proven: tuple[str, ...] = ()


_COPY_CACHE: dict[tuple, _Copy] = {}


def _load(p, cid: int, path: Path, merged: bool) -> int:
    flags = p.URDF_USE_IMPLICIT_CYLINDER | p.URDF_USE_SELF_COLLISION
    if merged:
        flags |= p.URDF_MERGE_FIXED_LINKS
    with quiet_c_output():
        return p.loadURDF(str(path), useFixedBase=True, flags=flags, physicsClientId=cid)


def _link_frame(p, cid: int, body: int, link: int) -> NDArray[np.float64]:
    """URDF frame of a link of a robot loaded at the origin (the base's is the identity)."""
    if link < 0:
        return np.eye(4)
    state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)
    return pose_matrix(state[4], state[5])


def _min_distance(p, cid: int, body: int, pairs: Iterable[tuple[int, int]]) -> float:
    best = math.inf
    for a, b in pairs:
        for point in p.getClosestPoints(body, body, _PROOF_HORIZON, linkIndexA=a,
                                        linkIndexB=b, physicsClientId=cid):
            best = min(best, point[8])
    return best


def _plan_copy(world: World, setup: CollisionSetup, path: Path) -> _Copy:
    """Decide whether the rigid copy can be merged exactly, and how it maps (see module doc)."""
    p = world.p
    n_links = len(world.link_parent)
    identity = {k: np.eye(4) for k in world.link_index.values()}
    self_pairs = frozenset(setup.self_pairs)
    unmerged = _Copy(False, {k: k for k in world.link_index.values()}, identity, self_pairs)
    with quiet_c_output():
        scratch = p.connect(p.DIRECT)
    try:
        body = _load(p, scratch, path, merged=False)
        fixed = {j for j in range(n_links)
                 if p.getJointInfo(body, j, physicsClientId=scratch)[2] == p.JOINT_FIXED}
        # representative of every world link: itself, or the nearest ancestor not fixed to it
        rep = {}
        for k in world.link_index.values():
            r = k
            while r >= 0 and r in fixed:
                r = world.link_parent[r]
            rep[k] = r
        groups: dict[int, list[int]] = {}
        for k, r in rep.items():
            groups.setdefault(r, []).append(k)
        if all(len(members) == 1 for members in groups.values()):
            return unmerged
        if any(len({setup.part_of_link[m] for m in members}) > 1
               for members in groups.values()):
            return unmerged
        shaped = {k for k in world.link_index.values()
                  if p.getCollisionShapeData(body, k, physicsClientId=scratch)}
        merged_body = _load(p, scratch, path, merged=True)
        names = {-1: None}
        for j in range(p.getNumJoints(merged_body, physicsClientId=scratch)):
            names[j] = p.getJointInfo(merged_body, j, physicsClientId=scratch)[12].decode()
        p.removeBody(merged_body, physicsClientId=scratch)
        index_of_name = {v: k for k, v in world.link_index.items()}
        copy_index = {world.link_index[name]: j for j, name in names.items() if name}
        copy_index[-1] = -1
        if set(copy_index) != set(groups):
            return unmerged
        checked, proven = set(), []
        for r1, r2 in itertools.combinations(sorted(groups), 2):
            members = [(min(a, b), max(a, b)) for a in groups[r1] for b in groups[r2]
                       if a in shaped and b in shaped]
            on = [m for m in members if m in self_pairs]
            if not on:
                continue
            adjacent = world.link_parent.get(r2) == r1 or world.link_parent.get(r1) == r2
            if len(on) == len(members) and not adjacent:
                checked.add((copy_index[r1], copy_index[r2]))
                continue
            if not adjacent:
                return unmerged
            # parent-child merged links: pybullet never checks them; prove `on` cannot collide
            child = r2 if world.link_parent.get(r2) == r1 else r1
            if not _never_within_margin(p, scratch, body, child, groups[child], on):
                return unmerged
            proven += [f"{index_of_name[a]}~{index_of_name[b]}" for a, b in on]
        frames = {k: _link_frame(p, scratch, body, k) for k in world.link_index.values()}
        offset = {k: np.linalg.inv(frames[rep[k]]) @ frames[k] for k in frames}
        link_of = {k: copy_index[rep[k]] for k in rep}
        return _Copy(True, link_of, offset, frozenset(checked), tuple(proven))
    finally:
        p.disconnect(physicsClientId=scratch)


def _never_within_margin(p, cid: int, body: int, joint: int, child_links: list[int],
                         pairs: list[tuple[int, int]]) -> bool:
    """Whether ``pairs`` keep a positive clearance (inflated copy) at every angle of ``joint``.

    ``joint`` (= the child link's index) is the one revolute joint between the two merged
    links, so their relative pose depends on its angle only. Turning it by ``delta`` moves any
    point of the child by at most ``radius * |delta|`` relative to the parent (``radius``
    bounds the child's shapes about the joint's origin), so a clearance ``d`` measured at one
    angle holds, positive, for ``|delta| < d / radius``: the sweep advances by that much
    (conservative advancement) over the joint's range, one turn at most.
    """
    info = p.getJointInfo(body, joint, physicsClientId=cid)
    if info[2] != p.JOINT_REVOLUTE:
        return False
    low, high = float(info[8]), float(info[9])
    if not high > low or high - low >= 2 * math.pi:
        low, high = 0.0, 2 * math.pi
    origin = _link_frame(p, cid, body, joint)[:3, 3]
    radius = 0.0
    for link in child_links:
        if p.getCollisionShapeData(body, link, physicsClientId=cid):
            lo, hi = (np.array(v) for v in p.getAABB(body, link, physicsClientId=cid))
            corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
            radius = max(radius, float(np.max(np.linalg.norm(corners - origin, axis=1))))
    angle, samples = low, 0
    try:
        while True:
            p.resetJointState(body, joint, min(angle, high), physicsClientId=cid)
            p.performCollisionDetection(physicsClientId=cid)
            clearance = min(_min_distance(p, cid, body, pairs), _PROOF_HORIZON)
            samples += 1
            if clearance < _PROOF_MIN_CLEARANCE or samples > _PROOF_MAX_SAMPLES:
                return False
            if angle >= high:
                break
            angle += 0.99 * clearance / max(radius, 1e-9)
    finally:
        p.resetJointState(body, joint, 0.0, physicsClientId=cid)
    _log.debug("pairs %s keep clearance about joint %d (%d samples)", pairs, joint, samples)
    return True


def _robot_copy(world: World, setup: CollisionSetup, margin: float,
                fingers: NDArray[np.float64]) -> tuple[Path, _Copy]:
    """The rigid URDF for these fingers and how the copy maps, cached per process."""
    p, cid = world.p, world.client
    arm = set(world.arm_joints)
    finger_value = dict(zip(world.finger_joints, (float(v) for v in fingers), strict=True))
    fixed = {}
    for j in range(len(world.link_parent)):
        info = p.getJointInfo(world.robot_id, j, physicsClientId=cid)
        if j not in arm and info[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
            fixed[info[1].decode()] = finger_value.get(j, 0.0)
    path = rigid_urdf(world.robot.urdf_path, margin, fixed)
    key = (str(path), float(margin), setup.self_pairs)
    if key not in _COPY_CACHE:
        _COPY_CACHE[key] = _plan_copy(world, setup, path)
        plan = _COPY_CACHE[key]
        _log.debug("robot copy %s: %d links%s", path.name, len(set(plan.link_of.values())) - 1,
                   f"; never within the margin: {', '.join(plan.proven)}" if plan.proven else "")
    return path, _COPY_CACHE[key]


# -- the checker -----------------------------------------------------------------------------------


class PybulletChecker(PrivateClientChecker):
    """The pybullet backend; see the module docstring. Make it with
    :func:`tamp.sim.collision.make_collision_fn`."""

    backend = "pybullet"

    # -- construction ---------------------------------------------------------------------------

    def _build(self) -> None:
        p, cid, world = self.p, self.client, self.world
        p.resetSimulation(physicsClientId=cid)
        p.setPhysicsEngineParameter(contactBreakingThreshold=_CONTACT_THRESHOLD,
                                    physicsClientId=cid)
        self.setup = setup = collision_setup(world, self.margin, self._ignore)
        self._revision = world.revision
        path, plan = _robot_copy(world, setup, self.margin, self._fingers)
        self._copy_plan = plan
        base_pos, base_orn = world.robot_base
        flags = p.URDF_USE_IMPLICIT_CYLINDER | p.URDF_USE_SELF_COLLISION
        if plan.merged:
            flags |= p.URDF_MERGE_FIXED_LINKS
        with quiet_c_output():
            self.robot = p.loadURDF(str(path), basePosition=base_pos, baseOrientation=base_orn,
                                    useFixedBase=True, flags=flags, physicsClientId=cid)
        self._arm = [plan.link_of[j] for j in world.arm_joints]
        grasp = world.link_index[world.robot.grasp_frame_link]
        self._grasp_link = plan.link_of[grasp]
        self._grasp_offset = plan.offset[grasp]
        self._link_from_held: dict[HeldObject, tuple[list[float], tuple[float, ...]]] = {}
        #: copy link -> part name
        self._part: dict[int, str] = {}
        for k, part in setup.part_of_link.items():
            self._part[plan.link_of[k]] = part
        links = sorted(self._part)
        for a, b in itertools.combinations(links, 2):
            if (a, b) not in plan.checked_pairs:
                p.setCollisionFilterPair(self.robot, self.robot, a, b, 0, physicsClientId=cid)
        self._names: dict[int, str] = {}
        self._copies: dict[str, int] = {}
        for name, body in world.static_bodies.items():
            self._copies[name] = self._copy_static(name, world.client, body)
        for object_id in world.object_ids:
            self._copies[object_id] = self._copy_static(object_id, world.client,
                                                        world.object_body(object_id))
        self._proxies: dict[str, int] = {}
        self._current_held: str | None = None
        self.sync()

    def _copy_static(self, name: str, src: int, body: int) -> int:
        p, cid = self.p, self.client
        shape = self._shape_like(src, body)
        copy = p.createMultiBody(0.0, shape, physicsClientId=cid)
        self._names[copy] = name
        self._apply_ignores(copy, name)
        return copy

    def _shape_like(self, src: int, body: int, inflate: float = 0.0) -> int:
        p = self.p
        shape, info = _copy_shape(p, src, body, self.client, inflate)
        if shape == -1:
            # a mesh object: rebuild its convex hull from the world's scene description
            name = next(k for k in self.world.object_ids if self.world.object_body(k) == body)
            import trimesh

            mesh = trimesh.load(self.world.mesh_path(self.world.object_spec(name)),
                                force="mesh")
            shape = p.createCollisionShape(p.GEOM_MESH, vertices=np.asarray(
                mesh.vertices, dtype=float).tolist(), physicsClientId=self.client)
        return shape

    def _apply_ignores(self, copy: int, name: str) -> None:
        p, cid, setup = self.p, self.client, self.setup
        for link, part in self._part.items():
            if not setup.checks(part, name):
                p.setCollisionFilterPair(self.robot, copy, link, -1, 0, physicsClientId=cid)

    def _proxy(self, object_id: str) -> int:
        """A dynamic copy of a held object (static copies never meet static bodies)."""
        if object_id in self._proxies:
            return self._proxies[object_id]
        p, cid, setup = self.p, self.client, self.setup
        shape = self._shape_like(self.world.client, self.world.object_body(object_id),
                                 inflate=self.margin)
        proxy = p.createMultiBody(1.0, shape, basePosition=_PARKED, physicsClientId=cid)
        self._names[proxy] = object_id
        for link, part in self._part.items():
            if part == HAND or not setup.checks(part, object_id):
                p.setCollisionFilterPair(self.robot, proxy, link, -1, 0, physicsClientId=cid)
        for name, copy in self._copies.items():
            if name == object_id or not setup.checks(object_id, name):
                p.setCollisionFilterPair(proxy, copy, -1, -1, 0, physicsClientId=cid)
        for other in self._proxies.values():
            p.setCollisionFilterPair(proxy, other, -1, -1, 0, physicsClientId=cid)
        self._proxies[object_id] = proxy
        return proxy

    def sync(self) -> None:
        """Copy the obstacles' poses from the world (the finger state stays as made)."""
        world, p, cid = self.world, self.p, self.client
        if world.revision != self._revision:
            self._build()  # bodies came or went: copy everything again
            return
        for name, body in world.static_bodies.items():
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=world.client)
            p.resetBasePositionAndOrientation(self._copies[name], pos, orn, physicsClientId=cid)
        for object_id in world.object_ids:
            pose = world.object_pose(object_id)
            p.resetBasePositionAndOrientation(self._copies[object_id], pose.position,
                                              pose.orientation, physicsClientId=cid)
        self._current_held = None
        for proxy in self._proxies.values():
            p.resetBasePositionAndOrientation(proxy, _PARKED, (0, 0, 0, 1), physicsClientId=cid)

    # -- queries --------------------------------------------------------------------------------

    def _copy_link_pose(self, link: int, offset: NDArray[np.float64]) -> NDArray[np.float64]:
        if link < 0:
            return self.world.robot_base.matrix() @ offset
        state = self.p.getLinkState(self.robot, link, computeForwardKinematics=True,
                                    physicsClientId=self.client)
        return pose_matrix(state[4], state[5]) @ offset

    def _hold(self, held: HeldObject | None) -> int | None:
        """Make ``held`` the object in the hand; return its proxy (None for an empty hand)."""
        p, cid = self.p, self.client
        wanted = None if held is None else held.object_id
        if wanted != self._current_held:
            if self._current_held is not None:
                previous = self._current_held
                p.resetBasePositionAndOrientation(self._proxies[previous], _PARKED, (0, 0, 0, 1),
                                                  physicsClientId=cid)
                pose = self.world.object_pose(previous)
                p.resetBasePositionAndOrientation(self._copies[previous], pose.position,
                                                  pose.orientation, physicsClientId=cid)
            if wanted is not None:
                if wanted not in self._copies:
                    raise KeyError(f"held object {wanted!r} is not in the world")
                self._proxy(wanted)
                # the standing copy would otherwise stay behind where it was picked up
                p.resetBasePositionAndOrientation(self._copies[wanted], _PARKED, (0, 0, 0, 1),
                                                  physicsClientId=cid)
            self._current_held = wanted
        if held is None:
            return None
        proxy = self._proxies[held.object_id]
        if self._grasp_link < 0:
            world_from_object = self._copy_link_pose(self._grasp_link,
                                                     self._grasp_offset) @ held.matrix
            position = world_from_object[:3, 3].tolist()
            orientation = matrix_to_quaternion(world_from_object[:3, :3])
        else:
            # composed by pybullet from the link's state and a transform kept per grasp: the
            # matrices this replaced cost half of every check with an object in the hand
            link_from_object = self._link_from_held.get(held)
            if link_from_object is None:
                m = self._grasp_offset @ held.matrix
                link_from_object = (m[:3, 3].tolist(), matrix_to_quaternion(m[:3, :3]))
                self._link_from_held[held] = link_from_object
            state = p.getLinkState(self.robot, self._grasp_link, computeForwardKinematics=True,
                                   physicsClientId=cid)
            position, orientation = p.multiplyTransforms(state[4], state[5], *link_from_object)
        p.resetBasePositionAndOrientation(proxy, position, orientation, physicsClientId=cid)
        return proxy

    def _set_arm(self, q: ArrayLike) -> None:
        # Positions only: the copy never steps, so its joint velocities are never used.
        self.p.resetJointStatesMultiDof(self.robot, self._arm,
                                        np.asarray(q, dtype=float).reshape(-1, 1).tolist(),
                                        physicsClientId=self.client)

    def _contacts(self, q: ArrayLike, held: HeldObject | None) -> tuple[tuple, ...]:
        p, cid = self.p, self.client
        if self.world.revision != self._revision:
            self.sync()
        self._set_arm(q)
        held = held if held is not None else self.default_held
        proxy = None if held is None and self._current_held is None else self._hold(held)
        self._inflated = (self.robot, proxy)
        p.performCollisionDetection(physicsClientId=cid)
        contacts = p.getContactPoints(self.robot, physicsClientId=cid)
        if proxy is not None:
            contacts = contacts + p.getContactPoints(proxy, physicsClientId=cid)
        return contacts

    def is_valid(self, q: ArrayLike, held: HeldObject | None = None) -> bool:
        """True if the arm at q (rad) keeps ``margin`` from everything checked.

        Parameters
        ----------
        q : array_like, shape ``(dof,)``
        held : HeldObject, optional
            Overrides the checker's own held object for this query.
        """
        contacts = self._contacts(q, held)
        if not contacts:
            return True
        inflated, both = self._inflated, -self.margin
        return all(c[8] >= (both if c[1] in inflated and c[2] in inflated else 0.0)
                   for c in contacts)

    def colliding(self, q: ArrayLike, held: HeldObject | None = None) -> set[Contact]:
        """The pairs closer than ``margin`` at q."""
        out = set()
        contacts = self._contacts(q, held)  # first: it may rebuild the tables below
        part, names, robot = self._part, self._names, self.robot
        inflated, both = self._inflated, -self.margin
        for c in contacts:
            if c[8] >= (both if c[1] in inflated and c[2] in inflated else 0.0):
                continue
            if c[1] == robot and c[2] == robot:
                low, high = sorted((c[3], c[4]))
                a, b = part[low], part[high]
            elif c[1] == robot:
                a, b = part[c[3]], names[c[2]]
            elif c[2] == robot:
                a, b = part[c[4]], names[c[1]]
            else:
                a, b = names[c[1]], names[c[2]]
            out.add(Contact(a, b))
        return out

    def link_pose(self, q: ArrayLike, link: str) -> NDArray[np.float64]:
        """World pose (4x4) of a robot link at q, by the checker's own forward kinematics."""
        self._set_arm(q)
        index = self.world.link_index[link]
        if index < 0:
            return self.world.robot_base.matrix()
        plan = self._copy_plan
        return self._copy_link_pose(plan.link_of[index], plan.offset[index])
