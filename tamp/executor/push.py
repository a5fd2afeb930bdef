"""The push action planner: one object pushed along the shelf floor, rolled out in physics first.

The pusher is one finger. The hand is rolled a quarter turn about its axis so that the
thumb (the KG-3's finger 1, alone on its side) points down, held open while the other two
close: 26 mm wide where the closed fist is over 10 cm (docs/design.md, "Pushes"). The thumb's
tip goes :data:`TIP_HEIGHT` above the floor, so it meets the object low and does not tip it;
where an object stands in the hand body's way (:attr:`~tamp.task.push.Push.over`), the hand
is carried over the objects instead, its axis :data:`HAND_ABOVE` over the tallest.
A push of object o along
``phi + pi`` by d (:class:`~tamp.task.push.Push`) is, from the current arm configuration:

1. *transit* (OMPL) to the pre-push, the hand shaped as the pusher first;
2. *approach*: a straight line until the thumb's front meets o's front on the push line;
3. *push*: a straight line d further at :data:`PUSH_SPEED`;
4. *withdraw*: straight back to where the approach began;
5. a way home (OMPL), with the pushed objects where the rollout left them, proves that the
   arm can leave; it is not run: the next action's transit starts where the withdrawal
   ends (:meth:`~tamp.executor.arm.Arm.transit`).

Approach, push and withdrawal let the hand touch the pushed objects and nothing else. Before
the plan is returned, those three moves are *rolled out* with physics on the planning world,
as it was observed: the plan is refused (stage ``rollout``) if an object not pushed moves more
than 1 cm or tips more than 10 deg, a pushed object tips more than 10 deg, or a pushed object
ends more than 2 cm from its prediction (:class:`~tamp.executor.actions.RolloutLimits`). The
planning world is put back exactly afterwards; the executed world runs the same moves with
physics, in ``--kinematic`` mode too (:attr:`~tamp.core.segment.Segment.contact`).
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from tamp.core.pose import tilt_deg
from tamp.core.segment import Segment, SegmentKind
from tamp.executor.actions import (
    ActionPlan,
    PlanFailure,
    PullAction,
    PushAction,
    PushRollout,
    RolloutLimits,
    Stage,
    planner_failure,
)
from tamp.executor.arm import Arm
from tamp.robots.config import RobotConfig
from tamp.robots.hand import pusher_sizes
from tamp.scene import Scene
from tamp.sim.collision import make_collision_fn
from tamp.sim.control import Controller, ControlOptions
from tamp.sim.interpreter import SegmentInterpreter

__all__ = ["CONTACT_GAP", "HAND_ABOVE", "PUSH_SPEED", "TIP_HEIGHT", "ContactPlanner",
           "PushPlanner", "pusher_fingers", "thumb_reach", "world_from_pusher"]

#: Speed of the pushing line (m/s); the limit is 5 cm/s.
PUSH_SPEED = 0.03
#: Height of the hand axis above the objects the hand body passes over (m): the JACO's palm
#: reaches 45.9 mm below its axis when rolled, plus the 3 mm margin and 6 mm to spare.
HAND_ABOVE = 0.055
#: Height of the thumb's tip above the floor in a low push (m).
TIP_HEIGHT = 0.02
#: How far in front of the object the approach begins (m).
STANDOFF = 0.05
#: Gap between the thumb and the object when the approach ends (m).
CONTACT_GAP = 0.002


def pusher_fingers(robot: RobotConfig) -> tuple[float, ...]:
    """Finger positions of the pusher: closed, with the first finger's joints open."""
    closed = np.array(robot.finger_positions("closed"), dtype=float)
    opened = np.array(robot.finger_positions("open"), dtype=float)
    per_finger = len(closed) // 3 if len(closed) % 3 == 0 else 1
    closed[:per_finger] = opened[:per_finger]
    return tuple(float(v) for v in closed)


@functools.lru_cache(maxsize=4)
def thumb_reach(robot: RobotConfig, fingers: tuple[float, ...]) -> tuple[float, float]:
    """How far the open thumb reaches from the grasp frame (m): down (along the closing
    direction, the hand rolled) and ahead (along the hand axis)."""
    sizes = pusher_sizes(robot, fingers)
    return sizes.thumb_down, sizes.thumb_ahead


