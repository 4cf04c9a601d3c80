"""Segmentation of coloured points into objects and the objects' full poses, on clouds ray-cast
from house_2022's objects (tests/synthetic_clouds.py: colours shaded by the view, 1 mm noise).
Only these tests read the scenario; the perception sees points, colours and camera positions."""

import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic_clouds import ROBOT_CAMERA_Z_M, colored_cloud, true_height, views_around

from youbot_drake.autonomy.perception.box_fit import box_rotation_error_rad, fit_box, fit_upright_cylinder
from youbot_drake.autonomy.perception.objects import KINDS
from youbot_drake.autonomy.perception.registration import point_colors
from youbot_drake.autonomy.perception.segmentation import color_labels, match_objects, segment_objects
from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M


@pytest.fixture(scope="module")
def tables(house):
    centres = {t.name: np.array(t.center_xy) for t in house.house.tables}
    objects = {name: [o for o in house.house.objects if o.table == name] for name in centres}
    return centres, objects


def true_kind(obj) -> str:
    if obj.shape == "cylinder":
        return "cylinder"
    roll, pitch, _ = obj.rpy_deg
    if pitch == 90:
        return "lying_box"
    return "tilted_box" if roll % 180 else "upright_box"


def axis_error_deg(estimate, obj) -> float:
    """The angle between the estimate's and the object's long axes (either sign), deg."""
    R = Rotation.from_euler("xyz", obj.rpy_deg, degrees=True).as_matrix()
    return math.degrees(math.acos(min(1.0, abs(float(estimate.rotation[:, 2] @ R[:, 2])))))


def on_table(cloud, table_xy, radius_m=0.43):
    points, colors, views = cloud
    near = np.hypot(points[:, 0] - table_xy[0], points[:, 1] - table_xy[1]) < radius_m
    return points[near], colors[near], views[near]


def level_views(table_xy, azimuths_deg):
    """The robot's own level camera, 1 m from the table's centre, 4 cm above its top."""
    return [(eye[:2] + (ROBOT_CAMERA_Z_M,), (*target[:2], ROBOT_CAMERA_Z_M))
            for eye, target in views_around(table_xy, 1.0, ROBOT_CAMERA_Z_M, azimuths_deg)]


def assert_found(estimates, scene_objects, centre_m=0.01, axis_deg=5.0, height_m=0.01):
    assert len(estimates) == len(scene_objects), estimates
    for obj in scene_objects:
        est = min(estimates, key=lambda e: np.linalg.norm(e.center_xyz - obj.xyz_m))
        assert np.linalg.norm(est.center_xyz - obj.xyz_m) <= centre_m, (obj.name, est)
        assert est.kind == true_kind(obj) and est.kind in KINDS, (obj.name, est)
        assert est.shape == obj.shape and est.lying == (est.kind == "lying_box"), (obj.name, est)
        assert abs(est.height_m - true_height(obj)) <= height_m, (obj.name, est)
        assert axis_error_deg(est, obj) <= axis_deg, (obj.name, est)
        assert np.allclose(est.rotation @ est.rotation.T, np.eye(3), atol=1e-9)
        if obj.shape == "box":
            yaw_error = (math.degrees(est.yaw_rad) - obj.rpy_deg[2] + 45.0) % 90.0 - 45.0
            assert abs(yaw_error) <= axis_deg, (obj.name, est)
        # The colour found is the object's (shaded: the same chromaticity).
        chroma = np.asarray(est.color_rgb) / sum(est.color_rgb)
        truth = np.asarray(obj.color_rgba[:3]) / sum(obj.color_rgba[:3])
        assert np.abs(chroma - truth).max() < 0.03, (obj.name, est.color_rgb)
    assert len({id(min(estimates, key=lambda e: np.linalg.norm(e.center_xyz - o.xyz_m))) for o in scene_objects}) == 5


