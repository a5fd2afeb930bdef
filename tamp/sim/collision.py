"""Collision checking of arm configurations: the factory :func:`make_collision_fn`.

A checker answers "is the arm at q (holding this object) clear of everything by at least
``margin``?" tens of thousands of times per second. The factory does the expensive work once:
it copies the world's geometry into a private checking scene, decides which pairs of parts are
checked, and returns an object whose :meth:`~CollisionChecker.is_valid` and
:meth:`~CollisionChecker.colliding` are small closures over precomputed tables.

What is checked
---------------
- every robot link against every shelf part, the staging table and every standing object;
- robot self-collision, except adjacent links (parent and child), pairs inside the hand (link
  and fingers touching each other is the gripper's business, not the planner's) and pairs found
  within the margin at the home pose with the hand open, preshaped and closed (they touch by
  construction);
- a held object (:class:`HeldObject`, rigidly attached to the grasp frame) against everything
  except the hand that holds it; it moves with q;
- minus whatever ``ignore`` names: a body name drops that body from the checks, a pair
  ``(part, body)`` allows that part and body to touch (e.g. ``("hand", "o3")`` at the grasp).

Names
-----
Robot parts are named by link, except that the hand link and every link below it (the
fingers) are one part, ``hand``: the grasp frame's parent link and its descendants. Static
bodies keep their world names (``shelf.ceiling``, ``staging.table``) and objects their ids.
:meth:`~CollisionChecker.colliding` reports pairs as :class:`~tamp.core.contact.Contact` values
``Contact(part, other)``, e.g. ``Contact("link_4", "shelf.ceiling")``, ``Contact("hand", "o3")``,
``Contact("link_2", "hand")``; a held object's pairs are ``Contact("o3", "shelf.floor")`` or
``Contact("link_3", "o3")``. ``str(contact)`` reads ``"hand~o3"``.

The margin
----------
A configuration is invalid when two checked parts are closer than ``margin`` (default
:data:`DEFAULT_MARGIN` = 3 mm), not only when they touch: asymptotically optimal planners
graze obstacles by 0.1 mm (docs/design.md, "Margins"), and the margin absorbs that as well as
interpolation between checked states.

Semantics: a snapshot of the obstacles
--------------------------------------
A checker copies the obstacles' poses and the finger state when it is made. It never changes
the world it was made from, and it does not see later obstacle moves until :meth:`sync` (a
changed :attr:`World.revision` -- bodies added or removed -- is picked up automatically). The
finger state is part of the checked geometry and stays as it was made (``fingers=``).

Backends
--------
``pybullet`` (default, the faster; see ``scripts/bench_collision.py``,
:mod:`tamp.sim.pybullet_backend`): a private DIRECT client holding an inflated, rigid copy of
the robot (the margin built into its shapes, the fingers fixed and the links joined by fixed
joints merged) and a static copy of every obstacle; one query is one joint reset, one
``performCollisionDetection`` and one ``getContactPoints``. ``fcl``: python-fcl primitives
placed by pybullet forward kinematics (:mod:`tamp.sim.fcl_backend`), each flagged pair
confirmed by an exact distance. The pybullet backend's inflated cylinders and boxes are
slightly larger than the true margin shell at their rims and corners, so the two can differ
only in that band (documented in :mod:`tamp.sim.pybullet_backend`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from tamp.core.contact import Contact
from tamp.core.grasp import HeldObject
from tamp.sim.collision_base import HAND, collision_setup
from tamp.sim.fcl_backend import FclChecker
from tamp.sim.pybullet_backend import PybulletChecker
from tamp.sim.world import World

__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "DEFAULT_MARGIN",
    "CollisionChecker",
    "HeldObject",
    "make_collision_fn",
    "reference_colliding",
    "reference_distances",
]

#: Clearance (m) below which two parts count as colliding.
DEFAULT_MARGIN = 0.003
BACKENDS = ("pybullet", "fcl")
#: The faster backend on this machine (scripts/bench_collision.py).
DEFAULT_BACKEND = "pybullet"


class CollisionChecker(Protocol):
    """What :func:`make_collision_fn` returns (both backends)."""

    margin: float
    backend: str

    def is_valid(self, q: ArrayLike, held: HeldObject | None = None) -> bool:
        """True if the arm at q (rad) keeps ``margin`` from everything checked."""
        ...

    def colliding(self, q: ArrayLike, held: HeldObject | None = None) -> set[Contact]:
        """Names of the pairs closer than ``margin`` at q (empty when valid)."""
        ...

    def sync(self) -> None:
        """Re-read the obstacles' poses from the world."""
        ...

    def close(self) -> None:
        """Release the checker's private resources (idempotent)."""
        ...


