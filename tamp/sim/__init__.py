"""The simulated shelf world (pybullet): world, snapshots, collision checking and IK.

Only this package (and :mod:`tamp.robots`) imports pybullet, always quietly through
:func:`tamp.sim.quiet.import_pybullet`; importing the package itself does not load it.
"""

from tamp.sim.collision import (
    DEFAULT_MARGIN,
    CollisionChecker,
    make_collision_fn,
    reference_colliding,
)
from tamp.sim.ik import GraspIK, IKOptions, IKResult, solve_grasp_ik, solve_ik, solve_ik_path
from tamp.sim.snapshot import WorldSnapshot, restore, take
from tamp.sim.world import DEFAULT_MOUNT, RobotMount, StagingArea, World

__all__ = [
    "DEFAULT_MARGIN",
    "DEFAULT_MOUNT",
    "CollisionChecker",
    "GraspIK",
    "IKOptions",
    "IKResult",
    "RobotMount",
    "StagingArea",
    "World",
    "WorldSnapshot",
    "make_collision_fn",
    "reference_colliding",
    "restore",
    "solve_grasp_ik",
    "solve_ik",
    "solve_ik_path",
    "take",
]
