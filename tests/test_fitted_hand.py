"""Specifications of the hand opened to fit each object and of its footprint (docs/design.md,
"The hand's footprint")."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pybullet as p
import pytest

from tamp.core.segment import SegmentKind
from tamp.executor.actions import ActionPlan
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.episode import run_episode
from tamp.executor.options import EpisodeOptions
from tamp.executor.pick import PickPlanner
from tamp.executor.policy import History, RoundPolicy
from tamp.generator import GeneratorOptions, generate
from tamp.motion.grasps import GraspOptions
from tamp.robots import RobotConfigError, get_robot
from tamp.robots.config import FingerFit
from tamp.robots.hand import (
    COLLISION_MARGIN,
    fingertip_points,
    fitted_opening,
    footprint,
    hand_geometry,
    hand_model,
    table_radii,
    widest_fit_radius,
)
from tamp.sim.collision import DEFAULT_MARGIN
from tamp.sim.control import Controller, ControlOptions
from tamp.sim.world import World
from tamp.task.geometry import Layout
from tamp.task.methods import get_method

JACO = get_robot("jaco6")
PANDA = get_robot("panda")
#: The footprint of tamp/executor/hand.py, calibrated against the 3D checks at the 0.5 rad
#: preshape (m): preshaped half-width and reach, closed half-width and reach.
TODAY = (0.077, 0.039, 0.051, 0.047)


def proximal(robot, positions) -> np.ndarray:
    """The positions of the joints the fit turns."""
    names = robot.finger_fit.joints
    return np.array([v for n, v in zip(robot.finger_joint_names, positions, strict=True)
                     if n in names])


def pybullet_slide_clearance(robot, positions, radius: float) -> float:
    """Least distance (m) between the fingers and a cylinder slid into the grasp frame,
    measured by pybullet on the URDF (an independent check of the numpy kinematics)."""
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(robot.urdf_path), useFixedBase=True,
                          flags=p.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=cid)
        names = {p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
                 for j in range(p.getNumJoints(body, physicsClientId=cid))}
        links = {p.getJointInfo(body, j, physicsClientId=cid)[12].decode(): j
                 for j in names.values()}
        for name, value in zip(robot.finger_joint_names, positions, strict=True):
            p.resetJointState(body, names[name], float(value), physicsClientId=cid)
        state = p.getLinkState(body, links[robot.grasp_frame_link],
                               computeForwardKinematics=True, physicsClientId=cid)
        world_from_grasp = np.reshape(p.getMatrixFromQuaternion(state[5]), (3, 3))
        axis = world_from_grasp @ robot.cylinder_axis
        out = world_from_grasp @ robot.hand_axis
        z = np.array([0.0, 0.0, 1.0])
        turn = np.cross(z, axis)
        quat = (p.getQuaternionFromAxisAngle(turn / np.linalg.norm(turn),
                                             math.acos(float(np.clip(z @ axis, -1, 1))))
                if np.linalg.norm(turn) > 1e-9 else (0.0, 0.0, 0.0, 1.0))
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=0.3,
                                       physicsClientId=cid)
        cylinder = p.createMultiBody(0, shape, physicsClientId=cid)
        fingers = [links[n] for n in hand_geometry(robot).finger_links]
        least = math.inf
        for depth in np.arange(0.0, 0.10, 0.0005):
            p.resetBasePositionAndOrientation(cylinder, np.array(state[4]) + depth * out, quat,
                                              physicsClientId=cid)
            least = min(least, *(pt[8] for link in fingers
                                 for pt in p.getClosestPoints(body, cylinder, 0.05, link, -1,
                                                              physicsClientId=cid)))
        return least
    finally:
        p.disconnect(cid)


# -- the fitted opening ---------------------------------------------------------------------------


def test_the_default_clearance_is_no_more_than_the_preshape_leaves_the_largest_object() -> None:
    preshape_leaves = hand_geometry(JACO).slide_clearance(0.0375, JACO.finger_preshape)
    assert 0.0 < JACO.finger_fit.clearance <= preshape_leaves
    # so the 7.5 cm cylinder is fitted, and at no wider a hand than the preshape
    opening = fitted_opening(JACO, 0.0375)
    assert opening.fitted
    assert np.all(proximal(JACO, opening.positions) >= proximal(JACO, JACO.finger_preshape))


@pytest.mark.parametrize("diameter", [0.06, 0.075])
def test_the_jaco_closes_its_fingers_until_they_leave_the_clearance(diameter: float) -> None:
    radius = diameter / 2.0
    opening = fitted_opening(JACO, radius)
    angles = proximal(JACO, opening.positions)
    assert opening.fitted and opening.clearance == pytest.approx(0.004, abs=1e-5)
    assert np.all(angles == angles[0])  # the proximal joints turn together
    assert proximal(JACO, JACO.finger_preshape)[0] <= angles[0] < proximal(
        JACO, JACO.finger_closed)[0]
    # the tips stay as the preshape has them
    tips = [v for n, v, s in zip(JACO.finger_joint_names, opening.positions, JACO.finger_preshape,
                                 strict=True) if n not in JACO.finger_fit.joints and v != s]
    assert tips == []
    # pybullet, on the same URDF, measures the same clearance
    assert pybullet_slide_clearance(JACO, opening.positions, radius) == pytest.approx(
        opening.clearance, abs=2e-4)
    # a little more closed would leave less than asked
    closer = np.array(opening.positions)
    closer[[n in JACO.finger_fit.joints for n in JACO.finger_joint_names]] += 0.01
    assert hand_geometry(JACO).slide_clearance(radius, closer) < 0.004


def test_a_smaller_object_gets_a_narrower_hand_and_a_bigger_one_never_a_wider_than_the_preshape(
        ) -> None:
    widths = [footprint(JACO, fitted_opening(JACO, r).positions).half_width
              for r in (0.030, 0.035, 0.0375, 0.040, 0.045)]
    assert widths == sorted(widths)
    assert widths[0] < widths[2] - 0.008
    preshape_width = footprint(JACO, JACO.finger_preshape).half_width
    assert max(widths) == pytest.approx(preshape_width)
    too_wide = fitted_opening(JACO, 0.040)
    assert not too_wide.fitted and too_wide.positions == JACO.finger_preshape
    assert too_wide.clearance == pytest.approx(
        hand_geometry(JACO).slide_clearance(0.040, JACO.finger_preshape))
    assert widest_fit_radius(JACO) == pytest.approx(
        0.0375 + hand_geometry(JACO).slide_clearance(0.0375, JACO.finger_preshape) - 0.004)


def test_a_larger_clearance_opens_the_hand_wider() -> None:
    assert (proximal(JACO, fitted_opening(JACO, 0.03, clearance=0.008).positions)[0]
            < proximal(JACO, fitted_opening(JACO, 0.03).positions)[0])


def test_the_panda_opens_its_gripper_to_the_objects_width_plus_the_clearance() -> None:
    assert PANDA.finger_fit.kind == "width" and PANDA.finger_fit.max_width == pytest.approx(0.08)
    opening = fitted_opening(PANDA, 0.030)
    assert opening.fitted and opening.clearance == pytest.approx(0.004, abs=1e-6)
    # each finger slides out to about r + c (its pad stands a fraction of a mm off its joint)
    assert opening.positions[0] == opening.positions[1] == pytest.approx(0.034, abs=5e-4)


def test_the_panda_opens_fully_for_an_object_too_wide_and_records_the_clearance_it_got() -> None:
    opening = fitted_opening(PANDA, 0.0375)
    assert not opening.fitted
    assert opening.positions == (0.04, 0.04)  # 80 mm, the widest
    assert 0.0 < opening.clearance < 0.004
    assert opening.clearance == pytest.approx(
        hand_geometry(PANDA).slide_clearance(0.0375, (0.04, 0.04)))


def test_the_pandas_fingers_spread_as_far_as_they_slide_and_its_palm_is_the_wider() -> None:
    narrow, wide = footprint(PANDA, (0.02, 0.02)), footprint(PANDA, (0.04, 0.04))
    assert wide.half_width - narrow.half_width == pytest.approx(0.02, abs=1e-9)
    assert wide.reach == pytest.approx(narrow.reach)  # they slide sideways only
    model = hand_model(PANDA)
    assert model.strip_half_width(0.03) == pytest.approx(wide.palm_half_width)
    assert wide.palm_half_width > wide.half_width


def test_a_robot_config_without_a_fit_or_with_a_bad_one_is_refused() -> None:
    with pytest.raises(ValueError, match="finger_fit"):
        fitted_opening(replace(JACO, finger_fit=None), 0.03)
    with pytest.raises(RobotConfigError, match="kind"):
        FingerFit("squeeze", 0.004)
    with pytest.raises(RobotConfigError, match="unknown keys"):
        FingerFit.from_dict({"kind": "width", "clearance": 0.004, "max": 0.08, "min": 0.0})
    with pytest.raises(RobotConfigError, match="not all finger joints"):
        replace(JACO, finger_fit=FingerFit("proximal_angle", 0.004, ("joint_1",)))


# -- the footprint --------------------------------------------------------------------------------


def test_the_margin_is_the_3d_checks() -> None:
    assert COLLISION_MARGIN == DEFAULT_MARGIN


def test_at_the_old_preshape_the_footprint_is_todays() -> None:
    f = footprint(JACO, JACO.finger_preshape)
    got = (f.half_width, f.reach, f.closed_half_width, f.closed_reach)
    assert got == pytest.approx(TODAY, abs=1e-3)
    # the hand cylinder (r 48 mm, 2.1 mm off the grasp frame's axis) with the margin
    assert f.palm_half_width == pytest.approx(0.048 + 0.0021 + DEFAULT_MARGIN, abs=1e-6)
    # and the fingertips are those the side grasp's back-wall rule was given
    tips = fingertip_points(JACO, JACO.finger_preshape)
    for reach, side in GraspOptions().fingertips:
        assert min(math.hypot(reach - r, side - s) for r, s in tips) < 1e-4


def test_the_hand_model_at_the_old_preshape_reproduces_today() -> None:
    # the clearance today's 0.5 rad preshape leaves a 7.5 cm cylinder fits it at 0.5 rad
    old = hand_geometry(JACO).slide_clearance(0.0375, JACO.finger_preshape)
    assert fitted_opening(JACO, 0.0375, old).positions == pytest.approx(JACO.finger_preshape,
                                                                        abs=1e-5)
    model = hand_model(JACO, clearance=old)
    (reach, strip), (closed_reach, closed_hw) = model.rectangles(0.0375)
    assert (float(strip), float(reach), float(closed_hw), float(closed_reach)) == \
        pytest.approx(TODAY, abs=1e-3)


def test_the_hand_model_covers_the_scene_objects_with_the_default_clearance() -> None:
    model = hand_model(JACO)
    assert model.kind == "robot" and model.stop_short == GraspOptions().max_backoff
    assert model.clearance == JACO.finger_fit.clearance
    assert model.radii[0] <= 0.025 and model.radii[-1] >= 0.045
    # within a millimetre of the preshape's for the largest generated objects, narrower below
    preshaped = footprint(JACO, JACO.finger_preshape)
    (reach, strip), _ = model.rectangles(0.0375)
    assert float(strip) == pytest.approx(preshaped.half_width, abs=1e-3)
    assert float(reach) == pytest.approx(preshaped.reach, abs=1e-3)
    assert model.strip_half_width(0.030) < TODAY[0] - 0.01


def test_the_hand_models_rows_are_never_narrower_or_shorter_than_the_hand_between_them() -> None:
    model = hand_model(JACO, radii=table_radii(0.029, 0.039, 0.0025))
    for radius in np.random.default_rng(3).uniform(0.029, 0.039, 12):
        f = footprint(JACO, fitted_opening(JACO, radius).positions)
        (reach, strip), (closed_reach, closed_hw) = model.rectangles(radius)
        assert strip >= f.half_width - 1e-5 and reach >= f.reach - 1e-5
        assert closed_hw >= f.closed_half_width - 1e-9


@pytest.mark.parametrize("radius", [0.030, 0.0375])
@pytest.mark.parametrize(("robot", "target_xy", "placements", "widest_slack"), [
    (JACO, (0.30, 0.22), 30, 0.01),
    # the Panda's palm is far wider than its fingers, so the strip is loose in front of them;
    # its meshes are checked as pybullet grows them, 1 mm more than written (with that
    # millimetre left out, 200 stop-short placements miss one at either radius)
    (PANDA, (0.30, 0.15), 200, 0.06),
], ids=["jaco6", "panda"])
def test_the_footprint_never_calls_clear_what_the_3d_checks_find_hit(
        load_script, radius: float, robot, target_xy, placements: int,
        widest_slack: float) -> None:
    check = load_script("hand_footprint_check")
    model = hand_model(robot)
    rig = check.make_rig(radius, math.radians(-90.0), robot_name=robot.name,
                         target_xy=target_xy)
    try:
        rng = np.random.default_rng(11)
        for stop_short in (False, True):
            counts = check.compare(rig, model, radius, placements, stop_short, rng)
            assert counts["missed"] == 0, counts
            assert counts["both_hit"] > 0 and counts["both_clear"] > 0, counts
        # from the footprint's boundary inwards the 3D checks find a hit soon
        slacks = check.slack(rig, model, radius, 6, rng)
        assert min(slacks) >= 0.0 and max(slacks) < widest_slack, slacks
    finally:
        rig.close()


# -- the executor -------------------------------------------------------------------------------


def test_the_controller_moves_the_fingers_to_positions_in_a_share_of_the_opening_time() -> None:
    scene = generate(GeneratorOptions(n=2), 0)
    with World.build(scene) as world:
        world.set_fingers("preshape")
        controller = Controller(world, ControlOptions(physics=False))
        target = fitted_opening(JACO, 0.03).positions
        seconds = controller.reshape_seconds(target)
        share = (proximal(JACO, target)[0] - 0.5) / (1.0 - 0.0)
        assert seconds == pytest.approx(share * 1.0)
        controller.fingers(target, seconds=seconds)
        np.testing.assert_allclose(world.finger_q(), target, atol=1e-9)
        assert controller.time_s == pytest.approx(seconds)
        assert controller.reshape_seconds(target) == 0.0


def test_a_pick_opens_the_hand_to_fit_its_object_for_the_transit_and_the_release() -> None:
    scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
    layout = Layout.from_scene(scene)
    method = get_method("vfh")
    plan = method(scene, layout=layout)
    with World.build(scene) as world:
        world.set_fingers("preshape")
        picker = PickPlanner(Arm(world, MotionSettings(), np.random.default_rng(0)))
        policy = RoundPolicy(scene, layout, plan, History((), world.staging.slots()), method,
                             EpisodeOptions().policy)
        picker.observe(scene)
        found = picker.plan(policy.start())
        picker.close()
    assert isinstance(found, ActionPlan), found
    obj = scene.object(found.action.object)
    transit = found.segments[0]
    release = next(s for s in found.segments if s.kind == SegmentKind.RELEASE)
    assert transit.label == "transit"
    assert transit.fingers == fitted_opening(JACO, obj.radius).positions
    assert transit.fingers != JACO.finger_preshape
    assert release.fingers == transit.fingers


def test_a_kinematic_episode_with_the_fitted_hand_succeeds() -> None:
    scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
    result = run_episode(scene, EpisodeOptions(physics=False))
    assert result.success, result.failure_reason
    assert result.disturbed == ()


def test_a_physics_episode_with_the_fitted_hand_succeeds_and_disturbs_nothing() -> None:
    scene = generate(GeneratorOptions(n=4, min_gap=0.045), 0)
    assert max(o.radius for o in scene.objects) < widest_fit_radius(JACO)  # all fitted
    result = run_episode(scene, EpisodeOptions(physics=True))
    assert result.success, result.failure_reason
    assert result.disturbed == ()