def test_the_five_touching_objects_of_table_2_from_above(tables):
    centres, objects = tables
    t2 = centres["Table2"]
    points, colors, views = on_table(colored_cloud(objects["Table2"], t2, views_around(t2, 0.9, 0.5, (60, 150, 240, 330)),
                                                   seed=2), t2)
    assert_found(segment_objects(points, colors, views_W=views), objects["Table2"])


def test_the_five_touching_objects_of_table_2_seen_level_by_the_robots_camera(tables):
    """Four cm above the top, the camera sees the sides, and the lying boxes' middles hidden by
    their neighbours from some sides."""
    centres, objects = tables
    t2 = centres["Table2"]
    points, colors, views = on_table(colored_cloud(objects["Table2"], t2, level_views(t2, (20, 110, 200, 290)), seed=5), t2)
    assert_found(segment_objects(points, colors, views_W=views), objects["Table2"])


def test_table_1_spread_objects_still_come_out_right(tables):
    centres, objects = tables
    t1 = centres["Table1"]
    points, colors, views = on_table(colored_cloud(objects["Table1"], t1, level_views(t1, (20, 110, 200, 290)), seed=1), t1)
    assert_found(segment_objects(points, colors, views_W=views), objects["Table1"])


def test_two_touching_objects_of_one_colour_are_split_by_their_height_step(house):
    """Colour cannot part them: the geometry does (a 0.12 m and a 0.06 m box side by side)."""
    by_name = {o.name: o for o in house.house.objects}
    tall, short = by_name["yellowRectangle"], by_name["redRectangle"]
    tall = dc.replace(tall, xyz_m=[0.0, 0.0, TABLE_HEIGHT_M + 0.06], rpy_deg=[0, 0, 0])
    short = dc.replace(short, xyz_m=[0.0, 0.05, TABLE_HEIGHT_M + 0.03], rpy_deg=[0, 0, 0], color_rgba=tall.color_rgba)
    points, colors, views = on_table(colored_cloud([tall, short], (0.0, 0.0), views_around((0.0, 0.0), 0.8, 0.45, (0, 90, 180, 270)),
                                                   seed=4), (0.0, 0.0))
    estimates = segment_objects(points, colors, views_W=views)
    assert len(estimates) == 2, estimates
    for obj in (tall, short):
        est = min(estimates, key=lambda e: np.linalg.norm(e.center_xyz - obj.xyz_m))
        assert np.linalg.norm(est.center_xyz - obj.xyz_m) <= 0.01, (obj.name, est)
        assert est.kind == "upright_box" and abs(est.height_m - obj.size_m[2]) <= 0.01, (obj.name, est)


@pytest.mark.parametrize("name", ["blueRectangle", "whiteRectangle"])
def test_the_pose_of_a_lying_and_of_a_tilted_box_alone(tables, name):
    """fit_box on one object's ray-cast points, seen by the level camera from two sides."""
    centres, objects = tables
    (obj,) = (o for o in objects["Table2"] if o.name == name)
    t2 = centres["Table2"]
    points, _, views = on_table(colored_cloud([obj], t2, level_views(t2, (60, 150)), seed=6), t2)
    above = points[:, 2] > TABLE_HEIGHT_M + 0.01
    fit = fit_box(points[above], TABLE_HEIGHT_M, views[above])
    R = Rotation.from_euler("xyz", obj.rpy_deg, degrees=True).as_matrix()
    assert np.linalg.norm(fit.center - obj.xyz_m) <= 0.005, fit.center
    assert math.degrees(math.acos(min(1.0, abs(fit.rotation[:, 2] @ R[:, 2])))) <= 2.0
    assert abs(fit.size_m[2] - obj.size_m[2]) <= 0.01 and fit.size_m[:2] == (0.05, 0.05)
    # The whole rotation, up to the box's symmetries.
    assert math.degrees(box_rotation_error_rad(fit.rotation, R)) <= 2.0
    assert fit.rms_m < 0.002


