"""The task-layer methods behind one interface: ``Scene -> Plan``.

Every method also takes the hand model it plans for as ``hand=`` (:mod:`tamp.task.hand`; the
paper's disc by default) and the scene's :class:`~tamp.task.geometry.Layout` for that hand as
``layout=`` when the caller has made it already (the executor makes one per observation).
"""

from __future__ import annotations

from typing import Protocol

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.baseline import plan_baseline
from tamp.task.gaussian import plan_gaussian
from tamp.task.geometry import Layout
from tamp.task.hand import DISC
from tamp.task.optimal import plan_optimal
from tamp.task.plan import Plan
from tamp.task.vfh import plan_vfh


class Method(Protocol):
    """A task-layer method."""

    def __call__(self, scene: Scene, *, layout: Layout | None = None,
                 hand: HandModel = DISC) -> Plan: ...


def _plan_optimal(scene: Scene, *, layout: Layout | None = None, hand: HandModel = DISC
                  ) -> Plan:
    return plan_optimal(scene, layout=layout, hand=hand)


METHODS: dict[str, Method] = {
    "vfh": plan_vfh,
    "baseline": plan_baseline,
    "gaussian": plan_gaussian,
    "optimal": _plan_optimal,
}


def get_method(name: str) -> Method:
    """Return the planner called ``name``; raise ValueError naming the known ones."""
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r} (known: {', '.join(METHODS)})") from None


def plan(scene: Scene, method: str = "vfh", hand: HandModel = DISC) -> Plan:
    """Plan the retrieval of ``scene.target`` with ``method`` for ``hand``."""
    return get_method(method)(scene, hand=hand)
