"""Specification of the collision meshes grown by the margin (tamp.robots.grown_mesh).

The checker's copy of a robot with mesh links (the Panda) must contain each link's convex hull
grown by the margin, or it calls valid what the true geometry puts closer than the margin.
"""

from __future__ import annotations

import itertools
import os
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tamp.robots.grown_mesh import grow_hull, growth_excess, read_obj_vertices
from tamp.scenario import load_scene
from tamp.scene import SceneObject
from tamp.sim.collision import DEFAULT_MARGIN, make_collision_fn, reference_colliding
from tamp.sim.pybullet_backend import inflated_urdf
from tamp.sim.world import World

CUBE = np.array(list(itertools.product((-0.02, 0.02), repeat=3)))


def _obj(path: Path, vertices: np.ndarray) -> Path:
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in vertices) + "f 1 2 3\n")
    return path


@pytest.mark.parametrize("points", [
    CUBE,
    # a thin wedge: its sharp edges are where moving the facets alone overshoots most
    np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.004, 0], [0, 0, 0.05], [0.1, 0, 0.05],
              [0, 0.004, 0.05]], dtype=float),
    np.random.default_rng(5).normal(scale=0.03, size=(200, 3)),
], ids=["cube", "wedge", "cloud"])
def test_the_grown_hull_contains_the_exact_sum_and_adds_little_more(points):
    grown = grow_hull(points, DEFAULT_MARGIN)
    least, most = growth_excess(points, grown, DEFAULT_MARGIN)
    assert least >= -1e-9  # contains the hull grown by the margin, in every direction tried
    assert most < DEFAULT_MARGIN  # at most twice the margin at the sharpest edge


def test_growing_by_nothing_is_the_hull_and_growing_by_less_is_refused():
    inside = np.vstack([CUBE, [[0.0, 0.0, 0.0]]])
    assert sorted(map(tuple, grow_hull(inside, 0.0))) == sorted(map(tuple, CUBE))
    with pytest.raises(ValueError, match="at least 0"):
        grow_hull(CUBE, -1e-3)


def test_the_inflated_urdf_points_each_collision_mesh_at_its_grown_hull_with_the_scale_applied(
        tmp_path):
    _obj(tmp_path / "cube.obj", CUBE)
    (tmp_path / "one.urdf").write_text(
        '<robot name="one"><link name="base"><collision><geometry>'
        '<mesh filename="cube.obj" scale="2 2 2"/></geometry></collision>'
        '<visual><geometry><mesh filename="cube.obj"/></geometry></visual></link></robot>')
    root = ET.parse(inflated_urdf(tmp_path / "one.urdf", DEFAULT_MARGIN)).getroot()
    collision_mesh = root.find("link/collision/geometry/mesh")
    visual_mesh = root.find("link/visual/geometry/mesh")
    assert "scale" not in collision_mesh.attrib
    assert visual_mesh.get("filename") == str(tmp_path / "cube.obj")  # only made absolute
    grown = read_obj_vertices(Path(collision_mesh.get("filename")))
    least, most = growth_excess(2 * CUBE, grown, DEFAULT_MARGIN)
    assert least >= -1e-9 and most < DEFAULT_MARGIN
    np.testing.assert_allclose(np.ptp(grown, axis=0), 0.08 + 2 * DEFAULT_MARGIN, atol=1e-9)


def test_a_collision_mesh_that_cannot_be_grown_is_refused_by_name(tmp_path):
    (tmp_path / "one.urdf").write_text(
        '<robot name="one"><link name="base"><collision><geometry>'
        '<mesh filename="part.stl"/></geometry></collision></link></robot>')
    (tmp_path / "part.stl").write_text("solid part\nendsolid part\n")
    with pytest.raises(ValueError, match="part.stl"):
        inflated_urdf(tmp_path / "one.urdf", DEFAULT_MARGIN)


def test_the_panda_checker_never_calls_valid_what_is_closer_than_the_margin():
    # before the meshes were grown, 3 % of random configurations were such (92 of 3,000)
    scene = load_scene(os.path.join(os.path.dirname(__file__), "..", "scenes", "default.json"))
    scene = replace(scene, robot=replace(scene.robot, model="panda"),
                    objects=scene.objects + (SceneObject("near", 0.3, 0.1, 0.03, 0.12),))
    with World.build(scene) as world, make_collision_fn(world) as checker:
        lower, upper = world.robot.lower_limits_array, world.robot.upper_limits_array
        samples = np.random.default_rng(11).uniform(lower, upper, size=(400, world.robot.dof))
        valid = [checker.is_valid(q) for q in samples]
        unsafe = [q for q, ok in zip(samples, valid, strict=True)
                  if ok and reference_colliding(world, q)]
    assert 0.2 < np.mean(valid) < 0.9  # the sample holds both kinds
    assert unsafe == []


def test_pybullet_checks_a_urdf_mesh_as_its_hull_grown_by_its_own_margin(tmp_path):
    import pybullet
    import trimesh

    from tamp.robots.grown_mesh import PYBULLET_MESH_MARGIN

    trimesh.creation.box((0.04, 0.04, 0.04)).export(tmp_path / "cube.obj")  # CUBE, faced
    (tmp_path / "one.urdf").write_text(
        '<robot name="one"><link name="base"><collision><geometry>'
        '<mesh filename="cube.obj"/></geometry></collision></link></robot>')
    client = pybullet.connect(pybullet.DIRECT)
    try:
        cube = pybullet.loadURDF(str(tmp_path / "one.urdf"), physicsClientId=client)
        rod = pybullet.createMultiBody(0, pybullet.createCollisionShape(
            pybullet.GEOM_CYLINDER, radius=0.01, height=0.05, physicsClientId=client),
            physicsClientId=client)
        for gap in (0.004, 0.002, 0.0005):
            pybullet.resetBasePositionAndOrientation(rod, [0.02 + 0.01 + gap, 0.0, 0.0],
                                                     [0, 0, 0, 1], physicsClientId=client)
            (point,) = pybullet.getClosestPoints(cube, rod, 0.01, physicsClientId=client)
            assert point[8] == pytest.approx(gap - PYBULLET_MESH_MARGIN, abs=1e-5)
    finally:
        pybullet.disconnect(client)
