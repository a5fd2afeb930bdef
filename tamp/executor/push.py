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
5. *return* home (OMPL), with the pushed objects where the rollout left them.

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
import math

import numpy as np

from tamp.core.pose import tilt_deg
from tamp.core.segment import Segment, SegmentKind
from tamp.executor.actions import (
    ActionPlan,
    PlanFailure,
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
from tamp.sim.ik import solve_ik
from tamp.sim.interpreter import SegmentInterpreter

__all__ = ["HAND_ABOVE", "PUSH_SPEED", "TIP_HEIGHT", "PushPlanner", "pusher_fingers",
           "world_from_pusher"]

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
def _thumb(robot: RobotConfig, fingers: tuple[float, ...]) -> tuple[float, float]:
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


class PushPlanner:
    """Plans :class:`~tamp.executor.actions.PushAction` values on the planning world.

    Parameters
    ----------
    arm : Arm
        Motion queries on the planning world.
    limits : RolloutLimits, optional
        What a rollout may do.
    """

    def __init__(self, arm: Arm, limits: RolloutLimits | None = None) -> None:
        self.arm = arm
        self.limits = limits or RolloutLimits()
        self._scene: Scene | None = None

    def observe(self, scene: Scene) -> None:
        """Plan from now on for ``scene`` (the planning world must show it)."""
        self._scene = scene

    def close(self) -> None:
        """Nothing to release: a push's checkers live for one plan."""

    def plan(self, action: PushAction) -> ActionPlan | PlanFailure:
        """The push's motions, rolled out in physics; or why there are none (up to
        ``action.branches`` IK branches of the pre-push are tried)."""
        assert self._scene is not None, "observe() a scene before planning"
        scene, arm, push = self._scene, self.arm, action.push
        world = arm.world
        obj = scene.object(push.object)
        fingers = pusher_fingers(world.robot)
        margin = arm.settings.margin
        touching = tuple(("hand", name) for name in push.pushed)
        free = make_collision_fn(world, margin=margin, fingers=fingers)
        pushing = make_collision_fn(world, margin=margin, fingers=fingers, ignore=touching)
        try:
            down, ahead = _thumb(world.robot, fingers)
            height = (max(o.height for o in scene.objects) + HAND_ABOVE if push.over
                      else TIP_HEIGHT + down)
            u = np.array([math.cos(push.phi), math.sin(push.phi)])
            front = np.array([obj.x, obj.y]) + u * (obj.radius + CONTACT_GAP + ahead)
            at = [world_from_pusher(*(front + u * along), height, push.phi)
                  for along in (STANDOFF, 0.0, -push.distance)]
            pre, contact, end = at
            q_start = world.arm_q()
            with world.preserved():
                world.set_fingers(fingers)
                found = self._lines(pre, contact, end, q_start, free, pushing,
                                    action.branches)
                if found == Stage.IK:
                    return PlanFailure(Stage.IK, obj.id, f"no verified IK for the push of "
                                       f"{obj.id} at {push.phi_deg:.1f} deg")
                if found == Stage.CARTESIAN:
                    return PlanFailure(Stage.CARTESIAN, obj.id, f"no straight push of {obj.id} "
                                       f"along {(push.phi_deg + 180) % 360:.1f} deg")
                ik, approach, moving, back = found
                transit = arm.joint_motion(q_start, ik.q, free, None).result
                if not transit.success:
                    return planner_failure(Stage.TRANSIT, obj.id, f"transit to push {obj.id}",
                                           transit.reason)
            contact_moves = (Segment(SegmentKind.MOVE, "approach", approach[0], contact=True),
                             Segment(SegmentKind.MOVE, "push", moving[0], contact=True),
                             Segment(SegmentKind.MOVE, "withdraw", back[0], contact=True))
            with world.preserved():
                rollout = self._roll_out(action, ik.q, fingers, contact_moves)
                refused = self._refusal(rollout)
                if refused is not None:
                    return PlanFailure(Stage.ROLLOUT, obj.id, f"the push of {obj.id} "
                                       f"{refused} in its physics rollout")
                home = make_collision_fn(world, margin=margin, fingers=fingers)
                try:
                    back_home = arm.joint_motion(back[1], arm.home, home, None).result
                finally:
                    home.close()
                if not back_home.success:
                    return planner_failure(Stage.RETURN, obj.id, "return after the push",
                                           back_home.reason)
        finally:
            free.close()
            pushing.close()
        segments = (Segment(SegmentKind.MOVE, "transit", arm.timed(transit.path),
                            fingers=fingers),
                    *contact_moves,
                    Segment(SegmentKind.MOVE, "return", arm.timed(back_home.path)))
        return ActionPlan(action, segments, transit.planner, rollout=rollout)

    def _lines(self, pre: np.ndarray, contact: np.ndarray, end: np.ndarray, q_start: np.ndarray,
               free, pushing, branches: int):
        """The pre-push IK and the three straight lines on one arm branch, or the stage that
        failed (``IK``: no IK from any seed; ``CARTESIAN``: a line failed on every branch).

        The rolled hand's oblique pushes often follow their lines on one IK branch only: the
        pre-push is solved as every IK is (the arm's configuration, home, then random
        restarts), and where that branch's lines fail, from up to ``branches`` - 1 random
        seeds more, each a branch of its own; the first whose lines all hold is kept."""
        arm = self.arm
        robot = arm.world.robot

        def solutions():
            yield arm.ik(pre, q_start, free)
            for _ in range(branches - 1):  # drawn only when needed
                seed = arm.rng.uniform(robot.lower_limits_array, robot.upper_limits_array)
                yield solve_ik(arm.world, pre, seeds=(seed,), checker=free,
                               options=arm.settings.ik)

        failed = Stage.IK
        for k, ik in enumerate(solutions()):
            if ik is None:
                if k == 0:
                    return failed  # no IK from any seed: no branch to try
                continue
            failed = Stage.CARTESIAN
            approach = arm.line(pre, contact, ik.q, pushing, detour=False)
            moving = None if approach is None else arm.line(
                contact, end, approach[1], pushing, detour=False, speed=PUSH_SPEED)
            back = None if moving is None else arm.line(end, pre, moving[1], pushing,
                                                        detour=False)
            if back is not None:
                return ik, approach, moving, back
        return failed

    def _roll_out(self, action: PushAction, q_pre: np.ndarray, fingers: tuple[float, ...],
                  moves: tuple[Segment, ...]) -> PushRollout:
        """Run the contact moves with physics from the pre-push; where everything ends."""
        world = self.arm.world
        world.set_arm(q_pre)
        world.set_fingers(fingers)
        before = {name: world.object_pose(name) for name in world.object_ids}
        controller = Controller(world, ControlOptions(physics=True))
        interpreter = SegmentInterpreter(world, controller)
        for segment in moves:
            interpreter.run(segment)
        predicted = {name: (x, y) for name, x, y in action.push.moved}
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
        limits = rollout.limits
        if rollout.others_m > limits.others_m or rollout.others_deg > limits.others_deg:
            return (f"moved another object {rollout.others_m * 100:.1f} cm / "
                    f"{rollout.others_deg:.0f} deg")
        if rollout.tilt_deg > limits.tilt_deg:
            return f"tipped the pushed object {rollout.tilt_deg:.0f} deg"
        if rollout.error_m > limits.error_m:
            return f"ended {rollout.error_m * 100:.1f} cm from its prediction"
        return None

