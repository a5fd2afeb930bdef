"""Specification of the simulated shelf world, its snapshots and the quiet pybullet import."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from tamp.generator import GeneratorOptions, generate
from tamp.scenario import load_scene
from tamp.scene import SceneError, SceneObject
from tamp.sim.quiet import quiet_c_output
from tamp.sim.snapshot import restore, take
from tamp.sim.world import (
    DEFAULT_MOUNT,
    DEFAULT_MOUNT_HEIGHT,
    SHELF_PARTS,
    Pose,
    RobotMount,
    StagingArea,
    World,
)

SCENE = load_scene(os.path.join(os.path.dirname(__file__), "..", "scenes", "default.json"))


@pytest.fixture(scope="module")
def world():
    with World.build(SCENE) as w:
        yield w


def aabb(world: World, body: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = world.p.getAABB(body, physicsClientId=world.client)
    return np.array(lo), np.array(hi)


# -- quiet import ----------------------------------------------------------------------------------


def test_importing_and_building_a_world_prints_nothing():
    code = ("from tamp.scenario import load_scene; from tamp.sim.world import World; "
            "w = World.build(load_scene('scenes/default.json')); w.close()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=os.path.join(os.path.dirname(__file__), ".."), check=True)
    assert out.stdout == ""
    assert "pybullet build time" not in out.stderr


def test_quiet_c_output_swallows_file_descriptor_writes_and_restores_them(capfd):
    with quiet_c_output():
        os.write(1, b"hidden\n")
    os.write(1, b"shown\n")
    captured = capfd.readouterr()
    assert "hidden" not in captured.out
    assert "shown" in captured.out


# -- the world matches the scene -------------------------------------------------------------------


def test_every_scene_object_is_a_body_at_its_scene_position_standing_on_the_floor(world):
    assert world.object_ids == SCENE.ids
    for o in SCENE.objects:
        (x, y, z), quaternion = world.object_pose(o.id)
        assert (x, y) == pytest.approx((o.x, o.y), abs=1e-12)
        assert z == pytest.approx(o.height / 2)
        lo, hi = aabb(world, world.object_body(o.id))
        assert lo[2] == pytest.approx(0.0, abs=2e-3)  # on the floor (AABB pads a little)
        assert (hi[0] - lo[0]) / 2 == pytest.approx(o.radius, abs=2e-3)


def test_objects_are_true_cylinders_with_mass(world):
    p = world.p
    body = world.object_body(SCENE.objects[0].id)
    shape = p.getCollisionShapeData(body, -1, physicsClientId=world.client)[0]
    assert shape[2] == p.GEOM_CYLINDER
    assert shape[3][1] == pytest.approx(SCENE.objects[0].radius)
    assert p.getDynamicsInfo(body, -1, physicsClientId=world.client)[0] == pytest.approx(0.3)


def test_shelf_parts_enclose_the_interior_with_an_open_front(world):
    s = SCENE.shelf
    assert set(SHELF_PARTS) <= set(world.static_bodies)
    bounds = {name: aabb(world, world.static_bodies[name]) for name in SHELF_PARTS}
    tol = 2e-3
    assert bounds["shelf.floor"][1][2] == pytest.approx(0.0, abs=tol)
    assert bounds["shelf.ceiling"][0][2] == pytest.approx(s.height, abs=tol)
    assert bounds["shelf.left"][1][0] == pytest.approx(0.0, abs=tol)
    assert bounds["shelf.right"][0][0] == pytest.approx(s.width, abs=tol)
    assert bounds["shelf.back"][0][1] == pytest.approx(s.depth, abs=tol)
    # nothing closes the front: every part starts at the opening plane y = 0 or behind it
    assert all(lo[1] >= -tol for lo, _ in bounds.values())


def test_robot_base_stands_at_the_scene_base_on_the_documented_mount(world):
    assert world.mount == DEFAULT_MOUNT
    assert world.mount.height == DEFAULT_MOUNT_HEIGHT < 0.0  # below the shelf floor
    base = world.link_pose("base_link")
    np.testing.assert_allclose(base[:3, 3], [*SCENE.robot.base, DEFAULT_MOUNT_HEIGHT],
                               atol=1e-9)
    # the shoulder (joint 2 axis) is 0.2755 m above the base plate
    shoulder = world.link_pose("link_2")[:3, 3]
    assert shoulder[2] - DEFAULT_MOUNT_HEIGHT == pytest.approx(0.2755, abs=1e-3)


def test_the_mount_is_the_robot_configs_unless_the_scene_sets_its_height():
    from dataclasses import replace

    from tamp.robots import get_robot
    from tamp.sim.world import mount_for

    jaco = get_robot("jaco6")
    assert mount_for(SCENE) == jaco.mount == DEFAULT_MOUNT
    lower = replace(jaco, mount=RobotMount(height=-0.30, yaw_deg=0.0))
    assert mount_for(SCENE, lower) == lower.mount
    raised = replace(SCENE, robot=replace(SCENE.robot, mount_height=-0.40))
    assert mount_for(raised, lower) == RobotMount(height=-0.40, yaw_deg=0.0)
    with World.build(raised) as world:
        assert world.mount.height == -0.40
        assert world.link_pose("base_link")[2, 3] == pytest.approx(-0.40)
        assert world.twin().mount == world.mount


def test_mount_yaw_turns_the_base(world):
    with World.build(SCENE, mount=RobotMount(height=-0.3, yaw_deg=90.0)) as turned:
        base = turned.link_pose("base_link")
        np.testing.assert_allclose(base[:3, 0], [0.0, 1.0, 0.0], atol=1e-9)
        assert base[2, 3] == pytest.approx(-0.3)
        # the yaw turns the base about its own axis: it still stands at the scene's robot.base
        np.testing.assert_allclose(base[:2, 3], SCENE.robot.base, atol=1e-9)
        assert turned.robot_base.position[:2] == pytest.approx(SCENE.robot.base)


def test_home_hand_is_outside_the_shelf_and_off_the_staging_table(world):
    world.set_arm(world.robot.home)
    hand = world.link_pose(world.robot.grasp_frame_link)[:3, 3]
    assert hand[1] < 0.0
    lo, hi = aabb(world, world.static_bodies["staging.table"])
    assert not (lo[0] <= hand[0] <= hi[0] and lo[1] <= hand[1] <= hi[1])


def test_staging_slots_lie_on_the_table_outside_the_shelf_in_a_fixed_order(world):
    area = world.staging
    slots = area.slots(SCENE.robot.base)
    assert slots == area.slots(SCENE.robot.base)
    assert len(slots) >= 6
    half = area.max_diameter / 2
    (cx, cy), (sx, sy) = area.centre, area.size
    for x, y in slots:
        assert cx - sx / 2 + half <= x <= cx + sx / 2 - half
        assert cy - sy / 2 + half <= y <= cy + sy / 2 - half
        inside_shelf = 0 <= x <= SCENE.shelf.width and y >= 0
        assert not inside_shelf
    distances = [math.hypot(x - SCENE.robot.base[0], y - SCENE.robot.base[1]) for x, y in slots]
    assert distances == sorted(distances, reverse=True)
    gaps = [math.dist(a, b) for i, a in enumerate(slots) for b in slots[i + 1:]]
    assert min(gaps) >= area.max_diameter


def test_a_staging_area_too_small_for_one_object_has_no_slots():
    assert StagingArea(size=(0.05, 0.5)).slots() == ()


def test_the_staging_area_of_a_20_object_scene_has_a_slot_for_every_obstacle():
    scene = generate(GeneratorOptions(n=20), 0)
    base = scene.robot.base
    with World.build(scene) as w:
        area = w.staging
        slots = area.slots(base)
        lo, hi = aabb(w, w.static_bodies["staging.table"])
    assert len(slots) >= 19
    half = area.max_diameter / 2
    for x, y in slots:
        assert lo[0] + half - 1e-6 <= x <= hi[0] - half + 1e-6   # on the table ...
        assert lo[1] + half - 1e-6 <= y <= hi[1] - half + 1e-6
        assert math.hypot(x - base[0], y - base[1]) <= area.reach + 1e-9  # ... within reach
    # behind the robot, clear of the sweep into the shelf (the default table's near edge)
    assert hi[1] <= base[1] - 0.35
    gaps = [math.dist(a, b) for i, a in enumerate(slots) for b in slots[i + 1:]]
    assert min(gaps) >= area.pitch - 1e-9


def test_small_scenes_keep_the_default_staging_table():
    scene = generate(GeneratorOptions(n=6), 0)
    assert StagingArea.for_objects(len(scene.objects), scene.robot.base) == StagingArea()
    assert len(StagingArea.for_objects(10).slots()) >= 9


@pytest.mark.parametrize("n", [4, 10, 20])
def test_a_table_beside_the_robot_is_the_table_behind_it_turned_a_quarter(n):
    base = (0.30, -0.20)
    behind = StagingArea.for_objects(n, base, bearing_deg=270.0)
    right = StagingArea.for_objects(n, base, bearing_deg=0.0)
    # as far from the base, its long side across the bearing, and as many slots
    assert right.centre[1] == pytest.approx(base[1])
    assert right.centre[0] - base[0] == pytest.approx(base[1] - behind.centre[1])
    assert right.size == pytest.approx(behind.size[::-1])
    assert len(right.slots(base)) == len(behind.slots(base)) >= n - 1
    # clear of the shelf's right wall (x = 0.62 m)
    assert right.centre[0] - right.size[0] / 2 > 0.62


def test_the_table_follows_the_base_and_stands_only_square_to_the_world():
    moved = StagingArea.for_objects(4, (0.50, -0.30))
    assert moved.centre == pytest.approx((0.50, -0.92))
    with pytest.raises(ValueError, match="multiple of 90"):
        StagingArea.for_objects(4, bearing_deg=45.0)


def test_each_robot_stands_its_table_where_its_config_says():
    from tamp.robots import get_robot

    assert get_robot("jaco6").staging_bearing_deg == 270.0
    assert get_robot("panda").staging_bearing_deg == 0.0
    with World.build(SCENE.with_robot("panda")) as panda:
        assert panda.staging == StagingArea.for_objects(len(SCENE.objects), SCENE.robot.base,
                                                        bearing_deg=0.0)


def test_a_scene_may_stand_the_table_elsewhere_than_its_robots_config_says():
    from dataclasses import replace

    scene = replace(SCENE, robot=replace(SCENE.robot, staging_bearing_deg=0.0))
    with World.build(scene) as jaco:
        assert jaco.staging == StagingArea.for_objects(len(SCENE.objects), SCENE.robot.base,
                                                       bearing_deg=0.0)


# -- robot state -----------------------------------------------------------------------------------


def test_set_arm_and_set_fingers_read_back(world):
    with world.preserved():
        q = world.robot.home_array + 0.1
        world.set_arm(q)
        np.testing.assert_allclose(world.arm_q(), q, atol=1e-12)
        world.set_fingers("closed")
        np.testing.assert_allclose(world.finger_q(), world.robot.finger_positions("closed"))
        with pytest.raises(ValueError, match="finger values"):
            world.set_fingers([0.1, 0.2])


def test_link_pose_is_forward_kinematics_of_the_current_arm(world):
    with world.preserved():
        world.set_arm(world.robot.home)
        before = world.link_pose("grasp_frame")
        q = world.robot.home_array.copy()
        q[0] += 0.3
        world.set_arm(q)
        after = world.link_pose("grasp_frame")
        assert np.linalg.norm(after[:3, 3] - before[:3, 3]) > 0.05
        np.testing.assert_allclose(after[:3, :3] @ after[:3, :3].T, np.eye(3), atol=1e-6)


# -- objects and observation -----------------------------------------------------------------------


def test_observe_scene_round_trips_the_scene_when_nothing_moved(world):
    observed = world.observe_scene(SCENE)
    assert observed.ids == SCENE.ids
    for a, b in zip(observed.objects, SCENE.objects, strict=True):
        assert (a.x, a.y, a.radius, a.height) == pytest.approx((b.x, b.y, b.radius, b.height),
                                                               abs=1e-12)
    assert observed.target == SCENE.target


def test_observe_scene_reflects_a_moved_and_a_removed_object():
    with World.build(SCENE) as w:
        moved, gone = SCENE.objects[0].id, SCENE.objects[1].id
        w.set_object_pose(moved, w.standing_pose(moved, 0.30, 0.20))
        w.remove_object(gone)
        observed = w.observe_scene(SCENE)
        assert gone not in observed.ids
        assert (observed.object(moved).x, observed.object(moved).y) == pytest.approx((0.3, 0.2))
        # an object taken off the shelf (lifted out in front) is no longer on it
        third = SCENE.objects[2].id
        w.set_object_pose(third, Pose((0.3, -0.1, 0.2)))
        assert third not in w.observe_scene(SCENE).ids


@pytest.mark.parametrize(("sink_mm", "level"), [(0.3, "DEBUG"), (5.0, "WARNING")])
def test_objects_resting_in_contact_are_no_warning_and_a_deeper_overlap_is(caplog, sink_mm,
                                                                           level):
    a, b = SceneObject("a", 0.20, 0.25, 0.03), SceneObject("t", 0.30, 0.25, 0.03)
    scene = replace(SCENE, objects=(a, b), target="t")
    with World.build(scene) as w:
        w.set_object_pose("a", w.standing_pose("a", 0.24 + sink_mm / 1000.0, 0.25))
        with caplog.at_level("DEBUG", logger="tamp.sim.world"):
            observed = w.observe_scene(scene)
    assert observed.object("a").x == pytest.approx(0.24 + sink_mm / 1000.0)
    records = [r for r in caplog.records if "breaks the scene contract" in r.message]
    assert [r.levelname for r in records] == [level]


def test_observe_scene_fails_clearly_when_the_target_has_left_the_shelf():
    with World.build(SCENE) as w:
        w.set_object_pose(SCENE.target, Pose((0.3, -0.15, 0.1)))
        with pytest.raises(SceneError, match="no longer on the shelf"):
            w.observe_scene(SCENE)


def test_add_object_builds_boxes_and_rejects_duplicates():
    box = SceneObject(id="b0", x=0.3, y=0.25, radius=0.05, height=0.1, shape="box",
                      half_extents=(0.03, 0.02, 0.05), yaw_deg=30.0)
    scene = replace(SCENE, objects=(box,), target="b0")
    with World.build(scene) as w:
        p = w.p
        shape = p.getCollisionShapeData(w.object_body("b0"), -1, physicsClientId=w.client)[0]
        assert shape[2] == p.GEOM_BOX
        observed = w.observe_scene(scene).object("b0")
        assert observed.yaw_deg == pytest.approx(30.0)
        assert w.object_pose("b0").position[2] == pytest.approx(0.05)
        with pytest.raises(ValueError, match="already in the world"):
            w.add_object(box)


def test_closing_a_world_is_idempotent_and_the_context_manager_closes_it():
    with World.build(SCENE) as w:
        assert not w.closed
    assert w.closed
    w.close()


# -- snapshots -------------------------------------------------------------------------------------


def _state(world: World):
    p = world.p
    joints = [j for j in range(p.getNumJoints(world.robot_id, physicsClientId=world.client))]
    joint_states = [p.getJointState(world.robot_id, j, physicsClientId=world.client)[:2]
                    for j in joints]
    objects = {k: (world.object_pose(k),
                   p.getBaseVelocity(world.object_body(k), physicsClientId=world.client))
               for k in world.object_ids}
    return joint_states, objects, world.object_ids, sorted(world.attachments)


def test_restore_leaves_the_world_bit_identical_after_many_changes():
    with World.build(SCENE) as w:
        w.set_arm(w.robot.home_array + 0.05)
        w.set_fingers("preshape")
        for _ in range(5):  # some physics, so poses and velocities are not round numbers
            w.p.stepSimulation(physicsClientId=w.client)
        before = _state(w)
        snap = take(w)
        w.set_arm(w.robot.home_array - 0.4)
        w.set_fingers("closed")
        w.set_object_pose("o0", Pose((0.1, 0.1, 0.3)))
        w.remove_object("o1")
        w.add_object(SceneObject(id="extra", x=0.5, y=0.45, radius=0.03))
        w.attach("o2")
        for _ in range(20):
            w.p.stepSimulation(physicsClientId=w.client)
        restore(w, snap)
        assert _state(w) == before


def test_preserved_restores_even_when_the_block_raises():
    with World.build(SCENE) as w:
        before = _state(w)
        with pytest.raises(RuntimeError), w.preserved():
            w.set_arm(w.robot.home_array + 1.0)
            w.remove_object("o3")
            raise RuntimeError("planner failed")
        assert _state(w) == before


def test_snapshot_records_attachments_and_restores_them():
    with World.build(SCENE) as w:
        w.attach("o4", constraint=False)
        snap = take(w)
        w.detach("o4")
        restore(w, snap)
        assert list(w.attachments) == ["o4"]
        w.set_arm(w.robot.home_array + 0.2)
        w.carry_attached()
        held_at = w.link_pose(w.robot.grasp_frame_link) @ w.attachments["o4"]
        np.testing.assert_allclose(w.object_pose("o4").matrix(), held_at, atol=1e-6)


def test_mesh_objects_load_from_their_file_and_are_checked_like_any_body(tmp_path):
    import trimesh

    from tamp.sim.collision import make_collision_fn

    path = tmp_path / "can.obj"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(path)
    can = SceneObject(id="m0", x=0.3, y=0.3, radius=0.03, height=0.1, shape="mesh",
                      mesh="can.obj")
    scene = replace(SCENE, objects=(can,), target="m0")
    with World.build(scene, scene_dir=tmp_path) as w:
        lo, hi = aabb(w, w.object_body("m0"))
        assert lo[2] == pytest.approx(0.0, abs=3e-3)  # its lowest point on the floor
        assert (hi[0] - lo[0]) / 2 == pytest.approx(0.03, abs=3e-3)
        with make_collision_fn(w) as checker:
            assert checker.is_valid(w.robot.home)
        with pytest.raises(ValueError, match="meshes"):
            make_collision_fn(w, backend="fcl")
    with pytest.raises(SceneError, match="cannot read mesh"):
        World.build(replace(scene, objects=(replace(can, mesh="missing.obj"),)),
                    scene_dir=tmp_path)