def world_from_pusher(x: float, y: float, z: float, phi: float) -> np.ndarray:
    """The grasp frame of the pusher at (x, y, z) (m): hand axis along -u, thumb down."""
    u = np.array([math.cos(phi), math.sin(phi), 0.0])
    z_axis, x_axis = -u, np.array([0.0, 0.0, -1.0])
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2] = x_axis, np.cross(z_axis, x_axis), z_axis
    out[:3, 3] = (x, y, z)
    return out


class ContactPlanner:
    """What the push and the pull planners share: a transit to a pre-pose, straight contact
    lines on one IK branch rolled out in physics, and a way home that proves the arm can leave.

    Parameters
    ----------
    arm : Arm
        Motion queries on the planning world.
    limits : RolloutLimits, optional
        What a rollout may do.
    """

    #: What the move is called in failures (``push``, ``pull``).
    noun = "move"

    def __init__(self, arm: Arm, limits: RolloutLimits | None = None) -> None:
        self.arm = arm
        self.limits = limits or RolloutLimits()
        self._scene: Scene | None = None

    def observe(self, scene: Scene) -> None:
        """Plan from now on for ``scene`` (the planning world must show it)."""
        self._scene = scene

    def close(self) -> None:
        """Nothing to release: a contact move's checkers live for one plan."""

    def _plan_lines(self, action: PushAction | PullAction, poses: tuple[np.ndarray, ...],
                    labels: tuple[str, str, str], fingers: tuple[float, ...]
                    ) -> ActionPlan | PlanFailure:
        """Transit to ``poses[0]``, the three straight contact lines through the rest (the
        second at :data:`PUSH_SPEED`), rolled out in physics, then a way home (planned, not
        run); or why
        there are none (up to ``action.branches`` IK branches of the first pose tried)."""
        arm, noun = self.arm, self.noun
        world = arm.world
        name = action.object
        margin = arm.settings.margin
        touching = tuple(("hand", moved) for moved, _, _ in action.moved)
        free = make_collision_fn(world, margin=margin, fingers=fingers)
        contact = make_collision_fn(world, margin=margin, fingers=fingers, ignore=touching)
        here = arm.here()
        try:
            with world.preserved():
                world.set_fingers(fingers)
                # seeded from home wherever the arm stands, as a pick's IK is
                found = self._lines(poses, arm.home, free, contact, action.branches)
                if found == Stage.IK:
                    return PlanFailure(Stage.IK, name, f"no verified IK for the {noun} of "
                                       f"{name} at {action.phi_deg:.1f} deg")
                if found == Stage.CARTESIAN:
                    along = action.phi_deg if noun == "pull" else (action.phi_deg + 180) % 360
                    return PlanFailure(Stage.CARTESIAN, name, f"no straight {noun} of {name} "
                                       f"along {along:.1f} deg")
                q_pre, lines = found
            with world.preserved():
                transit = arm.transit(here, q_pre, free, fingers)
                if not transit.result.success:
                    return planner_failure(Stage.TRANSIT, name, f"transit to {noun} {name}",
                                           transit.result.reason)
            contact_moves = tuple(Segment(SegmentKind.MOVE, label, line[0], contact=True)
                                  for label, line in zip(labels, lines, strict=True))
            with world.preserved():
                rollout = self._roll_out(action, q_pre, fingers, contact_moves)
                refused = self._refusal(rollout)
                if refused is not None:
                    return PlanFailure(Stage.ROLLOUT, name, f"the {noun} of {name} "
                                       f"{refused} in its physics rollout")
                # The way home, with the objects where the rollout left them, proves the arm
                # can leave; it is not run: the next action's transit starts where the
                # contact lines end (Arm.transit).
                home = make_collision_fn(world, margin=margin, fingers=fingers)
                try:
                    back_home = arm.joint_motion(lines[-1][1], arm.home, home, None).result
                finally:
                    home.close()
                if not back_home.success:
                    return planner_failure(Stage.RETURN, name, f"return after the {noun}",
                                           back_home.reason)
        finally:
            free.close()
            contact.close()
        segments = (*transit.segments, *contact_moves)
        return ActionPlan(action, segments, transit.result.planner, rollout=rollout)

    def _lines(self, poses: tuple[np.ndarray, ...], q_start: np.ndarray, free, contact,
               branches: int):
        """The IK of ``poses[0]`` (rad) and the straight lines through the rest on one arm branch
        (the second line at :data:`PUSH_SPEED`), or the stage that failed (``IK``: no IK from
        any seed; ``CARTESIAN``: a line failed on every branch).

        The rolled hand's oblique moves often follow their lines on one IK branch only: the
        first pose is solved as every IK is (the arm's configuration, home, then random
        restarts), and where that branch's lines fail, from up to ``branches`` - 1 random
        seeds more, each a branch of its own; the first whose lines all hold is kept."""
        arm = self.arm
        first = arm.ik(poses[0], q_start, free)
        if first is None:
            return Stage.IK  # no IK from any seed: no branch to try
        others = arm.other_branches(poses[0], free, branches - 1, restarts=False)
        for q_first in itertools.chain((first.q,), others):  # others drawn only when needed
            q, lines = q_first, []
            for j, (a, b) in enumerate(zip(poses[:-1], poses[1:], strict=True)):
                line = arm.line(a, b, q, contact, detour=False,
                                **({"speed": PUSH_SPEED} if j == 1 else {}))
                if line is None:
                    break
                lines.append(line)
                q = line[1]
            else:
                return q_first, tuple(lines)
        return Stage.CARTESIAN

    def _roll_out(self, action: PushAction | PullAction, q_pre: np.ndarray,
                  fingers: tuple[float, ...], moves: tuple[Segment, ...]) -> PushRollout:
        """Run the contact moves with physics from the pre-pose; where everything ends."""
        world = self.arm.world
        world.set_arm(q_pre)
        world.set_fingers(fingers)
        before = {name: world.object_pose(name) for name in world.object_ids}
        controller = Controller(world, ControlOptions(physics=True))
        interpreter = SegmentInterpreter(world, controller)
        for segment in moves:
            interpreter.run(segment)
        predicted = {name: (x, y) for name, x, y in action.moved}
        ends, error, tilt, others_m, others_deg = [], 0.0, 0.0, 0.0, 0.0
        for name, was in before.items():
            now = world.object_pose(name)
            turned = tilt_deg(was.orientation, now.orientation)
            if name in predicted:
                ends.append((name, float(now.position[0]), float(now.position[1])))
                error = max(error, math.dist(now.position[:2], predicted[name]))
                tilt = max(tilt, turned)
            else:
                others_m = max(others_m, math.dist(now.position[:2], was.position[:2]))
                others_deg = max(others_deg, turned)
        return PushRollout(tuple(ends), error, tilt, others_m, others_deg, self.limits)

    def _refusal(self, rollout: PushRollout) -> str | None:
        limits, moved = rollout.limits, f"{self.noun}ed"
        if rollout.others_m > limits.others_m or rollout.others_deg > limits.others_deg:
            return (f"moved another object {rollout.others_m * 100:.1f} cm / "
                    f"{rollout.others_deg:.0f} deg")
        if rollout.tilt_deg > limits.tilt_deg:
            return f"tipped the {moved} object {rollout.tilt_deg:.0f} deg"
        if rollout.error_m > limits.error_m:
            return f"ended {rollout.error_m * 100:.1f} cm from its prediction"
        return None


