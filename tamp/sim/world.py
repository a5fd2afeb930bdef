"""The simulated shelf world: a pybullet client holding the shelf, the objects and the robot.

A :class:`World` is built from a :class:`~tamp.scene.Scene` and owns one pybullet physics
client (DIRECT by default, GUI on request). Every pybullet call passes that client's id: there
is no global client, so several worlds can live in one process (one per worker, one per test).

Frames
------
The world frame is the scene frame: shelf floor at z = 0, x to the robot's right across the
opening, y into the shelf, z up. An object's frame is its pybullet body frame: the centre of a
cylinder or box (mid-height, on its footprint centre), or a mesh's own origin placed on the
footprint centre with the mesh's lowest point on the floor.

Bodies and names
----------------
- ``shelf.floor``, ``shelf.ceiling``, ``shelf.left``, ``shelf.right``, ``shelf.back``: static
  boxes ``wall_thickness`` thick around the interior, front open. The floor and ceiling span
  the full outer width and depth, so they also close the corners.
- ``staging.table``: a static box whose top is the :class:`StagingArea` surface.
- one dynamic body per object (``mass`` 0.3 kg by default) standing on the floor, named by its
  scene id.
- the robot, fixed-base, at ``scene.robot.base`` on the :class:`RobotMount`.

The mount (a tested design choice)
----------------------------------
:data:`DEFAULT_MOUNT` puts the JACO's base plate :data:`DEFAULT_MOUNT_HEIGHT` = 0.45 m below
the shelf floor, yaw 0: the shoulder (0.2755 m above the plate) is then 0.17 m below the floor.
The arm reaches into the shelf from below, with the elbow outside the opening, so the forearm
enters under the 0.30 m ceiling with a horizontal hand, and a pull-out towards the base (which
stands only 0.2 m in front of the opening) passes the hand above the robot's own shoulder.
With the shoulder at floor height the elbow has to rise into the ceiling for deep grasps.
The reachability map (``scripts/reachability_map.py``) chose the height. It asks for the
grasp the executor's pick plans (the hand opened to fit a lone 7.5 cm cylinder, the pick's
checkers and back-wall steps) over a 2 cm grid of the object area and every 5 deg direction of
the robot hand's 70 deg cone that the side walls leave the hand's corridor: 8005 grasps, 275
of them in the back-left corner (x < 0.25 m, y > 0.40 m). Every 5th grasp, by mount:

============  =========  ======  =================  ==============
height (m)    yaw (deg)  solved  back-left (of 56)  median per grasp
============  =========  ======  =================  ==============
-0.35         0          72.6 %  0.0 %              22 ms
-0.40         0          97.5 %  91.1 %             21 ms
-0.425        0          97.9 %  91.1 %             22 ms
-0.45         0          98.2 %  91.1 %             23 ms
-0.475        0          98.1 %  91.1 %             --
-0.50         0          98.1 %  91.1 %             25 ms
-0.55         0          89.6 %  73.2 %             30 ms
-0.45         90, 180    98.2 %  91.1 %             --
============  =========  ======  =================  ==============

(The machine was shared: times marked -- were inflated by other work.) At -0.35 m no grasp of
the back-left corner is solved, and at -0.55 m the grasps start to fail again. Yaw changes
nothing: joint 1 turns +-2 pi, so a yaw only shifts joint 1 (the same counts, by pose). Between
-0.40 and -0.50 m the misses are the hand's and the task's geometry, not the mount's, and no IK
budget removes them (400 random seeds instead of 40 solve none of the 29 misses of every 5th
grasp): oblique grasps of objects against the back wall that would have to stop short by more
than the side grasp's 30 mm (up to 50 mm) for the fingertips to clear the wall; shallow
pull-outs near the front (40-70 deg off the base bearing) whose retreat, 0.3-0.6 m long, leaves
the hand pointing back at the robot (mostly no IK solution at all; the pick's straight retreat
has since ended once the held object passed its neighbours, docs/design.md "Grasp poses");
and pre-grasps near the
front edge where the forearm meets the floor.

The full map at -0.45 m, yaw 0: 98.30 % (136 misses of 8005; 25 ms median per grasp); the
back-left corner 94.55 % (260 of its 275 grasps: all 257 within the 30 mm stop-short, and 3 of
the 18 beyond it). The misses: 30 oblique grasps (15-25 deg) against the back wall beyond the
30 mm stop-short (all 15 of the back-left corner's), 64 retreats of shallow pull-outs (40-70
deg) from the three front rows, and 42 pre-grasps or grasps within 0.14 m of the front where
the forearm meets the floor or the hand a side wall's front edge. The issue's 99.5 % is not
reached by any mount (docs/design.md, "Mount").
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tamp.core.pose import Pose, pose_matrix, yaw_quaternion
from tamp.meshes import load_mesh
from tamp.overlaps import worst_overlap
from tamp.robots import RobotConfig, get_robot
from tamp.robots.config import DEFAULT_MOUNT_HEIGHT, RobotMount
from tamp.scene import Scene, SceneError, SceneObject
from tamp.sim.quiet import import_pybullet, quiet_c_output
from tamp.sim.snapshot import restore, take

__all__ = [
    "DEFAULT_MOUNT",
    "DEFAULT_MOUNT_HEIGHT",
    "DEFAULT_OBJECT_MASS",
    "ON_FLOOR_TOLERANCE",
    "SHELF_PARTS",
    "STAGING_TABLE",
    "Pose",
    "RobotMount",
    "StagingArea",
    "World",
    "mount_for",
    "staging_bearing",
]

#: Footprints of objects at rest in contact may overlap this much in the solver (m).
CONTACT_OVERLAP = 0.001
_log = logging.getLogger(__name__)

#: Mass of every object body (kg).
DEFAULT_OBJECT_MASS = 0.3
#: Names of the shelf's static parts.
SHELF_PARTS = ("shelf.floor", "shelf.ceiling", "shelf.left", "shelf.right", "shelf.back")
#: Name of the staging table's static body.
STAGING_TABLE = "staging.table"
#: An object counts as standing on the shelf floor when its lowest point is within this (m).
ON_FLOOR_TOLERANCE = 0.005

_SHELF_RGBA = (0.80, 0.72, 0.60, 0.35)
_TABLE_RGBA = (0.55, 0.45, 0.35, 1.0)
_OBJECT_RGBA = (0.85, 0.20, 0.20, 1.0)
_TARGET_RGBA = (0.15, 0.70, 0.25, 1.0)


#: The JACO's mount (:data:`~tamp.robots.config.DEFAULT_MOUNT_HEIGHT`, yaw 0); every robot
#: names its own in its config (:attr:`~tamp.robots.config.RobotConfig.mount`).
DEFAULT_MOUNT = RobotMount()


def mount_for(scene: Scene, robot: RobotConfig | None = None) -> RobotMount:
    """Where ``scene``'s robot stands: its config's mount (``robot``, default the scene's
    model), at the scene's ``robot.mount_height`` where the scene gives one."""
    robot = robot if robot is not None else get_robot(scene.robot.model)
    height = scene.robot.mount_height
    return robot.mount if height is None else replace(robot.mount, height=height)


