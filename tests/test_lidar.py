"""The Hokuyo lidar against geometry computed by hand from a small test house, and against
depth strips rendered at the same poses (the lidar's former implementation, and what the
camera still does), there and in house_2022.

The house: 12 x 12 m, four outer walls, a 3 m wall 2 m in front of the robot (past its ends
the rays go further than the lidar's 5 m), one table (0.8 m across, top 0.185 m: above the 0.174 m scan
plane) with a long object lying on it that overhangs the table's edge towards the robot (its
underside, 0.185 m, is above the scan plane too, so the rays pass under it). The robot stands
at a known pose facing that wall, its arm reaching down in front of the sensor through the
scan plane: a sensor that saw the robot's own body would see the arm there.
"""

import math

import numpy as np
import pytest
from pydrake.geometry import Role
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from youbot_drake import youbot_model as ym
from pydrake.systems.sensors import ImageDepth32F

from youbot_drake.station.scenario import load_scenario, parse_scenario
from youbot_drake.station.sensors.lidar import HokuyoLidar, LidarSettings, add_lidar
from youbot_drake.station.sensors.ray_cast import SceneShapes
from youbot_drake.station.sensors.rendering import (
    R_SENSOR_CAMERA,
    SensorRenderer,
    depth_camera,
    pinhole,
    pixel_rays,
)
from youbot_drake.station.station import add_world, set_start_pose

BASE_XY, BASE_YAW_DEG = (-1.2, -0.4), 15.0
TABLE_XY, TABLE_RADIUS = (-0.5, 1.8), 0.4
FRONT_WALL_X = 1.0
# The mount (docs/robot.md): 0.23 m forward of the base centre.
HOKUYO_FORWARD_M = 0.23
# Arm reaching forward and down through the scan plane 5-12 cm in front of the sensor.
ARM_DEG = [0.0, 68.75, 22.92, 34.38, 0.0]


def _overhang():
    """A 0.3 m bar on the table's edge nearest the sensor, pointing at it: half of it sticks out."""
    sensor = _sensor_xy()
    towards = (np.array(TABLE_XY) - sensor) / np.linalg.norm(np.array(TABLE_XY) - sensor)
    center = np.array(TABLE_XY) - TABLE_RADIUS * towards
    return center, towards


def _sensor_xy():
    yaw = math.radians(BASE_YAW_DEG)
    return np.array(BASE_XY) + HOKUYO_FORWARD_M * np.array([math.cos(yaw), math.sin(yaw)])


def _scenario_text():
    center, towards = _overhang()
    bar_yaw = math.degrees(math.atan2(towards[1], towards[0]))
    return f"""
name: lidar_test_house
house:
  size_m: 12.0
  walls:
  - {{name: north, center_xy: [0.0, 5.95], yaw_deg: 0, length_m: 12.0}}
  - {{name: south, center_xy: [0.0, -5.95], yaw_deg: 0, length_m: 12.0}}
  - {{name: east, center_xy: [5.95, 0.0], yaw_deg: 90, length_m: 12.0}}
  - {{name: west, center_xy: [-5.95, 0.0], yaw_deg: 90, length_m: 12.0}}
  - {{name: front, center_xy: [{FRONT_WALL_X}, 0.0], yaw_deg: 90, length_m: 3.0}}
  tables:
  - {{name: table, center_xy: [{TABLE_XY[0]}, {TABLE_XY[1]}], diameter_m: {2 * TABLE_RADIUS}, height_m: 0.185}}
  objects:
  - {{name: bar, table: table, shape: box, size_m: [0.3, 0.06, 0.05],
     xyz_m: [{center[0]:.6f}, {center[1]:.6f}, 0.21], rpy_deg: [0, 0, {bar_yaw:.6f}]}}
robot_start: {{xy_m: [{BASE_XY[0]}, {BASE_XY[1]}], yaw_deg: {BASE_YAW_DEG}, arm_deg: {ARM_DEG}}}
"""


@pytest.fixture(scope="module")
def scenario():
    return parse_scenario(_scenario_text())


def _build(scenario):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    youbot = add_world(plant, scenario)
    plant.Finalize()
    set_start_pose(plant, youbot, scenario)
    lidar = add_lidar(builder, plant, scene_graph, youbot, LidarSettings())
    # For the rendered strips the scan is compared with.
    renderer = SensorRenderer(plant, scene_graph, youbot)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    lidar_context = lidar.GetMyMutableContextFromRoot(context)
    lidar.ExecuteForcedEvents(lidar_context)
    read = {name: lidar.GetOutputPort(name).Eval(lidar_context).copy()
            for name in ("ranges", "angles", "hit", "points")}
    return dict(diagram=diagram, plant=plant, scene_graph=scene_graph, youbot=youbot, lidar=lidar,
                renderer=renderer, context=context, **read)


