"""Objects on tables from depth points: clouds ray-cast from the scenario's objects and tables
(tests/synthetic_clouds.py). Only these tests read the scenario; the perception sees the
points alone.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic_clouds import ROBOT_CAMERA_Z_M, TABLE_RADIUS_M, cloud, true_height, views_around

from youbot_drake.autonomy.perception.objects import (
    ObjectEstimate,
    classify_table,
    cluster_objects,
    min_area_rectangle,
    points_on_table,
)
from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M
from youbot_drake.station.scenario import load_scenario


def match(estimates, scene_objects):
    """Each scene object with the estimate nearest it in x, y (one to one)."""
    pairs = []
    for obj in scene_objects:
        nearest = min(estimates, key=lambda e: np.hypot(*(e.center_xyz[:2] - obj.xyz_m[:2])))
        pairs.append((obj, nearest))
    assert len({id(e) for _, e in pairs}) == len(pairs), "two objects matched one cluster"
    return pairs


def yaw_error_deg(estimate: ObjectEstimate, obj) -> float:
    error = (math.degrees(estimate.yaw_rad) - obj.rpy_deg[2] + 45.0) % 90.0 - 45.0
    return abs(error)


@pytest.fixture(scope="module")
def house():
    scenario = load_scenario("house_2022")
    tables = {t.name: np.array(t.center_xy) for t in scenario.house.tables}
    by_table = {name: [o for o in scenario.house.objects if o.table == name] for name in tables}
    return tables, by_table


@pytest.fixture(scope="module")
def table1_cloud(house):
    """Four views round table 1, 0.9 m from its centre and 0.5 m up (0.6-1.2 m from the
    objects), 160 x 160 at 60 deg: 4-8 mm between points on the objects."""
    tables, by_table = house
    t1 = tables["Table1"]
    return cloud(by_table["Table1"], t1, views_around(t1, 0.9, 0.5, (20, 110, 200, 290)))


def assert_table1_estimates(estimates, scene_objects, centre_m=0.01, height_m=0.01, yaw_deg=5.0):
    assert len(estimates) == 5
    for obj, est in match(estimates, scene_objects):
        centre_error = np.linalg.norm(est.center_xyz - obj.xyz_m)
        assert centre_error <= centre_m, (obj.name, est, centre_error)
        assert abs(est.height_m - true_height(obj)) <= height_m, (obj.name, est)
        assert est.shape == obj.shape, (obj.name, est)
        assert not est.lying
        if obj.shape == "box":
            assert yaw_error_deg(est, obj) <= yaw_deg, (obj.name, est)
            assert -math.pi / 4 <= est.yaw_rad < math.pi / 4
            assert np.allclose(est.footprint_m, obj.size_m[:2], atol=0.01), (obj.name, est)
        else:
            assert est.yaw_rad == 0.0 and abs(est.footprint_m[0] - obj.size_m[0]) <= 0.01, (obj.name, est)


def test_points_on_table_keeps_what_stands_on_it(house, table1_cloud):
    tables, _ = house
    on = points_on_table(table1_cloud, tables["Table1"])
    assert len(on) > 1000 and not np.isnan(on).any()
    assert np.all(on[:, 2] >= TABLE_HEIGHT_M + 0.01)
    assert np.all(np.hypot(*(on[:, :2] - tables["Table1"]).T) <= TABLE_RADIUS_M + 0.03)
    assert np.isnan(table1_cloud).any()  # the raw cloud has pixels that saw nothing
    # The table top and the floor are most of what the camera sees.
    assert len(on) < 0.5 * np.isfinite(table1_cloud[:, 0]).sum()


def test_the_five_objects_of_table_1(house, table1_cloud):
    """The raw cloud, NaN rows, floor and table top (z = 0.185 + noise) included."""
    _, by_table = house
    assert_table1_estimates(cluster_objects(table1_cloud), by_table["Table1"])


def test_the_five_objects_of_table_1_seen_level_by_the_robots_camera(house):
    """The robot's own camera is level, 4 cm above the table top: it sees no object's top but
    the sides from four places round the table; the tops are the side faces' upper edges."""
    tables, by_table = house
    views = [(eye[:2] + (ROBOT_CAMERA_Z_M,), (*target[:2], ROBOT_CAMERA_Z_M))
             for eye, target in views_around(tables["Table1"], 1.0, ROBOT_CAMERA_Z_M, (20, 110, 200, 290))]
    points = points_on_table(cloud(by_table["Table1"], tables["Table1"], views, seed=1), tables["Table1"])
    assert_table1_estimates(cluster_objects(points), by_table["Table1"])