def staging_bearing(scene: Scene, robot: RobotConfig | None = None) -> float:
    """Where ``scene``'s staging table stands seen from the base (deg): the scene's
    ``robot.staging_bearing_deg``, else the robot config's."""
    robot = robot if robot is not None else get_robot(scene.robot.model)
    bearing = scene.robot.staging_bearing_deg
    return robot.staging_bearing_deg if bearing is None else float(bearing) % 360.0


@dataclass(frozen=True)
class StagingArea:
    """A side table outside the shelf where relocated objects are put down.

    The default stands behind the robot (the shelf is in front of it), its 8 slots 0.56-0.70 m
    from the base axis, its top level with the shelf floor so the same horizontal side grasp
    puts objects down and picks them up there. (A 0.40 m wide table with 6 slots ran out in
    dense N = 10 episodes; the wider one blocks no more retreats of the reachability map,
    every 7th grasp: 13 misses either way.) It stays out of the space the arm sweeps when it
    reaches into the shelf and pulls objects out: tables beside the robot (left, right, in
    front, at the floor height or 0.2 m lower) blocked 6-25 % of the retreats of the
    reachability map, and a counter beside the shelf is hidden behind the side wall; this one
    blocks none (``scripts/reachability_map.py --staging``). Slots sit on a square grid of
    pitch ``pitch`` and are ordered far from the robot base first: an object put down later
    never stands between the base and an earlier one.

    The capacity follows the scene (:meth:`for_objects`, what :meth:`World.build` uses): a
    slot for every object but the target. Beyond 9 objects a third row is added on the
    robot's side (12 slots), then a column on either side (18, then 22 slots on a 1.0 m x
    0.38 m table at N = 20; the far row's outer corners lie beyond :attr:`reach` and are left
    out). Measured with ``scripts/staging_reachability.py --n 20`` (the whole put-down of a
    7.5 cm cylinder from a pick's retreat, two grasps per slot): all 22 slots reached, 43 of
    the 44 put-downs planned (one OMPL transfer timeout). The near row, 0.44 m behind the
    base, stays out of the arm's sweep: the reachability map misses the same 13 of 1046
    grasps with this table as with the default (``--stride 7 --staging 0.30 -0.76 1.0 0.38
    0``). A row at y = -1.00 m (0.80 m from the base) is out of reach altogether.

    Attributes
    ----------
    centre : tuple[float, float]
        Centre of the table top (m, world frame).
    size : tuple[float, float]
        Table top extent along x and y (m).
    top_z : float
        Height of the table top (m).
    thickness : float
        Table top thickness (m).
    pitch : float
        Slot spacing (m): the preshaped JACO fingers spread 74 mm to either side of a held
        object's axis, so a neighbour's surface must be farther than that plus the margin.
    max_diameter : float
        Largest object diameter a slot takes (m); slots keep it fully on the table.
    reach : float
        Slots farther than this from the robot base's axis are left out (m): the JACO puts
        objects down up to 0.74 m away (``scripts/staging_reachability.py``).
    """

    centre: tuple[float, float] = (0.30, -0.82)
    size: tuple[float, float] = (0.52, 0.26)
    top_z: float = 0.0
    thickness: float = 0.02
    pitch: float = 0.12
    max_diameter: float = 0.075
    reach: float = 0.745

    @classmethod
    def for_objects(cls, n: int, base_xy: Sequence[float] = (0.30, -0.20),
                    max_rows: int = 3, max_width: float = 1.0,
                    bearing_deg: float = 270.0) -> StagingArea:
        """The staging area of a scene of ``n`` objects: a slot for every obstacle.

        The default table (8 slots) while it has at least ``n - 1`` slots; otherwise a row
        nearer the robot is added (up to ``max_rows``), then a column on either side (up to
        ``max_width``), until it has. Slots beyond :attr:`reach` do not count.

        Parameters
        ----------
        n : int
            Objects in the scene, target included.
        base_xy : sequence of float
            The robot base (m).
        max_rows : int
            Most rows of slots.
        max_width : float
            Widest table across the robot's view of it (m).
        bearing_deg : float
            Where the table stands seen from the base (deg, world frame, counter-clockwise
            from +x; a multiple of 90): 270, behind a robot that faces the shelf (+y), is the
            JACO's (:attr:`RobotConfig.staging_bearing_deg
            <tamp.robots.config.RobotConfig.staging_bearing_deg>`). The table keeps the
            default's distance from the base and its long side across the bearing.

        Returns
        -------
        StagingArea
            One with at least ``n - 1`` slots, or the largest these limits allow.
        """
        quarter = round(bearing_deg / 90.0)
        if abs(bearing_deg - 90.0 * quarter) > 1e-9:
            raise ValueError(f"bearing_deg must be a multiple of 90, got {bearing_deg}")
        radial = (round(math.cos(math.radians(bearing_deg))),
                  round(math.sin(math.radians(bearing_deg))))
        axis = 0 if radial[0] else 1  # the axis along which the table lies from the base
        area = cls()
        # the default's distance from the default base, and its sizes across and along
        distance = math.dist(area.centre, (0.30, -0.20))
        across, along = area.size
        bx, by = float(base_xy[0]), float(base_xy[1])
        # rounded to the nanometre, so the JACO's table is the default's to the bit
        area = replace(area, centre=(round(bx + radial[0] * distance, 9),
                                     round(by + radial[1] * distance, 9)),
                       size=(along, across) if axis == 0 else (across, along))
        need = n - 1
        while len(area.slots(base_xy)) < need:
            centre, size = list(area.centre), list(area.size)
            rows = int(math.floor((size[axis] - area.max_diameter) / area.pitch + 1e-9)) + 1
            other = 1 - axis
            if rows < max_rows:
                towards = math.copysign(1.0, float(base_xy[axis]) - centre[axis])
                centre[axis] += towards * area.pitch / 2.0
                size[axis] += area.pitch
            elif size[other] + 2.0 * area.pitch <= max_width + 1e-9:
                size[other] += 2.0 * area.pitch
            else:
                break
            area = replace(area, centre=(centre[0], centre[1]), size=(size[0], size[1]))
        return area

    def slots(self, base_xy: Sequence[float] = (0.30, -0.20)) -> tuple[tuple[float, float], ...]:
        """Candidate object centres (m), farthest from ``base_xy`` first (ties: smaller x, y).

        Parameters
        ----------
        base_xy : sequence of float
            The robot base (m), which sets the order.
        """
        half = self.max_diameter / 2.0
        axes = []
        for centre, size in zip(self.centre, self.size, strict=True):
            usable = size - 2.0 * half
            count = int(math.floor(usable / self.pitch + 1e-9)) + 1 if usable >= 0 else 0
            span = (count - 1) * self.pitch
            axes.append([centre - span / 2.0 + k * self.pitch for k in range(count)])
        bx, by = float(base_xy[0]), float(base_xy[1])
        cells = [(x, y) for x in axes[0] for y in axes[1]
                 if math.hypot(x - bx, y - by) <= self.reach + 1e-9]
        cells.sort(key=lambda c: (-round(math.hypot(c[0] - bx, c[1] - by), 9), c[0], c[1]))
        return tuple((float(x), float(y)) for x, y in cells)


