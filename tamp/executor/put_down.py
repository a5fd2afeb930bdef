"""The second half of a pick: deliver the held target home, or put a held obstacle down.

Both start where the pick's retreat left the arm: out of the shelf, or inside it once the held
object has passed its neighbours (:func:`tamp.motion.grasps.clear_travel`). A put-down is:

1. *transfer* (OMPL, holding the object) to above a staging slot, or to the retreat pose of an
   in-shelf spot and then *carry* it in straight (the pick's own retreat, run backwards: from
   where the object, carried in, starts to pass the spot's neighbours, or from outside the
   shelf front where that is nearer);
2. *lower* it straight onto the surface, *release* it (the hand opens to the object's fitted
   opening, the one it came in with), *withdraw* straight back along the hand axis, or, where
   that line fails, the way it came in: straight up, then (in the shelf) the carry backwards;
3. the arm stays where the withdrawal left it, and the next action's transit starts there
   (:meth:`~tamp.executor.arm.Arm.transit`); inside the shelf a way home (OMPL) is planned,
   not run, to prove that the arm can leave.

The object keeps its place in the hand, so it stands upright at the site. Both the staging
table's top and the shelf floor are the plane z = 0 of the world. Planning runs on the
planning world inside :meth:`World.preserved`.
"""

from __future__ import annotations

import math

import numpy as np

from tamp.core.grasp import HeldObject
from tamp.core.segment import Segment, SegmentKind
from tamp.executor.actions import PlanFailure, Stage, planner_failure
from tamp.executor.arm import Arm, Motions
from tamp.executor.checkers import Checkers
from tamp.motion.grasps import grasp_poses, world_from_grasp_frame
from tamp.scene import Scene, SceneObject
from tamp.sim.collision import make_collision_fn
from tamp.task.placement import PutDownSite

__all__ = ["plan_delivery", "plan_put_down"]


def plan_delivery(arm: Arm, held: HeldObject, q_start: np.ndarray, checkers: Checkers
                  ) -> Motions | PlanFailure:
    """Bring the held target back to the home configuration."""
    with arm.world.preserved():
        query = arm.joint_motion(q_start, arm.home, checkers.holding, held)
        result = query.result
        if not result.success:
            return planner_failure(Stage.TRANSFER, held.object_id, "delivery to home",
                                   result.reason)
        transfer = Segment(SegmentKind.MOVE, "transfer",
                           arm.timed(result.path, checker=checkers.holding, held=held))
    return Motions((transfer,),
                   np.asarray(result.path[-1]), result.planner,
                   (query.retried_after,) if query.retried_after else ())


