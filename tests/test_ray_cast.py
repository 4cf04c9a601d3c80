"""The exact ray cast (station/sensors/ray_cast.py) against distances worked out by hand."""

import math

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from youbot_drake.station.sensors.ray_cast import PosedShapes, cast_rays


def posed(rpy, origin, size):
    return PosedShapes(RollPitchYaw(rpy).ToRotationMatrix().matrix()[None], np.array([origin], float),
                       np.array([size], float))


def rays(*angles_deg):
    a = np.radians(angles_deg)
    return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)


def test_a_box_face_at_its_distance_along_each_ray():
    # A 0.2 m thick wall 2 m ahead (near face at x = 1.9), 4 m long, standing upright.
    wall = {"box": posed([0, 0, 0], [2.0, 0.0, 0.5], [0.1, 2.0, 0.5])}
    d = rays(0.0, 30.0, -45.0, 60.0, 180.0)
    t = cast_rays([0, 0, 0.2], d, wall)
    np.testing.assert_allclose(t[:3], [1.9, 1.9 / math.cos(math.radians(30)), 1.9 / math.cos(math.radians(45))])
    # 60 deg: past the wall's end (y = 2) before reaching x = 1.9 (y = 3.29); backwards: nothing.
    assert np.isinf(t[3]) and np.isinf(t[4])


def test_a_turned_box_and_a_ray_above_it():
    # A 1 m cube turned 45 deg about z, centre 3 m ahead: its corner points at the origin.
    cube = {"box": posed([0, 0, math.pi / 4], [3.0, 0.0, 0.5], [0.5, 0.5, 0.5])}
    assert cast_rays([0, 0, 0.5], rays(0.0), cube)[0] == pytest.approx(3.0 - math.sqrt(0.5))
    assert np.isinf(cast_rays([0, 0, 1.2], rays(0.0), cube)[0])


def test_a_cylinder_side_and_an_upright_cylinder_seen_from_inside():
    table = {"cylinder": posed([0, 0, 0], [2.0, 1.0, 0.4], [0.4, 0.4])}
    d = rays(math.degrees(math.atan2(1.0, 2.0)))
    assert cast_rays([0, 0, 0.2], d, table)[0] == pytest.approx(math.hypot(2.0, 1.0) - 0.4)
    # Above its top (z = 0.8): missed; from inside it: not seen.
    assert np.isinf(cast_rays([0, 0, 0.9], d, table)[0])
    assert np.isinf(cast_rays([2.0, 1.0, 0.2], rays(0.0), table)[0])


def test_a_cylinder_lying_down_is_met_on_its_cap():
    # Axis along x (pitch 90 deg), 1 m long, centre 3 m ahead: the cap at x = 2.5.
    bar = {"cylinder": posed([0, math.pi / 2, 0], [3.0, 0.0, 0.3], [0.1, 0.5])}
    assert cast_rays([0, 0, 0.3], rays(0.0), bar)[0] == pytest.approx(2.5)


def test_a_sphere_and_the_nearest_of_several_shapes():
    shapes = {"sphere": posed([0, 0, 0], [4.0, 0.0, 0.0], [0.5]),
              "box": posed([0, 0, 0], [6.0, 0.0, 0.0], [0.5, 5.0, 5.0])}
    t = cast_rays([0, 0, 0], rays(0.0, 20.0), shapes)
    assert t[0] == pytest.approx(3.5)
    assert t[1] == pytest.approx(5.5 / math.cos(math.radians(20)))


def test_skipping_shapes_out_of_reach_changes_no_distance_within_it():
    rng = np.random.default_rng(3)
    n = 30
    shapes = {
        "box": PosedShapes(np.array([RollPitchYaw(r).ToRotationMatrix().matrix() for r in rng.uniform(-3, 3, (n, 3))]),
                           rng.uniform(-6, 6, (n, 3)), rng.uniform(0.05, 1.0, (n, 3))),
        "cylinder": PosedShapes(np.array([RollPitchYaw(r).ToRotationMatrix().matrix() for r in rng.uniform(-3, 3, (n, 3))]),
                                rng.uniform(-6, 6, (n, 3)), rng.uniform(0.05, 1.0, (n, 2))),
    }
    d = rays(*np.linspace(-180, 180, 721))
    full = cast_rays([0, 0, 0.1], d, shapes)
    culled = cast_rays([0, 0, 0.1], d, shapes, plane_normal=[0, 0, 1], max_range=5.0)
    within = full <= 5.0
    assert within.sum() > 100
    np.testing.assert_array_equal(culled[within], full[within])
