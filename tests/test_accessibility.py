"""The exact accessibility test agrees with dense angular sampling by an independent checker.

The reference checker below shares no code with :mod:`tamp.task.geometry`. It tests one world
direction phi at a time, straight from the model in docs/design.md ("Exact accessibility"):

* obstacle j (C-space radius R = r_i + r_s + r_j + r_g) blocks the ray from object i's centre
  along u = (cos phi, sin phi) iff it lies ahead (dot(c_j - c_i, u) > 0) and the ray passes
  closer than R to its centre (|cross(c_j - c_i, u)| < R). For a neighbour closer than R this is
  exactly the half-plane of directions facing it (open point 1, the 90 deg clamp);
* the walls (open point 6): a direction with sin phi >= 0 never leaves; otherwise the centre
  line crosses y = 0 at x_e = x0 + y0 cos(phi) / (-sin phi), which must satisfy x_e >= c when
  cos phi < 0 and x_e <= W - c when cos phi > 0, with c = r_i + r_s + r_g; cos phi = 0 is never
  wall-blocked;
* the direction must lie in the workspace cone |phi - phi0| <= half-angle, phi0 the bearing
  from the object to the robot base.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tamp.generator import GeneratorOptions, generate
from tamp.scene import RobotSpec, Scene, SceneObject, Shelf
from tamp.task.geometry import Layout, free_intervals, is_accessible

SAMPLES = 20_000
#: A sampled direction counts as robustly free when it and its neighbours this far away (rad)
#: are free: its free interval is then wider than the exact test's MIN_FREE_WIDTH (1e-9 rad).
NUDGE = 1e-7
#: Sampled directions this close (rad) to a free interval's end are not compared pointwise:
#: the two implementations round differently within a few ulps of a tangent.
EDGE = 1e-9


def reference_free(scene: Scene, i: int, theta: np.ndarray) -> np.ndarray:
    """Free mask of approach-frame directions theta (rad) of object i, by docs/design.md's model."""
    objects = scene.objects
    target = objects[i]
    x0, y0 = target.x, target.y
    bx, by = scene.robot.base
    r_g, r_s = scene.robot.gripper_radius, scene.safety_margin
    phi = math.atan2(by - y0, bx - x0) + theta
    ux, uy = np.cos(phi), np.sin(phi)

    in_cone = np.abs(theta) <= math.radians(scene.robot.approach_half_angle_deg)

    c = target.radius + r_s + r_g
    leaves = uy < 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        x_exit = x0 + y0 * ux / -uy
    clear_left = np.where(ux < 0.0, x_exit >= c, True)
    clear_right = np.where(ux > 0.0, x_exit <= scene.shelf.width - c, True)
    walls_ok = leaves & clear_left & clear_right

    blocked = np.zeros(theta.shape, dtype=bool)
    for k, o in enumerate(objects):
        if k == i:
            continue
        dx, dy = o.x - x0, o.y - y0
        reach = target.radius + r_s + o.radius + r_g
        ahead = dx * ux + dy * uy > 0.0
        miss_distance = np.abs(dx * uy - dy * ux)
        blocked |= ahead & (miss_distance < reach)
    return in_cone & walls_ok & ~blocked