@dataclass(frozen=True)
class _ObjectBody:
    body: int
    spec: SceneObject
    #: object frame z above the floor when standing (m)
    rest_z: float


class World:
    """A pybullet simulation of one scene. Build it with :meth:`build`; close it when done.

    Attributes
    ----------
    client : int
        The pybullet physics client id.
    p : module
        The pybullet module (imported quietly).
    robot : RobotConfig
    robot_id : int
        The robot's body id.
    scene : Scene
        The scene the world was built from.
    mount : RobotMount
    staging : StagingArea
    static_bodies : dict[str, int]
        Shelf parts and the staging table by name.
    robot_base : Pose
        World pose of the robot's URDF base frame (the bottom of the base plate for the JACO).
    revision : int
        Incremented whenever bodies are added or removed, so cached collision data can tell
        it is stale.
    """

    def __init__(self, *, p, client: int, robot: RobotConfig, scene: Scene, mount: RobotMount,
                 staging: StagingArea, scene_dir: Path | None,
                 object_mass: float = DEFAULT_OBJECT_MASS) -> None:
        self.p = p
        self._object_mass = float(object_mass)
        self.client = client
        self.robot = robot
        self.scene = scene
        self.mount = mount
        self.staging = staging
        self.scene_dir = scene_dir
        self.static_bodies: dict[str, int] = {}
        self._objects: dict[str, _ObjectBody] = {}
        self._attachments: dict[str, tuple[NDArray[np.float64], int | None]] = {}
        self.revision = 0
        self._closed = False
        self.robot_id = -1
        self.joint_index: dict[str, int] = {}
        self.link_index: dict[str, int] = {}
        self.link_parent: dict[int, int] = {}

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def build(cls, scene: Scene, robot: RobotConfig | None = None, *, gui: bool = False,
              mount: RobotMount | None = None, staging: StagingArea | None = None,
              object_mass: float = DEFAULT_OBJECT_MASS, scene_dir: str | Path | None = None,
              verbose: bool = False) -> World:
        """Create a physics client and load the shelf, the staging table, objects and robot.

        Parameters
        ----------
        scene : Scene
        robot : RobotConfig, optional
            Default: ``get_robot(scene.robot.model)``.
        gui : bool
            Open pybullet's GUI instead of a headless DIRECT client.
        mount : RobotMount, optional
            Base height and yaw; default :func:`mount_for` the scene and robot.
        staging : StagingArea, optional
            Default: :meth:`StagingArea.for_objects` for the scene's objects (the default
            8-slot table up to 9 objects).
        object_mass : float
            Mass of every object (kg).
        scene_dir : str or Path, optional
            Folder that relative mesh paths are resolved against; default the folder of the
            file the scene was loaded from (:attr:`Scene.source_dir`), else the working one.
        verbose : bool
            Let pybullet's C-level output through.

        Returns
        -------
        World
        """
        p = import_pybullet(verbose)
        robot = robot if robot is not None else get_robot(scene.robot.model)
        mount = mount if mount is not None else mount_for(scene, robot)
        with quiet_c_output(not verbose):
            client = p.connect(p.GUI if gui else p.DIRECT)
        if client < 0:
            raise RuntimeError("pybullet could not connect (is another GUI client open?)")
        world = cls(p=p, client=client, robot=robot, scene=scene, mount=mount,
                    staging=(staging if staging is not None
                             else StagingArea.for_objects(len(scene.objects), scene.robot.base,
                                                          bearing_deg=staging_bearing(scene,
                                                                                      robot))),
                    scene_dir=Path(scene_dir) if scene_dir is not None else scene.source_dir,
                    object_mass=object_mass)
        try:
            if gui:
                p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=client)
            p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
            world._load_shelf()
            world._load_staging()
            with quiet_c_output(not verbose):
                world._load_robot()
            for spec in scene.objects:
                world.add_object(spec)
        except BaseException:
            world.close()
            raise
        return world

    def twin(self) -> World:
        """A second, headless world built as this one was: the same robot, mount, staging area,
        object mass and mesh folder, from the same scene.

        Planners work on such a twin (the *planning world*), brought to this world's state by
        :func:`tamp.sim.snapshot.copy_state`, so that nothing they do reaches this one.
        """
        return World.build(self.scene, self.robot, mount=self.mount, staging=self.staging,
                           object_mass=self._object_mass, scene_dir=self.scene_dir)

    def _box(self, name: str, lower: Sequence[float], upper: Sequence[float],
             rgba: Sequence[float]) -> int:
        p, cid = self.p, self.client
        lower_a, upper_a = np.asarray(lower, float), np.asarray(upper, float)
        half = ((upper_a - lower_a) / 2.0).tolist()
        centre = ((upper_a + lower_a) / 2.0).tolist()
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(rgba),
                                     physicsClientId=cid)
        body = p.createMultiBody(0.0, shape, visual, basePosition=centre, physicsClientId=cid)
        self.static_bodies[name] = body
        return body

    def _load_shelf(self) -> None:
        s = self.scene.shelf
        w, d, h, t = s.width, s.depth, s.height, s.wall_thickness
        self._box("shelf.floor", (-t, 0.0, -t), (w + t, d + t, 0.0), _SHELF_RGBA)
        self._box("shelf.ceiling", (-t, 0.0, h), (w + t, d + t, h + t), _SHELF_RGBA)
        self._box("shelf.left", (-t, 0.0, 0.0), (0.0, d + t, h), _SHELF_RGBA)
        self._box("shelf.right", (w, 0.0, 0.0), (w + t, d + t, h), _SHELF_RGBA)
        self._box("shelf.back", (0.0, d, 0.0), (w, d + t, h), _SHELF_RGBA)

    def _load_staging(self) -> None:
        a = self.staging
        (cx, cy), (sx, sy) = a.centre, a.size
        self._box(STAGING_TABLE, (cx - sx / 2, cy - sy / 2, a.top_z - a.thickness),
                  (cx + sx / 2, cy + sy / 2, a.top_z), _TABLE_RGBA)

    def _load_robot(self) -> None:
        p, cid = self.p, self.client
        bx, by = self.scene.robot.base
        z = self.mount.height + self.robot.base_height_offset
        flags = p.URDF_USE_IMPLICIT_CYLINDER | p.URDF_USE_SELF_COLLISION
        self.robot_base = Pose((float(bx), float(by), float(z)),
                               yaw_quaternion(math.radians(self.mount.yaw_deg)))
        self.robot_id = p.loadURDF(str(self.robot.urdf_path), basePosition=self.robot_base.position,
                                   baseOrientation=self.robot_base.orientation,
                                   useFixedBase=True, flags=flags, physicsClientId=cid)
        base_name = p.getBodyInfo(self.robot_id, physicsClientId=cid)[0].decode()
        self.link_index[base_name] = -1
        for j in range(p.getNumJoints(self.robot_id, physicsClientId=cid)):
            info = p.getJointInfo(self.robot_id, j, physicsClientId=cid)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
            self.link_parent[j] = info[16]
        missing = [n for n in (*self.robot.arm_joint_names, *self.robot.finger_joint_names)
                   if n not in self.joint_index]
        if missing:
            raise ValueError(f"{self.robot.name}: URDF has no joints {missing}")
        self.arm_joints = tuple(self.joint_index[n] for n in self.robot.arm_joint_names)
        self.finger_joints = tuple(self.joint_index[n] for n in self.robot.finger_joint_names)
        # pybullet's default joint motors would hold the arm at 0 whenever physics is stepped
        for j in range(p.getNumJoints(self.robot_id, physicsClientId=cid)):
            p.setJointMotorControl2(self.robot_id, j, p.VELOCITY_CONTROL, force=0.0,
                                    physicsClientId=cid)
        self._zero_velocities = [[0.0]] * len(self.arm_joints)
        self.set_arm(self.robot.home)
        self.set_fingers("open")

    # -- objects --------------------------------------------------------------------------------

    def mesh_path(self, spec: SceneObject) -> Path:
        """Where a mesh object's file is: relative paths resolve against ``scene_dir``."""
        path = Path(str(spec.mesh)).expanduser()
        if not path.is_absolute() and self.scene_dir is not None:
            path = self.scene_dir / path
        return path

    def add_object(self, spec: SceneObject, *, target: bool | None = None) -> int:
        """Create an object body standing on the shelf floor at its scene position.

        Parameters
        ----------
        spec : SceneObject
            ``cylinder``, ``box`` or ``mesh``; the id must be new.
        target : bool, optional
            Colour it as the target; default: whether it is the scene's target.

        Returns
        -------
        int
            The pybullet body id.

        Raises
        ------
        ValueError
            For an id already in the world or an unknown shape.
        SceneError
            For a mesh file that cannot be read.
        """
        if spec.id in self._objects:
            raise ValueError(f"object {spec.id!r} is already in the world")
        p, cid = self.p, self.client
        is_target = spec.id == self.scene.target if target is None else target
        rgba = list(_TARGET_RGBA if is_target else _OBJECT_RGBA)
        yaw = math.radians(spec.yaw_deg)
        if spec.shape == "cylinder":
            shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=spec.radius,
                                           height=spec.height, physicsClientId=cid)
            visual = p.createVisualShape(p.GEOM_CYLINDER, radius=spec.radius,
                                         length=spec.height, rgbaColor=rgba, physicsClientId=cid)
            rest_z = spec.height / 2.0
        elif spec.shape == "box":
            half = list(spec.half_extents or (spec.radius, spec.radius, spec.height / 2.0))
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba,
                                         physicsClientId=cid)
            rest_z = half[2]
        elif spec.shape == "mesh":
            path = self.mesh_path(spec)
            vertices, faces = load_mesh(path, f"object {spec.id!r}")
            # a dynamic body needs a convex shape: pybullet takes the hull of the vertices
            shape = p.createCollisionShape(p.GEOM_MESH, vertices=vertices.tolist(),
                                           physicsClientId=cid)
            visual = p.createVisualShape(p.GEOM_MESH, vertices=vertices.tolist(),
                                         indices=faces.ravel().tolist(),
                                         rgbaColor=rgba, physicsClientId=cid)
            rest_z = -float(vertices[:, 2].min())
        else:
            raise ValueError(f"object {spec.id!r}: unknown shape {spec.shape!r}")
        body = p.createMultiBody(self._object_mass, shape, visual,
                                 basePosition=(spec.x, spec.y, rest_z),
                                 baseOrientation=yaw_quaternion(yaw), physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=0.8, physicsClientId=cid)
        self._objects[spec.id] = _ObjectBody(body, spec, rest_z)
        self.revision += 1
        return body

    def remove_object(self, object_id: str) -> None:
        """Delete an object's body (and its attachment, if held).

        Raises
        ------
        KeyError
            For an id not in the world.
        """
        entry = self._objects.pop(object_id)
        if object_id in self._attachments:
            self.detach(object_id)
        self.p.removeBody(entry.body, physicsClientId=self.client)
        self.revision += 1

    def reorder_objects(self, order: Sequence[str]) -> None:
        """Put the objects in ``order`` (a permutation of :attr:`object_ids`).

        The order is the one :meth:`observe_scene` and the collision checkers follow.
        """
        if sorted(order) != sorted(self._objects):
            raise ValueError(f"not a permutation of the objects: {list(order)}")
        if tuple(order) != tuple(self._objects):
            self._objects = {k: self._objects[k] for k in order}
            self.revision += 1

    @property
    def object_ids(self) -> tuple[str, ...]:
        """Ids of the objects in the world, in the order they were added."""
        return tuple(self._objects)

    def object_body(self, object_id: str) -> int:
        """The pybullet body id of an object."""
        return self._objects[object_id].body

    def object_spec(self, object_id: str) -> SceneObject:
        """The scene description the object was created from (its position as created)."""
        return self._objects[object_id].spec

    def object_pose(self, object_id: str) -> Pose:
        """World pose of an object's frame (see the module docstring)."""
        pos, orn = self.p.getBasePositionAndOrientation(self._objects[object_id].body,
                                                        physicsClientId=self.client)
        return Pose(tuple(pos), tuple(orn))  # type: ignore[arg-type]

    def set_object_pose(self, object_id: str, pose: Pose | ArrayLike,
                        orientation: Sequence[float] | None = None) -> None:
        """Teleport an object (velocity zeroed).

        Parameters
        ----------
        object_id : str
        pose : Pose, 4x4 matrix, or position (m)
        orientation : sequence of float, optional
            Quaternion (x, y, z, w) when ``pose`` is a bare position; default keeps it upright.
        """
        if isinstance(pose, Pose):
            position, quaternion = pose.position, pose.orientation
        else:
            arr = np.asarray(pose, dtype=float)
            if arr.shape == (4, 4):
                position, quaternion = Pose.from_matrix(arr)
            else:
                position = tuple(arr.tolist())
                quaternion = tuple(orientation) if orientation is not None else (0, 0, 0, 1.0)
        body = self._objects[object_id].body
        self.p.resetBasePositionAndOrientation(body, position, quaternion,
                                               physicsClientId=self.client)
        self.p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=self.client)

    def standing_pose(self, object_id: str, x: float, y: float, z_floor: float = 0.0,
                      yaw: float | None = None) -> Pose:
        """The pose that stands an object upright with its footprint centre at (x, y) (m).

        Parameters
        ----------
        z_floor : float
            Height of the surface it stands on (m), e.g. ``staging.top_z``.
        yaw : float, optional
            Rotation about z (rad); default the scene's yaw.
        """
        entry = self._objects[object_id]
        yaw = math.radians(entry.spec.yaw_deg) if yaw is None else yaw
        return Pose((float(x), float(y), z_floor + entry.rest_z), yaw_quaternion(yaw))

    # -- attachments ----------------------------------------------------------------------------

    @property
    def attachments(self) -> dict[str, NDArray[np.float64]]:
        """Held objects: id to the 4x4 ``grasp_from_object`` transform (copies)."""
        return {k: v[0].copy() for k, v in self._attachments.items()}

    @property
    def constrained(self) -> frozenset[str]:
        """Held objects that hang on a physics constraint (rather than being carried)."""
        return frozenset(k for k, v in self._attachments.items() if v[1] is not None)

    def attach(self, object_id: str, grasp_from_object: ArrayLike | None = None, *,
               constraint: bool = True) -> None:
        """Rigidly attach an object to the grasp frame.

        Parameters
        ----------
        object_id : str
        grasp_from_object : 4x4 array, optional
            Default: the current relative pose of the object and the grasp frame.
        constraint : bool
            Also create a pybullet fixed constraint, so the object follows the hand when physics
            is stepped; kinematic users move it with :meth:`carry_attached`.
        """
        if object_id in self._attachments:
            self.detach(object_id)
        world_from_grasp = self.link_pose(self.robot.grasp_frame_link)
        if grasp_from_object is None:
            grasp_from_object = np.linalg.inv(world_from_grasp) @ self.object_pose(
                object_id).matrix()
        grasp_from_object = np.array(grasp_from_object, dtype=float)
        cid = None
        if constraint:
            child = Pose.from_matrix(grasp_from_object)
            cid = self.p.createConstraint(
                self.robot_id, self.link_index[self.robot.grasp_frame_link],
                self._objects[object_id].body, -1, self.p.JOINT_FIXED, (0, 0, 0),
                parentFramePosition=child.position, childFramePosition=(0, 0, 0),
                parentFrameOrientation=child.orientation, physicsClientId=self.client)
        self._attachments[object_id] = (grasp_from_object, cid)

    def detach(self, object_id: str) -> None:
        """Release a held object (it stays where it is)."""
        _, cid = self._attachments.pop(object_id)
        if cid is not None:
            self.p.removeConstraint(cid, physicsClientId=self.client)

    def carry_attached(self) -> None:
        """Move every held object to where the grasp frame holds it (after :meth:`set_arm`)."""
        if not self._attachments:
            return
        world_from_grasp = self.link_pose(self.robot.grasp_frame_link)
        for object_id, (grasp_from_object, _) in self._attachments.items():
            self.set_object_pose(object_id, world_from_grasp @ grasp_from_object)

    # -- the robot ------------------------------------------------------------------------------

    def set_arm(self, q: ArrayLike) -> None:
        """Set the arm joints (rad) in one ``resetJointStatesMultiDof`` call, velocities zero."""
        self.p.resetJointStatesMultiDof(self.robot_id, self.arm_joints,
                                        [[float(v)] for v in np.asarray(q, dtype=float)],
                                        self._zero_velocities, physicsClientId=self.client)

    def set_fingers(self, state: str | ArrayLike) -> None:
        """Set the finger joints to a named state (``open``, ``preshape``, ``closed``) or values."""
        values = self.robot.finger_positions(state) if isinstance(state, str) else state
        values = np.asarray(values, dtype=float)
        if values.shape != (len(self.finger_joints),):
            raise ValueError(f"expected {len(self.finger_joints)} finger values, got "
                             f"shape {values.shape}")
        self.p.resetJointStatesMultiDof(self.robot_id, self.finger_joints,
                                        [[float(v)] for v in values],
                                        [[0.0]] * len(self.finger_joints),
                                        physicsClientId=self.client)

    def arm_q(self) -> NDArray[np.float64]:
        """Current arm joint angles (rad)."""
        states = self.p.getJointStates(self.robot_id, self.arm_joints,
                                       physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_q(self) -> NDArray[np.float64]:
        """Current finger joint positions."""
        states = self.p.getJointStates(self.robot_id, self.finger_joints,
                                       physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def link_pose(self, name: str) -> NDArray[np.float64]:
        """World pose of a robot link frame (4x4 ``world_from_link``), by forward kinematics."""
        index = self.link_index[name]
        if index < 0:
            # getBasePositionAndOrientation gives the base's inertial frame, not its URDF frame
            pos, orn = self.robot_base
        else:
            state = self.p.getLinkState(self.robot_id, index, computeForwardKinematics=True,
                                        physicsClientId=self.client)
            pos, orn = state[4], state[5]
        return pose_matrix(pos, orn)

    # -- perception -----------------------------------------------------------------------------

    def on_shelf(self, object_id: str) -> bool:
        """Whether an object stands on the shelf floor: footprint centre inside the interior
        and its lowest point within :data:`ON_FLOOR_TOLERANCE` of the floor."""
        entry = self._objects[object_id]
        (x, y, z), _ = self.object_pose(object_id)
        s = self.scene.shelf
        return (0.0 <= x <= s.width and 0.0 <= y <= s.depth
                and abs(z - entry.rest_z) <= ON_FLOOR_TOLERANCE)

    def observe_scene(self, base_scene: Scene | None = None) -> Scene:
        """The scene as the simulator now has it: the objects standing on the shelf floor.

        Parameters
        ----------
        base_scene : Scene, optional
            Shelf, robot, margin, name and target come from it; default the scene the world
            was built from. Objects keep its order, then objects added later follow.

        Returns
        -------
        Scene
            Validated when it obeys the scene contract; physics can push two footprints a
            fraction of a millimetre into each other, and such a scene is returned unvalidated
            rather than refused (logged as a warning when an overlap exceeds
            :data:`CONTACT_OVERLAP`, else at debug level).

        Raises
        ------
        SceneError
            If the target is no longer on the shelf: the scene would have no target.
        """
        base = base_scene if base_scene is not None else self.scene
        known = {o.id: o for o in base.objects}
        order = [o.id for o in base.objects if o.id in self._objects]
        order += [i for i in self._objects if i not in known]
        objects = []
        for object_id in order:
            if not self.on_shelf(object_id):
                continue
            spec = known.get(object_id, self._objects[object_id].spec)
            (x, y, _), orn = self.object_pose(object_id)
            observed = spec.moved(x, y)
            if spec.shape != "cylinder":
                yaw = math.degrees(2.0 * math.atan2(orn[2], orn[3]))
                observed = replace(observed, yaw_deg=(yaw + 180.0) % 360.0 - 180.0)
            objects.append(observed)
        if base.target not in {o.id for o in objects}:
            raise SceneError(f"target {base.target!r} is no longer on the shelf")
        scene = replace(base, objects=tuple(objects))
        try:
            return scene.validated()
        except SceneError as exc:
            # objects resting in contact (a push leaves them so) sink a little into each
            # other in the solver: that is no news, a deeper overlap is
            xy = np.array([(o.x, o.y) for o in objects], dtype=float).reshape(-1, 2)
            radius = np.array([o.radius for o in objects], dtype=float)
            deep = worst_overlap(xy, radius, CONTACT_OVERLAP) is not None
            _log.log(logging.WARNING if deep else logging.DEBUG,
                     "observed scene breaks the scene contract (%s); returned as is", exc)
            return scene

    # -- state ------------------------------------------------------------------------------------

    @contextlib.contextmanager
    def preserved(self) -> Iterator[World]:
        """Run a block and put the world back exactly as it was (see :mod:`tamp.sim.snapshot`)."""
        snap = take(self)
        try:
            yield self
        finally:
            restore(self, snap)

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(Exception):
                self.p.disconnect(physicsClientId=self.client)

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
