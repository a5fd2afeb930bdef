"""Pulls: an object dragged straight out towards the shelf's opening (pure geometry).

A push moves an object into the shelf; a pull moves it out. The hand, shaped as the pusher
(rolled, the thumb open and pointing down, :mod:`tamp.task.push`), is carried over the
objects, lowered behind one object into free floor and drags it along +u (u = (cos phi,
sin phi), a pull-out direction of the search cone between the side walls, pointing out of
the shelf) by ``distance``. It parts a touching row from behind, and brings an object from
near the back wall, beyond the arm's reach, into reach.

The prediction is the push's (:func:`tamp.task.push.carried`) run the other way: the object
translates by ``distance`` along +u; an object it meets head-on joins and moves on by what is
left; an oblique contact is not offered; every moved object ends clear of the walls and of
the others and parts from every touching neighbour. What is the pull's own:

- *free floor*: the thumb's footprint behind the object (:attr:`PullOptions.thumb_depth` deep
  beyond the object's back, :attr:`~tamp.task.push.PushOptions.pusher_half_width` to either
  side of the hand axis, the margin included) keeps :attr:`~tamp.task.push.PushOptions.clearance`
  from every other object and from the walls: the thumb is lowered into it from above;
- *over*: the hand body passes above the objects under its strip (from the shelf front to the
  palm's front), its axis :attr:`PullOptions.hand_above` over the tallest of them;
- *no tipping*: the thumb reaches :attr:`PullOptions.thumb_down` below the hand axis, and an
  upright object dragged higher than r / :attr:`PullOptions.floor_friction` above the floor
  tips over; a pull whose thumb tip stays above that height is not offered (the hand is
  already as low as the objects under it allow).

The prediction is only a proposal: the executor rolls every pull out in physics before it
runs (docs/design.md, "Pulls").
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from tamp.scene import Scene, SceneObject
from tamp.task.angles import wrap
from tamp.task.push import (
    Push,
    PushOptions,
    axis_between_walls,
    carried,
    cone_candidates,
    strip_objects,
)

__all__ = ["Pull", "PullOptions", "candidate_pulls", "predict_pull"]


@dataclass(frozen=True)
class PullOptions(PushOptions):
    """The pull's geometry (lengths in metres); the rest is the push's (:class:`PushOptions`).

    Attributes
    ----------
    distances : tuple of float
        Pull distances tried.
    thumb_depth : float
        How deep the thumb's footprint reaches beyond the object's back, along the hand axis
        (the JACO's open thumb below the objects' tops: 56 mm, plus the 3 mm margin, rounded
        up).
    thumb_down : float
        How far the open thumb's tip reaches below the hand axis (the JACO's 107.4 mm,
        rounded down: the tip is never assumed lower than it is).
    hand_above : float
        Height of the hand axis above the objects the hand body passes over (the executor's
        ``HAND_ABOVE``).
    tip_height : float
        Lowest height of the thumb's tip above the floor (the executor's ``TIP_HEIGHT``).
    floor_friction : float
        Friction between object and floor: an object dragged higher than r / this above the
        floor tips.
    """

    distances: tuple[float, ...] = (0.03, 0.06, 0.09, 0.12, 0.15)
    thumb_depth: float = 0.06
    thumb_down: float = 0.107
    hand_above: float = 0.055
    tip_height: float = 0.02
    floor_friction: float = 0.4


@dataclass(frozen=True)
class Pull(Push):
    """One pull and the planar prediction of where it leaves the objects.

    A :class:`~tamp.task.push.Push` in every field, read the other way: the objects move along
    ``phi`` (out of the shelf), not ``phi + pi``, and the hand is always carried over the
    objects (``over``).

    Attributes
    ----------
    hand_height : float
        Height of the hand axis above the floor while it drags (m).
    """

    over: bool = True
    hand_height: float = 0.0

    @property
    def high(self) -> bool:
        # the thumb meets the object's back high up (it leans back towards the palm, about
        # 2 cm below a 12 cm object's top): it ranks with the pushes made from above
        return True

    @property
    def pulled(self) -> tuple[str, ...]:
        return self.pushed


def _rectangle_clear(obj: SceneObject, centre: np.ndarray, a: np.ndarray, s0: float,
                     s1: float, half_width: float, clearance: float) -> bool:
    """Whether ``obj``'s disc keeps ``clearance`` from the rectangle along ``a`` from ``s0``
    to ``s1`` past ``centre``, ``half_width`` to either side."""
    delta = np.array([obj.x, obj.y]) - centre
    s = float(delta @ a)
    t = abs(float(delta[0] * a[1] - delta[1] * a[0]))
    return math.hypot(max(s0 - s, 0.0, s - s1), max(t - half_width, 0.0)) \
        >= obj.radius + clearance


def predict_pull(scene: Scene, object_id: str, phi: float, distance: float,
                 options: PullOptions | None = None) -> Pull | None:
    """The planar prediction of pulling ``object_id`` along ``phi`` by ``distance`` (m).

    Parameters
    ----------
    scene : Scene
    object_id : str
    phi : float
        World direction the objects move along (rad), out of the shelf (sin phi < 0).
    distance : float
        How far the hand drags after its thumb meets the object (m).
    options : PullOptions, optional

    Returns
    -------
    Pull or None
        None when the prediction does not vouch for the pull: no free floor behind the object
        for the thumb, the hand's axis meets a side wall, a contact on the way is oblique, too
        many objects would move, a moved object would end against a wall or another object,
        or the thumb would meet the object high enough to tip it.
    """
    options = options or PullOptions()
    u = np.array([math.cos(phi), math.sin(phi)])
    a = -u  # the hand axis, into the shelf
    obj = scene.object(object_id)
    p = np.array([obj.x, obj.y])
    moved = carried(scene, object_id, u, distance, options)
    if moved is None:
        return None
    # the thumb goes down behind the object, from its back to thumb_depth beyond
    back, deepest = obj.radius, obj.radius + options.thumb_depth
    half = options.pusher_half_width
    if not all(_rectangle_clear(o, p, a, back, deepest, half, options.clearance)
               for o in scene.objects if o.id != object_id):
        return None
    side = np.array([-a[1], a[0]])
    shelf, keep = scene.shelf, options.clearance
    for s in (back, deepest):
        for t in (-half, half):
            x, y = p + a * s + side * t
            if not (keep <= x <= shelf.width - keep and y <= shelf.depth - keep):
                return None  # no floor there: a wall
    if not axis_between_walls(scene, p + a * deepest, u, half):
        return None
    # the hand body, from the palm's front out to the shelf front, passes over these
    palm_front = p + a * (deepest - options.palm_setback)
    under = strip_objects(scene, palm_front, a, 0.0, options.palm_half_width)
    hand_height = max([options.tip_height + options.thumb_down]
                      + [o.height + options.hand_above for o in under])
    if hand_height - options.thumb_down > obj.radius / options.floor_friction:
        return None  # the thumb would meet it too high: it would tip, not slide
    return Pull(object_id, float(wrap(phi)), float(distance),
                tuple((name, float(x), float(y)) for name, (x, y) in moved.items()),
                hand_height=float(hand_height))


def candidate_pulls(scene: Scene, options: PullOptions | None = None,
                    objects: Iterable[str] | None = None) -> list[Pull]:
    """Every pull the prediction vouches for: the directions of the cone x each object (of
    ``objects``, default all) x the distances, the directions nearest the one to the base
    first."""
    options = options or PullOptions()
    return cone_candidates(
        scene, lambda name, phi, distance: predict_pull(scene, name, phi, distance, options),
        options, objects)
