"""What both collision backends share: the checked parts and pairs, and a private client.

:func:`collision_setup` decides, once per checker, which robot parts are checked against which
bodies (:class:`CollisionSetup`; the rules are in :mod:`tamp.sim.collision`), and
:class:`PrivateClientChecker` owns a checker's options and its private DIRECT pybullet client.
The backends (:mod:`tamp.sim.pybullet_backend`, :mod:`tamp.sim.fcl_backend`) build on both;
:func:`tamp.sim.collision.make_collision_fn` picks one.
"""

from __future__ import annotations

import itertools
import logging
import weakref
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from tamp.core.grasp import HeldObject
from tamp.sim.quiet import quiet_c_output
from tamp.sim.world import World

_log = logging.getLogger(__name__)

#: The part name of the hand link and every link below it (the fingers).
HAND = "hand"


def _parse_ignore(ignore: Iterable[str | tuple[str, str]]
                  ) -> tuple[frozenset[str], frozenset[tuple[str, str]]]:
    bodies, pairs = set(), set()
    for item in ignore:
        if isinstance(item, str):
            bodies.add(item)
        else:
            a, b = item
            pairs.add((str(a), str(b)))
            pairs.add((str(b), str(a)))
    return frozenset(bodies), frozenset(pairs)


@dataclass(frozen=True)
class CollisionSetup:
    """What a checker checks, shared by the backends: the world's parts and the pair rules.

    Attributes
    ----------
    part_of_link : dict[int, str]
        Robot link index (-1 the base) to part name.
    hand_links : frozenset[int]
        The grasp frame's parent link and its descendants.
    self_pairs : tuple[tuple[int, int], ...]
        Robot link pairs checked for self-collision (a < b).
    ignored_bodies : frozenset[str]
    ignored_pairs : frozenset[tuple[str, str]]
        Both orders of every ignored (part, body) pair.
    """

    part_of_link: dict[int, str]
    hand_links: frozenset[int]
    self_pairs: tuple[tuple[int, int], ...]
    ignored_bodies: frozenset[str]
    ignored_pairs: frozenset[tuple[str, str]]

    def checks(self, part: str, body: str) -> bool:
        """Whether robot part (or held object) ``part`` is checked against ``body``."""
        return body not in self.ignored_bodies and (part, body) not in self.ignored_pairs


def _descendants(world: World, root: int) -> set[int]:
    out = {root}
    changed = True
    while changed:
        changed = False
        for child, parent in world.link_parent.items():
            if parent in out and child not in out:
                out.add(child)
                changed = True
    return out


def _collision_links(world: World) -> list[int]:
    p, cid = world.p, world.client
    links = [-1, *sorted(world.link_parent)]
    return [k for k in links
            if p.getCollisionShapeData(world.robot_id, k, physicsClientId=cid)]


def _touching_at_rest(p, cid: int, body: int, world: World, pairs: list[tuple[int, int]],
                      margin: float) -> set[tuple[int, int]]:
    """Self pairs within the margin at home, for every named finger state."""
    touching = set()
    home = world.robot.home_array
    arm = list(world.arm_joints)
    p.resetJointStatesMultiDof(body, arm, [[float(v)] for v in home], physicsClientId=cid)
    for state in ("open", "preshape", "closed"):
        fingers = world.robot.finger_positions(state)
        p.resetJointStatesMultiDof(body, list(world.finger_joints),
                                   [[float(v)] for v in fingers], physicsClientId=cid)
        for a, b in pairs:
            if p.getClosestPoints(body, body, margin, linkIndexA=a, linkIndexB=b,
                                  physicsClientId=cid):
                touching.add((a, b))
    return touching


#: Self pairs within the margin at rest, per (URDF, robot, margin): the robot files do not change
#: while a process runs, and measuring costs a scratch client.
_TOUCHING_CACHE: dict[tuple, frozenset[tuple[int, int]]] = {}


def collision_setup(world: World, margin: float,
                    ignore: Iterable[str | tuple[str, str]] = ()) -> CollisionSetup:
    """Decide the checked parts and pairs for a world (used by both backends)."""
    grasp_parent = world.link_parent[world.link_index[world.robot.grasp_frame_link]]
    hand_links = frozenset(_descendants(world, grasp_parent))
    index_to_name = {v: k for k, v in world.link_index.items()}
    part_of_link = {k: (HAND if k in hand_links else index_to_name[k])
                    for k in world.link_index.values()}
    links = _collision_links(world)
    candidates = [(a, b) for a, b in itertools.combinations(sorted(links), 2)
                  if world.link_parent.get(b) != a and world.link_parent.get(a) != b
                  and not (a in hand_links and b in hand_links)]
    key = (str(world.robot.urdf_path), world.robot, float(margin))
    if key not in _TOUCHING_CACHE:
        # measure on a scratch copy of the robot, leaving the world untouched
        p = world.p
        with quiet_c_output():
            scratch = p.connect(p.DIRECT)
        try:
            body = p.loadURDF(str(world.robot.urdf_path), useFixedBase=True,
                              flags=p.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=scratch)
            _TOUCHING_CACHE[key] = frozenset(
                _touching_at_rest(p, scratch, body, world, candidates, margin))
        finally:
            p.disconnect(physicsClientId=scratch)
    touching = _TOUCHING_CACHE[key]
    if touching:
        _log.debug("self pairs within the margin at home, not checked: %s",
                   sorted((part_of_link[a], part_of_link[b]) for a, b in touching))
    bodies, pairs = _parse_ignore(ignore)
    return CollisionSetup(part_of_link=part_of_link, hand_links=hand_links,
                          self_pairs=tuple(c for c in candidates if c not in touching),
                          ignored_bodies=bodies, ignored_pairs=pairs)


class PrivateClientChecker:
    """What both backends share: the options, a private DIRECT client and its lifetime.

    Subclasses build their checking geometry in ``_build`` (called once here).
    """

    backend = ""

    def __init__(self, world: World, *, margin: float, held: HeldObject | None,
                 ignore: Iterable[str | tuple[str, str]], fingers: ArrayLike | None) -> None:
        if not margin >= 0.0:
            raise ValueError(f"margin must be non-negative, got {margin}")
        self.world = world
        self.margin = float(margin)
        self.default_held = held
        self._ignore = tuple(ignore)
        # the hand is part of the checked geometry: fix it now, so sync() cannot change it
        self._fingers = (world.finger_q() if fingers is None
                         else np.asarray(fingers, dtype=float))
        self.p = world.p
        with quiet_c_output():
            self.client = self.p.connect(self.p.DIRECT)
        self._finalizer = weakref.finalize(self, _disconnect, self.p, self.client)
        self._build()

    def _build(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Release the private client (idempotent)."""
        self._finalizer()

    def __enter__(self) -> PrivateClientChecker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _disconnect(p, client: int) -> None:
    try:
        p.disconnect(physicsClientId=client)
    except Exception:  # the client may be gone already at interpreter exit
        _log.debug("pybullet client %d already disconnected", client)