@pytest.fixture(scope="module")
def scan(scenario):
    return _build(scenario)


# ---------------------------------------------------------------------------------------
# Ray casting by hand in the scan plane: walls are rectangles, tables circles.


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _ray_segment(origin, directions, p, q):
    e = q - p
    denom = _cross(directions, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(p - origin, e) / denom
        s = _cross(p - origin, directions) / denom
    return np.where((np.abs(denom) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1), t, np.inf)


def _ray_circle(origin, directions, center, radius):
    oc = origin - center
    b = directions @ oc
    disc = b**2 - (oc @ oc - radius**2)
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def expected_ranges(scenario, angles_world):
    origin = _sensor_xy()
    d = np.stack([np.cos(angles_world), np.sin(angles_world)], axis=1)
    best = np.full(len(angles_world), np.inf)
    for w in scenario.house.walls:
        c, s = math.cos(math.radians(w.yaw_deg)), math.sin(math.radians(w.yaw_deg))
        along, across = np.array([c, s]) * w.length_m / 2, np.array([-s, c]) * w.thickness_m / 2
        corners = [np.array(w.center_xy) + a + b for a, b in
                   ((along, across), (-along, across), (-along, -across), (along, -across))]
        for p, q in zip(corners, corners[1:] + corners[:1]):
            best = np.minimum(best, _ray_segment(origin, d, p, q))
    for t in scenario.house.tables:
        best = np.minimum(best, _ray_circle(origin, d, np.array(t.center_xy), t.diameter_m / 2))
    return best


def grazing_the_table(angles_world, ranges):
    """Rays that meet the table at more than 80 deg from its normal. The renderer draws the
    cylinder as a 50-sided prism (up to 0.8 mm inside the circle): at grazing incidence that
    moves a ray's range by up to 1 cm, or lets a ray tangent to the circle pass the prism."""
    d = np.stack([np.cos(angles_world), np.sin(angles_world)], axis=1)
    with np.errstate(invalid="ignore"):
        p = _sensor_xy() + ranges[:, None] * d
    normal = p - np.array(TABLE_XY)
    on_table = np.abs(np.linalg.norm(normal, axis=1) - TABLE_RADIUS) < 1e-6
    cos_incidence = np.abs(np.sum(normal * d, axis=1)) / TABLE_RADIUS
    return on_table & (cos_incidence < math.cos(math.radians(80)))


def assert_scan_matches(ranges, hit, angles_world, expected):
    """Each ray: a return exactly when the hand-computed one is within 5 m, its range along the
    ray within 5 mm of it; a ray grazing the table: if it returns, its point within 1 mm of the
    circle. Rays ending within 5 mm of the 5 m limit may go either way."""
    grazing = grazing_the_table(angles_world, expected)
    assert grazing.sum() <= 3, "the exception is for the few rays tangent to the table"
    within = expected <= 5.0
    clear = (np.abs(expected - 5.0) > 0.005) & ~grazing
    assert np.array_equal(hit[clear], within[clear]), np.flatnonzero(hit[clear] != within[clear])
    both = hit & within & ~grazing
    worst = np.max(np.abs(ranges[both] - expected[both]))
    assert worst < 0.005, f"worst range error {worst * 1e3:.2f} mm"
    touch = grazing & hit
    xy = _sensor_xy()[:, None] + ranges[touch] * np.stack([np.cos(angles_world[touch]), np.sin(angles_world[touch])])
    off = np.linalg.norm(xy - np.array(TABLE_XY)[:, None], axis=0) - TABLE_RADIUS
    assert np.all(np.abs(off) < 0.001), off


def to_world(points_flat):
    """Sensor-frame points (the flattened 3 x N output) in the world, in the scan plane."""
    p = points_flat.reshape(3, -1)
    yaw = math.radians(BASE_YAW_DEG)
    c, s = math.cos(yaw), math.sin(yaw)
    return _sensor_xy()[:, None] + np.array([[c, -s], [s, c]]) @ p[:2]


# ---------------------------------------------------------------------------------------


def test_ports_and_shapes(scan):
    lidar = scan["lidar"]
    assert [lidar.get_input_port(i).get_name() for i in range(lidar.num_input_ports())] == ["query_object"]
    sizes = {lidar.get_output_port(i).get_name(): lidar.get_output_port(i).size()
             for i in range(lidar.num_output_ports())}
    assert sizes == {"ranges": 512, "hit": 512, "points": 3 * 512, "angles": 512}
    assert lidar.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == pytest.approx(0.05)


def test_the_scan_plane_is_the_hokuyo_mount(scan):
    plant = scan["plant"]
    plant_context = plant.GetMyContextFromRoot(scan["context"])
    X_WS = plant.GetFrameByName(ym.HOKUYO_FRAME, scan["youbot"]).CalcPoseInWorld(plant_context)
    np.testing.assert_allclose(X_WS.translation(), [*_sensor_xy(), 0.174], atol=1e-9)


def test_angles_follow_the_pinhole_model(scan):
    width, fov = 256, math.radians(120)
    fx = (width / 2) / math.tan(fov / 2)
    cx = width / 2
    u = np.arange(width)
    strips = [math.radians(aim) - np.arctan((u - cx + 0.5) / fx) for aim in (-60.0, 60.0)]
    expected = np.sort(np.concatenate(strips))
    np.testing.assert_allclose(scan["angles"], expected, atol=1e-12)
    steps = np.diff(scan["angles"])
    assert np.all(steps > 0), "ordered from right to left"
    # Not evenly spaced: on a strip's axis rays are 1/fx apart, at its edges cos^2(60 deg)/fx.
    assert steps.max() / steps.min() > 3.5
    # The first ray: the -60 deg strip's last pixel, half a pixel inside the image's edge.
    assert scan["angles"][0] == pytest.approx(-math.radians(60) - math.atan((width / 2 - 0.5) / fx), abs=1e-12)


def test_every_range_matches_the_hand_computed_geometry(scenario, scan):
    angles_world = scan["angles"] + math.radians(BASE_YAW_DEG)
    expected = expected_ranges(scenario, angles_world)
    hit = scan["hit"] == 1.0
    assert_scan_matches(scan["ranges"], hit, angles_world, expected)
    # No return within 5 m: flagged, reported at the maximum range, no point.
    missed = ~hit
    assert missed.sum() > 20 and hit.sum() > 200, (missed.sum(), hit.sum())
    np.testing.assert_array_equal(scan["ranges"][missed], 5.0)
    assert np.all(np.isnan(scan["points"].reshape(3, -1)[:, missed]))


def test_points_lie_along_the_rays(scan):
    points = scan["points"].reshape(3, -1)
    hit = scan["hit"] == 1.0
    a, r = scan["angles"][hit], scan["ranges"][hit]
    np.testing.assert_allclose(points[0, hit], r * np.cos(a), atol=1e-9)
    np.testing.assert_allclose(points[1, hit], r * np.sin(a), atol=1e-9)
    np.testing.assert_allclose(points[2, hit], 0.0, atol=1e-9)


def test_the_table_is_a_circle_and_the_object_on_it_is_unseen(scan):
    xy = to_world(scan["points"])[:, scan["hit"] == 1.0]
    near = np.linalg.norm(xy - np.array(TABLE_XY)[:, None], axis=0) < TABLE_RADIUS + 0.2
    assert near.sum() >= 20, near.sum()
    x, y = xy[:, near]
    # Algebraic circle fit: x^2 + y^2 + D x + E y + F = 0.
    (D, E, F), *_ = np.linalg.lstsq(np.stack([x, y, np.ones_like(x)], axis=1), -(x**2 + y**2), rcond=None)
    center = np.array([-D / 2, -E / 2])
    radius = math.sqrt(center @ center - F)
    np.testing.assert_allclose(center, TABLE_XY, atol=0.005)
    assert radius == pytest.approx(TABLE_RADIUS, abs=0.005)
    # The bar sticks 0.15 m out of the table towards the sensor; no ray stops under it.
    bar_center, towards = _overhang()
    rel = xy - bar_center[:, None]
    along, across = towards @ rel, np.array([-towards[1], towards[0]]) @ rel
    under_bar = (along > -0.15) & (along < -0.005) & (np.abs(across) < 0.03)
    assert not under_bar.any()


def test_the_arm_is_hidden(scenario, scan):
    # What the lidar's rays would meet if the robot's body were among the shapes they see.
    query = scan["lidar"].GetInputPort("query_object").Eval(scan["lidar"].GetMyContextFromRoot(scan["context"]))
    X_WS = _sensor_pose(scan)
    a = scan["angles"]
    directions = (X_WS.rotation().matrix() @ np.vstack([np.cos(a), np.sin(a), np.zeros_like(a)])).T
    seen = SceneShapes(scan["scene_graph"].model_inspector()).cast(query, X_WS.translation(), directions)
    blocked = seen < 0.3
    assert blocked.sum() >= 20, "the test's arm pose should cross the scan plane in front"
    angles_world = scan["angles"][blocked] + math.radians(BASE_YAW_DEG)
    expected = expected_ranges(scenario, angles_world)
    assert_scan_matches(scan["ranges"][blocked], scan["hit"][blocked] == 1.0, angles_world, expected)
    assert np.all(scan["ranges"][blocked] > 1.0), "the rays through the arm see the house"


def test_the_renderer_hides_the_robot_and_keeps_its_roles(scan):
    """The camera's renderer (rendering.py), as the rendered strips here use it."""
    plant, scene_graph, renderer = scan["plant"], scan["scene_graph"], scan["renderer"]
    renderer.update(scan["lidar"].GetInputPort("query_object").Eval(scan["lidar"].GetMyContextFromRoot(scan["context"])))
    inspector = scene_graph.model_inspector()
    geometries = [g for body in plant.GetBodyIndices(scan["youbot"])
                  for g in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body))]
    # The robot is not in the sensors' engine; its SceneGraph roles are all there.
    perceived = [g for g in geometries if inspector.GetPerceptionProperties(g) is not None]
    assert len(perceived) >= 10
    assert not any(renderer.has_geometry(g) for g in geometries)
    assert sum(inspector.GetIllustrationProperties(g) is not None for g in geometries) >= 10
    # The world is still there for the sensors.
    house = plant.GetBodyByName("house")
    house_geometries = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(house.index()), Role.kPerception)
    assert len(house_geometries) >= 5
    assert all(renderer.has_geometry(g) for g in house_geometries)
    assert renderer.has_geometry(inspector.GetGeometries(
        plant.GetBodyFrameIdOrThrow(plant.GetBodyByName("bar").index()), Role.kPerception)[0])
    # And the scene graph has no renderer to keep up to date at every plant step.
    assert scene_graph.RendererCount() == 0


