"""The recovery policy, on planar scenes: no simulator, failures fed in by hand."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from itertools import islice
from pathlib import Path

import pytest

from tamp.executor.actions import (
    ActionPlan,
    FailureKind,
    PickAction,
    PlanFailure,
    RecoveryKind,
    Stage,
)
from tamp.executor.policy import (
    History,
    PolicyOptions,
    RoundPolicy,
)
from tamp.scenario import load_scene
from tamp.scene import Scene, SceneObject
from tamp.task.directions import directions
from tamp.task.geometry import Layout
from tamp.task.hand import DISC, PRESHAPED, hand_hits
from tamp.task.methods import get_method
from tamp.task.placement import Place, PutDownSite
from tamp.task.plan import PickNote
from tamp.task.walls import leaves_between_walls

ROOT = Path(__file__).resolve().parents[1]
SCENE = load_scene(ROOT / "scenes" / "default.json")
R = 0.0375
SLOTS = ((0.10, -0.80), (0.20, -0.80))


def scene_of(*objects: tuple[str, float, float], target: str = "t") -> Scene:
    return replace(SCENE, objects=tuple(SceneObject(i, x, y, R, 0.12) for i, x, y in objects),
                   target=target)


def round_for(scene: Scene, method: str = "vfh", relocated: tuple[str, ...] = (),
              slots: tuple[tuple[float, float], ...] = SLOTS,
              options: PolicyOptions | None = None) -> RoundPolicy:
    planner = get_method(method)
    return RoundPolicy(scene, Layout.from_scene(scene), planner(scene),
                       History(relocated, slots), planner, options or PolicyOptions())


def failure(stage: Stage, action: PickAction, blocking: tuple[str, ...] = (),
            reason: str | None = None) -> PlanFailure:
    return PlanFailure(stage, action.object, f"{stage} failed", blocking, reason)


def kinds(policy: RoundPolicy) -> list[RecoveryKind]:
    return [r.kind for r in policy.recoveries]


# -- the first action --------------------------------------------------------------------------


def test_the_first_action_is_the_plans_first_pick_along_its_direction() -> None:
    scene = scene_of(("t", 0.30, 0.25))
    policy = round_for(scene)
    action = policy.start()
    assert action is not None and action.object == "t"
    assert action.phi_deg == pytest.approx(action.decision.approach_deg)
    assert action.sites is None  # the target goes home
    assert policy.recoveries == []


def test_an_obstacle_is_put_down_on_a_free_staging_slot_first_then_inside_the_shelf() -> None:
    scene = scene_of(("t", 0.30, 0.40), ("o", 0.30, 0.25))
    action = round_for(scene).start()
    assert action is not None and action.object == "o"
    first = list(islice(action.sites, 2))
    assert [s.xy for s in first] == list(SLOTS) and not any(s.in_shelf for s in first)
    # with every slot taken (or none taking it), the same pick comes with in-shelf spots
    policy = round_for(scene, slots=())
    full = policy.start()
    assert full.sites == ()
    again = policy.after(failure(Stage.PLACEMENT, full))
    assert again is not None and (again.decision, again.phi) == (full.decision, full.phi)
    spot = again.sites[0]
    assert spot.in_shelf and 0.0 < spot.x < scene.shelf.width and 0.0 < spot.y < scene.shelf.depth
    # and when no spot takes it either, the policy moves on
    assert policy.after(failure(Stage.PLACEMENT, again)) != again


def test_directions_clear_the_walls_and_lie_apart() -> None:
    scene = scene_of(("t", 0.06, 0.30), ("n", 0.30, 0.30))  # near the left wall
    layout = Layout.from_scene(scene)
    decision = round_for(scene).start().decision
    found = directions(scene, layout, decision, PolicyOptions().hand)
    assert 1 <= len(found.phis) <= PolicyOptions().max_directions
    assert all(leaves_between_walls(scene, "t", phi, DISC) for phi in found.phis)
    gaps = [abs(a - b) for i, a in enumerate(found.phis) for b in found.phis[i + 1:]]
    assert all(g >= math.radians(5.0) - 1e-9 for g in gaps)


# -- each recovery -------------------------------------------------------------------------------


def test_ik_direction_an_unreachable_direction_makes_the_next_one_be_tried() -> None:
    scene = scene_of(("t", 0.30, 0.25))
    policy = round_for(scene)
    first = policy.start()
    second = policy.after(failure(Stage.IK, first))
    assert second is not None and second.object == "t" and second.phi != first.phi
    assert kinds(policy) == [RecoveryKind.IK_DIRECTION]
    assert policy.recoveries[0].object == "t"


def test_reach_blocked_when_every_clear_direction_is_out_of_reach_a_neighbour_is_moved() -> None:
    # 3 cm to the right of t: the hand clears n only when t leaves towards the left
    scene = scene_of(("t", 0.30, 0.25), ("n", 0.30 + 2 * R + 0.03, 0.25))
    # try every clear direction, so that none is left for the footprint search
    policy = round_for(scene, options=PolicyOptions(max_directions=40))
    action = policy.start()
    assert action.object == "t"
    while action is not None and action.object == "t":
        assert not hand_hits(scene, "t", action.phi, PRESHAPED)  # precondition: footprint-clear
        action = policy.after(failure(Stage.IK, action))
    assert action is not None and action.object == "n"
    assert kinds(policy)[-1] == RecoveryKind.REACH_BLOCKED
    assert action.decision.note == PickNote.HAND_CLEARING
    assert "footprint search" in policy.recoveries[-1].detail


def test_approach_blocked_the_neighbour_the_hand_meets_comes_first() -> None:
    # 3 cm apart: the disc lets t out straight, the real hand meets n there
    scene = scene_of(("t", 0.30, 0.25), ("n", 0.30 + 2 * R + 0.03, 0.25))
    policy = round_for(scene)
    action = policy.start()
    assert action.object == "t"
    while action is not None and action.object == "t":
        action = policy.after(failure(Stage.APPROACH, action, blocking=("n",)))
    assert action is not None and action.object == "n"
    assert kinds(policy)[-1] == RecoveryKind.APPROACH_BLOCKED
    assert "relocating n first" in policy.recoveries[-1].detail


def test_a_blocker_put_down_inside_the_shelf_before_is_not_moved_again() -> None:
    # n was put down inside the shelf in an earlier round, and the hand meets it again:
    # moving it to a spot the footprint chooses could put it back where the arm meets it
    scene = scene_of(("t", 0.30, 0.25), ("n", 0.30 + 2 * R + 0.03, 0.25))
    policy = round_for(scene, relocated=("n",))
    action = policy.start()
    while action is not None and action.object == "t":
        action = policy.after(failure(Stage.APPROACH, action, blocking=("n",)))
    assert action is None or action.object != "n"
    assert not any("relocating n first" in r.detail for r in policy.recoveries)


def test_approach_blocked_with_the_footprint_blocked_everywhere_the_search_frees_it() -> None:
    gap = 2 * R + 0.038  # the disc leaves t a narrow way out; the hand meets a neighbour in it
    scene = scene_of(("t", 0.30, 0.20), ("l", 0.30 - gap, 0.20), ("r", 0.30 + gap, 0.20))
    layout = Layout.from_scene(scene)
    policy = round_for(scene)
    action = policy.start()
    assert action.object == "t"
    found = directions(scene, layout, action.decision, PolicyOptions().hand)
    assert found.hand_blockers  # precondition: no direction clears the footprint
    assert len(found.phis) <= PolicyOptions().max_blocked_directions
    assert all(hand_hits(scene, "t", phi, PRESHAPED) for phi in found.phis)
    while action is not None and action.object == "t":
        action = policy.after(failure(Stage.IK, action))
    assert action is not None and action.object in ("l", "r")
    assert kinds(policy)[-1] == RecoveryKind.APPROACH_BLOCKED
    assert action.decision.note == PickNote.HAND_CLEARING


def test_a_failed_transit_tries_the_next_direction_then_sets_the_pick_aside() -> None:
    # two obstacles side by side in front of the target: both accessible, baseline takes both
    scene = scene_of(("t", 0.30, 0.42), ("a", 0.25, 0.20), ("b", 0.36, 0.20))
    policy = round_for(scene, method="baseline")
    first = policy.start()
    assert first.object in ("a", "b") and len(policy.queue) >= 1  # precondition
    # another direction is another pre-grasp, so another goal for OMPL
    action, tried = first, [first.phi]
    while True:
        action = policy.after(failure(Stage.TRANSIT, action, reason="timeout"))
        assert action is not None
        if action.object != first.object:
            break
        assert action.phi not in tried
        tried.append(action.phi)
    assert len(tried) > 1
    assert kinds(policy) == ([RecoveryKind.IK_DIRECTION] * (len(tried) - 1)
                             + [RecoveryKind.PLANNER_BUDGET, RecoveryKind.OTHER_OBJECT])


def test_shelf_placement_is_recorded_when_the_plan_puts_the_obstacle_in_the_shelf() -> None:
    scene = scene_of(("t", 0.30, 0.40), ("o", 0.30, 0.25))
    policy = round_for(scene, slots=())
    action = policy.start()
    site = PutDownSite(0.10, 0.40, -math.pi / 2, Place.SHELF)
    policy.accept(ActionPlan(action, (), "rrt", site))
    assert kinds(policy) == [RecoveryKind.SHELF_PLACEMENT]
    staged = round_for(scene)
    staged.accept(ActionPlan(staged.start(), (), "rrt", PutDownSite(0.1, -0.8, 0.0)))
    assert staged.recoveries == []


# -- nothing left to try -------------------------------------------------------------------------


def test_a_target_whose_transit_fails_ends_the_episode_with_that_failure() -> None:
    scene = scene_of(("t", 0.30, 0.25))
    policy = round_for(scene)
    action = policy.start()
    while action is not None:  # every direction's transit fails
        action = policy.after(failure(Stage.TRANSIT, action, reason="timeout"))
    assert policy.failure is not None
    assert policy.failure.kind == FailureKind.TRANSIT_FAILED
    assert policy.failure.object == "t"
    assert str(policy.failure).startswith("transit_failed: ")


def test_a_lone_target_out_of_reach_in_every_direction_ends_as_ik_failed() -> None:
    scene = scene_of(("t", 0.30, 0.25))
    policy = round_for(scene)
    action, tried = policy.start(), 0
    while action is not None:
        tried += 1
        action = policy.after(failure(Stage.IK, action))
    assert tried == PolicyOptions().max_directions
    assert policy.failure.kind == FailureKind.IK_FAILED


def test_the_policy_imports_no_simulator() -> None:
    code = ("import sys, tamp.executor.policy; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('pybullet', 'ompl', 'tamp') and m.startswith(('pybullet', 'ompl', 'tamp.sim'))))")
    import subprocess

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"
