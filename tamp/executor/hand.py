"""The hand the executor plans and checks with, until the robot layer fits it to each object.

:data:`~tamp.task.hand.PRESHAPED` is the JACO hand preshaped at 0.5 rad for every object,
measured on the URDF's finger boxes and checked against the 3D collision checks (its numbers
are documented there; docs/design.md, "The hand's footprint"); :func:`robot_hand` gives the
fingers fitted to each object.

The geometry of the footprint (which neighbours it meets along a direction, how far a grasp
must stop short) is the task layer's, :mod:`tamp.task.hand`, so that the plan and the
executor's checks are the same computation.
"""

from __future__ import annotations

import functools
from dataclasses import replace

from tamp.core.hand import HandKind, HandModel
from tamp.executor.reach import reach_for
from tamp.robots import get_robot
from tamp.robots.hand import hand_model
from tamp.scene import Scene
from tamp.task.angles import SEARCH_CONE_DEG
from tamp.task.hand import DISC, PRESHAPED

__all__ = ["hand_for", "robot_hand", "with_reach"]



def robot_hand(model: str, fitted: bool = True) -> HandModel:
    """The footprint of robot ``model``'s hand (its registry name), for planning and checks.

    ``fitted``: the fingers opened to fit each object (:func:`tamp.robots.hand.hand_model`,
    computed from the URDF once per process); otherwise the JACO's fixed preshape
    (:data:`PRESHAPED`). Either way the arm searches :data:`SEARCH_CONE_DEG`.

    Raises
    ------
    ValueError
        An unknown robot, or the fixed preshape asked of another robot than the JACO.
    """
    if not fitted:
        if model != "jaco6":
            raise ValueError(f"the fixed preshape is the JACO's, not {model!r}'s")
        return PRESHAPED
    return _fitted(model)


@functools.lru_cache(maxsize=8)
def _fitted(model: str) -> HandModel:
    return replace(hand_model(get_robot(model)), cone_deg=SEARCH_CONE_DEG, slide=True)


def with_reach(hand: HandModel, scene: Scene) -> HandModel:
    """``hand`` knowing the arm's reach for ``scene``'s robot, mount and shelf
    (:func:`tamp.executor.reach.reach_for`); the disc is the paper's and knows no arm."""
    if hand.is_disc:
        return hand
    return replace(hand, arm_reach=reach_for(scene, replace(hand, arm_reach=None)))


def hand_for(kind: str, scene: Scene, *, reach: bool = True) -> HandModel:
    """The hand model called ``kind`` (a :class:`~tamp.core.hand.HandKind`, or its value) for
    ``scene``'s robot; with ``reach``, the robot's hand knows the arm's reach there."""
    if HandKind.from_name(kind) == HandKind.DISC:
        return DISC
    hand = robot_hand(scene.robot.model)
    return with_reach(hand, scene) if reach else hand