def reference_distances(world: World, q: ArrayLike, *, horizon: float = 0.02,
                        margin: float = DEFAULT_MARGIN, held: HeldObject | None = None,
                        ignore: Iterable[str | tuple[str, str]] = ()) -> dict[Contact, float]:
    """True distances (m) of the checked pairs closer than ``horizon`` at q.

    A slow (about a millisecond) but independent method: ``getClosestPoints`` on the world
    itself, true geometry, no copies, no inflation, one query per body or self pair, with the
    checked pairs of :func:`~tamp.sim.collision_base.collision_setup` (``margin`` only decides
    which self pairs touch at rest). Tests and ``scripts/bench_collision.py`` compare the
    backends with it. The world is left unchanged; fingers are as the world has them. Names as
    in :meth:`CollisionChecker.colliding`; negative distances are penetrations.
    """
    p, cid = world.p, world.client
    setup = collision_setup(world, margin, ignore)
    robot = world.robot_id
    out: dict[Contact, float] = {}

    def record(name: Contact, points) -> None:
        for point in points:
            out[name] = min(point[8], out.get(name, np.inf))

    with world.preserved():
        world.set_arm(q)
        bodies = dict(world.static_bodies)
        bodies.update({k: world.object_body(k) for k in world.object_ids})
        held_body = None
        if held is not None:
            world.set_object_pose(held.object_id,
                                  world.link_pose(world.robot.grasp_frame_link) @ held.matrix)
            held_body = bodies.pop(held.object_id)
        # resetJointStatesMultiDof leaves the colliders' transforms stale until the next
        # collision pass; getClosestPoints would measure the previous configuration
        p.performCollisionDetection(physicsClientId=cid)
        for a, b in setup.self_pairs:
            record(Contact(setup.part_of_link[a], setup.part_of_link[b]),
                   p.getClosestPoints(robot, robot, horizon, linkIndexA=a, linkIndexB=b,
                                      physicsClientId=cid))
        if held_body is not None:
            for point in p.getClosestPoints(robot, held_body, horizon, physicsClientId=cid):
                part = setup.part_of_link[point[3]]
                if part != HAND and setup.checks(part, held.object_id):
                    record(Contact(part, held.object_id), (point,))
        for name, body in bodies.items():
            for point in p.getClosestPoints(robot, body, horizon, physicsClientId=cid):
                part = setup.part_of_link[point[3]]
                if setup.checks(part, name):
                    record(Contact(part, name), (point,))
            if held_body is not None and setup.checks(held.object_id, name):
                record(Contact(held.object_id, name),
                       p.getClosestPoints(held_body, body, horizon, physicsClientId=cid))
    return out


def reference_colliding(world: World, q: ArrayLike, *, margin: float = DEFAULT_MARGIN,
                        held: HeldObject | None = None,
                        ignore: Iterable[str | tuple[str, str]] = ()) -> set[Contact]:
    """The pairs closer than ``margin`` at q by :func:`reference_distances` (true geometry)."""
    distances = reference_distances(world, q, horizon=margin, margin=margin, held=held,
                                    ignore=ignore)
    return {name for name, d in distances.items() if d < margin}


def make_collision_fn(world: World, *, margin: float = DEFAULT_MARGIN,
                      held: HeldObject | None = None,
                      ignore: Iterable[str | tuple[str, str]] = (),
                      backend: str = DEFAULT_BACKEND,
                      fingers: ArrayLike | None = None) -> CollisionChecker:
    """Make a collision checker for the arm in ``world``.

    Parameters
    ----------
    world : World
    margin : float
        Clearance (m) below which a configuration is invalid.
    held : HeldObject, optional
        Object held in the hand for every query (a query may override it).
    ignore : iterable of str or (str, str)
        Body names to leave out, and (part, body) pairs allowed to touch.
    backend : {"pybullet", "fcl"}
    fingers : array_like, optional
        Finger joint positions to check with; default the world's at construction. Either
        way they are fixed for the checker's life (:meth:`sync` does not change them).

    Returns
    -------
    CollisionChecker
        Has ``is_valid(q, held=None) -> bool``, ``colliding(q, held=None) -> set[Contact]``,
        ``sync()`` and ``close()``; it is also a context manager.

    Raises
    ------
    ValueError
        For an unknown backend or a negative margin.
    """
    if backend == "pybullet":
        return PybulletChecker(world, margin=margin, held=held, ignore=ignore, fingers=fingers)
    if backend == "fcl":
        return FclChecker(world, margin=margin, held=held, ignore=ignore, fingers=fingers)
    raise ValueError(f"unknown collision backend {backend!r}; known: {', '.join(BACKENDS)}")