@st.composite
def small_scenes(draw: st.DrawFn) -> tuple[Scene, int]:
    """A valid scene of 1 to 9 objects with varied shelf, robot and margins, and an object."""
    width = draw(st.floats(0.15, 0.9))
    depth = draw(st.floats(0.2, 0.6))
    base = (draw(st.floats(-0.4, width + 0.4)), draw(st.floats(-0.6, -0.02)))
    robot = RobotSpec(base=base, gripper_radius=draw(st.floats(0.005, 0.06)),
                      approach_half_angle_deg=draw(st.sampled_from([30.0, 45.0, 60.0])
                                                   | st.floats(5.0, 85.0)))
    objects: list[SceneObject] = []
    for k in range(draw(st.integers(1, 9))):
        r = draw(st.floats(0.02, 0.045))
        x_max, y_max = width - r - 1e-12, depth - r - 1e-12  # rounding stays inside
        if objects and draw(st.booleans()):
            # Crowd the first object, so that blocked and multi-gap cases are common.
            first = objects[0]
            distance = draw(st.floats(first.radius + r, first.radius + r + 0.25))
            bearing = draw(st.floats(-math.pi, 0.0) | st.floats(-math.pi, math.pi))
            x = first.x + distance * math.cos(bearing)
            y = first.y + distance * math.sin(bearing)
        else:
            # Against a wall is where the wall rule and the clamp interact; make it common.
            x = draw(st.sampled_from([r, x_max]) | st.floats(r, x_max))
            y = draw(st.sampled_from([r, y_max]) | st.floats(r, y_max))
        inside = r <= x <= x_max and r <= y <= y_max
        if inside and all(math.hypot(x - o.x, y - o.y) >= r + o.radius + 1e-12
                          for o in objects):
            objects.append(SceneObject(f"o{k}", x, y, r))
    i = draw(st.just(0) | st.integers(0, len(objects) - 1))
    scene = Scene(target=objects[i].id, objects=tuple(objects), robot=robot,
                  shelf=Shelf(width=width, depth=depth),
                  safety_margin=draw(st.floats(0.0, 0.01))).validated()
    return scene, i


def sample_directions(scene: Scene) -> tuple[np.ndarray, float]:
    """SAMPLES directions evenly spread over the open cone (rad), and their spacing."""
    half = math.radians(scene.robot.approach_half_angle_deg)
    step = 2.0 * half / SAMPLES
    return -half + step * (np.arange(SAMPLES) + 0.5), step


@dataclass(frozen=True)
class Comparison:
    """The exact free set and the reference, evaluated at the sampled directions."""

    theta: np.ndarray
    step: float
    free: np.ndarray  # exact free intervals (rad), shape (K, 2)
    sampled: np.ndarray  # reference says free
    robust: np.ndarray  # reference says free, and NUDGE to either side too
    exact_inside: np.ndarray  # inside an exact free interval, farther than EDGE from its ends
    near_edge: np.ndarray  # within EDGE of an exact interval's end


def compare(scene: Scene, i: int) -> Comparison:
    layout = Layout.from_scene(scene)
    theta, step = sample_directions(scene)
    free = free_intervals(layout, i, layout.all_present())
    sampled = reference_free(scene, i, theta)
    robust = (sampled & reference_free(scene, i, theta - NUDGE)
              & reference_free(scene, i, theta + NUDGE))
    exact_inside = np.zeros(theta.shape, dtype=bool)
    near_edge = np.zeros(theta.shape, dtype=bool)
    for lo, hi in free.tolist():
        exact_inside |= (theta > lo + EDGE) & (theta < hi - EDGE)
        near_edge |= (np.abs(theta - lo) <= EDGE) | (np.abs(theta - hi) <= EDGE)
    return Comparison(theta, step, free, sampled, robust, exact_inside, near_edge)


