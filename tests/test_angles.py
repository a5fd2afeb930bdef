"""The task layer's angle rules, each from one source (tamp.task.angles)."""

from __future__ import annotations

import inspect
import math

import numpy as np

from tamp.task.angles import SEARCH_CONE_DEG, bearing_to_base, cone_offsets, cone_steps, points_out
from tamp.task.clearing import hand_clearing
from tamp.task.hand import PRESHAPED
from tamp.task.placement import PutDownSite
from tamp.task.push import PushOptions
from tamp.task.push_search import ranked_pushes


def test_the_bearing_to_the_base_points_from_the_object_to_the_base() -> None:
    base = (0.3, -0.4)
    assert bearing_to_base(0.3, 0.1, base) == -math.pi / 2  # straight out of the shelf
    assert bearing_to_base(0.0, -0.4, base) == 0.0  # the base due +x
    assert math.isclose(bearing_to_base(0.7, 0.0, base), math.radians(-135.0))
    xs, ys = np.array([0.3, 0.0, 0.7]), np.array([0.1, -0.4, 0.0])
    many = bearing_to_base(xs, ys, np.array(base))
    assert isinstance(many, np.ndarray)
    assert many.tolist() == [bearing_to_base(x, y, base) for x, y in zip(xs, ys, strict=True)]
    assert PutDownSite.staging_slot((0.0, -0.4), base).phi == 0.0


def test_a_direction_points_out_of_the_shelf_only_with_a_negative_y_component() -> None:
    degrees = np.array([-90.0, -1.0, -179.0, 0.0, 90.0, 180.0, 45.0])
    assert points_out(np.radians(degrees)).tolist() == [True, True, True, False, False, False,
                                                       False]
    assert points_out(-math.pi / 2)


def test_the_cone_grid_runs_nearest_the_base_first_to_the_cone_edge() -> None:
    assert cone_steps(3.0).tolist() == [0, -1, 1, -2, 2, -3, 3]
    assert cone_steps(70.0).tolist() == sorted(range(-70, 71), key=abs)
    assert cone_steps(70.0, 10.0).tolist() == [0, -1, 1, -2, 2, -3, 3, -4, 4, -5, 5, -6, 6, -7, 7]
    assert cone_steps(70.0, 3.0).tolist()[-2:] == [-23, 23]
    assert cone_steps(0.0).tolist() == [0]
    # a cone a rounding error short of a grid direction keeps it
    assert cone_steps(math.degrees(math.radians(60.0))).tolist()[-1] == 60
    assert cone_offsets(2.0).tolist() == [math.radians(k) for k in (0, -1, 1, -2, 2)]
    assert cone_offsets(20.0, 10.0).tolist() == [math.radians(k * 10.0)
                                                 for k in (0, -1, 1, -2, 2)]


def test_every_search_over_the_cone_defaults_to_the_one_search_cone() -> None:
    assert SEARCH_CONE_DEG == 70.0
    assert PushOptions().half_angle_deg == SEARCH_CONE_DEG
    assert PRESHAPED.cone_deg == SEARCH_CONE_DEG
    for search in (hand_clearing, ranked_pushes):
        default = inspect.signature(search).parameters["half_angle_deg"].default
        assert default == SEARCH_CONE_DEG
