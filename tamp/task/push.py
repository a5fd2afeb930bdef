"""Pushes: an object slid straight along the shelf floor by one finger (pure geometry).

Objects that touch, or stand a few millimetres apart, leave no room for the fingers beside
them, so no grasp parts them. A push can. The hand holds one finger open and pointing down,
the others closed, and comes in like a grasp, along -u (u = (cos phi, sin phi) is the
pull-out direction of that grasp, inside the search cone and between the side walls); the
finger meets the object's front on the push line through its centre and moves on by
``distance`` into the shelf. The hand goes low, the finger's tip just above the floor, or,
where an object stands in the hand body's way, over the objects. A push through the centre
of an upright object translates it; this is the planar quasi-static prediction
:func:`predict` makes:

- the pushed object ends ``distance`` further along -u;
- an object it meets on the way joins the push when the contact is nearly head-on (its centre
  within :attr:`PushOptions.group_cone_deg` of the push line); it moves on by what is left of
  the distance, and may push others in turn. An oblique contact would turn the pushed object
  aside, which the straight prediction cannot tell: such a push is not offered;
- a pushed object must move away from every neighbour it touches (within
  :attr:`PushOptions.touch_gap`) by at least :attr:`PushOptions.part_deg`: sliding along a
  touching neighbour drags it, and the friction tips them;
- every pushed object must end clear of the walls and of every object not pushed; the
  pusher's strip (:attr:`PushOptions.pusher_half_width` to either side of its axis) must meet
  no object but the pushed ones from the front of the shelf to where it stops, nor the hand
  body's wider strip up to :attr:`PushOptions.palm_setback` short of that.

The prediction is only a proposal: the executor rolls every push out in physics before it
runs and rejects those that end elsewhere (docs/design.md, "Pushes").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

import numpy as np

from tamp.scene import Scene, SceneObject
from tamp.task.angles import SEARCH_CONE_DEG, bearing_to_base, cone_offsets, wrap

__all__ = ["JACO_PUSHER", "Push", "PushOptions", "Pusher", "axis_between_walls",
           "candidate_pushes", "carried", "cone_candidates", "predict", "strip_clear",
           "strip_objects"]


@dataclass(frozen=True)
class Pusher:
    """The pusher's sizes where it meets the objects (m, the collision margin included).

    Attributes
    ----------
    half_width : float
        The finger held open and pointing down, to its wider side of the hand axis.
    palm_half_width : float
        The hand body behind the finger, from the hand axis.
    palm_setback : float
        How far the hand body's front stays behind the finger's tip along the push.
    """

    half_width: float
    palm_half_width: float
    palm_setback: float


#: The JACO's pusher, the source of :class:`PushOptions`' defaults: its thumb 15.8 mm to its
#: wider side plus the 3 mm margin (18.8 mm, rounded up), its palm 50.1 mm plus 3 mm, the palm's
#: front 58.2 mm behind the thumb's tip less the margin (55.2 mm, rounded down). Measured on the
#: URDF by :func:`tamp.robots.hand.pusher_sizes`, which a test holds these within 0.5 mm of,
#: never narrower nor with a longer setback.
JACO_PUSHER = Pusher(half_width=0.019, palm_half_width=0.0531, palm_setback=0.055)


@dataclass(frozen=True)
class PushOptions:
    """The push's geometry and the candidates searched (lengths in metres).

    Attributes
    ----------
    pusher_half_width : float
        Half-width of the pusher where it meets the objects, the collision margin included:
        one finger held open and pointing down, its tip just above the floor (default the
        JACO's, :data:`JACO_PUSHER`).
    palm_half_width : float
        Half-width of the hand body behind the finger (:data:`JACO_PUSHER`).
    palm_setback : float
        How far the hand body's front stays behind the finger's tip along the push
        (:data:`JACO_PUSHER`): the body passes no nearer the pushed object, so the
        neighbours beside it are safe from the body for pushes shorter than that.
    palm_clearance_height : float
        Where an object stands in the hand body's strip, the hand is carried over the objects
        instead (its finger then meets the pushed object higher up, which tips more of them):
        only objects up to this height (m) pass under it.
    distances : tuple of float
        Push distances tried.
    direction_step_deg : float
        Spacing of the push directions tried over the search cone (deg).
    half_angle_deg : float
        Half-angle of that cone around the direction to the robot base (deg).
    group_cone_deg : float
        A contact counts as head-on when the met object's centre lies within this angle of
        the push line, seen from the pushing object's centre at contact (deg).
    clearance : float
        Gap a pushed object keeps from the walls and from objects not pushed at its end.
    max_group : int
        Most objects one push may move.
    touch_gap : float
        Neighbours nearer than this count as touching (m).
    part_deg : float
        Least angle between the push and the tangent of a touching neighbour (deg): the gap
        must open.
    """

    pusher_half_width: float = JACO_PUSHER.half_width
    palm_half_width: float = JACO_PUSHER.palm_half_width
    palm_setback: float = JACO_PUSHER.palm_setback
    palm_clearance_height: float = 0.125
    distances: tuple[float, ...] = (0.03, 0.045, 0.06, 0.09)
    direction_step_deg: float = 10.0
    half_angle_deg: float = SEARCH_CONE_DEG
    group_cone_deg: float = 20.0
    clearance: float = 0.005
    max_group: int = 3
    touch_gap: float = 0.004
    part_deg: float = 15.0

    def __post_init__(self) -> None:
        if self.pusher_half_width <= 0.0 or not self.distances or min(self.distances) <= 0.0:
            raise ValueError("pusher_half_width and the distances must be positive")
        if not 0.0 < self.direction_step_deg <= 90.0:
            raise ValueError("direction_step_deg must be in (0, 90]")
        if not 0.0 <= self.half_angle_deg < 90.0:
            raise ValueError("half_angle_deg must be in [0, 90)")
        if self.max_group < 1:
            raise ValueError("max_group must be at least 1")


@dataclass(frozen=True)
class Push:
    """One push and the planar prediction of where it leaves the objects.

    Attributes
    ----------
    object : str
        The object the hand pushes.
    phi : float
        World direction the hand leaves by (rad): it pushes along ``phi + pi``.
    distance : float
        How far the hand moves after meeting the object (m).
    moved : tuple of (str, float, float)
        Every pushed object (the one the hand meets first) and its predicted world x, y (m).
    over : bool
        The hand body is carried over the objects (an object stands in its strip); False:
        it goes low, the finger's tip just above the floor.
    """

    object: str
    phi: float
    distance: float
    moved: tuple[tuple[str, float, float], ...]
    over: bool = False

    @property
    def pushed(self) -> tuple[str, ...]:
        return tuple(name for name, _, _ in self.moved)

    @property
    def phi_deg(self) -> float:
        return math.degrees(self.phi) % 360.0

    @property
    def high(self) -> bool:
        """The finger meets the object high up (the hand carried over), which tips most."""
        return self.over

    def apply(self, scene: Scene) -> Scene:
        """The scene with the pushed objects where the prediction puts them."""
        at = {name: (x, y) for name, x, y in self.moved}
        return replace(scene, objects=tuple(o.moved(*at[o.id]) if o.id in at else o
                                            for o in scene.objects))


def _first_contact(p: np.ndarray, w: np.ndarray, q: np.ndarray, reach: float) -> float | None:
    """Travel s >= 0 along w at which a disc at p meets a disc at q (centres ``reach``
    apart at contact), or None when it passes by."""
    delta = q - p
    along = float(delta @ w)
    side2 = float(delta @ delta) - along * along
    if side2 >= reach * reach or along <= 0.0:
        return None
    return max(0.0, along - math.sqrt(reach * reach - side2))


def strip_objects(scene: Scene, start: np.ndarray, w: np.ndarray, end_along: float,
                  half_width: float) -> list[SceneObject]:
    """The objects that meet the strip of ``half_width`` around the line through ``start``
    along -w (to the front), up to ``end_along`` along w."""
    out = []
    for o in scene.objects:
        delta = np.array([o.x, o.y]) - start
        along = float(delta @ w)
        side = abs(float(delta[0] * w[1] - delta[1] * w[0]))
        if side < half_width + o.radius and along - o.radius < end_along:
            out.append(o)
    return out


def strip_clear(scene: Scene, start: np.ndarray, w: np.ndarray, end_along: float,
                half_width: float, skip: set[str]) -> bool:
    """Whether that strip (:func:`strip_objects`) misses every object outside ``skip``."""
    return all(o.id in skip for o in strip_objects(scene, start, w, end_along, half_width))


def _inside(scene: Scene, x: float, y: float, radius: float, clearance: float) -> bool:
    s = scene.shelf
    keep = radius + clearance
    return keep <= x <= s.width - keep and keep <= y <= s.depth - keep


def axis_between_walls(scene: Scene, deepest: np.ndarray, u: np.ndarray,
                       half_width: float) -> bool:
    """The hand's axis, from its deepest point ``deepest`` out of the shelf along ``u``, keeps
    ``half_width`` from the side walls where it crosses the front and at ``deepest`` (the axis
    is straight, so those are its nearest points)."""
    if u[1] >= 0.0:
        return False  # the arm comes in from the front
    front_x = deepest[0] - deepest[1] * u[0] / u[1]
    width = scene.shelf.width
    return all(half_width <= x <= width - half_width for x in (front_x, float(deepest[0])))


def carried(scene: Scene, object_id: str, w: np.ndarray, distance: float,
            options: PushOptions) -> dict[str, np.ndarray] | None:
    """Where a straight move of ``object_id`` by ``distance`` (m) along the unit vector ``w``
    leaves every object it moves: a push (``w`` = -u, into the shelf) and a pull (``w`` = +u,
    out of it) share this planar prediction.

    Objects met head-on (within :attr:`PushOptions.group_cone_deg`) join and move on by what
    is left of the distance; the moved objects must end inside the walls, clear of the others,
    and part from each touching neighbour (:attr:`PushOptions.part_deg`).

    Returns
    -------
    dict of str to ndarray or None
        Each moved object's predicted world x, y (m), the one moved first first; None when an
        oblique contact, more than :attr:`PushOptions.max_group` objects, a wall, a rub along a
        touching neighbour or an end against another object rules the move out.
    """
    objects = {o.id: o for o in scene.objects}
    cone = math.radians(options.group_cone_deg)
    moved: dict[str, np.ndarray] = {}
    queue: list[tuple[SceneObject, float]] = [(objects[object_id], distance)]
    while queue:
        obj, travel = queue.pop(0)
        if obj.id in moved:
            continue
        p = np.array([obj.x, obj.y])
        moved[obj.id] = p + w * travel
        if len(moved) > options.max_group:
            return None
        for other in scene.objects:
            if other.id in moved:
                continue
            q = np.array([other.x, other.y])
            s = _first_contact(p, w, q, obj.radius + other.radius)
            if s is None or s >= travel:
                continue
            normal = q - (p + w * s)
            if math.acos(np.clip(normal @ w / np.linalg.norm(normal), -1.0, 1.0)) > cone:
                return None
            queue.append((other, travel - s))
    part = math.sin(math.radians(options.part_deg))
    for name, (x, y) in moved.items():
        obj = objects[name]
        if not _inside(scene, x, y, obj.radius, options.clearance):
            return None
        for other in scene.objects:
            if other.id in moved:
                continue
            delta = np.array([other.x - obj.x, other.y - obj.y])
            apart = float(np.linalg.norm(delta))
            touching = apart - other.radius - obj.radius < options.touch_gap
            if touching and float(delta @ w) > -part * apart:
                return None  # it would slide along a touching neighbour
            if math.hypot(other.x - x, other.y - y) - other.radius - obj.radius \
                    < options.clearance:
                return None  # it would end against one
    return moved


def predict(scene: Scene, object_id: str, phi: float, distance: float,
            options: PushOptions | None = None) -> Push | None:
    """The planar prediction of pushing ``object_id`` along ``phi + pi`` by ``distance`` (m).

    Returns
    -------
    Push or None
        None when the prediction does not vouch for the push: the pusher's strip meets an
        object not pushed or a side wall, a contact on the way is oblique, more than
        :attr:`PushOptions.max_group` objects would move, or a pushed object would end
        against a wall or another object.
    """
    options = options or PushOptions()
    w = -np.array([math.cos(phi), math.sin(phi)])
    first = scene.object(object_id)
    moved = carried(scene, object_id, w, distance, options)
    if moved is None:
        return None
    start = np.array([first.x, first.y]) - w * first.radius
    if not axis_between_walls(scene, start + w * distance, -w, options.pusher_half_width):
        return None
    if not strip_clear(scene, start, w, distance, options.pusher_half_width, set(moved)):
        return None
    over = not strip_clear(scene, start, w, distance - options.palm_setback,
                           options.palm_half_width, set(moved))
    low = {o.id for o in scene.objects if o.height <= options.palm_clearance_height}
    if over and not strip_clear(scene, start, w, distance, options.palm_half_width,
                                low | set(moved)):
        return None
    return Push(object_id, float(wrap(phi)), float(distance),
                tuple((name, float(x), float(y)) for name, (x, y) in moved.items()), over)


def cone_candidates(scene: Scene, predict_one: Callable[[str, float, float], Push | None],
                    options: PushOptions, objects: Iterable[str] | None = None) -> list[Push]:
    """Every move ``predict_one(object, phi, distance)`` vouches for over the directions of
    the cone x each object (of ``objects``, default all) x :attr:`PushOptions.distances`, the
    directions nearest the one to the base first (pushes and pulls search alike)."""
    offsets = cone_offsets(options.half_angle_deg, options.direction_step_deg).tolist()
    out = []
    chosen = [scene.object(i) for i in (scene.ids if objects is None else objects)]
    for offset in offsets:
        for obj in chosen:
            phi0 = bearing_to_base(obj.x, obj.y, scene.robot.base)
            for distance in options.distances:
                move = predict_one(obj.id, phi0 + offset, distance)
                if move is not None:
                    out.append(move)
    return out


def candidate_pushes(scene: Scene, options: PushOptions | None = None,
                     objects: Iterable[str] | None = None) -> list[Push]:
    """Every push the prediction vouches for: the directions of the cone x each object (of
    ``objects``, default all) x the distances, the directions nearest the one to the base
    first."""
    options = options or PushOptions()
    return cone_candidates(
        scene, lambda name, phi, distance: predict(scene, name, phi, distance, options),
        options, objects)