PROPERTY = settings(max_examples=300, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(small_scenes())
def test_a_sampled_free_direction_implies_accessible(case: tuple[Scene, int]) -> None:
    scene, i = case
    layout = Layout.from_scene(scene)
    c = compare(scene, i)
    if c.robust.any():
        assert is_accessible(layout, i, layout.all_present()), \
            f"sampling finds {np.degrees(c.theta[c.robust][0]):.4f} deg free"


@PROPERTY
@given(small_scenes())
def test_every_wide_free_interval_contains_a_sampled_free_direction(
        case: tuple[Scene, int]) -> None:
    c = compare(*case)
    for lo, hi in c.free.tolist():
        if hi - lo > 2.0 * c.step:
            inside = (c.theta > lo) & (c.theta < hi)
            assert c.sampled[inside].any(), \
                f"[{math.degrees(lo):.4f}, {math.degrees(hi):.4f}] deg has no free sample"


@PROPERTY
@given(small_scenes())
def test_every_free_interval_midpoint_is_free_by_the_reference(case: tuple[Scene, int]) -> None:
    scene, i = case
    layout = Layout.from_scene(scene)
    free = free_intervals(layout, i, layout.all_present())
    if free.shape[0]:
        assert reference_free(scene, i, free.mean(axis=1)).all(), np.degrees(free).tolist()


@PROPERTY
@given(small_scenes())
def test_exact_free_set_and_the_reference_agree_at_every_sample(
        case: tuple[Scene, int]) -> None:
    c = compare(*case)
    assert not np.any(c.exact_inside & ~c.sampled), "the exact test frees a blocked direction"
    assert not np.any(c.robust & ~c.exact_inside & ~c.near_edge), \
        "the exact test misses a free direction"


CROWDED = {
    "paper": GeneratorOptions(n=12, target_rule="random"),
    # A wide cone, a thin hand and a base close to the opening give several gaps per object.
    "wide-cone": GeneratorOptions(n=10, target_rule="random", approach_half_angle_deg=80.0,
                                  gripper_radius=0.01, area=(0.8, 0.5), base=(0.45, -0.05)),
}


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("kind", list(CROWDED))
def test_exact_free_set_and_the_reference_agree_for_every_object_of_crowded_scenes(
        kind: str, seed: int) -> None:
    scene = generate(CROWDED[kind], seed)
    layout = Layout.from_scene(scene)
    for i in range(layout.n):
        c = compare(scene, i)
        assert not np.any(c.exact_inside & ~c.sampled), scene.ids[i]
        assert not np.any(c.robust & ~c.exact_inside & ~c.near_edge), scene.ids[i]
        if c.robust.any():
            assert is_accessible(layout, i, layout.all_present()), scene.ids[i]
        if c.free.shape[0] and np.max(np.diff(c.free, axis=1)) > 2.0 * c.step:
            assert c.robust.any(), scene.ids[i]


# ----------------------------------------- the reference itself, on known cases
def test_reference_frees_the_whole_cone_of_a_lone_central_object() -> None:
    scene = Scene(target="t", objects=(SceneObject("t", 0.30, 0.10, 0.03),)).validated()
    theta, _ = sample_directions(scene)
    assert reference_free(scene, 0, theta).all()


def test_reference_applies_both_wall_rules_to_an_object_against_the_left_wall() -> None:
    # c = 0.03 + 0.002 + 0.035 = 0.067 > x0: no heading to the left (-x) gets out, and heading
    # right the centre line must cross y = 0 at most 0.6 - c = 0.533 m from the left wall.
    scene = Scene(target="t", objects=(SceneObject("t", 0.03, 0.20, 0.03),)).validated()
    phi0 = math.degrees(math.atan2(-0.40, 0.27))  # -56 deg; straight out is theta = -34 deg
    theta_deg = np.array([-40.0, -35.0, -90.0 - phi0, -30.0, 0.0, 30.0, 45.0])
    # world heading:      -96    -91     -90          -86    -56   -26   -11 deg
    # exit x_e (m):      wall   wall    0.03         0.04   0.17  0.44  1.06
    expected = [False, False, True, True, True, True, False]
    assert reference_free(scene, 0, np.radians(theta_deg)).tolist() == expected


def test_reference_blocks_the_half_plane_facing_a_touching_neighbour() -> None:
    objects = (SceneObject("t", 0.30, 0.20, 0.03), SceneObject("n", 0.36, 0.20, 0.03))
    scene = Scene(target="t", objects=objects).validated()
    # The base is straight below, so the neighbour (+x, the robot's right) sits at theta = +90
    # deg, closer than R = 0.097 m: every direction with theta > 0 faces it.
    free = reference_free(scene, 0, np.radians([-20.0, -0.01, 0.01, 20.0]))
    assert free.tolist() == [True, True, False, False]


def test_reference_lets_a_ray_pass_a_distant_disc_outside_its_enlargement_angle() -> None:
    objects = (SceneObject("t", 0.30, 0.40, 0.03), SceneObject("n", 0.30, 0.10, 0.03))
    scene = Scene(target="t", objects=objects).validated()
    gamma = math.degrees(math.asin(0.097 / 0.30))  # 18.9 deg
    free = reference_free(scene, 0, np.radians([0.0, gamma - 0.1, gamma + 0.1, -gamma - 0.1]))
    assert free.tolist() == [False, False, True, True]