def plan_put_down(arm: Arm, obj: SceneObject, held: HeldObject, site: PutDownSite,
                  q_start: np.ndarray, checkers: Checkers, scene: Scene | None = None,
                  retry: bool = True) -> Motions | PlanFailure:
    """Carry the held obstacle to ``site``, put it down and withdraw.

    ``scene`` is the observed scene whose objects (``obj`` apart) are the in-shelf spot's
    neighbours, which the straight carry passes; default the planning world's as it stands.
    ``retry``: a transfer OMPL does not find is searched again with the bigger budget
    (:meth:`Arm.joint_motion`).
    """
    world, settings = arm.world, arm.settings
    floor_z = 0.0 if site.in_shelf else world.staging.top_z
    where = f"{'shelf spot' if site.in_shelf else 'slot'} ({site.x:.3f}, {site.y:.3f})"
    # world_from_grasp = world_from_object @ inv(grasp_from_object).
    grasp_from_object = held.matrix
    # the robot's own grasp axes, as the pick held it (the Panda's differ from the JACO's)
    place = world_from_grasp_frame((0.0, 0.0, 0.0), site.phi, settings.grasp.hand_axis,
                                   settings.grasp.cylinder_axis)
    object_position = np.array([site.x, site.y, floor_z + obj.height / 2.0])
    place[:3, 3] = object_position - place[:3, :3] @ grasp_from_object[:3, 3]
    above = place.copy()
    above[2, 3] += settings.grasp.lift
    u = np.array([math.cos(site.phi), math.sin(site.phi), 0.0])
    entry = above
    if site.in_shelf:
        # The pick's own retreat, run backwards: straight in from where it would end.
        around = scene if scene is not None else world.observe_scene()
        poses = grasp_poses(site.xy, obj.radius, obj.height, site.phi, around,
                            settings.grasp, exclude=(obj.id,))
        entry = place.copy()
        entry[:3, 3] += poses.retreat[:3, 3] - poses.grasp[:3, 3]
    withdraw = place.copy()
    withdraw[:3, 3] += (obj.radius + settings.grasp.standoff) * u
    with world.preserved():
        entry_ik = arm.ik(entry, q_start, checkers.holding, held)
        if entry_ik is None:
            return PlanFailure(Stage.IK, obj.id, f"no verified IK to reach {where}")
        carry = None
        q_above = entry_ik.q
        if site.in_shelf:
            carry = arm.line(entry, above, entry_ik.q, checkers.holding, held)
            if carry is None:
                return PlanFailure(Stage.CARTESIAN, obj.id, f"no smooth carry into {where}")
            q_above = carry[1]
        lower = arm.line(above, place, q_above, checkers.lifting, held)
        if lower is None:
            return PlanFailure(Stage.CARTESIAN, obj.id, f"no smooth lowering onto {where}")
        transfer_query = arm.joint_motion(q_start, entry_ik.q, checkers.holding, held,
                                          retry=retry)
        transfer = transfer_query.result
        if not transfer.success:
            return planner_failure(Stage.TRANSFER, obj.id, f"transfer of {obj.id}", transfer.reason)
        carried = arm.timed(transfer.path, checker=checkers.holding, held=held)
        # After the release the object stands at the site: check the withdrawal against it.
        world.set_object_pose(obj.id, world.standing_pose(obj.id, site.x, site.y, floor_z))
        # the hand re-opens to the object's own opening and withdraws with it
        preshape = checkers.preshape
        with make_collision_fn(world, margin=settings.margin, fingers=preshape,
                               ignore=(("hand", obj.id),)) as after_touching, \
                make_collision_fn(world, margin=settings.margin, fingers=preshape) as after:
            back = arm.line(place, withdraw, lower[1], after_touching, detour=False)
            if back is not None:
                withdrawal = [back[0]]
                q_back = back[1]
            else:
                # The way in, run backwards: in the shelf, up as it came down and out as it
                # was carried in; on the open table, straight up past the object's top (the
                # Panda's fingers still straddle it a lift above the lowering's start). A
                # withdrawal towards the base can need an IK branch flip that a straight line
                # forbids; these lines follow the lowering's and the carry's own branches.
                over = place.copy()
                over[2, 3] += obj.height + settings.grasp.lift
                legs = [(place, above), (above, entry)] if site.in_shelf else [(place, over)]
                withdrawal, q_back = [], lower[1]
                for a, b in legs:
                    leg = arm.line(a, b, q_back, after_touching, detour=False)
                    if leg is None:
                        return PlanFailure(Stage.CARTESIAN, obj.id,
                                           f"no smooth withdrawal from {where}")
                    withdrawal.append(leg[0])
                    q_back = leg[1]
            # only the last leg is the "withdraw": the hand is clear of the object after it
            labels = ["rise"] * (len(withdrawal) - 1) + ["withdraw"]
            # The arm stays where the withdrawal leaves it: the next action's transit starts
            # there (Arm.transit). Inside the shelf, a way home proves that it can leave
            # with the object standing at the spot; it is not run.
            home_query = (None if not site.in_shelf
                          else arm.joint_motion(q_back, arm.home, after, None))
            if home_query is not None and not home_query.result.success:
                return planner_failure(Stage.RETURN, obj.id, "return home",
                                       home_query.result.reason)
    segments = (
        Segment(SegmentKind.MOVE, "transfer", carried),
        *((Segment(SegmentKind.MOVE, "carry", carry[0]),) if carry is not None else ()),
        Segment(SegmentKind.MOVE, "lower", lower[0]),
        Segment(SegmentKind.RELEASE, "release", object_id=obj.id,
                place_at=(site.x, site.y, floor_z), fingers=checkers.preshape),
        *(Segment(SegmentKind.MOVE, label, leg)
          for label, leg in zip(labels, withdrawal, strict=True)),
    )
    retried = tuple(q.retried_after for q in (transfer_query, home_query)
                    if q is not None and q.retried_after)
    return Motions(segments, np.asarray(q_back), transfer.planner, retried)
