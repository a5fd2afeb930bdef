"""The pull action planner: one object dragged from behind towards the opening, rolled out first.

The hand is shaped as the pusher (:mod:`tamp.executor.push`: rolled a quarter turn, the thumb
open and pointing down), its axis into the shelf along -u, and carried over the objects at
the height the prediction chose (:attr:`~tamp.task.pull.Pull.hand_height`). A pull of object
o along ``phi`` by d (:class:`~tamp.task.pull.Pull`) is, from the current arm configuration:

1. *transit* (OMPL) to the pre-pull, :data:`RAISE` above the pull's start, the thumb over the
   free floor behind o, the hand shaped as the pusher first;
2. *lower*: straight down until the hand axis is at the pull's height, the thumb's lower part
   :data:`~tamp.executor.push.CONTACT_GAP` behind o's back;
3. *pull*: a straight line d along u at :data:`~tamp.executor.push.PUSH_SPEED`;
4. *lift*: straight up by :data:`RAISE`;
5. a way home (OMPL), with the pulled objects where the rollout left them, planned to prove
   that the arm can leave and not run: the next action's transit starts where the lift ends.

Lower, pull and lift let the hand touch the pulled objects and nothing else, and are rolled
out in physics on the planning world before the plan is returned, held to the push's limits
(:class:`~tamp.executor.actions.RolloutLimits`); the planning world is put back exactly
afterwards (:class:`~tamp.executor.push.ContactPlanner`, which the push planner shares).
"""

from __future__ import annotations

import math

import numpy as np

from tamp.executor.actions import ActionPlan, PlanFailure, PullAction
from tamp.executor.push import (
    CONTACT_GAP,
    ContactPlanner,
    pusher_fingers,
    thumb_reach,
    world_from_pusher,
)
from tamp.task.pull import PullOptions

__all__ = ["RAISE", "PullPlanner", "thumb_rear"]

#: How far above the pull's height the hand comes in and leaves (m): the thumb's tip then
#: clears the objects beside the free floor it is lowered into.
RAISE = 0.04


def thumb_rear(ahead: float, margin: float, options: PullOptions | None = None) -> float:
    """How far the thumb's lower part reaches behind the grasp frame along the hand axis (m):
    the prediction's thumb depth (:attr:`~tamp.task.pull.PullOptions.thumb_depth`, the margin
    included) less the margin and the tip's reach ``ahead`` of the frame."""
    options = options or PullOptions()
    return options.thumb_depth - margin - ahead


class PullPlanner(ContactPlanner):
    """Plans :class:`~tamp.executor.actions.PullAction` values on the planning world.

    Parameters
    ----------
    arm : Arm
        Motion queries on the planning world.
    limits : RolloutLimits, optional
        What a rollout may do (the push's).
    """

    noun = "pull"

    def plan(self, action: PullAction) -> ActionPlan | PlanFailure:
        """The pull's motions, rolled out in physics; or why there are none (up to
        ``action.branches`` IK branches of the pre-pull are tried)."""
        assert self._scene is not None, "observe() a scene before planning"
        pull = action.pull
        robot = self.arm.world.robot
        obj = self._scene.object(pull.object)
        fingers = pusher_fingers(robot)
        _, ahead = thumb_reach(robot, fingers)
        u = np.array([math.cos(pull.phi), math.sin(pull.phi)])
        rear = thumb_rear(ahead, self.arm.settings.margin)
        # the grasp frame behind o: the thumb's lower part just clear of o's back
        start_xy = np.array([obj.x, obj.y]) - u * (obj.radius + CONTACT_GAP + rear)
        end_xy = start_xy + u * pull.distance
        z, phi = pull.hand_height, pull.phi
        pre = world_from_pusher(*start_xy, z + RAISE, phi)
        low = world_from_pusher(*start_xy, z, phi)
        end = world_from_pusher(*end_xy, z, phi)
        up = world_from_pusher(*end_xy, z + RAISE, phi)
        return self._plan_lines(action, (pre, low, end, up), ("lower", "pull", "lift"),
                                fingers)