def test_a_sparse_cloud_of_table_1_still_holds_five_objects(house):
    """One 32 x 32 image at 45 deg from 1 m away and 0.5 m up (about 2.5 cm between points):
    the five clusters, their centres within 3 cm and their heights within 2.5 cm; shape and yaw
    are not determined from so few points."""
    tables, by_table = house
    t1 = tables["Table1"]
    eye = (t1[0] - 1.0, t1[1] + 0.25, 0.5)
    points = points_on_table(cloud(by_table["Table1"], t1, [(eye, (*t1, TABLE_HEIGHT_M))],
                                   fov_deg=45.0, pixels=32), t1)
    assert len(points) < 150
    estimates = cluster_objects(points, camera_xy=eye[:2])
    assert len(estimates) == 5
    for obj, est in match(estimates, by_table["Table1"]):
        assert np.linalg.norm(est.center_xyz[:2] - obj.xyz_m[:2]) <= 0.03, (obj.name, est)
        assert abs(est.height_m - true_height(obj)) <= 0.025, (obj.name, est)


def test_each_object_of_table_2_alone_lying_tilted_or_upright(house):
    """The hard table's objects one at a time (together they touch): the lying boxes lie along
    x, the tilted box is neither lying nor upright-sized."""
    tables, by_table = house
    t2 = tables["Table2"]
    for obj in by_table["Table2"]:
        views = views_around(t2, 0.9, 0.5, (60, 150, 240, 330))
        points = points_on_table(cloud([obj], t2, views, seed=3), t2)
        (est,) = cluster_objects(points)
        assert np.linalg.norm(est.center_xyz - obj.xyz_m) <= 0.01, (obj.name, est)
        assert abs(est.height_m - true_height(obj)) <= 0.01, (obj.name, est)
        assert est.shape == obj.shape, (obj.name, est)
        lying = obj.rpy_deg[1] == 90
        assert est.lying == lying, (obj.name, est)
        if lying:  # its long side (size z) along world x: yaw 0, footprint (along x, along y)
            assert abs(est.yaw_rad) <= math.radians(5)
            np.testing.assert_allclose(est.footprint_m, (obj.size_m[2], obj.size_m[0]), atol=0.01)


def test_table_2_is_packed_table_1_spread_and_an_empty_top_empty(house, table1_cloud):
    tables, by_table = house
    t2 = tables["Table2"]
    table2_cloud = cloud(by_table["Table2"], t2, views_around(t2, 0.9, 0.5, (60, 150, 240, 330)), seed=2)
    target = tables["TargetTable"]
    empty_cloud = cloud([], target, views_around(target, 0.9, 0.5, (0, 120, 240)))
    assert classify_table(points_on_table(table1_cloud, tables["Table1"]), tables["Table1"]) == "spread"
    assert classify_table(points_on_table(table2_cloud, t2), t2) == "packed"
    on_target = points_on_table(empty_cloud, tables["TargetTable"], min_height_m=-0.01)
    assert len(on_target) > 1000  # the top's own points, which do not count
    assert classify_table(on_target, tables["TargetTable"]) == "empty"
    # The packed objects touch: the clusters hold all five, in fewer groups, all on the pile.
    estimates = cluster_objects(points_on_table(table2_cloud, t2))
    assert 1 <= len(estimates) <= 5
    assert sum(e.num_points for e in estimates) > 1000
    assert all(np.hypot(*(e.center_xyz[:2] - (-1.025, -5.75))) <= 0.15 for e in estimates)


def test_min_area_rectangle_of_a_turned_square_and_a_disc():
    rng = np.random.default_rng(4)
    turn = Rotation.from_euler("z", 20, degrees=True).as_matrix()[:2, :2]
    square = rng.uniform(-0.025, 0.025, (400, 2)) @ turn.T
    center, sides, angle, fill = min_area_rectangle(square + (1.0, 2.0))
    np.testing.assert_allclose(center, (1.0, 2.0), atol=0.002)
    np.testing.assert_allclose(sides, (0.05, 0.05), atol=0.003)
    assert abs(math.degrees(angle) - 20.0) < 2.0 and fill > 0.95
    t = rng.uniform(0, 2 * math.pi, 400)
    disc = 0.025 * np.sqrt(rng.uniform(0, 1, 400))[:, None] * np.column_stack([np.cos(t), np.sin(t)])
    assert 0.7 < min_area_rectangle(disc)[3] < 0.85


def test_cluster_objects_takes_nan_rows_and_nothing(house):
    assert cluster_objects(np.full((10, 3), np.nan)) == []
    assert cluster_objects(np.empty((0, 3))) == []


def test_one_object_split_by_a_misaligned_view_is_merged_back_into_one():
    rng = np.random.default_rng(3)
    y, z = np.meshgrid(np.linspace(-0.025, 0.025, 12), np.linspace(0.19, 0.245, 12))
    face = np.stack([np.full(y.size, -0.025), y.ravel(), z.ravel()], axis=1)
    shifted = face + [0.016, 0.0, 0.0]  # the same face from a second pose, 16 mm off
    points = np.vstack([face, shifted]) + rng.normal(0, 0.0005, (2 * len(face), 3))
    assert len(cluster_objects(points, eps_m=0.01, merge_m=0.0)) == 2
    assert len(cluster_objects(points, eps_m=0.01)) == 1
