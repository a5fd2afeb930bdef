"""Value types that the simulator and the motion layer share.

A leaf package: it imports numpy and nothing else of the project's, so that ``tamp.sim`` and
``tamp.motion`` both build on it without importing each other.
"""

from tamp.core.contact import Contact
from tamp.core.grasp import GraspPoses, HeldObject
from tamp.core.pose import Pose, matrix_to_quaternion, pose_matrix, yaw_quaternion
from tamp.core.segment import Segment, SegmentKind
from tamp.core.trajectory import GRIPPER_CLOSE_S, GRIPPER_OPEN_S, Trajectory

__all__ = [
    "GRIPPER_CLOSE_S",
    "GRIPPER_OPEN_S",
    "Contact",
    "GraspPoses",
    "HeldObject",
    "Pose",
    "Segment",
    "SegmentKind",
    "Trajectory",
    "matrix_to_quaternion",
    "pose_matrix",
    "yaw_quaternion",
]
