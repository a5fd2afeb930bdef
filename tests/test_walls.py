"""The side walls' rule, one function with the corridor chosen by the caller (tamp.task.walls)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tamp.executor.hand import robot_hand
from tamp.scene import RobotSpec, Scene, SceneObject, Shelf
from tamp.task.geometry import Layout, wall_window
from tamp.task.hand import DISC
from tamp.task.walls import corridor_for, leaves_between_walls

HAND = robot_hand("jaco6")


def corner_scene(x: float = 0.08) -> Scene:
    return Scene(target="t", objects=(SceneObject(id="t", x=x, y=0.40, radius=0.0375),),
                 robot=RobotSpec(base=(0.30, -0.20)), shelf=Shelf(width=0.6, depth=0.5),
                 name="by-the-left-wall").validated()


def exit_x(obj: SceneObject, phi: float) -> float:
    """Where the centre line along phi crosses the front plane y = 0."""
    return obj.x + obj.y * math.cos(phi) / -math.sin(phi)


def test_the_corridor_is_the_objects_own_for_the_disc_and_the_strip_for_the_hand() -> None:
    scene = corner_scene()
    r, r_s, r_g = 0.0375, scene.safety_margin, scene.robot.gripper_radius
    assert corridor_for(DISC, r, r_s, r_g) == r + r_s + r_g
    assert corridor_for(HAND, r, r_s, r_g) == float(HAND.strip_half_width(r))
    assert np.array_equal(Layout.from_scene(scene, HAND).corridor, HAND.strip_half_width([r]))


def test_a_pull_out_leaves_between_the_walls_when_its_centre_line_keeps_the_corridor() -> None:
    scene = corner_scene()
    obj = scene.object("t")
    c = float(corridor_for(DISC, obj.radius, scene.safety_margin, scene.robot.gripper_radius))
    phis = np.radians(np.arange(181.0, 360.0, 0.5))
    open_ = leaves_between_walls(scene, "t", phis, DISC)
    # the exit point keeps c from the left wall heading left, from the right one heading right
    width = scene.shelf.width
    expected = [exit_x(obj, p) >= c if math.cos(p) < 0.0 else exit_x(obj, p) <= width - c
                for p in phis.tolist()]
    assert open_.tolist() == expected
    assert not open_.all() and open_.any()
    # no direction that does not point out of the shelf leaves it
    assert not leaves_between_walls(scene, "t", math.radians(10.0), DISC)
    assert not leaves_between_walls(scene, "t", math.radians(180.0), DISC)


def test_the_corridor_is_chosen_by_the_caller_never_by_a_default() -> None:
    scene = corner_scene()
    with pytest.raises(TypeError):
        leaves_between_walls(scene, "t", -math.pi / 2)  # type: ignore[call-arg]
    # a wider corridor closes more: the layout's wall window is the rule with its hand's
    for hand in (DISC, HAND):
        layout = Layout.from_scene(scene, hand)
        lo, hi = wall_window(layout, 0)
        phi0 = float(layout.phi0[0])
        thetas = np.radians(np.arange(-89.0, 90.0, 1.0))
        inside = (lo <= thetas) & (thetas <= hi)
        assert leaves_between_walls(scene, "t", phi0 + thetas, hand).tolist() == inside.tolist()
