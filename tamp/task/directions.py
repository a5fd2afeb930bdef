"""The directions a pick tries, best first: pure geometry on the observed scene.

Candidates lie on a 1 deg grid over the hand's search cone, minus the directions the side
walls close, plus the planned direction itself; the hand's footprint orders them
(docs/design.md, "Recovery policy").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.angles import cone_offsets, wrap
from tamp.task.geometry import Layout
from tamp.task.hand import DISC, hand_hits_along
from tamp.task.plan import Decision
from tamp.task.slide import Slide
from tamp.task.walls import leaves_between_walls

__all__ = ["Directions", "directions"]


@dataclass(frozen=True)
class Directions:
    """The world directions (rad) to try for one pick, best first.

    Attributes
    ----------
    phis : tuple[float, ...]
    hand_blockers : tuple[str, ...]
        When no direction clears the hand's footprint: the objects in its way along the
        direction with the fewest of them (nearest the planned one). Empty otherwise.
    slides : tuple[Slide | None, ...]
        Per direction, the slide-and-pull it is the first leg of, or ``None`` for a straight
        pull-out (empty: all straight).
    """

    phis: tuple[float, ...]
    hand_blockers: tuple[str, ...] = ()
    slides: tuple[Slide | None, ...] = ()

    def slide(self, k: int) -> Slide | None:
        return self.slides[k] if self.slides else None


def directions(scene: Scene, layout: Layout, decision: Decision, hand: HandModel, *,
               step_deg: float = 5.0, max_directions: int = 8, max_blocked: int = 3
               ) -> Directions:
    """World directions (rad) to try for ``decision``, and the hand's blockers if none is clear.

    Candidates lie on a 1 deg grid over the search cone, minus the directions the side walls
    close, plus the planned direction itself. Directions where the real hand's footprint
    (``hand``) meets no other object come first, those inside the task layer's free interval
    before the others, nearest the planned direction first, at least ``step_deg`` apart, at
    most ``max_directions`` (``max_blocked`` when no direction is clear). With a hand that
    slides, the free slide-and-pulls (:mod:`tamp.task.slide`, the shortest per direction) join
    the footprint-clear ones after the straight ones; a planned slide comes first.
    """
    i = layout.index(decision.object)
    phi0 = float(layout.phi0[i])
    planned = math.radians(decision.theta_deg)
    cone_deg = hand.half_angle_deg(scene.robot.approach_half_angle_deg)
    half = math.radians(cone_deg)
    free = [(math.radians(lo), math.radians(hi)) for lo, hi in decision.free_deg]
    grid_thetas = cone_offsets(cone_deg).tolist()
    grid_phis = wrap(phi0 + np.array(grid_thetas))
    open_ = leaves_between_walls(scene, decision.object, grid_phis, DISC)  # the object's corridor
    if hand.arm_reach is not None:
        obj = scene.object(decision.object)
        open_ &= hand.arm_reach.reaches(obj.x, obj.y, grid_phis, obj.radius)
    keys, phis = [], []
    for theta, phi, is_open in zip(grid_thetas, grid_phis.tolist(), open_.tolist(), strict=True):
        if is_open:
            inside = any(lo <= theta <= hi for lo, hi in free)
            keys.append((not inside, abs(theta - planned), theta))
            phis.append(phi)
    if abs(planned) <= half + 1e-9 and decision.slide is None and _reached(
            scene, decision.object, hand, phi0 + planned):
        keys.append((False, 0.0, planned))
        phis.append(float(wrap(phi0 + planned)))
    # key: (hits, rank, distance from the planned direction, theta); rank 0 inside the free
    # interval (or the planned slide), 1 outside it, 2 another slide
    grid: list[tuple[tuple, float, tuple[str, ...], Slide | None]] = [
        ((len(hits), int(outside), gap, theta), phi, hits, None)
        for (outside, gap, theta), phi, hits
        in zip(keys, phis, hand_hits_along(scene, decision.object, phis, hand),
               strict=True)]
    grid += [((0, 0 if slide == decision.slide else 2, abs(theta - planned), theta), phi, (),
              slide) for theta, phi, slide in _free_slides(scene, layout, i, hand)]
    grid.sort(key=lambda g: g[0])
    if not grid:
        return Directions(())
    step = math.radians(step_deg)
    chosen: list[tuple[float, float, Slide | None]] = []
    for key, phi, hits, slide in grid:
        if hits and not grid[0][2] and chosen:
            break
        theta = key[3]
        if all(abs(theta - t) >= step - 1e-9 for t, _, _ in chosen):
            chosen.append((theta, phi, slide))
        if len(chosen) >= max_directions:
            break
    blockers = grid[0][2]
    if blockers:
        chosen = chosen[:max_blocked]
    slides = tuple(slide for _, _, slide in chosen)
    return Directions(tuple(phi for _, phi, _ in chosen), blockers,
                      slides if any(slides) else ())


def _reached(scene: Scene, object_id: str, hand: HandModel, phi: float) -> bool:
    """Whether the arm reaches ``object_id``'s pull-out along ``phi`` (yes without a model)."""
    if hand.arm_reach is None:
        return True
    obj = scene.object(object_id)
    return bool(hand.arm_reach.reaches(obj.x, obj.y, phi, obj.radius))


def _free_slides(scene: Scene, layout: Layout, i: int, hand: HandModel
                 ) -> list[tuple[float, float, Slide]]:
    """(theta, phi, slide) of object i's free slide-and-pulls for ``hand``, the shortest per
    direction (none if it does not slide). The slides are the hand's, whatever hand the plan
    was made for (``layout`` may be the paper's disc)."""
    if not hand.slide:
        return []
    layout = layout.for_hand(scene, hand)
    table = layout.slide_table(i)
    if table.empty:
        return []
    out, seen = [], set()
    for k in np.flatnonzero(table.free(layout.all_present())).tolist():
        phi = float(table.phis[k])
        theta = round(float(wrap(phi - layout.phi0[i])), 9)
        if theta not in seen:
            seen.add(theta)
            out.append((theta, float(wrap(phi)), table.slides[k]))
    return out
