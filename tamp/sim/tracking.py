"""How far executed motion strays from planned motion: the tracking error, measured.

The planner checks the *planned* configurations with a margin; physics executes them with
position-controlled joints, which lag and sag. :class:`TrackingMonitor` keeps a headless
*shadow* world at the planned state (the set point, the planned held object, the observed
obstacles) next to the executed world and, sampled as the controller steps, compares the two:

- the deviation (m) of the hand's link frames, its fingertips (distal links) and the held
  object between the planned configuration's forward kinematics and the executed one;
- the clearance (m) of the hand, the rest of the arm and the held object to the other
  objects, planned (shadow) and executed.

It only reads the executed world. ``scripts/tracking_error.py`` wires it into episodes and
prints the table of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from tamp.sim.snapshot import copy_state
from tamp.sim.world import World

__all__ = ["SegmentTrack", "TrackingMonitor", "hand_links"]

_log = logging.getLogger(__name__)

#: Clearances beyond this (m) are not measured: only near neighbours matter.
NEAR_M = 0.03
#: An object that moves more than this (m) during one segment is recorded as moved by it.
MOVED_M = 0.002


def hand_links(world: World) -> tuple[int, ...]:
    """Link indices of the hand: the grasp frame's parent and everything below it."""
    root = world.link_parent[world.link_index[world.robot.grasp_frame_link]]
    out = {root}
    while True:
        more = {c for c, parent in world.link_parent.items() if parent in out} - out
        if not more:
            return tuple(sorted(out))
        out |= more


def _leaves(world: World, links: tuple[int, ...]) -> tuple[int, ...]:
    """The links of ``links`` with no child: the fingertips (distal links) and the frames."""
    parents = set(world.link_parent.values())
    return tuple(k for k in links if k not in parents)


@dataclass
class SegmentTrack:
    """What one executed segment did against its plan (lengths m).

    Attributes
    ----------
    label : str
        The segment's label (``transit``, ``approach``, ``lift``, ``retreat``, ...).
    contact : bool
        A move that touches objects on purpose (a push): its clearances are not judged.
    hand_deviation : list[float]
        Per sample, the largest deviation of a hand link frame or fingertip (m).
    held_deviation : list[float]
        Per sample with an object held, the deviation of its centre (m).
    planned_clearance, executed_clearance : float
        Smallest clearance of the robot (hand and arm) to another object, planned and
        executed (m; :data:`NEAR_M` when nothing came nearer).
    held_planned_clearance, held_executed_clearance : float
        The same for the held object (m).
    worst_loss : float
        Largest drop of the robot's clearance from planned to executed at one sample (m),
        where the planned clearance was under :data:`NEAR_M`.
    moved : dict[str, float]
        Objects neither held nor touched on purpose that moved more than :data:`MOVED_M`
        during the segment, by how much (m): who disturbed them.
    acting_on : tuple[str, ...]
        The objects the action picks or pushes.
    """

    label: str
    contact: bool = False
    hand_deviation: list[float] = field(default_factory=list)
    held_deviation: list[float] = field(default_factory=list)
    planned_clearance: float = NEAR_M
    executed_clearance: float = NEAR_M
    held_planned_clearance: float = NEAR_M
    held_executed_clearance: float = NEAR_M
    worst_loss: float = 0.0
    moved: dict[str, float] = field(default_factory=dict)
    acting_on: tuple[str, ...] = ()


