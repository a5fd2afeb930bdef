"""Specification of the collision checkers (pybullet and fcl backends) and their margin."""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from tamp.core.contact import Contact
from tamp.core.grasp import HeldObject
from tamp.generator import GeneratorOptions, generate
from tamp.motion.grasps import grasp_poses
from tamp.scenario import load_scene
from tamp.scene import SceneObject
from tamp.sim.collision import (
    DEFAULT_MARGIN,
    make_collision_fn,
    reference_distances,
)
from tamp.sim.ik import solve_ik
from tamp.sim.world import World

SCENE = load_scene(os.path.join(os.path.dirname(__file__), "..", "scenes", "default.json"))
LONE = replace(SCENE, objects=(SceneObject("t", 0.30, 0.35, 0.0375, 0.12),), target="t")
AGREEMENT_SAMPLES = 2000
AGREEMENT_SEED = 7
#: how much more a backend may report than the true distances say (m): the pybullet backend
#: inflates the hand cylinder and finger boxes, which overshoots at rims and corners (0.73
#: margin at most against an obstacle, twice that between two inflated robot parts); fcl's
#: and pybullet's distances between two cylinders differ by up to 0.7 mm (GJK tolerances).
CONSERVATIVE_BAND = {("pybullet", False): 0.75 * DEFAULT_MARGIN + 3e-4,
                     ("pybullet", True): 1.5 * DEFAULT_MARGIN + 3e-4,
                     ("fcl", False): 1e-3, ("fcl", True): 1e-3}
#: how far inside the margin a true pair may be missed (m): distance-solver noise only
MISS_TOLERANCE = 3e-4


@pytest.fixture(scope="module")
def world():
    with World.build(SCENE) as w:
        yield w


@pytest.fixture(scope="module")
def lone_world():
    with World.build(LONE) as w:
        yield w


@pytest.fixture(scope="module", params=["pybullet", "fcl"])
def backend(request):
    return request.param


def _ik(world: World, pose: np.ndarray, collision_free: bool = False) -> np.ndarray:
    checker = make_collision_fn(world) if collision_free else None
    result = solve_ik(world, pose, rng=np.random.default_rng(3), checker=checker)
    if checker is not None:
        checker.close()
    assert result is not None, "test setup: the pose must be reachable"
    return result.q


def _straight_in(x: float, y: float, z: float) -> np.ndarray:
    pose = grasp_poses((x, y), 0.03, 0.12, -math.pi / 2).grasp.copy()
    pose[2, 3] = z
    return pose


# -- basic answers ---------------------------------------------------------------------------------


def test_home_pose_is_valid_with_every_hand_state(world, backend):
    for state in ("open", "preshape", "closed"):
        with world.preserved():
            world.set_fingers(state)
            with make_collision_fn(world, backend=backend) as checker:
                assert checker.is_valid(world.robot.home)
                assert checker.colliding(world.robot.home) == set()


def test_a_hand_driven_into_the_ceiling_is_invalid_and_named(lone_world, backend):
    q = _ik(lone_world, _straight_in(0.30, 0.10, LONE.shelf.height - 0.03))
    with make_collision_fn(lone_world, backend=backend) as checker:
        assert not checker.is_valid(q)
        assert Contact("hand", "shelf.ceiling") in checker.colliding(q)


def test_a_hand_driven_into_an_object_is_invalid_unless_that_pair_is_ignored(lone_world,
                                                                             backend):
    q = _ik(lone_world, _straight_in(0.30, 0.39, 0.06))  # the palm 3.5 cm into the object
    with lone_world.preserved():
        lone_world.set_fingers("open")
        with make_collision_fn(lone_world, backend=backend) as checker:
            assert Contact("hand", "t") in checker.colliding(q)
        with make_collision_fn(lone_world, backend=backend,
                               ignore=(("hand", "t"),)) as checker:
            assert not any(c.part == "hand" for c in checker.colliding(q))
        with make_collision_fn(lone_world, backend=backend, ignore=("t",)) as checker:
            assert not any(c.other == "t" for c in checker.colliding(q))


def test_a_held_object_makes_an_otherwise_valid_pose_invalid(lone_world, backend):
    q = _ik(lone_world, _straight_in(0.30, 0.18, 0.13), collision_free=True)
    # the cylinder hangs 0.13 m below the grasp frame: its bottom is under the floor
    grasp_from_object = np.eye(4)
    grasp_from_object[1, 3] = -0.13  # grasp +y is world +z
    held = HeldObject("t", grasp_from_object)
    with make_collision_fn(lone_world, backend=backend) as checker:
        assert checker.is_valid(q)
        assert not checker.is_valid(q, held=held)
        assert Contact("t", "shelf.floor") in checker.colliding(q, held=held)
        assert checker.is_valid(q)  # the standing copy is back where it was
    with make_collision_fn(lone_world, backend=backend, held=held) as holding:
        assert not holding.is_valid(q)


