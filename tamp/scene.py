"""The immutable scene value every planner takes as input, and its JSON contract.

A scene is a shelf (an open-front box), a robot base in front of its opening, and the objects
standing on the shelf floor. Units are metres and degrees; the world frame is right-handed with
the shelf floor at z = 0, x running to the robot's right across the opening, y running from the
opening into the shelf and z up. The shelf interior spans x in [0, width] and y in [0, depth].

The contract is documented in docs/design.md ("Scene contract") and the README ("Scene files").
Loading validates every rule and raises :class:`SceneError` with one message that names the
offending object or key.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tamp import limits
from tamp.jsonfile import JsonInputError, parse_json, read_json
from tamp.outputs import write_text
from tamp.overlaps import worst_overlap

SHAPES = ("cylinder", "box", "mesh")
DEFAULT_OBJECT_HEIGHT = 0.12
#: Two footprints closer than this (m) count as touching, not overlapping: generated scenes
#: and perception output put objects exactly side by side.
OVERLAP_TOLERANCE = 1e-9


class SceneError(ValueError):
    """A scene file or value breaks the contract. The message is one line, fit for a user."""


@dataclass(frozen=True)
class Shelf:
    """The shelf interior and its walls.

    Attributes
    ----------
    width, depth, height : float
        Interior extent along x, y and z (m).
    wall_thickness : float
        Thickness of the side walls, back wall, floor and ceiling (m).
    """

    width: float = 0.6
    depth: float = 0.5
    height: float = 0.30
    wall_thickness: float = 0.02


@dataclass(frozen=True)
class RobotSpec:
    """Where the robot stands and the planar model of its hand.

    Attributes
    ----------
    model : str
        Robot name in the robot registry (``jaco6`` by default).
    base : tuple[float, float]
        World position (m) of the base axis on the floor plane; it must be in front of the
        opening (y < 0).
    gripper_radius : float
        Planar disc radius r_g of the hand (m).
    approach_half_angle_deg : float
        Half-angle of the workspace cone around the direction to the base (deg), in (0, 90).
    mount_height : float | None
        z (m) of the bottom of the robot's base plate relative to the shelf floor (negative:
        below it); ``None``: the robot config's mount.
    staging_bearing_deg : float | None
        Where the staging table stands seen from the base (deg, world frame, counter-clockwise
        from +x, a multiple of 90: 270 behind the robot, 0 to its right); ``None``: the robot
        config's (``staging_bearing_deg``).
    """

    base: tuple[float, float] = (0.30, -0.20)
    gripper_radius: float = 0.035
    approach_half_angle_deg: float = 45.0
    model: str = "jaco6"
    mount_height: float | None = None
    staging_bearing_deg: float | None = None


@dataclass(frozen=True)
class SceneObject:
    """One object standing on the shelf floor.

    Attributes
    ----------
    id : str
        Unique name.
    x, y : float
        World position of the footprint centre (m).
    radius : float
        Radius of the footprint's circumscribed circle (m): the task layer's disc model.
    height : float
        Height (m).
    shape : str
        ``cylinder``, ``box`` (with ``half_extents`` and ``yaw_deg``) or ``mesh`` (``mesh``
        file path; ``radius`` may then be computed from it with
        :func:`tamp.meshes.mesh_footprint_radius`).
    half_extents : tuple[float, float, float] | None
        Box half sizes along its own x, y, z (m).
    yaw_deg : float
        Box or mesh rotation about z (deg).
    mesh : str | None
        Mesh file path, relative to the scene file or absolute.
    """

    id: str
    x: float
    y: float
    radius: float
    height: float = DEFAULT_OBJECT_HEIGHT
    shape: str = "cylinder"
    half_extents: tuple[float, float, float] | None = None
    yaw_deg: float = 0.0
    mesh: str | None = None

    def moved(self, x: float, y: float) -> SceneObject:
        """Return this object standing at (x, y) (m)."""
        return replace(self, x=float(x), y=float(y))


@dataclass(frozen=True)
class Scene:
    """A shelf, a robot and the objects; the one input of every planner.

    Construct it with :func:`tamp.scenario.load_scene` (from a file), :meth:`from_json` or
    :meth:`from_dict` (which validate), or directly followed by :meth:`validated`.
    """

    target: str
    objects: tuple[SceneObject, ...]
    robot: RobotSpec = field(default_factory=RobotSpec)
    shelf: Shelf = field(default_factory=Shelf)
    safety_margin: float = 0.002
    name: str = "unnamed"
    #: The folder of the file the scene was loaded from: relative mesh paths resolve against
    #: it. Not part of the value (equality, JSON): the same scene may live anywhere.
    source_dir: Path | None = field(default=None, compare=False, repr=False)

    # ----------------------------------------------------------------- queries
    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(o.id for o in self.objects)

    def object(self, object_id: str) -> SceneObject:
        """Return the object called ``object_id``; raise :class:`KeyError` if absent."""
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(object_id)

    def mesh_path(self, o: SceneObject) -> Path | None:
        """Where ``o``'s mesh file is: absolute, or relative to :attr:`source_dir` (else cwd)."""
        if o.mesh is None:
            return None
        path = Path(o.mesh).expanduser()
        if not path.is_absolute() and self.source_dir is not None:
            path = self.source_dir / path
        return path

    # --------------------------------------------------------------- updates
    def without(self, object_ids: Iterable[str]) -> Scene:
        """Return the scene with these objects taken away (the target may not be)."""
        gone = set(object_ids)
        if self.target in gone:
            raise SceneError(f"cannot remove the target {self.target!r} from the scene")
        return replace(self, objects=tuple(o for o in self.objects if o.id not in gone))

    def with_robot(self, model: str) -> Scene:
        """Return the scene with another robot model (a registry name), validated."""
        return replace(self, robot=replace(self.robot, model=model)).validated()

    def with_objects(self, objects: Iterable[SceneObject]) -> Scene:
        """Return the scene with its objects replaced, validated."""
        return replace(self, objects=tuple(objects)).validated()

    # ------------------------------------------------------------ validation
    def validated(self) -> Scene:
        """Return ``self`` if it obeys the contract; raise :class:`SceneError` otherwise."""
        _validate(self)
        return self

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready dict; :meth:`from_dict` inverts it exactly."""
        objects = []
        for o in self.objects:
            d: dict[str, Any] = {"id": o.id, "shape": o.shape, "x": o.x, "y": o.y,
                                 "radius": o.radius, "height": o.height}
            if o.half_extents is not None:
                d["half_extents"] = list(o.half_extents)
            if o.yaw_deg != 0.0:
                d["yaw_deg"] = o.yaw_deg
            if o.mesh is not None:
                d["mesh"] = o.mesh
            objects.append(d)
        return {
            "name": self.name,
            "shelf": {"width": self.shelf.width, "depth": self.shelf.depth,
                      "height": self.shelf.height, "wall_thickness": self.shelf.wall_thickness},
            "robot": {"model": self.robot.model, "base": list(self.robot.base),
                      "gripper_radius": self.robot.gripper_radius,
                      "approach_half_angle_deg": self.robot.approach_half_angle_deg,
                      **({} if self.robot.mount_height is None
                         else {"mount_height": self.robot.mount_height}),
                      **({} if self.robot.staging_bearing_deg is None
                         else {"staging_bearing_deg": self.robot.staging_bearing_deg})},
            "safety_margin": self.safety_margin,
            "target": self.target,
            "objects": objects,
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent) + ("\n" if indent is not None else "")

    def save(self, path: str | Path) -> None:
        """Write the canonical JSON, whole or not at all (:func:`tamp.outputs.write_text`)."""
        write_text(Path(path), self.to_json())

    @classmethod
    def from_dict(cls, data: Any) -> Scene:
        """Build and validate a scene from parsed JSON; raise :class:`SceneError`."""
        return _parse(data).validated()

    @classmethod
    def from_json(cls, text: str) -> Scene:
        try:
            data = parse_json(text)
        except JsonInputError as exc:
            raise SceneError(str(exc)) from None
        return cls.from_dict(data)


def read_scene_json(path: Path) -> Any:
    """The parsed JSON of a scene or scenario file; :class:`SceneError` naming the file."""
    try:
        return read_json(path)
    except JsonInputError as exc:
        raise SceneError(str(exc)) from None


# ---------------------------------------------------------------- parsing
_TOP_KEYS = {"name", "shelf", "robot", "safety_margin", "target", "objects"}
_SHELF_KEYS = {"width", "depth", "height", "wall_thickness"}
_ROBOT_KEYS = {"model", "base", "gripper_radius", "approach_half_angle_deg", "mount_height",
               "staging_bearing_deg"}
_OBJECT_KEYS = {"id", "shape", "x", "y", "radius", "height", "half_extents", "yaw_deg", "mesh"}


def _mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SceneError(f"{where} must be a JSON object")
    return value


def shown(value: Any, limit: int = 40) -> str:
    """``repr(value)`` cut to ``limit`` characters: messages stay one short line."""
    text = repr(value) if not isinstance(value, list | dict) else type(value).__name__
    return text if len(text) <= limit else text[:limit] + "..."


def text_value(value: Any, where: str, limit: int, *, empty: bool = False) -> str:
    """A printable string of at most ``limit`` characters (ids and names go into one-line
    messages and file contents, so no control characters)."""
    if not isinstance(value, str) or (not value and not empty):
        raise SceneError(f"{where} must be a{'' if empty else ' non-empty'} string")
    if len(value) > limit:
        raise SceneError(f"{where} has {len(value):,} characters (limit {limit})")
    if not value.isprintable():
        raise SceneError(f"{where} {shown(value)} holds control characters")
    return value


def _check_keys(d: Mapping[str, Any], allowed: set[str], required: set[str], where: str) -> None:
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SceneError(f"{where}: unknown key {shown(unknown[0])}")
    missing = sorted(required - set(d))
    if missing:
        raise SceneError(f"{where}: missing required key {missing[0]!r}")


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SceneError(f"{where} must be a number, got {shown(value)}")
    return float(value)  # parse_json bounds literal lengths, so this never overflows


def _numbers(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise SceneError(f"{where} must be a list of {n} numbers")
    return tuple(_number(v, f"{where}[{k}]") for k, v in enumerate(value))


def _parse(data: Any) -> Scene:
    top = _mapping(data, "scene")
    _check_keys(top, _TOP_KEYS, {"target", "objects", "robot", "safety_margin"}, "scene")
    shelf_d = _mapping(top.get("shelf", {}), "shelf")
    _check_keys(shelf_d, _SHELF_KEYS, set(), "shelf")
    shelf = Shelf(**{k: _number(v, f"shelf.{k}") for k, v in shelf_d.items()})
    robot_d = _mapping(top["robot"], "robot")
    _check_keys(robot_d, _ROBOT_KEYS, {"base", "gripper_radius", "approach_half_angle_deg"},
                "robot")
    model = robot_d.get("model", RobotSpec.model)
    if not isinstance(model, str):
        raise SceneError("robot.model must be a string")
    text_value(model, "robot.model", limits.MAX_ID_CHARS)
    robot = RobotSpec(
        model=model,
        base=_numbers(robot_d["base"], 2, "robot.base"),  # type: ignore[arg-type]
        gripper_radius=_number(robot_d["gripper_radius"], "robot.gripper_radius"),
        approach_half_angle_deg=_number(robot_d["approach_half_angle_deg"],
                                        "robot.approach_half_angle_deg"),
        mount_height=(None if robot_d.get("mount_height") is None
                      else _number(robot_d["mount_height"], "robot.mount_height")),
        staging_bearing_deg=(None if robot_d.get("staging_bearing_deg") is None
                             else _number(robot_d["staging_bearing_deg"],
                                          "robot.staging_bearing_deg")),
    )
    target = top["target"]
    if not isinstance(target, str):
        raise SceneError("target must be a string object id")
    text_value(target, "target", limits.MAX_ID_CHARS)
    raw_objects = top["objects"]
    if not isinstance(raw_objects, list):
        raise SceneError("objects must be a list")
    if len(raw_objects) > limits.MAX_OBJECTS:
        raise SceneError(f"{len(raw_objects):,} objects (limit {limits.MAX_OBJECTS:,})")
    objects = tuple(parse_object(o, k) for k, o in enumerate(raw_objects))
    name = top.get("name", Scene.name)
    if not isinstance(name, str):
        raise SceneError("name must be a string")
    text_value(name, "name", limits.MAX_NAME_CHARS, empty=True)
    return Scene(target=target, objects=objects, robot=robot, shelf=shelf,
                 safety_margin=_number(top["safety_margin"], "safety_margin"), name=name)


def parse_object(raw: Any, k: int, where: str | None = None) -> SceneObject:
    """Parse the k-th entry of a scene's ``objects`` list (validated with its scene).

    ``where`` names the entry in messages instead (default ``objects[k]``), e.g.
    ``events[0].appear`` for an object a scenario event brings.
    """
    where = f"objects[{k}]" if where is None else where
    d = _mapping(raw, where)
    _check_keys(d, _OBJECT_KEYS, {"id", "x", "y", "radius"}, where)
    oid = text_value(d["id"], f"{where}.id", limits.MAX_ID_CHARS)
    where = f"object {oid!r}"
    shape = d.get("shape", "cylinder")
    if not isinstance(shape, str):
        raise SceneError(f"{where}: shape must be a string, got {shown(shape)}")
    half_extents = d.get("half_extents")
    if half_extents is not None:
        half_extents = _numbers(half_extents, 3, f"{where}.half_extents")
    mesh = d.get("mesh")
    if isinstance(mesh, str):
        text_value(mesh, f"{where}: mesh", limits.MAX_PATH_CHARS)
    return SceneObject(
        id=oid,
        x=_number(d["x"], f"{where}.x"),
        y=_number(d["y"], f"{where}.y"),
        radius=_number(d["radius"], f"{where}.radius"),
        height=_number(d.get("height", DEFAULT_OBJECT_HEIGHT), f"{where}.height"),
        shape=shape,
        half_extents=half_extents,  # type: ignore[arg-type]
        yaw_deg=_number(d.get("yaw_deg", 0.0), f"{where}.yaw_deg"),
        mesh=mesh,
    )


# ------------------------------------------------------------- validation
def _positive(value: float, where: str) -> None:
    """A size: finite, positive and inside the physical range of :mod:`tamp.limits`."""
    if not math.isfinite(value):
        raise SceneError(f"{where} must be finite, got {value}")
    if value <= 0.0:
        raise SceneError(f"{where} must be positive, got {value}")
    if not limits.MIN_SIZE_M <= value <= limits.MAX_SIZE_M:
        raise SceneError(f"{where} must be between {limits.MIN_SIZE_M:g} m and "
                         f"{limits.MAX_SIZE_M:g} m, got {value:g}")


def _finite(value: float, where: str, bound: float | None = None) -> None:
    if not math.isfinite(value):
        raise SceneError(f"{where} must be finite, got {value}")
    if bound is not None and abs(value) > bound:
        raise SceneError(f"{where} must be between {-bound:g} and {bound:g}, got {value:g}")


def _validate(scene: Scene) -> None:
    shelf, robot = scene.shelf, scene.robot
    for k in ("width", "depth", "height", "wall_thickness"):
        _positive(getattr(shelf, k), f"shelf.{k}")
    _positive(robot.gripper_radius, "robot.gripper_radius")
    _finite(scene.safety_margin, "safety_margin")
    if scene.safety_margin < 0.0:
        raise SceneError(f"safety_margin must not be negative, got {scene.safety_margin}")
    if scene.safety_margin > limits.MAX_MARGIN_M:
        raise SceneError(f"safety_margin must be at most {limits.MAX_MARGIN_M:g} m, got "
                         f"{scene.safety_margin:g}")
    half = robot.approach_half_angle_deg
    if not (math.isfinite(half) and 0.0 < half < 90.0):
        raise SceneError(f"robot.approach_half_angle_deg must be in (0, 90), got {half}")
    if robot.mount_height is not None:
        _finite(robot.mount_height, "robot.mount_height", limits.MAX_MOUNT_M)
    bearing = robot.staging_bearing_deg
    if bearing is not None and not (math.isfinite(bearing) and bearing % 90.0 == 0.0):
        raise SceneError(f"robot.staging_bearing_deg must be a multiple of 90, got {bearing}")
    bx, by = robot.base
    _finite(bx, "robot.base[0]", limits.MAX_COORD_M)
    _finite(by, "robot.base[1]", limits.MAX_COORD_M)
    if by >= 0.0:
        inside = 0.0 <= bx <= shelf.width and by <= shelf.depth
        what = "inside the shelf" if inside else "not in front of the shelf opening"
        raise SceneError(f"robot base ({bx}, {by}) is {what}: it needs y < 0")

    seen: set[str] = set()
    for o in scene.objects:
        where = f"object {o.id!r}"
        if not isinstance(o.id, str):
            raise SceneError(f"object id {shown(o.id)} must be a string")
        if o.id in seen:
            raise SceneError(f"duplicate object id {o.id!r}")
        seen.add(o.id)
        _finite(o.x, f"{where}: x")
        _finite(o.y, f"{where}: y")
        _positive(o.radius, f"{where}: radius")
        _positive(o.height, f"{where}: height")
        _finite(o.yaw_deg, f"{where}: yaw_deg", limits.MAX_YAW_DEG)
        _validate_shape(o, where)
        if (o.x - o.radius < 0.0 or o.x + o.radius > shelf.width
                or o.y - o.radius < 0.0 or o.y + o.radius > shelf.depth):
            raise SceneError(f"{where} at ({o.x}, {o.y}) with radius {o.radius} lies outside "
                             f"the shelf (0..{shelf.width} x 0..{shelf.depth})")
        tall = standing_height(o)
        if tall > shelf.height:
            raise SceneError(f"{where} is {tall:g} m tall, above the shelf ceiling "
                             f"({shelf.height} m)")
    if len(scene.objects) > limits.MAX_OBJECTS:
        raise SceneError(f"{len(scene.objects):,} objects (limit {limits.MAX_OBJECTS:,})")
    if scene.target not in seen:
        raise SceneError(f"unknown target {shown(scene.target)}")
    _check_overlaps(scene.objects)


def standing_height(o: SceneObject) -> float:
    """How tall ``o`` stands (m): a box its own ``2 * half_extents.z`` (the simulator builds
    it so) when that is more than ``height``; otherwise ``height``. A mesh's own height is
    checked against the ceiling with its file (:func:`tamp.meshes.check_meshes`)."""
    if o.shape == "box" and o.half_extents is not None:
        return max(o.height, 2.0 * o.half_extents[2])
    return o.height


def _validate_shape(o: SceneObject, where: str) -> None:
    if not isinstance(o.shape, str) or o.shape not in SHAPES:
        raise SceneError(f"{where}: unknown shape {o.shape!r} (expected one of "
                         f"{', '.join(SHAPES)})")
    if o.mesh is not None and not isinstance(o.mesh, str):
        raise SceneError(f"{where}: mesh must be a file path string")
    if o.mesh is not None and o.shape != "mesh":
        raise SceneError(f"{where}: a {o.shape} has no mesh file (\"mesh\" belongs to shape "
                         "\"mesh\")")
    if o.shape == "mesh" and o.mesh is None:
        raise SceneError(f"{where}: a mesh needs a mesh file path")
    if o.shape == "box" and o.half_extents is None:
        raise SceneError(f"{where}: a box needs half_extents")
    if o.half_extents is not None:
        for axis, h in zip("xyz", o.half_extents, strict=True):
            _positive(h, f"{where}: half_extents.{axis}")
        if o.shape == "box":
            corner = math.hypot(o.half_extents[0], o.half_extents[1])
            if o.radius < corner - OVERLAP_TOLERANCE:
                raise SceneError(f"{where}: radius {o.radius} is smaller than the box footprint's "
                                 f"circumscribed radius {corner:.6f}")


def _check_overlaps(objects: tuple[SceneObject, ...]) -> None:
    """Refuse the deepest overlap of two footprints (linear time: :mod:`tamp.overlaps`)."""
    if len(objects) < 2:
        return
    xy = np.array([(o.x, o.y) for o in objects], dtype=float)
    r = np.array([o.radius for o in objects], dtype=float)
    found = worst_overlap(xy, r, OVERLAP_TOLERANCE)
    if found is not None:
        a, b, depth = found
        raise SceneError(f"objects {objects[a].id!r} and {objects[b].id!r} overlap by "
                         f"{depth * 1000:.1f} mm")
