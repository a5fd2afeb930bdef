"""The robot description the motion layer needs beyond its URDF: limits, named poses, hand frames.

A :class:`RobotConfig` is an immutable value read from a ``robot.json`` (:meth:`from_json`) or
built in code (the registry does so for pybullet_data's Panda). Sequences are stored as tuples
so the value is hashable and safely shared; the ``*_array`` properties give numpy copies.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.limits import MAX_MOUNT_M

__all__ = ["DEFAULT_MOUNT_HEIGHT", "FINGER_FIT_KINDS", "FINGER_STATES", "FingerFit",
           "RobotConfig", "RobotConfigError", "RobotMount"]

#: Named finger states, each a field ``finger_<state>`` of :class:`RobotConfig`.
FINGER_STATES: tuple[str, ...] = ("open", "preshape", "closed")

#: How a hand pushes (:attr:`RobotConfig.pusher`); ``None``: it does not.
PUSHERS: tuple[str | None, ...] = ("thumb", None)

#: How a hand opens to fit an object (:class:`FingerFit`).
FINGER_FIT_KINDS: tuple[str, ...] = ("proximal_angle", "width")

_AXIS_TOLERANCE = 1e-6

#: Base-plate height below the shelf floor (m) of a robot whose config names none: the
#: JACO's, chosen by the reachability map (docs/design.md, "Mount").
DEFAULT_MOUNT_HEIGHT = -0.45


class RobotConfigError(ValueError):
    """A robot description is malformed or inconsistent."""


def _floats(values: Any, field: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise RobotConfigError(f"{field}: expected a list of numbers, got {values!r}") from exc
    if not all(math.isfinite(v) for v in out):
        raise RobotConfigError(f"{field}: every value must be finite, got {out}")
    return out


def _names(values: Any, field: str) -> tuple[str, ...]:
    if isinstance(values, str) or not all(isinstance(v, str) and v for v in values):
        raise RobotConfigError(f"{field}: expected a list of non-empty names, got {values!r}")
    out = tuple(values)
    if len(set(out)) != len(out):
        raise RobotConfigError(f"{field}: names must be unique, got {out}")
    return out


def _entry(data: Any, name: str, keys: set[str]) -> dict[str, Any]:
    """A ``robot.json`` entry that must be an object of ``keys``: its items, ``_`` comments
    left out."""
    if not isinstance(data, dict):
        raise RobotConfigError(f"{name}: expected an object, got {data!r}")
    data = {k: v for k, v in data.items() if not k.startswith("_")}
    unknown = sorted(set(data) - keys)
    if unknown:
        raise RobotConfigError(f"{name}: unknown keys {unknown}")
    return data


def _readonly(values: tuple[float, ...]) -> NDArray[np.float64]:
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class RobotMount:
    """Where the robot's base plate stands, relative to the shelf floor.

    Attributes
    ----------
    height : float
        z of the bottom of the base plate (m); the shelf floor is z = 0, so a negative height
        puts the robot on a support below the shelf floor.
    yaw_deg : float
        Rotation of the base about the vertical (deg). The JACO's joint 1 turns a full circle
        either way, so yaw only moves where the home pose points: at 0 the home hand sits to
        the robot's right and behind it, away from the shelf and the staging table.
    """

    height: float = DEFAULT_MOUNT_HEIGHT
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("height", "yaw_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                    value):
                raise RobotConfigError(f"mount.{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if abs(self.height) > MAX_MOUNT_M:
            raise RobotConfigError(f"mount.height must be within {MAX_MOUNT_M:g} m of the "
                                   f"shelf floor, got {self.height:g}")

    @classmethod
    def from_dict(cls, data: Any) -> RobotMount:
        """Read the ``mount`` entry of a ``robot.json`` (``_`` keys are comments)."""
        return cls(**_entry(data, "mount", {"height", "yaw_deg"}))


@dataclass(frozen=True)
class FingerFit:
    """How the hand opens to fit each object (:func:`tamp.robots.hand.fitted_opening`).

    Attributes
    ----------
    kind : {"proximal_angle", "width"}
        ``proximal_angle``: the joints in ``joints`` turn together between the preshape (the
        widest allowed) and the closed state, the other finger joints stay as the preshape has
        them. ``width``: a parallel gripper whose finger joints slide apart, the gripper width
        at most ``max_width``.
    clearance : float
        Default clearance (m) between the object's surface and each finger's inner surface.
    joints : tuple of str
        ``proximal_angle``: the finger joints that turn.
    max_width : float
        ``width``: the widest opening (m) between the fingers.
    """

    kind: str
    clearance: float
    joints: tuple[str, ...] = ()
    max_width: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FINGER_FIT_KINDS:
            raise RobotConfigError(f"finger_fit kind must be one of {FINGER_FIT_KINDS}, "
                                   f"got {self.kind!r}")
        object.__setattr__(self, "clearance", float(self.clearance))
        object.__setattr__(self, "max_width", float(self.max_width))
        if not (math.isfinite(self.clearance) and self.clearance >= 0.0):
            raise RobotConfigError(f"finger_fit clearance must be >= 0, got {self.clearance}")
        if self.kind == "proximal_angle":
            object.__setattr__(self, "joints", _names(self.joints, "finger_fit joints"))
            if not self.joints:
                raise RobotConfigError("a proximal_angle finger_fit names its joints")
        elif not (math.isfinite(self.max_width) and self.max_width > 0.0):
            raise RobotConfigError(f"a width finger_fit needs max_width > 0, got "
                                   f"{self.max_width}")

    @classmethod
    def from_dict(cls, data: Any) -> FingerFit:
        """Read the ``finger_fit`` entry of a ``robot.json`` (``_`` keys are comments)."""
        mapping = {"kind": "kind", "clearance": "clearance", "joints": "joints",
                   "max": "max_width"}
        data = _entry(data, "finger_fit", set(mapping))
        if "kind" not in data or "clearance" not in data:
            raise RobotConfigError("finger_fit needs kind and clearance")
        return cls(**{mapping[k]: v for k, v in data.items()})


@dataclass(frozen=True)
class RobotConfig:
    """An arm with a hand: joint names and limits, named configurations, hand frames.

    Attributes
    ----------
    name : str
        Registry name, e.g. ``"jaco6"``.
    urdf_path : Path
        Absolute path of the URDF.
    arm_joint_names : tuple of str
        The arm's actuated joints, base to hand.
    lower_limits, upper_limits : tuple of float
        Arm joint position limits (rad), as in the URDF.
    max_velocity : tuple of float
        Arm joint speed limits (rad/s).
    max_acceleration : tuple of float
        Arm joint acceleration limits (rad/s^2) for time parameterisation.
    home : tuple of float
        Home configuration (rad), inside the limits.
    end_effector_link : str
        URDF link of the tool point.
    grasp_frame_link : str
        URDF link where a grasped cylinder's axis sits.
    finger_joint_names : tuple of str
        Every finger joint; each must be driven (pybullet ignores ``<mimic>``).
    finger_open, finger_preshape, finger_closed : tuple of float
        Finger joint positions (rad, or m for prismatic fingers), one per finger joint: fully
        open, pre-shaped for the approach to a 7.5 cm cylinder, and closed (beyond contact with a
        6-7.5 cm cylinder, so a position-controlled close squeezes it).
    base_height_offset : float
        Height (m) of the URDF base frame above the surface the robot is mounted on.
    hand_axis_in_grasp_frame : tuple of float
        Unit vector, in the grasp frame, from the palm out through the fingers (the approach
        direction of a side grasp).
    cylinder_axis_in_grasp_frame : tuple of float
        Unit vector, in the grasp frame, along which a grasped cylinder's axis lies; orthogonal
        to the hand axis. A side grasp of an upright cylinder makes it vertical.
    description : str
        Free text: where the model comes from.
    finger_fit : FingerFit | None
        How the hand opens to fit each object; None: it always travels at the preshape.
    mount : RobotMount
        Where the robot stands relative to the shelf floor unless a scene says otherwise
        (``robot.mount_height``); chosen per robot by ``scripts/reachability_map.py``.
    pusher : str | None
        How the hand pushes and pulls: ``"thumb"`` (the hand rolled a quarter turn, the first
        finger open and pointing down, the others closed: :mod:`tamp.executor.push`), or
        ``None``: it does not, and an episode only grasps.
    max_cartesian_speed : float | None
        The maker's published maximum speed of the tool (m/s): the robot-time bound runs
        Cartesian moves at it (:mod:`tamp.motion.bound`), and the arm's own lines never go
        faster (``MotionSettings.clear_speed``); ``None``: not known, and the bound runs
        Cartesian moves at their planned speed.
    staging_bearing_deg : float
        Where the staging table stands, seen from the base (deg, world frame, counter-clockwise
        from +x, a multiple of 90; the shelf is at +y): 270 behind the robot (the JACO), 0 to
        its right (the Panda, whose first joint cannot turn to face behind it).
    """

    name: str
    urdf_path: Path
    arm_joint_names: tuple[str, ...]
    lower_limits: tuple[float, ...]
    upper_limits: tuple[float, ...]
    max_velocity: tuple[float, ...]
    max_acceleration: tuple[float, ...]
    home: tuple[float, ...]
    end_effector_link: str
    grasp_frame_link: str
    finger_joint_names: tuple[str, ...]
    finger_open: tuple[float, ...]
    finger_preshape: tuple[float, ...]
    finger_closed: tuple[float, ...]
    base_height_offset: float = 0.0
    hand_axis_in_grasp_frame: tuple[float, float, float] = (0.0, 0.0, 1.0)
    cylinder_axis_in_grasp_frame: tuple[float, float, float] = (0.0, 1.0, 0.0)
    description: str = ""
    finger_fit: FingerFit | None = None
    mount: RobotMount = RobotMount()
    pusher: str | None = "thumb"
    max_cartesian_speed: float | None = None
    staging_bearing_deg: float = 270.0

    def __post_init__(self) -> None:
        if not self.name:
            raise RobotConfigError("name must not be empty")
        if not Path(self.urdf_path).is_absolute():
            raise RobotConfigError(f"{self.name}: urdf_path must be absolute, got {self.urdf_path}")
        object.__setattr__(self, "urdf_path", Path(self.urdf_path))
        arm = _names(self.arm_joint_names, "arm_joint_names")
        fingers = _names(self.finger_joint_names, "finger_joint_names")
        object.__setattr__(self, "arm_joint_names", arm)
        object.__setattr__(self, "finger_joint_names", fingers)
        if set(arm) & set(fingers):
            raise RobotConfigError(f"{self.name}: a joint is both an arm and a finger joint")
        for field, size in (
            ("lower_limits", len(arm)),
            ("upper_limits", len(arm)),
            ("max_velocity", len(arm)),
            ("max_acceleration", len(arm)),
            ("home", len(arm)),
            ("finger_open", len(fingers)),
            ("finger_preshape", len(fingers)),
            ("finger_closed", len(fingers)),
            ("hand_axis_in_grasp_frame", 3),
            ("cylinder_axis_in_grasp_frame", 3),
        ):
            values = _floats(getattr(self, field), field)
            if len(values) != size:
                raise RobotConfigError(
                    f"{self.name}: {field} has {len(values)} values, expected {size}"
                )
            object.__setattr__(self, field, values)
        object.__setattr__(self, "base_height_offset", float(self.base_height_offset))
        self._check_values()
        speed = self.max_cartesian_speed
        if speed is not None and not (isinstance(speed, int | float) and math.isfinite(speed)
                                      and speed > 0.0):
            raise RobotConfigError(f"{self.name}: max_cartesian_speed must be a positive number "
                                   f"(m/s) or null, got {speed!r}")
        bearing = self.staging_bearing_deg
        if not (isinstance(bearing, int | float) and math.isfinite(bearing)
                and bearing % 90.0 == 0.0):
            raise RobotConfigError(f"{self.name}: staging_bearing_deg must be a multiple of 90, "
                                   f"got {bearing!r}")
        object.__setattr__(self, "staging_bearing_deg", float(bearing) % 360.0)
        if self.pusher not in PUSHERS:
            raise RobotConfigError(f"{self.name}: pusher must be one of {PUSHERS}, got "
                                   f"{self.pusher!r}")
        fit = self.finger_fit
        if fit is not None and not set(fit.joints) <= set(fingers):
            raise RobotConfigError(f"{self.name}: finger_fit joints {fit.joints} are not all "
                                   "finger joints")

    def _check_values(self) -> None:
        lower, upper = self.lower_limits_array, self.upper_limits_array
        if np.any(lower >= upper):
            raise RobotConfigError(f"{self.name}: every lower limit must be below its upper limit")
        if np.any(self.max_velocity_array <= 0) or np.any(self.max_acceleration_array <= 0):
            raise RobotConfigError(f"{self.name}: velocity and acceleration limits must be > 0")
        if not self.within_limits(self.home):
            raise RobotConfigError(
                f"{self.name}: home {self.home} is outside the joint limits; wrap it first"
            )
        hand, cylinder = self.hand_axis, self.cylinder_axis
        for label, axis in (("hand", hand), ("cylinder", cylinder)):
            if abs(np.linalg.norm(axis) - 1.0) > _AXIS_TOLERANCE:
                raise RobotConfigError(f"{self.name}: the {label} axis must be a unit vector")
        if abs(float(hand @ cylinder)) > _AXIS_TOLERANCE:
            raise RobotConfigError(f"{self.name}: hand and cylinder axes must be orthogonal")

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def from_json(cls, path: str | Path) -> RobotConfig:
        """Read a ``robot.json``.

        Parameters
        ----------
        path : str or Path
            The JSON file. Its ``urdf`` entry is resolved relative to the file's folder. Keys
            beginning with ``_`` are comments and ignored.

        Returns
        -------
        RobotConfig

        Raises
        ------
        RobotConfigError
            On a missing or unknown key, a malformed value, or a URDF that does not exist.
        FileNotFoundError
            If ``path`` does not exist.
        """
        path = Path(path).resolve()
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise RobotConfigError(f"{path}: not valid JSON: {exc}") from exc
        if not isinstance(raw, dict):
            raise RobotConfigError(f"{path}: the top level must be an object")
        data = {k: v for k, v in raw.items() if not k.startswith("_")}
        mapping = {
            "name": "name",
            "urdf": "urdf_path",
            "arm_joints": "arm_joint_names",
            "lower_limits": "lower_limits",
            "upper_limits": "upper_limits",
            "max_velocity": "max_velocity",
            "max_acceleration": "max_acceleration",
            "home": "home",
            "end_effector_link": "end_effector_link",
            "grasp_frame_link": "grasp_frame_link",
            "finger_joints": "finger_joint_names",
            "finger_open": "finger_open",
            "finger_preshape": "finger_preshape",
            "finger_closed": "finger_closed",
            "base_height_offset": "base_height_offset",
            "hand_axis_in_grasp_frame": "hand_axis_in_grasp_frame",
            "cylinder_axis_in_grasp_frame": "cylinder_axis_in_grasp_frame",
            "description": "description",
            "finger_fit": "finger_fit",
            "mount": "mount",
            "pusher": "pusher",
            "max_cartesian_speed": "max_cartesian_speed",
            "staging_bearing_deg": "staging_bearing_deg",
        }
        optional = {"base_height_offset", "hand_axis_in_grasp_frame",
                    "cylinder_axis_in_grasp_frame", "description", "finger_fit", "mount",
                    "pusher", "max_cartesian_speed", "staging_bearing_deg"}
        unknown = sorted(set(data) - set(mapping))
        if unknown:
            raise RobotConfigError(f"{path}: unknown keys {unknown}")
        missing = sorted(set(mapping) - optional - set(data))
        if missing:
            raise RobotConfigError(f"{path}: missing keys {missing}")
        urdf = (path.parent / str(data["urdf"])).resolve()
        if not urdf.is_file():
            raise RobotConfigError(f"{path}: URDF {urdf} does not exist")
        kwargs = {mapping[key]: value for key, value in data.items()}
        kwargs["urdf_path"] = urdf
        if "finger_fit" in kwargs:
            kwargs["finger_fit"] = FingerFit.from_dict(kwargs["finger_fit"])
        if "mount" in kwargs:
            kwargs["mount"] = RobotMount.from_dict(kwargs["mount"])
        return cls(**kwargs)

    # -- numpy views ----------------------------------------------------------------------------

    @property
    def dof(self) -> int:
        """Number of arm joints."""
        return len(self.arm_joint_names)

    @property
    def lower_limits_array(self) -> NDArray[np.float64]:
        """Lower joint limits (rad), read-only array of shape ``(dof,)``."""
        return _readonly(self.lower_limits)

    @property
    def upper_limits_array(self) -> NDArray[np.float64]:
        """Upper joint limits (rad), read-only array of shape ``(dof,)``."""
        return _readonly(self.upper_limits)

    @property
    def max_velocity_array(self) -> NDArray[np.float64]:
        """Joint speed limits (rad/s), read-only array of shape ``(dof,)``."""
        return _readonly(self.max_velocity)

    @property
    def max_acceleration_array(self) -> NDArray[np.float64]:
        """Joint acceleration limits (rad/s^2), read-only array of shape ``(dof,)``."""
        return _readonly(self.max_acceleration)

    @property
    def home_array(self) -> NDArray[np.float64]:
        """Home configuration (rad), read-only array of shape ``(dof,)``."""
        return _readonly(self.home)

    @property
    def hand_axis(self) -> NDArray[np.float64]:
        """Palm-to-fingers unit vector in the grasp frame, read-only array of shape ``(3,)``."""
        return _readonly(self.hand_axis_in_grasp_frame)

    @property
    def cylinder_axis(self) -> NDArray[np.float64]:
        """Grasped-cylinder axis in the grasp frame, read-only array of shape ``(3,)``."""
        return _readonly(self.cylinder_axis_in_grasp_frame)

    def finger_positions(self, state: str) -> NDArray[np.float64]:
        """Finger joint targets for a named state.

        Parameters
        ----------
        state : {"open", "preshape", "closed"}

        Returns
        -------
        ndarray, shape ``(len(finger_joint_names),)``
            Positions (rad, or m for prismatic fingers), read-only.

        Raises
        ------
        ValueError
            For an unknown state name.
        """
        if state not in FINGER_STATES:
            raise ValueError(f"unknown finger state {state!r}; known: {', '.join(FINGER_STATES)}")
        return _readonly(getattr(self, f"finger_{state}"))

    # -- limits ---------------------------------------------------------------------------------

    def within_limits(self, q: ArrayLike, tolerance: float = 0.0) -> bool:
        """Whether an arm configuration respects the joint limits.

        Parameters
        ----------
        q : array_like, shape ``(dof,)``
            Joint angles (rad).
        tolerance : float
            Slack (rad) allowed beyond each limit.

        Returns
        -------
        bool
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ValueError(f"expected {self.dof} joint angles, got shape {q.shape}")
        lower, upper = self.lower_limits_array, self.upper_limits_array
        return bool(np.all(q >= lower - tolerance) and np.all(q <= upper + tolerance))

    def wrap_into_limits(self, q: ArrayLike) -> NDArray[np.float64]:
        """Shift each angle by whole turns so it lands inside its limits, nearest its midpoint.

        Parameters
        ----------
        q : array_like, shape ``(dof,)``
            Joint angles (rad), e.g. an IK result.

        Returns
        -------
        ndarray, shape ``(dof,)``
            The same physical configuration within the limits.

        Raises
        ------
        ValueError
            If some angle has no whole-turn equivalent inside its limits.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ValueError(f"expected {self.dof} joint angles, got shape {q.shape}")
        lower, upper = self.lower_limits_array, self.upper_limits_array
        turn = 2.0 * np.pi
        middle = 0.5 * (lower + upper)
        # the equivalent nearest the midpoint lies within pi of it, so it is inside the limits
        # whenever any equivalent is
        wrapped = q - turn * np.round((q - middle) / turn)
        bad = (wrapped < lower) | (wrapped > upper)
        if np.any(bad):
            raise ValueError(f"{self.name}: joints {np.flatnonzero(bad).tolist()} of {q.tolist()} "
                             "have no equivalent angle inside their limits")
        return wrapped