def test_an_upright_cylinder_fit_finds_its_axis_and_height(tables):
    centres, objects = tables
    (obj,) = (o for o in objects["Table2"] if o.name == "purpleCylinder")
    t2 = centres["Table2"]
    points, _, views = on_table(colored_cloud([obj], t2, level_views(t2, (100,)), seed=7), t2)
    above = points[:, 2] > TABLE_HEIGHT_M + 0.01
    fit = fit_upright_cylinder(points[above], TABLE_HEIGHT_M, views[above])
    assert np.linalg.norm(fit.center - obj.xyz_m) <= 0.003 and abs(fit.height_m - obj.size_m[2]) <= 0.005
    # A box does not explain a cylinder's points as well.
    assert fit.rms_m < 0.5 * fit_box(points[above], TABLE_HEIGHT_M, views[above]).rms_m


def test_the_palette_is_found_not_given():
    """Shaded faces of three colours and some too dark to tell: three labels, dark ones -1."""
    rng = np.random.default_rng(0)
    base = np.array([[0.9, 0.2, 0.1], [0.1, 0.3, 0.9], [0.95, 0.95, 0.95]])
    which = rng.integers(0, 3, 600)
    colors = base[which] * rng.uniform(0.3, 1.0, (600, 1))
    colors[:20] = 0.05  # too dark for a chromaticity
    labels = color_labels(colors)
    assert np.all(labels[:20] == -1)
    bright = labels[20:]
    assert len(set(bright.tolist())) == 3
    for k in range(3):
        assert len(set(bright[which[20:] == k].tolist())) == 1


def test_segment_objects_takes_nothing_and_refuses_mismatched_colours():
    assert segment_objects(np.empty((0, 3)), np.empty((0, 3))) == []
    assert segment_objects(np.full((5, 3), np.nan), np.full((5, 3), np.nan)) == []
    with pytest.raises(ValueError, match="one per point"):
        segment_objects(np.zeros((4, 3)), np.zeros((3, 3)))


def test_point_colors_reads_the_pixel_on_each_points_ray():
    """A 4 x 4 depth grid against an 8 x 8 colour image (each pixel's colour its own index):
    depth pixel (u, v)'s ray passes through colour pixel (2u + 1, 2v + 1)'s corner."""
    view = math.pi / 4
    f = 2 / math.tan(view / 2)  # depth focal length, px
    u, v = np.meshgrid(np.arange(4), np.arange(4))
    x_over_z = (u.ravel() + 0.5 - 2) / f
    y_over_z = (v.ravel() + 0.5 - 2) / f
    depth = np.linspace(0.5, 2.0, 16)
    points_S = np.vstack([depth, -x_over_z * depth, -y_over_z * depth])  # x fwd, y left, z up
    image = np.zeros((8, 8, 4), np.uint8)
    rows, cols = np.indices((8, 8))
    image[..., 0], image[..., 1], image[..., 3] = cols, rows, 255
    colors = point_colors(points_S.ravel(), image, view)
    np.testing.assert_allclose(colors[:, 0] * 255, 2 * u.ravel() + 1, atol=1e-9)
    np.testing.assert_allclose(colors[:, 1] * 255, 2 * v.ravel() + 1, atol=1e-9)
    points_S[:, 3] = np.nan
    assert np.isnan(point_colors(points_S, image, view)[3]).all()


