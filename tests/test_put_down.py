"""Specification of the in-shelf put-down after the shortened straight retreat."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tamp.core.segment import SegmentKind
from tamp.executor.actions import ActionPlan, PickAction, PlanFailure, Stage
from tamp.executor.arm import Arm, MotionSettings
from tamp.executor.pick import PickPlanner
from tamp.motion.grasps import grasp_poses
from tamp.scene import Scene, SceneObject
from tamp.sim.world import World
from tamp.task.placement import Place, PutDownSite
from tamp.task.plan import Decision


def _plan(scene: Scene, action: PickAction) -> ActionPlan | PlanFailure:
    """Plan one pick action in a fresh planning world of ``scene`` (the hand preshaped)."""
    with World.build(scene) as planning:
        planning.set_fingers("preshape")
        picker = PickPlanner(Arm(planning, MotionSettings(), np.random.default_rng(0)))
        picker.observe(scene)
        found = picker.plan(action)
        picker.close()
    return found

def test_an_in_shelf_put_down_plans_with_its_carry_starting_inside_the_shelf() -> None:
    # o1 is picked from the front and put down at a spot with a neighbour beside it: the
    # carry in runs the spot's retreat backwards, from where the held object has passed the
    # neighbour (inside the shelf), and the transfer plans into the shelf to its start
    o1 = SceneObject("o1", 0.30, 0.20, 0.034)
    spot = PutDownSite(0.12, 0.35, -math.pi / 2, Place.SHELF)
    neighbour = SceneObject("n", spot.x + 0.11, spot.y - 0.05, 0.034)  # beside, ahead
    scene = Scene(target="t", objects=(o1, SceneObject("t", 0.45, 0.35, 0.034), neighbour),
                  name="put-down").validated()
    settings = MotionSettings()
    with World.build(scene) as planning:
        planning.set_fingers("preshape")
        picker = PickPlanner(Arm(planning, settings, np.random.default_rng(0)))
        picker.observe(scene)
        found = picker.plan(PickAction(Decision("o1", 270.0, 0.0), -math.pi / 2, (spot,)))
        picker.close()
    assert isinstance(found, ActionPlan), found
    assert found.site == spot
    labels = [s.label for s in found.segments if s.kind == SegmentKind.MOVE]
    assert labels[:4] == ["transit", "approach", "lift", "retreat"]
    assert labels[4:7] == ["transfer", "carry", "lower"]
    # the carry is the spot's short retreat, not the way out of the front (39.4 cm)
    poses = grasp_poses(spot.xy, o1.radius, o1.height, spot.phi, scene, settings.grasp,
                        exclude=("o1",))
    travel = float(np.linalg.norm(poses.retreat[:2, 3] - poses.grasp[:2, 3]))
    assert travel < 0.15
    assert travel > settings.grasp.min_retreat


def test_a_delivery_that_fails_from_the_short_retreat_is_planned_again_from_the_whole_way_out(
        monkeypatch) -> None:
    # the straight retreat ends once the held object has passed its neighbours; when the
    # joint-space move from there fails, the pick is planned once more retreating the whole
    # way out of the shelf, and the delivery from there is the plan
    import tamp.executor.pick as pick_module

    target = SceneObject("t", 0.30, 0.25, 0.034)
    scene = Scene(target="t", objects=(target, SceneObject("n", 0.41, 0.27, 0.034)),
                  name="full-retreat").validated()
    real = pick_module.plan_delivery
    starts: list[np.ndarray] = []

    def first_fails(arm, held, q_start, checkers):
        starts.append(np.asarray(q_start, dtype=float))
        if len(starts) == 1:
            return PlanFailure(Stage.TRANSFER, held.object_id, "transfer: timeout (injected)")
        return real(arm, held, q_start, checkers)

    monkeypatch.setattr(pick_module, "plan_delivery", first_fails)
    with World.build(scene) as planning:
        planning.set_fingers("preshape")
        arm = Arm(planning, MotionSettings(), np.random.default_rng(0))
        picker = PickPlanner(arm)
        picker.observe(scene)
        found = picker.plan(PickAction(Decision("t", 270.0, 0.0), -math.pi / 2, None))
        picker.close()
        hand_y = []
        for q in starts:
            planning.set_arm(q)
            hand_y.append(planning.link_pose(planning.robot.grasp_frame_link)[1, 3])
    assert isinstance(found, ActionPlan), found
    whole = grasp_poses((target.x, target.y), target.radius, target.height, -math.pi / 2,
                        None, MotionSettings().grasp)
    # two deliveries planned: from where the short retreat ends (the neighbour passed, well
    # inside the shelf), then from the whole way out
    assert len(starts) == 2
    assert hand_y[0] > whole.retreat[1, 3] + 0.1
    assert hand_y[1] == pytest.approx(whole.retreat[1, 3], abs=2e-3)
    labels = [s.label for s in found.segments if s.kind == SegmentKind.MOVE]
    assert labels == ["transit", "approach", "lift", "retreat", "transfer"]


def test_a_pick_whose_delivery_fails_from_both_retreats_and_other_branches_reports_it(
        monkeypatch):
    import tamp.executor.pick as pick_module

    scene = Scene(target="t", objects=(SceneObject("t", 0.30, 0.25, 0.034),
                                       SceneObject("n", 0.41, 0.27, 0.034)),
                  name="no-delivery").validated()
    calls = []

    def never(arm, held, q_start, checkers):
        calls.append(q_start)
        return PlanFailure(Stage.TRANSFER, held.object_id, "transfer: timeout (injected)")

    monkeypatch.setattr(pick_module, "plan_delivery", never)
    found = _plan(scene, PickAction(Decision("t", 270.0, 0.0), -math.pi / 2, None))
    assert isinstance(found, PlanFailure)
    assert found.stage == Stage.TRANSFER and "injected" in found.detail
    # the short retreat, the whole one, then other IK branches of the grasp
    assert len(calls) == 2 + pick_module.DELIVERY_BRANCHES
    assert not np.allclose(calls[2], calls[1])  # another branch ends elsewhere


def test_a_target_with_no_way_home_from_its_first_grasp_branch_is_delivered_from_another(
        monkeypatch):
    import tamp.executor.pick as pick_module

    scene = Scene(target="t", objects=(SceneObject("t", 0.30, 0.25, 0.034),
                                       SceneObject("n", 0.41, 0.27, 0.034)),
                  name="no-delivery").validated()
    real, calls = pick_module.plan_delivery, []

    def twice_not(arm, held, q_start, checkers):
        calls.append(q_start)
        if len(calls) <= 2:  # neither retreat of the first branch gets home
            return PlanFailure(Stage.TRANSFER, held.object_id, "transfer: timeout (injected)")
        return real(arm, held, q_start, checkers)

    monkeypatch.setattr(pick_module, "plan_delivery", twice_not)
    found = _plan(scene, PickAction(Decision("t", 270.0, 0.0), -math.pi / 2, None))
    assert not isinstance(found, PlanFailure), found
    assert len(calls) == 3
    assert [s.label for s in found.segments if s.kind == SegmentKind.MOVE][-1] == "transfer"


def _lose_the_first_approach(monkeypatch, hits: tuple[str, ...]) -> list[np.ndarray]:
    """Make the first straight approach fail as if its IK branch ran out of reach part-way in,
    with ``hits`` as what the hand meets on the line; returns the approaches' start
    configurations."""
    starts: list[np.ndarray] = []
    real_line = Arm.line

    def line(self, start, end, q_start, checker, held=None, **kwargs):
        if kwargs.get("detour") is False and held is None and not starts:
            starts.append(np.asarray(q_start))
            return None
        if kwargs.get("detour") is False and held is None:
            starts.append(np.asarray(q_start))
        return real_line(self, start, end, q_start, checker, held, **kwargs)

    monkeypatch.setattr(Arm, "line", line)
    monkeypatch.setattr(Arm, "hits_on_line", lambda self, poses, q, checker: hits)
    return starts


def _pick_target_alone() -> ActionPlan | PlanFailure:
    # the Panda: its redundant elbow gives branches that follow the same line
    scene = Scene(target="t", objects=(SceneObject("t", 0.30, 0.15, 0.034),),
                  name="alone").validated().with_robot("panda")
    return _plan(scene, PickAction(Decision("t", 270.0, 0.0), -math.pi / 2, None))


def test_an_approach_whose_ik_branch_runs_out_part_way_in_comes_in_on_another(monkeypatch):
    starts = _lose_the_first_approach(monkeypatch, hits=())
    found = _pick_target_alone()
    assert not isinstance(found, PlanFailure), found
    assert len(starts) >= 2 and not np.allclose(starts[0], starts[1])
    transit = next(s for s in found.segments if s.label == "transit")
    # the transit goes to the branch the approach came in on
    np.testing.assert_allclose(transit.trajectory.positions[-1], starts[-1], atol=1e-9)


def test_an_approach_with_a_neighbour_in_the_hands_way_tries_no_other_branch(monkeypatch):
    starts = _lose_the_first_approach(monkeypatch, hits=("n",))
    found = _pick_target_alone()
    assert isinstance(found, PlanFailure)
    assert found.stage == Stage.APPROACH and found.blocking == ("n",)
    assert len(starts) == 1


def test_a_site_whose_transfer_times_out_gets_the_bigger_budget_only_after_every_other_site(
        monkeypatch):
    import tamp.executor.pick as pick_module
    from tamp.executor.actions import planner_failure

    far, unreachable, near = (PutDownSite(0.9, -0.4, 0.0), PutDownSite(0.9, -0.3, 0.0),
                              PutDownSite(0.9, -0.2, 0.0))
    calls = []

    def put_down(arm, obj, held, site, q_start, checkers, scene=None, retry=True):
        calls.append((site, retry))
        if site == unreachable:
            return PlanFailure(Stage.IK, obj.id, "no verified IK (injected)")
        if site == far and not retry:
            return planner_failure(Stage.TRANSFER, obj.id, "transfer (injected)", "timeout")
        return PlanFailure(Stage.CARTESIAN, obj.id, "no smooth lowering (injected)")

    monkeypatch.setattr(pick_module, "plan_put_down", put_down)
    scene = Scene(target="t", objects=(SceneObject("o1", 0.30, 0.20, 0.034),
                                       SceneObject("t", 0.45, 0.35, 0.034)),
                  name="sites").validated()
    found = _plan(scene, PickAction(Decision("o1", 270.0, 0.0), -math.pi / 2,
                                    (far, unreachable, near)))
    assert isinstance(found, PlanFailure) and found.stage == Stage.PLACEMENT
    # every site once without the retry; then the one OMPL timed out on, with it (and all
    # that again from the whole way out, the short retreat's put-downs having failed)
    once = [(far, False), (unreachable, False), (near, False), (far, True)]
    assert calls == once * 2
