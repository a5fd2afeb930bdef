"""The python-fcl collision backend: the same checker interface on fcl primitives.

Geometry is the world's own: every robot link's collision primitive (box, cylinder, capsule,
sphere) and every obstacle's are rebuilt as fcl shapes from ``getCollisionShapeData``, so both
backends check exactly the same solids. Links are placed by pybullet forward kinematics on a
private robot-only client (one ``resetJointStatesMultiDof`` and one ``getLinkStates`` call).

The margin is applied in two stages: the robot's shapes (and a held object's) are *inflated*
by the margin -- capsules and spheres exactly (radius + margin), cylinders and boxes as the
enclosing cylinder or box, which is slightly larger than the true margin shell at rims and
corners -- and checked against the true obstacles with fcl's broadphase managers. Each pair
that the inflated test flags is then confirmed with an exact ``fcl.distance`` of the true
shapes, so a pair counts exactly when it is closer than ``margin``, as in the pybullet backend.

Pair rules, names and snapshot semantics are those of :mod:`tamp.sim.collision`.
"""

from __future__ import annotations

import logging

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.contact import Contact
from tamp.core.grasp import HeldObject
from tamp.core.pose import pose_matrix
from tamp.sim.collision_base import HAND, PrivateClientChecker, collision_setup
from tamp.sim.quiet import quiet_c_output

__all__ = ["FclChecker"]

_log = logging.getLogger(__name__)
_MAX_CONTACTS = 100_000


def _fcl_shape(p, geom: int, dims, inflate: float):
    if geom == p.GEOM_BOX:
        return fcl.Box(*(float(d) + 2.0 * inflate for d in dims))
    if geom == p.GEOM_CYLINDER:
        return fcl.Cylinder(float(dims[1]) + inflate, float(dims[0]) + 2.0 * inflate)
    if geom == p.GEOM_CAPSULE:
        return fcl.Capsule(float(dims[1]) + inflate, float(dims[0]))
    if geom == p.GEOM_SPHERE:
        return fcl.Sphere(float(dims[0]) + inflate)
    raise ValueError(f"the fcl backend supports boxes, cylinders, capsules and spheres, not "
                     f"pybullet geometry type {geom} (use backend='pybullet' for meshes)")


def _transform(world_from_frame: NDArray[np.float64]) -> fcl.Transform:
    return fcl.Transform(world_from_frame[:3, :3], world_from_frame[:3, 3])


class _Part:
    """One solid: its true shape, its inflated shape and the fixed frame offset."""

    __slots__ = ("name", "true", "inflated", "frame_from_shape", "true_object", "key")

    def __init__(self, p, name: str, shape_data, margin: float, key: int) -> None:
        _, _, geom, dims, _, local_pos, local_orn = shape_data
        self.name = name
        self.key = key
        self.frame_from_shape = pose_matrix(local_pos, local_orn)
        self.true = _fcl_shape(p, geom, dims, 0.0)
        self.inflated = _fcl_shape(p, geom, dims, margin)
        self.true_object = fcl.CollisionObject(self.true, fcl.Transform())