def test_a_new_model_after_a_pick_is_matched_to_the_old_one(tables):
    """Table 2 modelled, its purple box taken and its white box nudged 15 mm: the four left
    pair with their old selves, the nudged one too; the taken one pairs with nothing."""
    centres, objects = tables
    t2 = centres["Table2"]
    views = views_around(t2, 0.9, 0.5, (60, 150, 240, 330))
    before = segment_objects(*_with_views(colored_cloud(objects["Table2"], t2, views, seed=2), t2))
    left = [o if o.name != "whiteRectangle" else dc.replace(o, xyz_m=[o.xyz_m[0] + 0.015, *o.xyz_m[1:]])
            for o in objects["Table2"] if o.name != "purpleRectangle"]
    after = segment_objects(*_with_views(colored_cloud(left, t2, views, seed=3), t2))
    assert len(before) == 5 and len(after) == 4
    pairs = match_objects(before, after)
    assert len(pairs) == 4
    for i, j in pairs:
        assert before[i].kind == after[j].kind
        assert np.linalg.norm(before[i].center_xyz - after[j].center_xyz) < 0.02
    (taken,) = set(range(5)) - {i for i, _ in pairs}
    assert before[taken].kind == "lying_box" and max(before[taken].footprint_m) < 0.08
    # An object already placed (None) is skipped; nothing new pairs with nothing.
    assert match_objects([None] + before[1:], after) == [p for p in pairs if p[0] != 0]
    assert match_objects(before, []) == []


def _with_views(cloud, table_xy):
    points, colors, views = on_table(cloud, table_xy)
    return points, colors, TABLE_HEIGHT_M, views


def test_an_object_seen_twice_is_kept_once_from_its_larger_part():
    from youbot_drake.autonomy.perception.objects import ObjectEstimate
    from youbot_drake.autonomy.perception.segmentation import MIN_APART_M, one_per_place

    def estimate(x, y, n, kind="cylinder"):
        return ObjectEstimate(np.array([x, y, 0.215]), 0.06, (0.05, 0.05), "cylinder", 0.0, n, kind=kind)

    # house_diagonal's yellow cylinder as a cylinder and a tilted box 17 mm apart; a real
    # neighbour touching it 0.05 m away stays.
    cylinder, ghost = estimate(5.025, -5.275, 300), estimate(5.008, -5.273, 60, "tilted_box")
    neighbour = estimate(4.975, -5.275, 250)
    assert one_per_place([ghost, cylinder, neighbour]) == [cylinder, neighbour]
    apart = estimate(5.025 + MIN_APART_M + 1e-3, -5.275, 40)
    assert one_per_place([cylinder, apart]) == [cylinder, apart]


def test_a_shaded_side_whose_colour_fell_out_of_its_objects_is_not_an_object_of_its_own():
    from youbot_drake.autonomy.perception.segmentation import _without_parts_of_others
    from youbot_drake.autonomy.perception.objects import ObjectEstimate

    def estimate(xyz, n, kind):
        return ObjectEstimate(np.array(xyz), 0.06, (0.05, 0.05), "cylinder" if kind == "cylinder" else "box", 0.0, n,
                              kind=kind, rotation=np.eye(3), size_m=(0.05, 0.05, 0.06))

    # corner_table, the second model of table 2: the yellow cylinder (112 points) and 8 of its
    # shaded side's points on its west face, taken for a "tilted box".
    cylinder = estimate([0.025, -2.275, 0.215], 112, "cylinder")
    rng = np.random.default_rng(0)
    a = rng.uniform(math.radians(100), math.radians(170), 8)
    side = np.column_stack([0.025 + 0.025 * np.cos(a), -2.275 + 0.025 * np.sin(a), rng.uniform(0.19, 0.245, 8)])
    ghost = estimate([*side.mean(axis=0)[:2], 0.219], 8, "tilted_box")
    neighbour = estimate([-0.025, -2.322, 0.21], 90, "lying_box")  # touching, its own points outside
    near_side = np.column_stack([rng.uniform(-0.05, 0.0, 20), rng.uniform(-2.347, -2.297, 20), np.full(20, 0.21)])
    cylinder_points = np.column_stack([0.025 + 0.025 * np.cos(np.linspace(0, 6, 112)),
                                       -2.275 + 0.025 * np.sin(np.linspace(0, 6, 112)), np.full(112, 0.22)])
    kept = _without_parts_of_others([cylinder, ghost, neighbour], [cylinder_points, side, near_side])
    assert kept == [cylinder, neighbour]