def test_the_held_object_may_touch_the_hand_that_holds_it(lone_world, backend):
    q = _ik(lone_world, _straight_in(0.30, 0.18, 0.13), collision_free=True)
    held = HeldObject("t")  # identity: the cylinder's axis on the grasp frame, in the fingers
    with lone_world.preserved():
        lone_world.set_fingers("closed")
        with make_collision_fn(lone_world, backend=backend) as checker:
            assert checker.is_valid(q, held=held)


def test_margin_rejects_a_pose_one_millimetre_from_contact():
    with World.build(LONE) as w:
        q = _ik(w, _straight_in(0.30, 0.18, 0.13), collision_free=True)
        # slide the object along the closest-point normal until it is 1 mm from the arm
        w.set_arm(q)
        w.p.performCollisionDetection(physicsClientId=w.client)
        points = w.p.getClosestPoints(w.robot_id, w.object_body("t"), 1.0,
                                      physicsClientId=w.client)
        closest = min(points, key=lambda pt: pt[8])
        normal = np.array(closest[7])  # from the object towards the robot
        position = np.array(w.object_pose("t").position)
        w.set_object_pose("t", position + (closest[8] - 0.001) * normal)
        distance = min(reference_distances(w, q, horizon=0.01).values())
        assert distance == pytest.approx(0.001, abs=5e-5)
        for backend in ("pybullet", "fcl"):
            with make_collision_fn(w, backend=backend, margin=0.003) as strict:
                assert not strict.is_valid(q)
            with make_collision_fn(w, backend=backend, margin=0.0005) as loose:
                assert loose.is_valid(q)


def test_a_checker_follows_bodies_added_or_removed_but_obstacle_moves_only_on_sync(backend):
    with World.build(LONE) as w:
        q = _ik(w, _straight_in(0.30, 0.39, 0.06))
        with make_collision_fn(w, backend=backend) as checker:
            assert Contact("hand", "t") in checker.colliding(q)
            w.set_object_pose("t", w.standing_pose("t", 0.10, 0.40))
            assert Contact("hand", "t") in checker.colliding(q)  # a snapshot of the obstacles
            checker.sync()
            assert Contact("hand", "t") not in checker.colliding(q)
            w.remove_object("t")
            w.add_object(SceneObject("u", 0.30, 0.35, 0.0375, 0.12))
            assert Contact("hand", "u") in checker.colliding(q)


def test_unknown_backend_and_negative_margin_are_refused(world):
    with pytest.raises(ValueError, match="unknown collision backend"):
        make_collision_fn(world, backend="ode")
    with pytest.raises(ValueError, match="margin"):
        make_collision_fn(world, margin=-0.001)


def test_a_checker_never_changes_the_world(world, backend):
    rng = np.random.default_rng(11)
    lower, upper = world.robot.lower_limits_array, world.robot.upper_limits_array
    before = (world.arm_q().tolist(), [world.object_pose(k) for k in world.object_ids])
    with make_collision_fn(world, backend=backend) as checker:
        for q in rng.uniform(lower, upper, size=(20, 6)):
            checker.colliding(q, held=HeldObject("o3"))
    assert (world.arm_q().tolist(), [world.object_pose(k) for k in world.object_ids]) == before


# -- the three methods agree -----------------------------------------------------------------------


def test_both_backends_agree_with_true_distances_on_random_configurations():
    scene = generate(GeneratorOptions(n=20), 1)
    with World.build(scene) as w:
        checkers = {name: make_collision_fn(w, backend=name) for name in ("pybullet", "fcl")}
        robot_parts = set(checkers["pybullet"].setup.part_of_link.values())
        rng = np.random.default_rng(AGREEMENT_SEED)
        lower, upper = w.robot.lower_limits_array, w.robot.upper_limits_array
        samples = rng.uniform(lower, upper, size=(AGREEMENT_SAMPLES, 6))
        validity_disagreements = {name: 0 for name in checkers}
        problems = []
        for q in samples:
            truth = reference_distances(w, q, horizon=DEFAULT_MARGIN + 0.005)
            true_pairs = {k for k, d in truth.items() if d < DEFAULT_MARGIN}
            for name, checker in checkers.items():
                found = checker.colliding(q)
                assert checker.is_valid(q) == (not found)
                validity_disagreements[name] += (not found) != (not true_pairs)
                for pair in true_pairs - found:
                    if truth[pair] < DEFAULT_MARGIN - MISS_TOLERANCE:
                        problems.append((name, "missed", pair, truth[pair], q.tolist()))
                for pair in found - true_pairs:
                    self_pair = set(pair) <= robot_parts
                    band = CONSERVATIVE_BAND[name, self_pair]
                    if truth.get(pair, math.inf) > DEFAULT_MARGIN + band:
                        problems.append((name, "extra", pair, truth.get(pair), q.tolist()))
        for checker in checkers.values():
            checker.close()
    print("validity disagreements with the true distances:", validity_disagreements)
    assert problems == [], problems[:10]
    for name, count in validity_disagreements.items():
        assert count <= 0.01 * AGREEMENT_SAMPLES, (name, count)


# -- the pybullet backend's rigid, merged copy of the robot ----------------------------------------