class TrackingMonitor:
    """Compares the executed world with a shadow world kept at the planned state.

    Parameters
    ----------
    world : World
        The executed world (only read).
    every : int
        Sample once every ``every`` physics steps (4: 60 Hz at pybullet's 240 Hz).

    Call :meth:`observe` whenever the planner observes the executed world, :meth:`begin` /
    :meth:`end_segment` around each segment, :meth:`grasped` / :meth:`released` as the hand
    closes and opens, and :meth:`step` after each physics step with the set point.
    """

    def __init__(self, world: World, every: int = 4) -> None:
        self.world = world
        self.shadow = world.twin()
        self.every = max(1, int(every))
        self.tracks: list[SegmentTrack] = []
        self._hand = hand_links(world)
        self._points = tuple(sorted(set(self._hand) | set(_leaves(world, self._hand))))
        self._current: SegmentTrack | None = None
        self._ignored: frozenset[str] = frozenset()
        self._count = 0
        self._start: dict[str, np.ndarray] = {}

    def close(self) -> None:
        self.shadow.close()

    # --------------------------------------------------------------- bookkeeping
    def observe(self) -> None:
        """The planner saw the executed world as it is now: so does the shadow."""
        copy_state(self.world, self.shadow)

    def action(self, objects: tuple[str, ...]) -> None:
        """The next segments may touch ``objects`` on purpose (the picked or pushed ones)."""
        self._ignored = frozenset(objects)

    def begin(self, label: str, *, contact: bool = False,
              fingers: ArrayLike | None = None) -> None:
        """A segment starts; the shadow's hand takes the planned opening ``fingers``."""
        if fingers is not None:
            self.shadow.set_fingers(np.asarray(fingers, dtype=float))
        self._current = SegmentTrack(label, contact, acting_on=tuple(sorted(self._ignored)))
        self._start = self._positions()

    def end_segment(self) -> None:
        track = self._current
        if track is not None and track.hand_deviation:
            held = set(self.world.attachments)
            for object_id, position in self._positions().items():
                if object_id in self._start and object_id not in held \
                        and object_id not in self._ignored:
                    moved = float(np.linalg.norm(position - self._start[object_id]))
                    if moved > MOVED_M:
                        track.moved[object_id] = moved
                        _log.info("%s moved %s by %.1f mm", track.label, object_id,
                                  moved * 1000)
            self.tracks.append(track)
        self._current = None

    def _positions(self) -> dict[str, np.ndarray]:
        return {o: np.asarray(self.world.object_pose(o).position)
                for o in self.world.object_ids}

    def grasped(self, object_id: str, grasp_from_object: ArrayLike | None) -> None:
        """The hand closed on ``object_id`` with the planned grasp."""
        self.shadow.set_fingers("closed")
        self.shadow.attach(object_id, grasp_from_object, constraint=False)
        self.shadow.carry_attached()

    def released(self, object_id: str, place_at: tuple[float, float, float],
                 fingers: ArrayLike | None) -> None:
        """The hand let go of ``object_id``, planned to stand at ``place_at``."""
        if object_id in self.shadow.attachments:
            self.shadow.detach(object_id)
        self.shadow.set_object_pose(object_id,
                                    self.shadow.standing_pose(object_id, *place_at))
        self.shadow.set_fingers("preshape" if fingers is None
                                else np.asarray(fingers, dtype=float))

    # ------------------------------------------------------------------ sampling
    def step(self, q_planned: ArrayLike) -> None:
        """After a physics step whose set point was ``q_planned`` (rad)."""
        self._count += 1
        if self._current is None or self._count % self.every:
            return
        track, world, shadow = self._current, self.world, self.shadow
        shadow.set_arm(q_planned)
        shadow.carry_attached()
        track.hand_deviation.append(max(
            float(np.linalg.norm(_link_position(world, k) - _link_position(shadow, k)))
            for k in self._points))
        held = tuple(world.attachments)
        for object_id in held:
            if object_id in shadow.object_ids:
                track.held_deviation.append(float(np.linalg.norm(
                    np.asarray(world.object_pose(object_id).position)
                    - np.asarray(shadow.object_pose(object_id).position))))
        if track.contact:
            return
        others = [o for o in world.object_ids
                  if o not in held and o not in self._ignored and o in shadow.object_ids]
        planned, executed = _robot_clearance(shadow, others), _robot_clearance(world, others)
        track.planned_clearance = min(track.planned_clearance, planned)
        track.executed_clearance = min(track.executed_clearance, executed)
        if planned < NEAR_M:
            track.worst_loss = max(track.worst_loss, planned - executed)
        for object_id in held:
            if object_id in shadow.object_ids:
                track.held_planned_clearance = min(track.held_planned_clearance,
                                                   _object_clearance(shadow, object_id, others))
                track.held_executed_clearance = min(track.held_executed_clearance,
                                                    _object_clearance(world, object_id, others))


def _link_position(world: World, link: int) -> np.ndarray:
    state = world.p.getLinkState(world.robot_id, link, computeForwardKinematics=True,
                                 physicsClientId=world.client)
    return np.asarray(state[4])


def _robot_clearance(world: World, others: list[str]) -> float:
    """Smallest distance (m) from any robot link to ``others``, capped at :data:`NEAR_M`."""
    best = NEAR_M
    for object_id in others:
        for point in world.p.getClosestPoints(world.robot_id, world.object_body(object_id),
                                              NEAR_M, physicsClientId=world.client):
            best = min(best, point[8])
    return best


def _object_clearance(world: World, object_id: str, others: list[str]) -> float:
    body, best = world.object_body(object_id), NEAR_M
    for other in others:
        for point in world.p.getClosestPoints(body, world.object_body(other), NEAR_M,
                                              physicsClientId=world.client):
            best = min(best, point[8])
    return best
