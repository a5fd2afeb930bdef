"""Specifications of the hand's planar footprint, the shallow grasp and the clearing search."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tamp.executor.checkers import near_neighbours
from tamp.executor.episode import run_episode
from tamp.executor.hand import robot_hand
from tamp.executor.options import EpisodeOptions
from tamp.generator import GeneratorOptions, generate
from tamp.motion.grasps import GraspOptions, grasp_poses
from tamp.scenario import load_scene
from tamp.scene import Scene, SceneObject
from tamp.sim.collision import DEFAULT_MARGIN
from tamp.task.clearing import EXCLUDED_HALF_WIDTH, hand_clearing
from tamp.task.geometry import wrap
from tamp.task.hand import DISC, PRESHAPED, grasp_backoff, hand_hits, needed_backoff
from tamp.task.walls import leaves_between_walls

ROOT = Path(__file__).resolve().parents[1]
SCENE = load_scene(ROOT / "scenes" / "default.json")
STRAIGHT_OUT = -math.pi / 2  # pulled out towards the front, -y
R = 0.0375


def scene_of(*objects: tuple[str, float, float], target: str = "t") -> Scene:
    return replace(SCENE, objects=tuple(SceneObject(i, x, y, R, 0.12) for i, x, y in objects),
                   target=target)


# -- footprint and grasp depth ---------------------------------------------------------------


def test_a_neighbour_just_behind_is_cleared_by_stopping_the_grasp_short() -> None:
    # touching, straight behind the target along the hand axis (+y when pulled out along -y)
    scene = scene_of(("t", 0.30, 0.25), ("n", 0.30, 0.25 + 2 * R + 0.001))
    fp = PRESHAPED
    assert hand_hits(scene, "t", STRAIGHT_OUT, PRESHAPED) == ()
    backoff = grasp_backoff(scene, "t", STRAIGHT_OUT, PRESHAPED)
    # the closed fingers reach furthest beyond the axis
    assert backoff == pytest.approx(fp.closed_reach[0] + R - (2 * R + 0.001))
    assert 0.0 < backoff <= fp.stop_short
    # the full-depth grasp alone would put the fingertips into it
    assert hand_hits(scene, "t", STRAIGHT_OUT, replace(fp, stop_short=0.0)) == ("n",)


def test_a_neighbour_beside_the_object_is_hit_whatever_the_grasp_depth() -> None:
    scene = scene_of(("t", 0.30, 0.25), ("n", 0.30 + 2 * R + 0.001, 0.25))
    assert hand_hits(scene, "t", STRAIGHT_OUT, PRESHAPED) == ("n",)
    # and it asks no stop-short: no depth clears it
    assert grasp_backoff(scene, "t", STRAIGHT_OUT, PRESHAPED) == 0.0


def test_neighbours_beyond_the_fingertips_or_beside_the_strip_ask_nothing() -> None:
    fp = PRESHAPED
    far_behind = 0.25 + max(fp.reach[0], fp.closed_reach[0]) + R + 0.001
    wide = 0.30 + fp.half_width[0] + R + 0.001
    scene = scene_of(("t", 0.30, 0.25), ("back", 0.30, far_behind), ("side", wide, 0.20))
    needed = needed_backoff(scene, "t", [STRAIGHT_OUT, STRAIGHT_OUT], PRESHAPED)
    assert needed.shape == (2, 2)
    assert np.all(np.isneginf(needed))
    assert hand_hits(scene, "t", STRAIGHT_OUT, PRESHAPED) == ()
    assert grasp_backoff(scene, "t", STRAIGHT_OUT, PRESHAPED) == 0.0


def test_hits_come_nearest_first() -> None:
    scene = scene_of(("t", 0.30, 0.30), ("far", 0.30, 0.10), ("near", 0.30, 0.20))
    assert hand_hits(scene, "t", STRAIGHT_OUT, PRESHAPED) == ("near", "far")


def test_a_requested_stop_short_moves_the_grasp_back_but_not_the_pre_grasp() -> None:
    full = grasp_poses((0.3, 0.25), R, 0.12, STRAIGHT_OUT, SCENE)
    short = grasp_poses((0.3, 0.25), R, 0.12, STRAIGHT_OUT, SCENE, min_backoff=0.02)
    assert short.backoff == pytest.approx(0.02)
    assert short.grasp[1, 3] == pytest.approx(full.grasp[1, 3] - 0.02)  # towards the front
    np.testing.assert_allclose(short.pre_grasp, full.pre_grasp, atol=1e-12)
    assert short.grasp_from_object[2, 3] == pytest.approx(0.02)


def test_a_stop_short_beyond_the_grasps_limit_is_refused() -> None:
    limit = GraspOptions().max_backoff
    with pytest.raises(ValueError, match="min_backoff"):
        grasp_poses((0.3, 0.25), R, 0.12, STRAIGHT_OUT, SCENE, min_backoff=limit + 0.001)
    with pytest.raises(ValueError, match="min_backoff"):
        grasp_poses((0.3, 0.25), R, 0.12, STRAIGHT_OUT, SCENE, min_backoff=-0.001)


# -- the clearing search ---------------------------------------------------------------------


def _pickable(scene: Scene, object_id: str, phi: float) -> bool:
    return (math.sin(phi) < 0.0 and leaves_between_walls(scene, object_id, phi, DISC)
            and hand_hits(scene, object_id, phi, PRESHAPED) == ())


def _first_clear(scene: Scene, object_id: str) -> bool:
    obj = scene.object(object_id)
    phi0 = math.atan2(scene.robot.base[1] - obj.y, scene.robot.base[0] - obj.x)
    return any(_pickable(scene, object_id, phi0 + math.radians(k)) for k in range(-70, 71))


def test_a_target_the_hand_reaches_needs_no_pick_but_its_own() -> None:
    scene = scene_of(("t", 0.30, 0.25))
    picks = hand_clearing(scene, "t")
    assert picks is not None and [p.object for p in picks] == ["t"]
    assert _pickable(scene, "t", picks[0].phi)


def flanked() -> Scene:
    """t with a touching neighbour on either side: the hand meets one of them in every direction."""
    gap = 2 * R + 0.001
    return scene_of(("t", 0.30, 0.10), ("left", 0.30 - gap, 0.10), ("right", 0.30 + gap, 0.10))


def test_a_flanked_object_is_freed_by_pulling_one_neighbour_out_at_a_slant() -> None:
    scene = flanked()
    assert hand_clearing(scene, "t", max_picks=1) is None  # not graspable as it stands
    picks = hand_clearing(scene, "t")
    assert picks is not None and len(picks) == 2 and picks[-1].object == "t"
    first = picks[0]
    assert first.object in ("left", "right")
    assert _pickable(scene, first.object, first.phi)
    assert _pickable(scene.without({first.object}), "t", picks[1].phi)


def test_a_pinned_neighbour_is_never_picked_and_the_search_works_around_it() -> None:
    scene = flanked()
    first = hand_clearing(scene, "t")[0].object
    other = "right" if first == "left" else "left"
    around = hand_clearing(scene, "t", pinned=(first,))
    assert around is not None and around[0].object == other and around[-1].object == "t"
    assert hand_clearing(scene, "t", pinned=("left", "right")) is None


@pytest.mark.parametrize("seed", range(8))
def test_every_pick_of_a_sequence_is_clear_at_its_turn_and_none_shorter_exists(seed) -> None:
    scene = generate(GeneratorOptions(n=6), seed)
    picks = hand_clearing(scene, scene.target)
    if picks is None:
        assert not _first_clear(scene, scene.target)
        return
    assert picks[-1].object == scene.target
    removed: set[str] = set()
    for pick in picks:
        assert _pickable(scene.without(removed), pick.object, pick.phi)
        removed.add(pick.object)
    # brute force: no shorter order of picks makes the target graspable
    others = [o.id for o in scene.objects if o.id != scene.target]
    for order in itertools.chain.from_iterable(
            itertools.permutations(others, k) for k in range(len(picks) - 1)):
        gone: set[str] = set()
        ok = True
        for object_id in order:
            ok = _first_clear(scene.without(gone), object_id)
            if not ok:
                break
            gone.add(object_id)
        assert not (ok and _first_clear(scene.without(gone), scene.target)), order


def test_directions_out_of_the_arms_reach_are_left_out_and_a_neighbour_moves_instead() -> None:
    # t can leave only at a slant away from n; once those directions are known to be out of
    # reach (no IK), the search frees another one by moving n.
    scene = scene_of(("t", 0.30, 0.10), ("n", 0.30 - 2 * R - 0.005, 0.10))
    assert [p.object for p in hand_clearing(scene, "t")] == ["t"]
    obj = scene.object("t")
    phi0 = math.atan2(scene.robot.base[1] - obj.y, scene.robot.base[0] - obj.x)
    clear = [phi0 + math.radians(k) for k in range(-70, 71)
             if _pickable(scene, "t", phi0 + math.radians(k))]
    assert clear
    picks = hand_clearing(scene, "t", excluded={"t": tuple(clear)})
    assert picks is not None and [p.object for p in picks] == ["n", "t"]
    assert all(abs(float(wrap(picks[-1].phi - c))) >= EXCLUDED_HALF_WIDTH for c in clear)


def test_a_search_bounded_below_the_fewest_picks_finds_nothing() -> None:
    assert hand_clearing(flanked(), "t", max_states=0) is None
    assert hand_clearing(flanked(), "t", max_picks=2) is not None


# -- in the episode ----------------------------------------------------------------------------


def test_a_target_the_hand_cannot_reach_is_retrieved_after_the_footprint_search_frees_it() -> None:
    # n stands 5 mm to the right of t. The paper's disc finds t free (n blocks only the
    # half-plane facing it); the fingers meet n in every direction the walls leave t, while n
    # can leave at a slant with t behind its fingertips. t's slide-and-pulls (to the left,
    # away from n) are tried first and lie beyond the arm's reach; the recovery relocates n.
    scene = scene_of(("t", 0.20, 0.20), ("n", 0.28, 0.20))
    assert hand_clearing(scene, "t", max_picks=1) is None
    result = run_episode(scene, EpisodeOptions(physics=False, plan_hand="disc"))
    assert result.success, result.failure_reason
    assert result.initial_plan == () and result.relocations == ("n",)
    assert any(r.kind in ("approach_blocked", "reach_blocked")
               and "relocating n first (footprint search)" in r.detail
               for r in result.recoveries)
    assert result.picks_substituted == 1


def test_a_task_layer_planning_for_the_real_hand_moves_the_neighbour_first_itself() -> None:
    scene = scene_of(("t", 0.20, 0.20), ("n", 0.28, 0.20))
    straight_only = replace(robot_hand("jaco6"), slide=False)
    result = run_episode(scene, EpisodeOptions(physics=False, plan_hand="robot",
                                               hand=straight_only))
    assert result.success, result.failure_reason
    assert result.initial_plan == ("n",) and result.relocations == ("n",)
    assert result.picks_substituted == 0
    assert not any(r.kind == "approach_blocked" for r in result.recoveries)



def test_a_target_with_a_neighbour_behind_comes_out_in_physics_disturbing_nothing() -> None:
    # A neighbour 6 mm away, diagonally behind (35 deg off the hand axis): at a full-depth
    # grasp the fingertips would reach into it when the target is pulled straight out;
    # stopping short clears it, and the shallow grasp still carries the target out.
    d, off = 2 * R + 0.006, math.radians(35.0)
    scene = scene_of(("t", 0.30, 0.15), ("n", 0.30 + d * math.sin(off), 0.15 + d * math.cos(off)))
    full_depth = replace(PRESHAPED, stop_short=0.0)
    assert hand_hits(scene, "t", STRAIGHT_OUT, full_depth) == ("n",)
    assert 0.0 < grasp_backoff(scene, "t", STRAIGHT_OUT, PRESHAPED) <= PRESHAPED.stop_short
    result = run_episode(scene, EpisodeOptions(physics=True))
    assert result.success, result.failure_reason
    assert result.relocations == () and result.disturbed == ()
    # taken along a direction only the shallow grasp makes possible
    phi = math.radians(result.steps[-1].approach_deg)
    assert hand_hits(scene, "t", phi, full_depth) == ("n",)
    assert hand_hits(scene, "t", phi, PRESHAPED) == ()


def test_an_object_touching_a_neighbour_is_pulled_out_away_from_it() -> None:
    # 0.5 mm apart, inside the 3 mm collision margin from the start: the pull-out may begin
    # there because it only moves away from the neighbour.
    scene = scene_of(("t", 0.30, 0.20), ("n", 0.30, 0.20 + 2 * R + 0.0005))
    assert near_neighbours(scene, "t", DEFAULT_MARGIN) == ("n",)
    result = run_episode(scene, EpisodeOptions(physics=False))
    assert result.success, result.failure_reason
    assert result.relocations == ()


def test_the_preshaped_hand_stops_short_by_the_side_grasps_limit() -> None:
    assert PRESHAPED.stop_short == GraspOptions().max_backoff


def test_the_incremental_table_gives_the_picks_the_whole_one_gives() -> None:
    from tamp.executor.hand import hand_for
    from tamp.task.clearing import ClearingTables
    from tamp.task.pull import candidate_pulls
    from tamp.task.push import candidate_pushes

    compared = 0
    for n, seed in ((10, 1), (20, 7), (8, 5)):
        scene = generate(GeneratorOptions(n=n), seed)
        hand = hand_for("robot", scene)  # the arm's reach too
        tables = ClearingTables(scene, hand=hand)
        assert hand_clearing(scene, scene.target, hand=hand, tables=tables) == hand_clearing(
            scene, scene.target, hand=hand)
        moves = candidate_pushes(scene) + candidate_pulls(scene)
        for move in moves[::max(len(moves) // 12, 1)]:
            after = move.apply(scene)
            assert hand_clearing(after, scene.target, hand=hand, tables=tables,
                                 max_states=3000) == hand_clearing(
                after, scene.target, hand=hand, max_states=3000)
            # and after a second move, relative to the same base
            for second in candidate_pushes(after)[:2]:
                twice = second.apply(after)
                assert hand_clearing(twice, scene.target, hand=hand, tables=tables,
                                     max_states=500) == hand_clearing(
                    twice, scene.target, hand=hand, max_states=500)
            compared += 1
    assert compared > 20


def test_tables_made_for_other_arguments_are_not_read() -> None:
    from tamp.task.clearing import ClearingTables

    hand = robot_hand("jaco6")
    scene = generate(GeneratorOptions(n=10), 1)
    tables = ClearingTables(scene, hand=hand, half_angle_deg=45.0)
    assert not tables.same_search(70.0, True, hand, None, ())
    assert hand_clearing(scene, scene.target, hand=hand, tables=tables) == hand_clearing(
        scene, scene.target, hand=hand)