def test_an_object_that_moves_is_seen_where_it_went(scenario):
    """The bar, teleported from its table to stand upright in the scan plane straight ahead,
    is in the next scan, and again after a second move; the renderer registers again only
    what moved."""
    rig = _build(scenario)
    plant, lidar, renderer = rig["plant"], rig["lidar"], rig["renderer"]
    plant_context = plant.GetMyMutableContextFromRoot(rig["context"])
    lidar_context = lidar.GetMyMutableContextFromRoot(rig["context"])
    query = lidar.GetInputPort("query_object").Eval(lidar_context)
    assert renderer.update(query) > 0, "the first update registers everything that may move"
    assert renderer.update(query) == 0, "nothing has moved since"
    bar = plant.GetBodyByName("bar")
    yaw = math.radians(BASE_YAW_DEG)
    forward = np.array([math.cos(yaw), math.sin(yaw)])
    ahead = np.abs(rig["angles"]) < math.radians(1.0)
    assert np.all(rig["ranges"][ahead] > 1.5), "before: the rays straight ahead reach the front wall"
    # Upright: the bar's 0.3 m along the world's z; its 0.05 m deep along the sensor's axis.
    for distance in (1.0, 0.6):
        xy = _sensor_xy() + distance * forward
        plant.SetFreeBodyPose(plant_context, bar, RigidTransform(
            RollPitchYaw(0.0, math.pi / 2, yaw), [xy[0], xy[1], 0.16]))
        lidar.ExecuteForcedEvents(lidar_context)
        ranges = lidar.GetOutputPort("ranges").Eval(lidar_context)
        face = distance - 0.025  # its near face, 0.06 m wide across the rays
        angles = rig["angles"]
        on_face = np.abs(face * np.tan(angles)) < 0.025
        assert on_face.sum() >= 10
        np.testing.assert_allclose(ranges[on_face], face / np.cos(angles[on_face]), atol=0.005)
        assert renderer.update(lidar.GetInputPort("query_object").Eval(lidar_context)) == 1
        assert_equals_rendered(rig, lidar.GetOutputPort("ranges").Eval(lidar_context),
                               lidar.GetOutputPort("hit").Eval(lidar_context) == 1.0)


