"""Value types that the layers share.

A leaf package: it imports numpy and nothing else of the project's, so that ``tamp.sim`` and
``tamp.motion`` build on it without importing each other, and ``tamp.robots`` and ``tamp.task``
read the hand model (:mod:`tamp.core.hand`) without importing each other.
"""

from tamp.core.contact import Contact
from tamp.core.grasp import MAX_BACKOFF, GraspPoses, HeldObject
from tamp.core.hand import HandKind, HandModel
from tamp.core.pose import Pose, matrix_to_quaternion, pose_matrix, yaw_quaternion
from tamp.core.segment import Segment, SegmentKind
from tamp.core.trajectory import GRIPPER_CLOSE_S, GRIPPER_OPEN_S, Trajectory

__all__ = [
    "GRIPPER_CLOSE_S",
    "GRIPPER_OPEN_S",
    "MAX_BACKOFF",
    "Contact",
    "GraspPoses",
    "HandKind",
    "HandModel",
    "HeldObject",
    "Pose",
    "Segment",
    "SegmentKind",
    "Trajectory",
    "matrix_to_quaternion",
    "pose_matrix",
    "yaw_quaternion",
]