class PushPlanner(ContactPlanner):
    """Plans :class:`~tamp.executor.actions.PushAction` values on the planning world.

    Parameters
    ----------
    arm : Arm
        Motion queries on the planning world.
    limits : RolloutLimits, optional
        What a rollout may do.
    """

    noun = "push"

    def plan(self, action: PushAction) -> ActionPlan | PlanFailure:
        """The push's motions, rolled out in physics; or why there are none (up to
        ``action.branches`` IK branches of the pre-push are tried)."""
        assert self._scene is not None, "observe() a scene before planning"
        scene, push = self._scene, action.push
        robot = self.arm.world.robot
        obj = scene.object(push.object)
        fingers = pusher_fingers(robot)
        down, ahead = thumb_reach(robot, fingers)
        height = (max(o.height for o in scene.objects) + HAND_ABOVE if push.over
                  else TIP_HEIGHT + down)
        u = np.array([math.cos(push.phi), math.sin(push.phi)])
        front = np.array([obj.x, obj.y]) + u * (obj.radius + CONTACT_GAP + ahead)
        pre, contact, end = (world_from_pusher(*(front + u * along), height, push.phi)
                             for along in (STANDOFF, 0.0, -push.distance))
        return self._plan_lines(action, (pre, contact, end, pre),
                                ("approach", "push", "withdraw"), fingers)
