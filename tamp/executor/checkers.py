"""The collision checkers of one pick, made once from the planning world as it is observed."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from tamp.scene import Scene
from tamp.sim.collision import make_collision_fn
from tamp.sim.world import STAGING_TABLE, World

__all__ = ["Checkers", "near_neighbours"]


def near_neighbours(scene: Scene, object_id: str, margin: float) -> tuple[str, ...]:
    """Objects whose footprint disc comes within ``margin`` (m) of ``object_id``'s."""
    obj = scene.object(object_id)
    return tuple(o.id for o in scene.objects if o.id != object_id
                 and math.hypot(o.x - obj.x, o.y - obj.y) - o.radius - obj.radius < margin)


class Checkers:
    """The collision checkers of one step, made once from the world as it is observed.

    ``near`` are the objects standing within the margin of the one to pick (generated scenes
    let footprints touch). Its pull-out starts inside their margin, so the lift and the
    retreat are checked by ``pulling_lift`` and ``pulling``, which let the held object be near
    them; :meth:`tamp.executor.pick.PickPlanner.plan` only pulls along directions that move
    away from every one of them, so the gap never shrinks.

    ``preshape`` is the hand's opening for this object (the fitted opening,
    :func:`tamp.robots.hand.fitted_opening`; default the robot's named preshape): the hand
    travels to the pre-grasp, approaches and grasps with it (``free``, ``touching``), and
    re-opens to it when it puts the object down. The checks with the object held use the
    closed fingers.
    """

    def __init__(self, world: World, object_id: str, margin: float,
                 near: tuple[str, ...] = (), preshape: ArrayLike | None = None) -> None:
        preshape = (world.robot.finger_positions("preshape") if preshape is None
                    else np.asarray(preshape, dtype=float))
        closed = world.robot.finger_positions("closed")
        self.object_id = object_id
        self.near = near
        #: The opening of the approach and of the release (finger joint positions).
        self.preshape: tuple[float, ...] = tuple(float(v) for v in preshape)
        self.free = make_collision_fn(world, margin=margin, fingers=preshape)
        self.touching = make_collision_fn(world, margin=margin, fingers=preshape,
                                          ignore=(("hand", object_id),))
        self.holding = make_collision_fn(world, margin=margin, fingers=closed,
                                         ignore=(object_id,))
        # The held object leaves the floor (or reaches the table) while these lines run.
        lifting = (object_id, (object_id, "shelf.floor"), (object_id, STAGING_TABLE))
        self.lifting = make_collision_fn(world, margin=margin, fingers=closed, ignore=lifting)
        self.pulling, self.pulling_lift = self.holding, self.lifting
        if near:
            apart = tuple((object_id, n) for n in near)
            self.pulling = make_collision_fn(world, margin=margin, fingers=closed,
                                             ignore=(object_id, *apart))
            self.pulling_lift = make_collision_fn(world, margin=margin, fingers=closed,
                                                  ignore=lifting + apart)

    def _all(self) -> tuple:
        return tuple({id(c): c for c in (self.free, self.touching, self.holding, self.lifting,
                                         self.pulling, self.pulling_lift)}.values())

    def sync(self) -> None:
        """Re-read the obstacles' poses from the world (after an object was moved)."""
        for c in self._all():
            c.sync()

    def close(self) -> None:
        for c in self._all():
            c.close()