def test_default_settings_are_the_course_fast_hokuyo():
    s = LidarSettings()
    assert (s.pixels_per_strip, s.strip_fov_deg, sorted(s.strip_yaws_deg)) == (256, 120.0, [-60.0, 60.0])
    assert (s.range_min_m, s.range_max_m, s.period_s, s.num_rays) == (0.01, 5.0, 0.05, 512)
    assert s.problems() == []


@pytest.mark.parametrize("field, value", [
    ("pixels_per_strip", 0),
    ("strip_fov_deg", 0.0),
    ("strip_fov_deg", -10.0),
    ("strip_fov_deg", 180.0),
    ("strip_fov_deg", math.nan),
    ("strip_yaws_deg", []),
    ("strip_yaws_deg", [60.0, 270.0]),
    ("range_min_m", 0.0),
    ("range_min_m", -0.1),
    ("range_max_m", 0.005),
    ("range_max_m", math.inf),
    ("period_s", 0.0),
])
def test_bad_settings_are_named(field, value):
    settings = LidarSettings(**{field: value})
    problems = settings.problems()
    assert [p[0] for p in problems] == [field], problems
    with pytest.raises(ValueError, match=field):  # before it looks at the plant
        HokuyoLidar(None, None, None, settings)


# ---------------------------------------------------------------------------------------
# The same scan rendered: two 256 x 2 depth strips, row 0 on the scan plane.


