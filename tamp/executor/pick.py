"""The pick action planner: grasp an object along a direction, then deliver or put it down.

A pick of object o along world direction phi is, from the current arm configuration:

1. *transit* (OMPL) to the pre-grasp, the hand opened to fit o first (its fitted opening,
   :func:`tamp.robots.hand.fitted_opening`; the named preshape without a ``finger_fit``);
2. *approach*: a straight Cartesian line into the grasp (the hand may touch o, nothing else);
3. close the fingers and attach o;
4. *lift* o straight up by the grasp's lift, then *retreat* straight along phi until o has
   passed its neighbours (:func:`~tamp.motion.grasps.clear_travel`; at most out of the shelf),
   or, for a slide-and-pull (:mod:`tamp.task.slide`), slide along phi, turn about o's axis and
   leave straight along the slide's exit (one Cartesian move through
   :func:`~tamp.motion.grasps.slide_poses`);
5. the target is delivered home; an obstacle is put down at the first site of the action's
   sites that works (:mod:`tamp.executor.put_down`).

:class:`PickPlanner` plans on the planning world and returns an
:class:`~tamp.executor.actions.ActionPlan` or a typed
:class:`~tamp.executor.actions.PlanFailure`; which direction or object to try next is the
recovery policy's business (:mod:`tamp.executor.policy`).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from tamp.core.grasp import GraspPoses, HeldObject
from tamp.core.hand import HandKind, HandModel
from tamp.core.segment import Segment, SegmentKind
from tamp.executor.actions import (
    ActionPlan,
    PickAction,
    PlanFailure,
    Recovery,
    RecoveryKind,
    Stage,
    planner_failure,
)
from tamp.executor.arm import CARTESIAN_STEP, Arm, Motions
from tamp.executor.checkers import Checkers, near_neighbours
from tamp.executor.put_down import plan_delivery, plan_put_down
from tamp.motion.grasps import cartesian_waypoints, grasp_poses, slide_poses
from tamp.robots.hand import fingertip_points, footprint
from tamp.scene import Scene, SceneObject
from tamp.sim.ik import GraspIK, solve_grasp_ik
from tamp.task.hand import PRESHAPED, grasp_backoff
from tamp.task.placement import PutDownSite
from tamp.task.slide import Slide

__all__ = ["BACK_CLEARANCE_STEPS", "Faults", "PickPlanner", "closable_grasp"]

_log = logging.getLogger(__name__)

#: Extra fingertip clearance from the back wall tried when the closed hand touches it (m).
BACK_CLEARANCE_STEPS = (0.0, 0.012, 0.024)
#: Random seeds tried for other IK branches of a pose (:meth:`Arm.other_branches`); on the
#: Panda about half of them give a verified grasp.
BRANCH_SEEDS = 8
#: Other pre-grasp IK branches an approach tries when its first one cannot follow the straight
#: line in and nothing is in the hand's way.
OTHER_BRANCHES = 4
#: Other grasp IK branches the target's pick tries when no way home is found from the first.
DELIVERY_BRANCHES = 2


@dataclass
class Faults:
    """Failures injected on purpose, to drill the recoveries (``EpisodeOptions.faults``).

    Attributes
    ----------
    ik : int
        The first ``ik`` picks planned report an IK failure.
    planner : int
        The first ``planner`` transit queries report a timeout.
    """

    ik: int = 0
    planner: int = 0

    def take_ik(self) -> bool:
        """Whether to inject an IK failure now (one fewer left)."""
        self.ik, taken = _take(self.ik)
        return taken

    def take_planner(self) -> bool:
        """Whether to inject a planner timeout now (one fewer left)."""
        self.planner, taken = _take(self.planner)
        return taken


def _take(left: int) -> tuple[int, bool]:
    """What is left after one more is taken from ``left``, and whether one was."""
    return max(left - 1, 0), left > 0


def closable_grasp(arm: Arm, scene: Scene, obj: SceneObject, phi: float, q_start,
                   checkers: Checkers, hand: HandModel = PRESHAPED, slide: Slide | None = None,
                   full_retreat: bool = False, seeds: Sequence[np.ndarray] | None = None,
                   ) -> tuple[GraspPoses, GraspIK | None]:
    """Grasp poses and IK whose grasp stays valid once the fingers close on the object.

    The grasp of a pick (:class:`PickPlanner`), also what ``scripts/reachability_map.py``
    measures. It stops short of the object's axis as far as the fingertips need to pass in
    front of the neighbours behind it (:func:`~tamp.task.hand.grasp_backoff`). It is solved
    with the hand at ``checkers.preshape`` (the fitted opening); closing moves the
    fingertips, which near the back wall can then touch it. Then the grasp is taken a little
    further from the wall (more backoff), up to :data:`BACK_CLEARANCE_STEPS`.

    Parameters
    ----------
    arm : Arm
        Its world, settings (grasp, IK) and random generator (IK restarts) are used.
    scene : Scene
        The observed scene: the back wall and the neighbours behind ``obj``.
    obj : SceneObject
        The object to grasp, where it stands.
    phi : float
        World pull-out direction (rad).
    q_start : array_like
        The arm's configuration (rad): the first IK seed, then home.
    checkers : Checkers
        The pick's checkers for ``obj`` (``free``, ``touching``, ``holding``,
        ``pulling_lift``).
    hand : HandModel
        The footprint for the stop-short when the hand comes in with the named preshape.
    slide : Slide, optional
        For a slide-and-pull, the retreat pose whose IK is verified is the slide's exit.
    full_retreat : bool
        Retreat straight the whole way out of the shelf, not only until ``obj`` has passed
        its neighbours (:func:`~tamp.motion.grasps.clear_travel`).
    seeds : sequence of ndarray, optional
        The grasp IK's first seeds (rad); default ``q_start``, then home.

    Returns
    -------
    (GraspPoses, GraspIK or None)
        The last poses tried, and their IK, or None when no step gave a closable grasp.
    """
    settings = arm.settings
    poses, ik = None, None
    opening = checkers.preshape
    fitted = opening != arm.world.robot.finger_preshape
    min_backoff = min(grasp_backoff(scene, obj.id, phi,
                                    _hand_at(arm, hand, opening, obj.radius) if fitted
                                    else hand),
                      settings.grasp.max_backoff)
    # the back-wall rule reads the fingertips of the opening the hand comes in with
    tips = fingertip_points(arm.world.robot, opening) if fitted else settings.grasp.fingertips
    for extra in BACK_CLEARANCE_STEPS:
        grasp = replace(settings.grasp, back_clearance=settings.grasp.back_clearance + extra,
                        max_backoff=settings.grasp.max_backoff + extra, fingertips=tips,
                        min_retreat=math.inf if full_retreat else settings.grasp.min_retreat)
        poses = grasp_poses((obj.x, obj.y), obj.radius, obj.height, phi, scene, grasp,
                            min_backoff=min_backoff)
        if slide is not None:
            exit_pose = slide_poses(poses, obj.radius, slide.distance, slide.exit_phi, grasp)[-1]
            exit_pose.flags.writeable = False
            poses = replace(poses, retreat=exit_pose)
        ik = solve_grasp_ik(arm.world, poses, obj.id, approach_checker=checkers.free,
                            grasp_checker=checkers.touching,
                            retreat_checker=checkers.holding, rng=arm.rng,
                            seeds=(q_start, arm.home) if seeds is None else seeds,
                            options=settings.ik)
        if ik is None:
            return poses, None
        held = HeldObject(obj.id, poses.grasp_from_object)
        if checkers.pulling_lift.is_valid(ik.grasp.q, held):
            return poses, ik
        if poses.backoff == min_backoff and extra > 0.0:
            break  # not a back-wall case: more clearance changes nothing
    return poses, None


def _hand_at(arm: Arm, hand: HandModel, opening: tuple[float, ...], radius: float
             ) -> HandModel:
    """The footprint of the hand opened to ``opening``, for the grasp's stop-short.

    Narrower fingers reach further beyond the object's axis than the preshaped ones, so
    the stop-short that clears a neighbour behind the object is reckoned with the fingers
    the hand really comes in with (measured on the URDF, margin included).
    """
    f = footprint(arm.world.robot, opening, arm.settings.margin)
    return HandModel(HandKind.ROBOT, radii=(radius,), half_width=(f.half_width,),
                     reach=(f.reach,), closed_half_width=(f.closed_half_width,),
                     closed_reach=(f.closed_reach,), palm_half_width=f.palm_half_width,
                     stop_short=hand.stop_short)


def _cut_short(obj: SceneObject, poses: GraspPoses) -> bool:
    """Whether the straight retreat of ``poses`` ends before ``obj`` has left the shelf."""
    left = poses.retreat[1, 3] - poses.grasp[1, 3]  # the held object's travel along y (m)
    return obj.y + left + obj.radius > 1e-6


class PickPlanner:
    """Plans :class:`PickAction` values on the planning world.

    The collision checkers of a pick depend on the object and on the observed scene; they are
    made once per object and observation, and dropped at the next :meth:`observe`. A pick
    whose put-down sites all failed is kept until the next plan: the policy then hands out the
    same pick with other sites (spots inside the shelf once no staging slot took the object),
    and only the put-down is planned again.

    Parameters
    ----------
    arm : Arm
        Motion queries on the planning world.
    faults : Faults, optional
        Failures to inject.
    hand : HandModel
        The hand's footprint, for how far a grasp must stop short of the object's axis.
    """

    def __init__(self, arm: Arm, faults: Faults | None = None,
                 hand: HandModel = PRESHAPED) -> None:
        self.arm = arm
        self.hand = hand
        self.faults = faults if faults is not None else Faults()
        self._scene: Scene | None = None
        self._checkers: Checkers | None = None
        self._kept: tuple[tuple, tuple[Motions, GraspPoses]] | None = None

    def observe(self, scene: Scene) -> None:
        """Plan from now on for ``scene`` (the planning world must show it)."""
        self.close()
        self._scene = scene

    def close(self) -> None:
        """Release the collision checkers."""
        self._kept = None
        if self._checkers is not None:
            self._checkers.close()
            self._checkers = None

    def _checkers_for(self, object_id: str) -> Checkers:
        if self._checkers is None or self._checkers.object_id != object_id:
            self.close()
            assert self._scene is not None, "observe() a scene before planning"
            margin = self.arm.settings.margin
            opening = self.arm.opening(self._scene.object(object_id).radius)
            self._checkers = Checkers(self.arm.world, object_id, margin,
                                      near_neighbours(self._scene, object_id, margin),
                                      preshape=opening)
        return self._checkers

    def plan(self, action: PickAction) -> ActionPlan | PlanFailure:
        """The pick's motions, then the delivery or the first put-down site that works."""
        assert self._scene is not None, "observe() a scene before planning"
        scene = self._scene
        obj = scene.object(action.object)
        checkers = self._checkers_for(obj.id)
        same_pick = (action.decision, action.phi, action.slide)
        kept, self._kept = self._kept, None
        if kept is not None and kept[0] == same_pick:
            picked = kept[1]  # other sites for the pick planned last: the put-down alone
        else:
            if self.faults.take_ik():
                return PlanFailure(Stage.IK, obj.id, f"injected IK failure for {obj.id}",
                                   injected=True)
            picked = self._pick(obj, action.phi, checkers, self.faults.take_planner(),
                                action.slide)
            if isinstance(picked, PlanFailure):
                return picked
        rest, site = self._rest(action, obj, picked, checkers)
        if isinstance(rest, PlanFailure) and action.slide is None and _cut_short(obj, picked[1]):
            # the joint-space move from a retreat cut short can fail where the whole way out
            # of the shelf leads on: try the pick once more with the full straight retreat
            whole = self._pick(obj, action.phi, checkers, False, None, full_retreat=True)
            if not isinstance(whole, PlanFailure):
                _log.debug("%s: the transfer from the short retreat failed (%s); retreating "
                           "the whole way out", obj.id, rest.detail)
                picked = whole  # also what other sites start from, if these fail too
                rest, site = self._rest(action, obj, whole, checkers)
        if isinstance(rest, PlanFailure) and action.sites is None and action.slide is None:
            # a contorted grasp branch can leave the target in a pocket with no way home
            # that OMPL finds: other branches of the same grasp, retreating all the way out
            branches = self.arm.other_branches(picked[1].grasp, checkers.touching,
                                               BRANCH_SEEDS)
            for q_seed in itertools.islice(branches, DELIVERY_BRANCHES):
                other = self._pick(obj, action.phi, checkers, False, None, full_retreat=True,
                                   seeds=(q_seed,))
                if isinstance(other, PlanFailure):
                    continue
                again, _ = self._rest(action, obj, other, checkers)
                if not isinstance(again, PlanFailure):
                    _log.debug("%s: the delivery failed (%s); another grasp branch delivers",
                               obj.id, rest.detail)
                    picked, rest = other, again
                    break
        if isinstance(rest, PlanFailure):
            if action.sites is not None and rest.stage == Stage.PLACEMENT:
                self._kept = (same_pick, picked)
            return rest
        pick = picked[0]
        recoveries = tuple(Recovery(RecoveryKind.PLANNER_BUDGET, obj.id,
                                    f"OMPL first attempt: {reason}; the retry with a bigger "
                                    f"budget succeeded")
                           for motions in (pick, rest) for reason in motions.retried_after)
        return ActionPlan(action, pick.segments + rest.segments, pick.planner, site, recoveries)

    def _rest(self, action: PickAction, obj: SceneObject,
              picked: tuple[Motions, GraspPoses], checkers: Checkers
              ) -> tuple[Motions | PlanFailure, PutDownSite | None]:
        """What follows the retreat: the delivery home, or the first of the action's put-down
        sites that works (and that site)."""
        pick, poses = picked
        held = HeldObject(obj.id, poses.grasp_from_object)
        if action.sites is None:
            return plan_delivery(self.arm, held, pick.q_end, checkers), None
        last, timed_out = None, []
        # every site with the first budget, then those whose transfer OMPL did not find with
        # the bigger one: a far slot the arm barely reaches costs a whole retry budget,
        # spent only once no nearer site took the object
        for candidate in action.sites:
            result = plan_put_down(self.arm, obj, held, candidate, pick.q_end, checkers,
                                   self._scene, retry=False)
            if not isinstance(result, PlanFailure):
                return result, candidate
            _log.debug("put-down of %s at %s failed: %s", obj.id, candidate, result.detail)
            last = result
            if result.stage == Stage.TRANSFER and result.motion_reason == "timeout":
                timed_out.append(candidate)
        for candidate in timed_out:
            result = plan_put_down(self.arm, obj, held, candidate, pick.q_end, checkers,
                                   self._scene)
            if not isinstance(result, PlanFailure):
                return result, candidate
            last = result
        detail = f" (last: {last.detail})" if last is not None else ""
        return PlanFailure(Stage.PLACEMENT, obj.id, f"no staging slot or free spot inside the "
                           f"shelf takes {obj.id}{detail}"), None

    # ----------------------------------------------------------------- the grasp
    def _closable_grasp(self, obj: SceneObject, phi: float, q_start, checkers: Checkers,
                        slide: Slide | None = None, full_retreat: bool = False,
                        seeds: Sequence[np.ndarray] | None = None
                        ) -> tuple[GraspPoses, GraspIK | None]:
        assert self._scene is not None, "observe() a scene before planning"
        return closable_grasp(self.arm, self._scene, obj, phi, q_start, checkers, self.hand,
                              slide, full_retreat, seeds)

    def _objects_in_the_way(self, poses: GraspPoses, object_id: str, q_start,
                            checkers: Checkers) -> tuple[str, ...]:
        """Other objects the hand meets at the pre-grasp or the grasp, by IK without collisions.

        The planar model's gripper disc is narrower than the real preshaped hand, so a
        direction the task layer finds free can still put a finger into a neighbour: that
        neighbour is then the one to relocate first.
        """
        hits: set[str] = set()
        for pose, checker in ((poses.grasp, checkers.touching),
                              (poses.pre_grasp, checkers.free)):
            ik = self.arm.ik(pose, q_start, None)
            if ik is not None:
                hits |= self.arm.objects_met(checker.colliding(ik.q))
        return tuple(sorted(hits - {object_id}))

    def _retreat(self, poses: GraspPoses, lifted, q_lifted, held: HeldObject,
                 checkers: Checkers, slide: Slide | None):
        """The move out of the shelf from the lifted grasp: straight along the grasp's phi, or
        a slide-and-pull. The slide leaves the touching neighbours (``pulling`` lets the held
        object be near them) and must stay straight to keep moving away from them; the turn
        and the pull then keep the margin from everything (``holding``)."""
        arm = self.arm
        if slide is None:
            # ``pulling`` lets the held object be near its touching neighbours, which only a
            # straight line away from them vouches for: a detour swings it through them
            line = arm.line(lifted, poses.retreat, q_lifted, checkers.pulling, held,
                            detour=not checkers.near)
            return None if line is None else ((Segment(SegmentKind.MOVE, "retreat", line[0]),),
                                              line[1])
        radius = self._scene.object(held.object_id).radius
        keys = slide_poses(poses, radius, slide.distance, slide.exit_phi, arm.settings.grasp)
        first = arm.line(keys[0], keys[1], q_lifted, checkers.pulling, held, detour=False)
        if first is None:
            return None
        rest = arm.through(keys[1:], first[1], checkers.holding, held)
        if rest is None:
            return None
        return ((Segment(SegmentKind.MOVE, "slide", first[0]),
                 Segment(SegmentKind.MOVE, "turn-and-pull", rest[0])), rest[1])

    def _pick(self, obj: SceneObject, phi: float, checkers: Checkers,
              inject_planner_failure: bool, slide: Slide | None = None,
              full_retreat: bool = False, seeds: Sequence[np.ndarray] | None = None
              ) -> tuple[Motions, GraspPoses] | PlanFailure:
        """Plan transit, approach, close, lift and retreat for pulling ``obj`` out along phi
        (or sliding along it, then out along ``slide.exit_phi``); ``seeds``: the grasp IK's
        first seeds (default home; the transit starts where the arm stands)."""
        arm, scene = self.arm, self._scene
        world = arm.world
        here = arm.here()
        # IK is seeded from home wherever the arm stands: the branches the reach model was
        # measured with, which OMPL reaches in fewer checks than those near the table
        q_seed = arm.home
        u = (math.cos(phi), math.sin(phi))
        closing = [n.id for n in map(scene.object, checkers.near)
                   if (n.x - obj.x) * u[0] + (n.y - obj.y) * u[1] > 1e-9]
        if closing:
            return PlanFailure(Stage.CARTESIAN, obj.id, f"pulling {obj.id} out along "
                               f"{math.degrees(phi) % 360:.1f} deg would close on "
                               f"{', '.join(closing)}")
        with world.preserved():
            poses, ik = self._closable_grasp(obj, phi, q_seed, checkers, slide, full_retreat,
                                             seeds)
            held = HeldObject(obj.id, poses.grasp_from_object)
            if ik is None:
                blocking = self._objects_in_the_way(poses, obj.id, q_seed, checkers)
                if blocking:
                    return PlanFailure(Stage.APPROACH, obj.id, f"the hand would hit "
                                       f"{', '.join(blocking)} at the grasp of {obj.id}",
                                       blocking=blocking)
                return PlanFailure(Stage.IK, obj.id, f"no verified IK for {obj.id} at "
                                                     f"{math.degrees(phi) % 360:.1f} deg")
            approach = arm.line(poses.pre_grasp, poses.grasp, ik.pre_grasp.q,
                                checkers.touching, detour=False)
            q_pre = ik.pre_grasp.q
            if approach is None:
                line = cartesian_waypoints(poses.pre_grasp, poses.grasp, CARTESIAN_STEP)
                blocking = tuple(b for b in arm.hits_on_line(line, ik.pre_grasp.q,
                                                             checkers.touching) if b != obj.id)
                # with nothing in the hand's way, the pre-grasp's IK branch may have run into
                # a joint limit or the shelf part-way in (the Panda's redundant elbow): other
                # branches can follow the whole line
                branches = () if blocking else arm.other_branches(
                    poses.pre_grasp, checkers.free, BRANCH_SEEDS)
                for q_other in itertools.islice(branches, OTHER_BRANCHES):
                    approach = arm.line(poses.pre_grasp, poses.grasp, q_other,
                                        checkers.touching, detour=False)
                    if approach is not None:
                        q_pre = q_other
                        break
            if approach is None:
                return PlanFailure(Stage.APPROACH, obj.id,
                                   f"the straight approach to {obj.id} is blocked"
                                   + (f" by {', '.join(blocking)}" if blocking else ""),
                                   blocking=blocking)
            lifted = poses.grasp.copy()
            lifted[2, 3] = poses.retreat[2, 3]
            lift = arm.line(poses.grasp, lifted, approach[1], checkers.pulling_lift, held,
                            detour=not checkers.near)
            retreat = None if lift is None else self._retreat(poses, lifted, lift[1], held,
                                                              checkers, slide)
            if lift is None or retreat is None:
                how = "" if slide is None else (f" (slide {slide.distance * 100:.0f} cm, out "
                                                f"along {math.degrees(slide.exit_phi) % 360:.1f}"
                                                " deg)")
                return PlanFailure(Stage.CARTESIAN, obj.id,
                                   f"no smooth retreat for {obj.id}{how}")
            transit = arm.transit(here, q_pre, checkers.free, checkers.preshape,
                                  inject_failure=inject_planner_failure)
            if not transit.result.success:
                return planner_failure(Stage.TRANSIT, obj.id, f"transit to {obj.id}",
                                       transit.result.reason)
        segments = (
            # the hand opens to fit the object before it leaves: transit, pre-grasp and
            # approach were checked with that opening
            *transit.segments,
            Segment(SegmentKind.MOVE, "approach", approach[0]),
            Segment(SegmentKind.CLOSE, "grasp", object_id=obj.id,
                    grasp_from_object=poses.grasp_from_object),
            Segment(SegmentKind.MOVE, "lift", lift[0]),
            *retreat[0],
        )
        return Motions(segments, retreat[1], transit.result.planner,
                       transit.retried_after), poses
