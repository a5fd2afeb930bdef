"""The hand the executor plans and checks with, until the robot layer fits it to each object.

:data:`PRESHAPED` is the JACO hand preshaped at 0.5 rad for every object, measured on the URDF's
finger boxes and checked against the 3D collision checks (docs/design.md, "The hand's
footprint"): the preshaped fingertips spread 73.4 mm to either side of the object's axis and
reach 35.4 mm beyond it; closed (past contact) they spread 47.4 mm and reach 43.3 mm. Each
number carries the 3 mm collision margin and 0.3 mm for the inflated boxes' corners; the 3D
checks put the sideways threshold at 76-77 mm. The grasp may stop short of the object's axis
by up to the side grasp's ``max_backoff`` (the fingertips then still reach the axis).

The geometry of the footprint (which neighbours it meets along a direction, how far a grasp
must stop short) is the task layer's, :mod:`tamp.task.hand`, so that the plan and the
executor's checks are the same computation.
"""

from __future__ import annotations

import functools
from dataclasses import replace

from tamp.core.hand import HandKind, HandModel
from tamp.robots import get_robot
from tamp.robots.hand import hand_model
from tamp.task.angles import SEARCH_CONE_DEG
from tamp.task.hand import DISC, PRESHAPED

__all__ = ["EPISODE_HAND", "hand_for", "robot_hand"]

#: The hand models a plan can be made for: :class:`~tamp.core.hand.HandKind`'s members, as a
#: tuple for membership tests of plain strings (``"disc" in HandKind`` raises before Python 3.12).
#: The hand episodes plan for unless told (``tamp run``, ``tamp demo``, the episode benches).
EPISODE_HAND = HandKind.ROBOT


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


def hand_for(kind: str, model: str) -> HandModel:
    """The hand model called ``kind`` (a :class:`~tamp.core.hand.HandKind`, or its value) for
    robot ``model``."""
    return DISC if HandKind.from_name(kind) == HandKind.DISC else robot_hand(model)