def _sensor_pose(rig) -> RigidTransform:
    plant = rig["plant"]
    return plant.GetFrameByName(ym.HOKUYO_FRAME, rig["youbot"]).CalcPoseInWorld(plant.GetMyContextFromRoot(rig["context"]))


def rendered_scan(rig, settings=LidarSettings()):
    """(ranges with inf for no return, angles) from depth strips rendered at the sensor's pose."""
    query = rig["lidar"].GetInputPort("query_object").Eval(rig["lidar"].GetMyContextFromRoot(rig["context"]))
    renderer = rig["renderer"]
    renderer.update(query)
    X_WS = _sensor_pose(rig)
    width = settings.pixels_per_strip
    half_fov = math.radians(settings.strip_fov_deg) / 2
    info = pinhole(width, 2, (width / 2) / math.tan(half_fov), center_y=0.5)
    camera = depth_camera(info, settings.range_min_m * math.cos(half_fov), settings.range_max_m)
    x_over_z = pixel_rays(info)[0][0]
    ranges, angles = [], []
    for yaw_deg in settings.strip_yaws_deg:
        X_WC = X_WS @ RigidTransform(RotationMatrix.MakeZRotation(math.radians(yaw_deg)) @ R_SENSOR_CAMERA)
        depth = np.asarray(renderer.render_depth(camera, X_WC, ImageDepth32F(width, 2)).data)[0, :, 0]
        with np.errstate(invalid="ignore"):
            ranges.append(depth * np.sqrt(1 + x_over_z**2))
        angles.append(math.radians(yaw_deg) - np.arctan(x_over_z))
    ranges, angles = np.concatenate(ranges), np.concatenate(angles)
    order = np.argsort(angles, kind="stable")
    ranges = ranges[order]
    ranges[~((ranges >= settings.range_min_m) & (ranges <= settings.range_max_m))] = np.inf
    return ranges, angles[order]


def assert_equals_rendered(rig, ranges, hit, settings=LidarSettings()):
    """The same rays return as in the rendered strips, at the same ranges: within 3 mm, or 1 cm
    for a ray meeting a cylinder (drawn as a prism) at more than 80 deg from its normal.
    Returns the range differences of the rays that return in both."""
    rendered, angles = rendered_scan(rig, settings)
    np.testing.assert_allclose(rig["angles"], angles, atol=1e-12)
    returned = np.isfinite(rendered)
    # A ray within 3 mm of the range limit, or grazing a surface, may go either way.
    edge = np.abs(np.where(returned, rendered, ranges) - settings.range_max_m) < 0.003
    disagree = (returned != hit) & ~edge
    assert disagree.sum() <= 2, np.flatnonzero(disagree)
    both = returned & hit
    error = np.abs(ranges[both] - rendered[both])
    assert np.percentile(error, 95) < 0.003, np.percentile(error, 95)
    assert error.max() < 0.01, error.max()
    return error


def test_the_scan_equals_the_rendered_strips(scan):
    error = assert_equals_rendered(scan, scan["ranges"], scan["hit"] == 1.0)
    assert len(error) > 200


@pytest.mark.parametrize("xy_m, yaw_deg", [((-5.0, -6.0), 0.0), ((-3.0, -5.2), 30.0), ((2.0, 1.0), 135.0),
                                            ((0.0, -2.0), -90.0)])
def test_in_house_2022_the_scan_equals_the_rendered_strips(xy_m, yaw_deg):
    scenario = load_scenario("house_2022")
    scenario.robot_start.xy_m, scenario.robot_start.yaw_deg = list(xy_m), yaw_deg
    rig = _build(scenario)
    error = assert_equals_rendered(rig, rig["ranges"], rig["hit"] == 1.0)
    assert len(error) > 100
