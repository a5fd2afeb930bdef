"""What decides an episode besides the scene (:func:`tamp.executor.episode.run_episode`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from tamp.core.hand import EPISODE_HAND, HandKind, HandModel
from tamp.executor.arm import MotionSettings
from tamp.executor.hand import robot_hand, with_reach
from tamp.executor.policy import PolicyOptions
from tamp.executor.push_policy import PushPolicyOptions
from tamp.scene import Scene

__all__ = ["EpisodeOptions"]


@dataclass(frozen=True)
class EpisodeOptions:
    """Everything that decides an episode besides the scene.

    Attributes
    ----------
    method : str
        Task-layer method.
    seed : int
        Seeds IK restarts (``numpy.random.Generator``) and OMPL (``seed + 1``, since OMPL needs
        a positive seed and seeds once per process).
    physics : bool
        Step pybullet physics (False: ``--kinematic``).
    motion : MotionSettings
    policy : PolicyOptions
        The recovery policy's knobs (directions tried, search cone, shelf spots).
    max_picks : int
        Executed picks after which the episode gives up (``step_limit``).
    staging_slots : int | None
        Staging-table slots in use (``None``: all of them). Fewer slots make relocated
        obstacles go into the shelf sooner (tests, small tables).
    disturbance_m, disturbance_deg : float
        A non-relocated object that moved more than this (m) or tipped more than this (deg)
        is reported as disturbed.
    faults : tuple[int, int]
        ``(ik, planner)`` failures to inject (see :class:`~tamp.executor.pick.Faults`).
    plan_hand : HandKind
        The hand the task layer plans for: the paper's disc, or the robot hand's footprint
        (the one the executor checks with, :attr:`hand`).
    hand : HandModel | None
        The robot hand's footprint the executor checks with (and ``policy.hand`` is replaced
        by); ``None``: the scene robot's, its fingers fitted to each object unless
        ``motion.fit_fingers`` is off (:func:`tamp.executor.hand.robot_hand`).
    hand_radius : float | None
        Gripper radius r_g (m) of the scene handed to the task layer; ``None`` keeps the scene
        file's. The preshaped 3-finger hand spreads 74 mm to either side of the object's axis,
        far wider than the scene's r_g = 0.035 m disc; the executor's footprint search repairs
        the plans the disc makes (docs/design.md, "The hand's footprint").
    pushes : PushPolicyOptions
        The push policy's knobs (``max_pushes=0``: grasps only).
    reach : bool
        The robot hand knows the arm's reach (docs/design.md, "Reach"): the task layer, the
        footprint search and the recovery policy never ask for a direction the arm's reach
        model says it cannot reach. Unused with an explicit :attr:`hand`.
    """

    method: str = "vfh"
    seed: int = 0
    physics: bool = True
    motion: MotionSettings = field(default_factory=MotionSettings)
    policy: PolicyOptions = field(default_factory=PolicyOptions)
    max_picks: int = 40
    staging_slots: int | None = None
    disturbance_m: float = 0.01
    disturbance_deg: float = 10.0
    faults: tuple[int, int] = (0, 0)
    plan_hand: HandKind = EPISODE_HAND
    hand: HandModel | None = None
    hand_radius: float | None = None
    pushes: PushPolicyOptions = field(default_factory=PushPolicyOptions)
    reach: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "plan_hand", HandKind.from_name(self.plan_hand))

    def robot_hand(self, scene: Scene) -> HandModel:
        """The robot hand's footprint for ``scene``'s robot, knowing the arm's reach there
        unless :attr:`reach` is off."""
        if self.hand is not None:
            return self.hand
        hand = robot_hand(scene.robot.model, fitted=self.motion.fit_fingers)
        return with_reach(hand, scene) if self.reach else hand

    @property
    def mode(self) -> str:
        return "physics" if self.physics else "kinematic"
