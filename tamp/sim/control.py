"""Moving the simulated robot along trajectories: with physics, or kinematically.

:class:`Controller` is the executor's only way to move the world. With physics it steps
pybullet at ``dt`` with position-controlled joints (the trajectory sampled at every step as the
set point) and gravity on, so a plan that brushes an object really pushes it. Kinematically it
teleports the arm along the trajectory and carries held objects with the hand: no contact, no
gravity, fast batch runs. Either way :attr:`Controller.time_s` advances by the trajectories'
durations: the episode's simulated robot time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from tamp.core.trajectory import GRIPPER_CLOSE_S, GRIPPER_OPEN_S, Trajectory
from tamp.sim.world import World

#: A frame hook is called with the world and the simulated time (s) as the robot moves.
FrameHook = Callable[[World, float], None]
#: A set-point hook is called after every physics step with the arm's set point (rad).
SetpointHook = Callable[[np.ndarray], None]


@dataclass(frozen=True)
class ControlOptions:
    """How trajectories are executed.

    Attributes
    ----------
    physics : bool
        Step the physics engine (True) or teleport along the path (False, ``--kinematic``).
    dt : float
        Physics step (s); pybullet's default 1/240 s.
    kinematic_dt : float
        Sampling step of a kinematic execution (s): only what a recording sees.
    settle_s : float
        Physics time given to the world after an object is put down (s).
    frame_every_s : float
        Simulated time between two frame-hook calls (s).
    arm_force_scale : float
        Joint motor force limit as a multiple of the URDF effort limit.
    position_gain, velocity_gain : float
        pybullet's position-control gains (the set point's velocity is fed forward too).
    """

    physics: bool = True
    dt: float = 1.0 / 240.0
    kinematic_dt: float = 0.1
    settle_s: float = 0.3
    frame_every_s: float = 0.25
    arm_force_scale: float = 4.0
    position_gain: float = 0.5
    velocity_gain: float = 1.0


class Controller:
    """Executes trajectories and gripper actions on a :class:`World` and keeps its clock."""

    def __init__(self, world: World, options: ControlOptions | None = None,
                 on_frame: FrameHook | None = None) -> None:
        self.world = world
        self.options = options or ControlOptions()
        self.on_frame = on_frame
        self.time_s = 0.0
        #: Largest joint tracking error seen with physics (rad): how far reality left the plan.
        self.max_tracking_error = 0.0
        #: Called after each physics step with the set point (a tracking monitor,
        #: :class:`tamp.sim.tracking.TrackingMonitor`); None: nobody listens.
        self.on_setpoint: SetpointHook | None = None
        self._next_frame = 0.0
        p, cid, robot_id = world.p, world.client, world.robot_id
        self._efforts = [
            max(1.0, p.getJointInfo(robot_id, j, physicsClientId=cid)[10])
            * self.options.arm_force_scale for j in world.arm_joints]
        self._finger_efforts = [
            max(1.0, p.getJointInfo(robot_id, j, physicsClientId=cid)[10])
            for j in world.finger_joints]
        self._finger_target = world.finger_q()
        self._frame()

    # ------------------------------------------------------------------ hooks
    def _frame(self) -> None:
        if self.on_frame is not None and self.time_s >= self._next_frame - 1e-9:
            self.on_frame(self.world, self.time_s)
            self._next_frame = self.time_s + self.options.frame_every_s

    def _step_physics(self, arm_target: np.ndarray,
                      arm_velocity: np.ndarray | None = None) -> None:
        w = self.world
        p, cid = w.p, w.client
        n = len(w.arm_joints)
        velocity = np.zeros(n) if arm_velocity is None else arm_velocity
        p.setJointMotorControlArray(w.robot_id, w.arm_joints, p.POSITION_CONTROL,
                                    targetPositions=arm_target.tolist(),
                                    targetVelocities=velocity.tolist(),
                                    forces=self._efforts,
                                    positionGains=[self.options.position_gain] * n,
                                    velocityGains=[self.options.velocity_gain] * n,
                                    physicsClientId=cid)
        p.setJointMotorControlArray(w.robot_id, w.finger_joints, p.POSITION_CONTROL,
                                    targetPositions=self._finger_target.tolist(),
                                    forces=self._finger_efforts, physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        self.time_s += self.options.dt
        error = float(np.max(np.abs(w.arm_q() - arm_target)))
        self.max_tracking_error = max(self.max_tracking_error, error)
        if self.on_setpoint is not None:
            self.on_setpoint(arm_target)
        self._frame()

    # ----------------------------------------------------------------- motion
    def follow(self, trajectory: Trajectory) -> None:
        """Execute a joint trajectory from its start (where the arm is) to its end."""
        duration = trajectory.duration
        if self.options.physics:
            dt = self.options.dt
            for k in range(1, max(1, math.ceil(duration / dt)) + 1):
                t = min(duration, k * dt)
                q = np.asarray(trajectory.sample(t))
                ahead = np.asarray(trajectory.sample(min(duration, t + dt)))
                self._step_physics(q, (ahead - q) / dt)
            return
        steps = max(1, math.ceil(duration / self.options.kinematic_dt))
        start = self.time_s
        for k in range(1, steps + 1):
            t = min(duration, k * self.options.kinematic_dt)
            self.world.set_arm(trajectory.sample(t))
            self.world.carry_attached()
            self.time_s = start + t
            self._frame()
        self.time_s = start + duration

    @contextmanager
    def stepping_physics(self) -> Iterator[Controller]:
        """Step physics inside the block whatever the mode (a push's contact moves).

        Kinematic mode teleports: the arm and fingers hold where they are set, so the motors
        start from there."""
        if self.options.physics:
            yield self
            return
        kinematic = self.options
        self.options = replace(kinematic, physics=True)
        self._finger_target = self.world.finger_q()
        try:
            yield self
        finally:
            self.options = kinematic

    def hold(self, seconds: float) -> None:
        """Keep the arm where it is for ``seconds`` (physics keeps stepping)."""
        if self.options.physics:
            q = self.world.arm_q()
            for _ in range(max(0, math.ceil(seconds / self.options.dt))):
                self._step_physics(q)
        else:
            self.time_s += seconds
            self._frame()

    def fingers(self, state: str | ArrayLike, seconds: float | None = None) -> None:
        """Open, preshape or close the hand, or move the fingers to given positions.

        Parameters
        ----------
        state : str or array_like
            A named state (``open``, ``preshape``, ``closed``) or one position per finger
            joint (rad, or m for prismatic fingers), e.g. an opening fitted to an object.
        seconds : float, optional
            How long it takes; default :data:`GRIPPER_CLOSE_S` to close, else
            :data:`GRIPPER_OPEN_S`. Zero: nothing moves and no time passes.
        """
        target = (self.world.robot.finger_positions(state) if isinstance(state, str)
                  else np.asarray(state, dtype=float))
        if seconds is None:
            seconds = GRIPPER_CLOSE_S if isinstance(state, str) and state == "closed" \
                else GRIPPER_OPEN_S
        if seconds <= 0.0:
            return
        if self.options.physics:
            self._finger_target = np.array(target, dtype=float)
            self.hold(seconds)
        else:
            self.world.set_fingers(target)
            self.time_s += seconds
            self._frame()

    def reshape_seconds(self, target: ArrayLike) -> float:
        """Time (s) to move the fingers from where they are commanded to ``target``.

        The full stroke between the robot's open and closed states takes
        :data:`GRIPPER_OPEN_S`; a partial change (fitting the opening to the next object) takes
        its share of it, by the finger joint that moves furthest. Zero when nothing changes.
        """
        robot = self.world.robot
        stroke = np.abs(robot.finger_positions("closed") - robot.finger_positions("open"))
        current = (self._finger_target if self.options.physics else self.world.finger_q())
        change = np.abs(np.asarray(target, dtype=float) - current)
        share = float(np.max(np.divide(change, stroke, out=np.zeros_like(change),
                                       where=stroke > 0.0)))
        return 0.0 if share < 1e-6 else GRIPPER_OPEN_S * min(share, 1.0)

    def hold_contacts(self, object_id: str, enabled: bool) -> None:
        """Switch physical contact between the robot and an object off while it is held.

        The fingers close past contact and the object is held by a fixed constraint; leaving
        finger-object contact on would make the solver fight the constraint, and the impulses
        fling neighbours about. The planner checks the arm against the held object itself.
        """
        w = self.world
        p, cid = w.p, w.client
        body = w.object_body(object_id)
        for link in range(-1, p.getNumJoints(w.robot_id, physicsClientId=cid)):
            p.setCollisionFilterPair(w.robot_id, body, link, -1, int(enabled),
                                     physicsClientId=cid)

    def place_kinematically(self, object_id: str, x: float, y: float, z_floor: float) -> None:
        """Stand a just-released object upright at (x, y): kinematic mode has no gravity."""
        if not self.options.physics:
            self.world.set_object_pose(object_id, self.world.standing_pose(object_id, x, y,
                                                                           z_floor))

    def settle(self) -> None:
        """Let physics settle after a release (no robot time is counted for it)."""
        if self.options.physics:
            start = self.time_s
            self.hold(self.options.settle_s)
            self.time_s = start