def _unmerged(world: World, **kwargs):
    """A pybullet checker whose robot copy keeps every link (fixed fingers only)."""
    from tamp.sim import pybullet_backend

    original = pybullet_backend._plan_copy

    def unmerged_plan(world, setup, path):
        links = world.link_index.values()
        return pybullet_backend._Copy(False, {k: k for k in links}, {k: np.eye(4) for k in links},
                                      frozenset(setup.self_pairs))

    saved = dict(pybullet_backend._COPY_CACHE)
    pybullet_backend._COPY_CACHE.clear()
    pybullet_backend._plan_copy = unmerged_plan
    try:
        return make_collision_fn(world, **kwargs)
    finally:
        pybullet_backend._plan_copy = original
        pybullet_backend._COPY_CACHE.clear()
        pybullet_backend._COPY_CACHE.update(saved)


@pytest.mark.parametrize("state", ["open", "preshape", "closed"])
def test_the_jaco_copy_is_one_link_per_part_and_its_link_poses_are_the_worlds(world, state):
    rng = np.random.default_rng(5)
    lower, upper = world.robot.lower_limits_array, world.robot.upper_limits_array
    with world.preserved():
        world.set_fingers(state)
        with make_collision_fn(world) as checker:
            plan = checker._copy_plan
            assert plan.merged and len(set(plan.link_of.values())) == 7  # base, 5 links, hand
            assert all(name.startswith("link_5~finger_") for name in plan.proven)
            for q in rng.uniform(lower, upper, size=(5, 6)):
                world.set_arm(q)
                for link in world.link_index:
                    np.testing.assert_allclose(checker.link_pose(q, link), world.link_pose(link),
                                               atol=2e-6)


def test_the_merged_copy_checks_exactly_what_the_unmerged_copy_checks():
    scene = generate(GeneratorOptions(n=20), 3)
    with World.build(scene) as w:
        w.set_fingers("preshape")
        held = HeldObject("o4", np.diag([1.0, 1.0, 1.0, 1.0]))
        merged = make_collision_fn(w, ignore=(("hand", "o2"),))
        unmerged = _unmerged(w, ignore=(("hand", "o2"),))
        assert merged._copy_plan.merged and not unmerged._copy_plan.merged
        rng = np.random.default_rng(2)
        lower, upper = w.robot.lower_limits_array, w.robot.upper_limits_array
        samples = rng.uniform(lower, upper, size=(1500, 6))
        for i, q in enumerate(samples):
            hold = held if i % 3 == 0 else None
            assert merged.colliding(q, held=hold) == unmerged.colliding(q, held=hold), q
            assert merged.is_valid(q, held=hold) == unmerged.is_valid(q, held=hold)
        merged.close()
        unmerged.close()


def test_rigid_urdf_fixes_revolute_and_prismatic_joints_where_they_were():
    from tamp.robots import get_robot
    from tamp.sim.pybullet_backend import rigid_urdf

    panda = get_robot("panda")
    with pytest.raises(ValueError, match="not_a_joint"):
        rigid_urdf(panda.urdf_path, 0.0, {"not_a_joint": 0.0})
    panda_scene = replace(LONE, robot=replace(LONE.robot, model="panda"))
    with World.build(panda_scene) as w, w.preserved():
        w.set_fingers("open")  # prismatic fingers at 4 cm
        with make_collision_fn(w) as checker:
            q = w.robot.home_array
            w.set_arm(q)
            for link in w.link_index:
                np.testing.assert_allclose(checker.link_pose(q, link), w.link_pose(link),
                                           atol=2e-6)


def test_a_held_object_is_checked_where_the_hand_holds_it_at_any_configuration():
    # a grasp turned about every axis and off the frame's origin, so a wrong composition of
    # the hand's pose with it would put the held cylinder elsewhere
    turn = np.array([[0.0, -1.0, 0.0], [0.6, 0.0, -0.8], [0.8, 0.0, 0.6]])
    grasp_from_object = np.eye(4)
    grasp_from_object[:3, :3] = turn
    grasp_from_object[:3, 3] = (0.01, -0.02, 0.03)
    scene = generate(GeneratorOptions(n=10), 2)
    held = HeldObject(scene.objects[0].id, grasp_from_object)
    with World.build(scene) as w, make_collision_fn(w) as checker:
        rng = np.random.default_rng(5)
        samples = rng.uniform(w.robot.lower_limits_array, w.robot.upper_limits_array,
                              size=(300, w.robot.dof))
        seen = 0
        for q in samples:
            truth = reference_distances(w, q, horizon=0.02, held=held)
            found = checker.colliding(q, held=held)
            for pair, d in truth.items():
                if held.object_id not in pair or set(pair) == {held.object_id, "hand"}:
                    continue
                seen += d < DEFAULT_MARGIN
                if d < DEFAULT_MARGIN - MISS_TOLERANCE:
                    assert pair in found, (pair, d, q.tolist())
            for pair in found:
                if held.object_id in pair and "hand" not in pair:
                    assert truth.get(pair, math.inf) < DEFAULT_MARGIN + CONSERVATIVE_BAND[
                        "pybullet", False], (pair, truth.get(pair), q.tolist())
        assert seen > 20  # the held object met things often enough to tell
