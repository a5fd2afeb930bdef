"""A frozen copy of a world's full state, and putting it back.

Planners work on a planning world, a twin of the executed world (:meth:`World.twin`) that
:func:`copy_state` brings to the executed world's state at each observation. Within it, a query
that moves anything (IK moves the arm, a put-down stands the object at its site) runs inside
:meth:`tamp.sim.world.World.preserved`, which takes a snapshot and restores it afterwards, so
one query never sees another's leftovers (docs/design.md, "Planning world").

A :class:`WorldSnapshot` holds every robot joint (arm and fingers: position and velocity),
every object's pose and velocity, which objects exist (with their scene description, so an
object removed since can be recreated), and the attachments (held objects and their
``grasp_from_object``). Restoring writes the recorded numbers back with pybullet's reset calls
and the restored world reads back bit-identical: joint states and positions are stored as
given; quaternions, which pybullet renormalises, are written so that they read back exactly
(see :func:`_reset_pose_exactly`). Objects whose state did not change are not touched.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.pose import Pose
from tamp.scene import SceneObject

__all__ = ["ObjectState", "SnapshotWorld", "WorldSnapshot", "copy_state", "restore", "take"]


class SnapshotWorld(Protocol):
    """What a snapshot reads and writes of a :class:`tamp.sim.world.World` (which imports this
    module for :meth:`~tamp.sim.world.World.preserved`)."""

    p: Any
    client: int
    robot_id: int
    link_parent: dict[int, int]

    @property
    def object_ids(self) -> tuple[str, ...]: ...

    @property
    def attachments(self) -> dict[str, NDArray[np.float64]]: ...

    @property
    def constrained(self) -> frozenset[str]: ...

    def object_body(self, object_id: str) -> int: ...

    def object_spec(self, object_id: str) -> SceneObject: ...

    def object_pose(self, object_id: str) -> Pose: ...

    def add_object(self, spec: SceneObject) -> int: ...

    def remove_object(self, object_id: str) -> None: ...

    def reorder_objects(self, order: Sequence[str]) -> None: ...

    def attach(self, object_id: str, grasp_from_object: ArrayLike | None = None, *,
               constraint: bool = True) -> None: ...

    def detach(self, object_id: str) -> None: ...


@dataclass(frozen=True)
class ObjectState:
    """One object's recorded state.

    Attributes
    ----------
    spec : SceneObject
        Its scene description (to recreate it).
    pose : Pose
        World pose of its frame.
    linear_velocity, angular_velocity : tuple[float, float, float]
        m/s and rad/s, world frame.
    """

    spec: SceneObject
    pose: Pose
    linear_velocity: tuple[float, float, float]
    angular_velocity: tuple[float, float, float]


@dataclass(frozen=True)
class WorldSnapshot:
    """The full state of a :class:`~tamp.sim.world.World` at one moment.

    Attributes
    ----------
    joint_positions, joint_velocities : tuple[float, ...]
        Every movable robot joint, in pybullet joint index order (rad, rad/s).
    objects : tuple[tuple[str, ObjectState], ...]
        Every object present, in the world's order.
    attachments : tuple[tuple[str, tuple[tuple[float, ...], ...], bool], ...]
        Held object id, its 4x4 ``grasp_from_object`` and whether it had a physics constraint.
    """

    joint_positions: tuple[float, ...]
    joint_velocities: tuple[float, ...]
    joints: tuple[int, ...]
    objects: tuple[tuple[str, ObjectState], ...]
    attachments: tuple[tuple[str, tuple[tuple[float, ...], ...], bool], ...]

    @property
    def object_ids(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.objects)


def _movable_joints(world: SnapshotWorld) -> tuple[int, ...]:
    p = world.p
    return tuple(j for j in sorted(world.link_parent)
                 if p.getJointInfo(world.robot_id, j, physicsClientId=world.client)[2]
                 != p.JOINT_FIXED)


#: Per-component nudges (in units in the last place) tried to write a quaternion exactly.
_NUDGES = (0, 1, -1, 2, -2)


def _reset_pose_exactly(p, cid: int, body: int, pose: Pose) -> None:
    """Reset a body's pose so that it reads back bit-identical.

    pybullet renormalises a quaternion on every reset, which moves its last bits (and not
    idempotently), so the recorded quaternion is written as is and, if it reads back
    different, as each of its neighbours a few units in the last place away until one reads
    back as recorded. Positions are stored exactly. If no neighbour works the pose is left
    within those few ulps (about 1e-16 rad).
    """
    p.resetBasePositionAndOrientation(body, pose.position, pose.orientation,
                                      physicsClientId=cid)
    if p.getBasePositionAndOrientation(body, physicsClientId=cid)[1] == pose.orientation:
        return
    for steps in itertools.product(_NUDGES, repeat=4):
        candidate = tuple(_ulps(v, k) for v, k in zip(pose.orientation, steps, strict=True))
        p.resetBasePositionAndOrientation(body, pose.position, candidate, physicsClientId=cid)
        if p.getBasePositionAndOrientation(body, physicsClientId=cid)[1] == pose.orientation:
            return
    p.resetBasePositionAndOrientation(body, pose.position, pose.orientation,
                                      physicsClientId=cid)


def _ulps(value: float, count: int) -> float:
    for _ in range(abs(count)):
        value = math.nextafter(value, math.copysign(math.inf, count))
    return value


def take(world: SnapshotWorld) -> WorldSnapshot:
    """Record the world's full state.

    Parameters
    ----------
    world : tamp.sim.world.World

    Returns
    -------
    WorldSnapshot
    """
    p, cid = world.p, world.client
    joints = _movable_joints(world)
    states = p.getJointStates(world.robot_id, joints, physicsClientId=cid)
    objects = []
    for object_id in world.object_ids:
        body = world.object_body(object_id)
        linear, angular = p.getBaseVelocity(body, physicsClientId=cid)
        objects.append((object_id, ObjectState(world.object_spec(object_id),
                                               world.object_pose(object_id),
                                               tuple(linear), tuple(angular))))
    attachments = tuple(
        (object_id, tuple(tuple(row) for row in matrix.tolist()),
         object_id in world.constrained)
        for object_id, matrix in world.attachments.items())
    return WorldSnapshot(joint_positions=tuple(s[0] for s in states),
                         joint_velocities=tuple(s[1] for s in states), joints=joints,
                         objects=tuple(objects), attachments=attachments)


def restore(world: SnapshotWorld, snap: WorldSnapshot) -> None:
    """Put the world back into the recorded state.

    Objects added since the snapshot are removed, objects removed since are recreated from
    their recorded description, attachments are reset to the recorded ones, and every joint
    and object pose and velocity is written back.

    Parameters
    ----------
    world : tamp.sim.world.World
    snap : WorldSnapshot
        Taken from this world (its robot).
    """
    p, cid = world.p, world.client
    recorded = dict(snap.objects)
    constrained = world.constrained
    held_now = {k: (m, k in constrained) for k, m in world.attachments.items()}
    held_then = {k: (np.array(m), c) for k, m, c in snap.attachments}
    same_attachments = held_now.keys() == held_then.keys() and all(
        np.array_equal(held_now[k][0], held_then[k][0]) and held_now[k][1] == held_then[k][1]
        for k in held_now)
    if not same_attachments:
        for object_id in list(world.attachments):
            world.detach(object_id)
    for object_id in world.object_ids:
        if object_id not in recorded:
            world.remove_object(object_id)
    for object_id, state in snap.objects:
        if object_id not in world.object_ids:
            world.add_object(state.spec)
    world.reorder_objects(snap.object_ids)
    p.resetJointStatesMultiDof(world.robot_id, list(snap.joints),
                               [[v] for v in snap.joint_positions],
                               [[v] for v in snap.joint_velocities], physicsClientId=cid)
    for object_id, state in snap.objects:
        body = world.object_body(object_id)
        now = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        if now != (state.pose.position, state.pose.orientation):
            _reset_pose_exactly(p, cid, body, state.pose)
        velocity = p.getBaseVelocity(body, physicsClientId=cid)
        if velocity != (state.linear_velocity, state.angular_velocity):
            p.resetBaseVelocity(body, state.linear_velocity, state.angular_velocity,
                                physicsClientId=cid)
    if not same_attachments:
        for object_id, matrix, constraint in snap.attachments:
            world.attach(object_id, np.array(matrix), constraint=constraint)


def copy_state(source: SnapshotWorld, target: SnapshotWorld) -> None:
    """Bring ``target`` to ``source``'s state: robot joints, objects, poses, attachments.

    Both worlds must have been built alike (:meth:`tamp.sim.world.World.twin`): the robot's
    joints are matched by index. ``source`` is only read.
    """
    restore(target, take(source))