class FclChecker(PrivateClientChecker):
    """The fcl backend; make it with :func:`tamp.sim.collision.make_collision_fn`."""

    backend = "fcl"

    # -- construction ---------------------------------------------------------------------------

    def _build(self) -> None:
        p, cid, world = self.p, self.client, self.world
        p.resetSimulation(physicsClientId=cid)
        self.setup = setup = collision_setup(world, self.margin, self._ignore)
        self._revision = world.revision
        base_pos, base_orn = world.robot_base
        with quiet_c_output():
            self.robot = p.loadURDF(str(world.robot.urdf_path), basePosition=base_pos,
                                    baseOrientation=base_orn, useFixedBase=True,
                                    flags=p.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=cid)
        p.resetJointStatesMultiDof(self.robot, list(world.finger_joints),
                                   [[float(v)] for v in self._fingers], physicsClientId=cid)
        self._arm = list(world.arm_joints)
        self._zeros = [[0.0]] * len(self._arm)
        self._grasp_link = world.link_index[world.robot.grasp_frame_link]
        # robot parts, keyed by link index
        self._links: list[tuple[int, _Part, fcl.CollisionObject]] = []
        self._by_geometry: dict[int, tuple[str, object]] = {}
        key = 0
        for link in sorted(setup.part_of_link):
            shapes = p.getCollisionShapeData(world.robot_id, link, physicsClientId=world.client)
            for data in shapes:
                part = _Part(p, setup.part_of_link[link], data, self.margin, key)
                key += 1
                obj = fcl.CollisionObject(part.inflated, fcl.Transform())
                self._links.append((link, part, obj))
                self._by_geometry[id(part.inflated)] = ("link", (link, part))
        base_links = [(lk, part, obj) for lk, part, obj in self._links if lk < 0]
        self._moving = [(lk, part, obj) for lk, part, obj in self._links if lk >= 0]
        self._moving_indices = sorted({lk for lk, _, _ in self._moving})
        base_frame = pose_matrix(*p.getBasePositionAndOrientation(self.robot,
                                                                  physicsClientId=cid))
        for _, part, obj in base_links:
            obj.setTransform(_transform(base_frame @ part.frame_from_shape))
        self._self_pairs = set(setup.self_pairs)
        # obstacles
        self._obstacles: dict[str, tuple[_Part, fcl.CollisionObject]] = {}
        for name, body in world.static_bodies.items():
            self._add_obstacle(name, body)
        for object_id in world.object_ids:
            self._add_obstacle(object_id, world.object_body(object_id))
        self._env = fcl.DynamicAABBTreeCollisionManager()
        self._env.registerObjects([obj for _, obj in self._obstacles.values()])
        self._env.setup()
        self._robot_manager = fcl.DynamicAABBTreeCollisionManager()
        self._robot_manager.registerObjects([obj for _, _, obj in self._links])
        self._robot_manager.setup()
        self._held_parts: dict[str, tuple[_Part, fcl.CollisionObject]] = {}
        self._current_held: str | None = None
        self._request = fcl.CollisionRequest(num_max_contacts=_MAX_CONTACTS,
                                             enable_contact=False)
        self.sync()

    def _add_obstacle(self, name: str, body: int) -> None:
        p, world = self.p, self.world
        data = p.getCollisionShapeData(body, -1, physicsClientId=world.client)
        if len(data) != 1:
            raise ValueError(f"{name}: expected one collision shape, got {len(data)}")
        part = _Part(p, name, data[0], 0.0, -1)
        obj = fcl.CollisionObject(part.true, fcl.Transform())
        self._obstacles[name] = (part, obj)
        self._by_geometry[id(part.true)] = ("obstacle", name)

    def _held_part(self, object_id: str) -> tuple[_Part, fcl.CollisionObject]:
        if object_id not in self._held_parts:
            data = self.p.getCollisionShapeData(self.world.object_body(object_id), -1,
                                                physicsClientId=self.world.client)
            part = _Part(self.p, object_id, data[0], self.margin, -1)
            obj = fcl.CollisionObject(part.inflated, fcl.Transform())
            self._held_parts[object_id] = (part, obj)
            self._by_geometry[id(part.inflated)] = ("held", object_id)
        return self._held_parts[object_id]

    def sync(self) -> None:
        """Copy the obstacles' poses from the world (the finger state stays as made)."""
        world = self.world
        if world.revision != self._revision:
            self._build()
            return
        for name, (part, obj) in self._obstacles.items():
            body = (world.static_bodies[name] if name in world.static_bodies
                    else world.object_body(name))
            frame = pose_matrix(*self.p.getBasePositionAndOrientation(
                body, physicsClientId=world.client))
            world_from_shape = frame @ part.frame_from_shape
            obj.setTransform(_transform(world_from_shape))
            part.true_object.setTransform(_transform(world_from_shape))
        self._env.update()

    # -- queries --------------------------------------------------------------------------------

    def _place(self, q: ArrayLike, held: HeldObject | None) -> None:
        p, cid = self.p, self.client
        if self.world.revision != self._revision:
            self.sync()
        p.resetJointStatesMultiDof(self.robot, self._arm, [[float(v)] for v in q], self._zeros,
                                   physicsClientId=cid)
        states = p.getLinkStates(self.robot, self._moving_indices,
                                 computeForwardKinematics=True, physicsClientId=cid)
        frames = {link: pose_matrix(s[0], s[1])
                  for link, s in zip(self._moving_indices, states, strict=True)}
        for link, part, obj in self._moving:
            obj.setTransform(_transform(frames[link] @ part.frame_from_shape))
        wanted = None if held is None else held.object_id
        if wanted != self._current_held:
            if self._current_held is not None:
                self._robot_manager.unregisterObject(self._held_parts[self._current_held][1])
            if wanted is not None:
                self._robot_manager.registerObject(self._held_part(wanted)[1])
            self._current_held = wanted
        if held is not None:
            state = p.getLinkState(self.robot, self._grasp_link, computeForwardKinematics=True,
                                   physicsClientId=cid)
            part, obj = self._held_parts[held.object_id]
            obj.setTransform(_transform(pose_matrix(state[4], state[5]) @ held.matrix
                                        @ part.frame_from_shape))
        self._robot_manager.update()

    def _exact_close(self, a: _Part, a_obj: fcl.CollisionObject, b: _Part,
                     b_obj: fcl.CollisionObject) -> bool:
        """Exact test of one flagged pair: true shapes closer than the margin."""
        a.true_object.setTransform(a_obj.getTransform())
        b.true_object.setTransform(b_obj.getTransform())
        distance = fcl.distance(a.true_object, b.true_object, fcl.DistanceRequest(),
                                fcl.DistanceResult())
        return distance < self.margin

    def _pairs(self, q: ArrayLike, held: HeldObject | None, first: bool) -> set[Contact]:
        held = held if held is not None else self.default_held
        self._place(q, held)
        setup = self.setup
        out: set[Contact] = set()
        held_id = self._current_held
        # robot (and held object) against the obstacles
        data = fcl.CollisionData(request=self._request)
        self._robot_manager.collide(self._env, data, fcl.defaultCollisionCallback)
        for contact in data.result.contacts:
            a_kind, a_info = self._by_geometry[id(contact.o1)]
            b_kind, b_info = self._by_geometry[id(contact.o2)]
            if a_kind == "obstacle":
                (a_kind, a_info), (b_kind, b_info) = (b_kind, b_info), (a_kind, a_info)
            name = b_info
            if name == held_id:
                continue  # the held object's standing copy
            if a_kind == "link":
                _, part = a_info
                if not setup.checks(part.name, name):
                    continue
                a_part, a_obj = part, self._link_object(part)
                label = part.name
            else:
                if not setup.checks(a_info, name):
                    continue
                a_part, a_obj = self._held_parts[a_info]
                label = a_info
            b_part, b_obj = self._obstacles[name]
            if Contact(label, name) in out:
                continue
            if self._exact_close(a_part, a_obj, b_part, b_obj):
                out.add(Contact(label, name))
                if first:
                    return out
        # self-collision, and the held object against the arm
        data = fcl.CollisionData(request=self._request)
        self._robot_manager.collide(data, fcl.defaultCollisionCallback)
        for contact in data.result.contacts:
            a_kind, a_info = self._by_geometry[id(contact.o1)]
            b_kind, b_info = self._by_geometry[id(contact.o2)]
            if a_kind == "link" and b_kind == "link":
                (la, pa), (lb, pb) = a_info, b_info
                if la > lb:
                    (la, pa), (lb, pb) = (lb, pb), (la, pa)
                if (la, lb) not in self._self_pairs:
                    continue
                label = Contact(pa.name, pb.name)
                if label in out:
                    continue
                if self._exact_close(pa, self._link_object(pa), pb, self._link_object(pb)):
                    out.add(label)
            else:
                if a_kind == "link":
                    (_, part), held_name = a_info, b_info
                else:
                    (_, part), held_name = b_info, a_info
                if part.name == HAND or not setup.checks(part.name, held_name):
                    continue
                label = Contact(part.name, held_name)
                if label in out:
                    continue
                h_part, h_obj = self._held_parts[held_name]
                if self._exact_close(part, self._link_object(part), h_part, h_obj):
                    out.add(label)
            if first and out:
                return out
        return out

    def _link_object(self, part: _Part) -> fcl.CollisionObject:
        return self._links[part.key][2]

    def is_valid(self, q: ArrayLike, held: HeldObject | None = None) -> bool:
        """True if the arm at q (rad) keeps ``margin`` from everything checked."""
        return not self._pairs(q, held, first=True)

    def colliding(self, q: ArrayLike, held: HeldObject | None = None) -> set[Contact]:
        """The pairs closer than ``margin`` at q."""
        return self._pairs(q, held, first=False)
