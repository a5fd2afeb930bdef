"""Executing planned segments on the executed world, through its :class:`Controller`."""

from __future__ import annotations

from tamp.core.pose import Pose
from tamp.core.segment import Segment, SegmentKind
from tamp.sim.control import Controller
from tamp.sim.world import World

__all__ = ["SegmentInterpreter"]


class SegmentInterpreter:
    """Runs :class:`~tamp.core.segment.Segment` values, in order, on one world.

    Parameters
    ----------
    world : World
        The executed world.
    controller : Controller
        Its controller (physics or kinematic).

    Attributes
    ----------
    at_grasp : dict[str, Pose]
        Each object's pose when the hand first closed on it: a later grasp finds it where it
        was put, so the first is the one that judges whether it was disturbed.
    """

    def __init__(self, world: World, controller: Controller) -> None:
        self.world = world
        self.controller = controller
        self.at_grasp: dict[str, Pose] = {}
        self._released: str | None = None

    def run(self, segment: Segment) -> None:
        """Execute one segment."""
        c, w = self.controller, self.world
        if segment.kind == SegmentKind.MOVE:
            assert segment.trajectory is not None
            if segment.fingers is not None:
                c.fingers(segment.fingers, seconds=c.reshape_seconds(segment.fingers))
            if segment.contact:
                with c.stepping_physics():
                    c.follow(segment.trajectory)
                    c.settle()
            else:
                c.follow(segment.trajectory)
            if segment.label == "withdraw" and self._released is not None:
                c.hold_contacts(self._released, True)  # the hand is clear of it again
                self._released = None
        elif segment.kind == SegmentKind.CLOSE:
            assert segment.object_id is not None
            self.at_grasp.setdefault(segment.object_id, w.object_pose(segment.object_id))
            c.hold_contacts(segment.object_id, False)
            w.attach(segment.object_id, segment.grasp_from_object,
                     constraint=c.options.physics)
            c.fingers("closed")
        elif segment.kind == SegmentKind.RELEASE:
            assert segment.object_id is not None and segment.place_at is not None
            w.detach(segment.object_id)
            c.fingers("preshape" if segment.fingers is None else segment.fingers)
            c.place_kinematically(segment.object_id, *segment.place_at)
            c.settle()
            self._released = segment.object_id
        else:
            raise ValueError(f"unknown segment kind {segment.kind!r}")
