"""The RGB-D camera against geometry computed by hand from a small test house.

The house: 6 x 6 m, four walls 1 m high, a red box (0.3 x 0.4 x 0.3 m) standing on the floor
1.1 m in front of the camera. Every scene piece is an axis-aligned box, so each pixel's
expected point is a ray-box (slab) intersection. The camera captures on request (the default
mode); the tests request captures by changing the `capture` input and run one tick with
`ExecuteForcedEvents`.
"""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from youbot_drake import ticks
from youbot_drake import youbot_model as ym
from youbot_drake.station.scenario import parse_scenario
from youbot_drake.station.sensors.camera import CameraSettings, RgbdCamera, add_camera
from youbot_drake.station.station import add_world, set_start_pose

BASE_XY, BASE_YAW_DEG = (-1.5, 0.0), 0.0
# The casing (docs/robot.md): 0.25 m forward of the base centre, optical axis 0.226 m above the floor.
CAMERA_FORWARD_M, CAMERA_HEIGHT_M = 0.25, 0.226
BOX_CENTER, BOX_SIZE = (0.0, 0.1, 0.15), (0.3, 0.4, 0.3)
BOX_RGBA = (0.85, 0.12, 0.10, 1.0)
WALL_HEIGHT_M = 1.0
FLOOR_THICKNESS_M = 0.1

SCENARIO = f"""
name: camera_test_house
house:
  size_m: 6.0
  walls:
  - {{name: north, center_xy: [0.0, 2.95], yaw_deg: 0, length_m: 6.0, height_m: {WALL_HEIGHT_M}}}
  - {{name: south, center_xy: [0.0, -2.95], yaw_deg: 0, length_m: 6.0, height_m: {WALL_HEIGHT_M}}}
  - {{name: east, center_xy: [2.95, 0.0], yaw_deg: 90, length_m: 6.0, height_m: {WALL_HEIGHT_M}}}
  - {{name: west, center_xy: [-2.95, 0.0], yaw_deg: 90, length_m: 6.0, height_m: {WALL_HEIGHT_M}}}
  objects:
  - {{name: box, shape: box, size_m: {list(BOX_SIZE)}, color_rgba: {list(BOX_RGBA)}, xyz_m: {list(BOX_CENTER)}}}
robot_start: {{xy_m: {list(BASE_XY)}, yaw_deg: {BASE_YAW_DEG}}}
"""


def _boxes():
    """The scene as axis-aligned boxes (lo, hi): floor, walls, the red box."""
    boxes = [((-3.0, -3.0, -FLOOR_THICKNESS_M), (3.0, 3.0, 0.0))]
    for (cx, cy), (hx, hy) in (((0, 2.95), (3.0, 0.05)), ((0, -2.95), (3.0, 0.05)),
                               ((2.95, 0), (0.05, 3.0)), ((-2.95, 0), (0.05, 3.0))):
        boxes.append(((cx - hx, cy - hy, 0.0), (cx + hx, cy + hy, WALL_HEIGHT_M)))
    c, h = np.array(BOX_CENTER), np.array(BOX_SIZE) / 2
    boxes.append((tuple(c - h), tuple(c + h)))
    return [(np.array(lo), np.array(hi)) for lo, hi in boxes]


def camera_origin():
    yaw = math.radians(BASE_YAW_DEG)
    return np.array([BASE_XY[0] + CAMERA_FORWARD_M * math.cos(yaw),
                     BASE_XY[1] + CAMERA_FORWARD_M * math.sin(yaw), CAMERA_HEIGHT_M])


def expected_points(view_angle_rad, camera_yaw_rad, width=32, height=32, depth_max_m=5.0):
    """Each pixel's first hit in the sensor frame (x forward, y left, z up), NaN beyond range.
    Pixel (u, v) looks along (1, -(u - cx + 0.5) / f, -(v - cy + 0.5) / f) with the image's
    middle (cx, cy) = (width / 2, height / 2) and f = (width / 2) / tan(view angle / 2)."""
    f = (max(width, height) / 2) / math.tan(view_angle_rad / 2)
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    rays = np.stack([np.ones(width * height), -(u.ravel() - width / 2 + 0.5) / f,
                     -(v.ravel() - height / 2 + 0.5) / f])
    yaw = math.radians(BASE_YAW_DEG) + camera_yaw_rad
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    d = (R @ rays).T
    o = camera_origin()
    depth = np.full(width * height, np.inf)  # the ray parameter is the depth: rays have x = 1
    with np.errstate(divide="ignore", invalid="ignore"):
        for lo, hi in _boxes():
            t1, t2 = (lo - o) / d, (hi - o) / d
            near = np.nanmax(np.minimum(t1, t2), axis=1)
            far = np.nanmin(np.maximum(t1, t2), axis=1)
            depth = np.where((near <= far) & (near > 0) & (near < depth), near, depth)
    depth = np.where(depth <= depth_max_m, depth, np.nan)
    return depth * rays


class Rig:
    """A diagram with the camera, its contexts, and a way to ask it for a capture."""

    def __init__(self, settings):
        scenario = parse_scenario(SCENARIO)
        builder = DiagramBuilder()
        self.plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
        self.youbot = add_world(self.plant, scenario)
        self.plant.Finalize()
        set_start_pose(self.plant, self.youbot, scenario)
        self.camera = add_camera(builder, self.plant, scene_graph, self.youbot, settings)
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.camera_context = self.camera.GetMyMutableContextFromRoot(self.context)
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.requests = 0

    def read(self, port):
        value = self.camera.GetOutputPort(port).Eval(self.camera_context)
        return value.copy() if isinstance(value, np.ndarray) else value

    def tick(self):
        self.camera.ExecuteForcedEvents(self.camera_context)

    def capture(self, view_angle_rad=math.pi / 4, camera_yaw_rad=0.0):
        """Points (3 x N, sensor frame) of a fresh on-request capture."""
        self.plant.GetJointByName(ym.CAMERA_YAW, self.youbot).set_angle(self.plant_context, camera_yaw_rad)
        self.camera.GetInputPort("view_angle").FixValue(self.camera_context, [view_angle_rad])
        self.requests += 1
        self.camera.GetInputPort("capture").FixValue(self.camera_context, [self.requests])
        before = self.read("capture_count")[0]
        self.tick()
        assert self.read("capture_count")[0] == before + 1
        return self.read("points").reshape(3, -1)


@pytest.fixture(scope="module")
def rig():
    return Rig(CameraSettings())


def test_ports_and_shapes(rig):
    camera = rig.camera
    inputs = [camera.get_input_port(i).get_name() for i in range(camera.num_input_ports())]
    assert inputs == ["query_object", "view_angle", "capture"]
    outputs = {camera.get_output_port(i).get_name(): camera.get_output_port(i)
               for i in range(camera.num_output_ports())}
    assert set(outputs) == {"points", "color_image", "capture_count", "capture_time"}
    assert outputs["points"].size() == 3 * 32 * 32
    image = rig.read("color_image")
    assert (image.width(), image.height()) == (512, 512)


def test_the_camera_sits_on_its_casing(rig):
    X_WC = rig.plant.GetFrameByName(ym.CAMERA_FRAME, rig.youbot).CalcPoseInWorld(rig.plant_context)
    np.testing.assert_allclose(X_WC.translation(), camera_origin(), atol=1e-9)


@pytest.mark.parametrize("camera_yaw_deg", [0.0, 90.0, -35.0])
def test_points_match_the_hand_computed_scene(rig, camera_yaw_deg):
    yaw = math.radians(camera_yaw_deg)
    points = rig.capture(camera_yaw_rad=yaw)
    expected = expected_points(math.pi / 4, yaw)
    got_nan, expected_nan = np.isnan(points[0]), np.isnan(expected[0])
    assert np.array_equal(got_nan, expected_nan), np.flatnonzero(got_nan != expected_nan)
    error = np.linalg.norm(points[:, ~got_nan] - expected[:, ~got_nan], axis=0)
    assert error.max() < 0.005, f"worst point error {error.max() * 1e3:.2f} mm"


def test_the_box_faces_are_seen(rig):
    points = rig.capture()
    # The box's front face is 1.1 m ahead (x = -0.15 in the world, the camera at -1.25).
    front = np.abs(points[0] - 1.1) < 0.005
    assert front.sum() > 100
    world_y = camera_origin()[1] + points[1, front]
    world_z = camera_origin()[2] + points[2, front]
    assert np.all((world_y > -0.1 - 0.005) & (world_y < 0.3 + 0.005))
    assert np.all((world_z > -0.005) & (world_z < 0.3 + 0.005))


def test_turning_the_casing_turns_the_view(rig):
    ahead = rig.capture(camera_yaw_rad=0.0)
    left = rig.capture(camera_yaw_rad=math.pi / 2)
    middle = 16 * 32 + 16  # just right of and below the optical axis
    assert ahead[0, middle] == pytest.approx(1.1, abs=0.005)  # the box
    assert left[0, middle] == pytest.approx(2.9, abs=0.005)  # the north wall, 2.9 m to the left


def _wall_width(points, depth_m):
    on_wall = np.abs(points[0] - depth_m) < 0.005
    return points[1, on_wall].max() - points[1, on_wall].min()


def test_halving_the_view_angle_shrinks_the_footprint(rig):
    # Casing turned to the north wall, 2.9 m away: pixel centres span 2 d tan(a/2) (w - 1)/w.
    d = 2.9
    wide = _wall_width(rig.capture(math.pi / 4, math.pi / 2), d)
    narrow = _wall_width(rig.capture(math.pi / 8, math.pi / 2), d)
    assert wide == pytest.approx(2 * d * math.tan(math.pi / 8) * 31 / 32, abs=0.005)
    assert narrow / wide == pytest.approx(math.tan(math.pi / 16) / math.tan(math.pi / 8), rel=1e-3)
    precise = _wall_width(rig.capture(math.pi / 64, math.pi / 2), d)
    assert precise == pytest.approx(2 * d * math.tan(math.pi / 128) * 31 / 32, abs=0.002)


def test_the_colour_image_shows_the_box(rig):
    rig.capture()
    rgba = np.asarray(rig.read("color_image").data)
    r, g, b, a = (int(c) for c in rgba[256, 256])
    assert a == 255 and r > 120 and r > 3 * g and r > 3 * b, (r, g, b)
    # Above the box: the white wall, grey, not red.
    r, g, b, _ = (int(c) for c in rgba[150, 256])
    assert abs(r - g) < 20 and abs(g - b) < 30, (r, g, b)


def test_a_moved_object_is_seen_where_it_went():
    moving = Rig(CameraSettings(color=False))
    box = moving.plant.GetBodyByName("box")
    middle = 16 * 32 + 16
    assert moving.capture()[0, middle] == pytest.approx(1.1, abs=0.005)
    # Out of the view, to the south: the east wall, 2.9 - (-1.25) m ahead, shows behind it.
    moving.plant.SetFreeBodyPose(moving.plant_context, box, RigidTransform([0.0, -2.5, 0.15]))
    assert moving.capture()[0, middle] == pytest.approx(4.15, abs=0.005)
    # Back, 0.5 m nearer than it started.
    moving.plant.SetFreeBodyPose(moving.plant_context, box, RigidTransform([-0.5, 0.1, 0.15]))
    assert moving.capture()[0, middle] == pytest.approx(0.6, abs=0.005)


def test_on_request_captures_only_on_a_changed_request(rig):
    rig.capture()
    count = rig.read("capture_count")[0]
    for _ in range(3):  # the same request value: no new capture
        rig.tick()
    assert rig.read("capture_count")[0] == count
    rig.camera.GetInputPort("capture").FixValue(rig.camera_context, [rig.requests + 5])
    rig.requests += 5
    rig.tick()
    rig.tick()
    assert rig.read("capture_count")[0] == count + 1


def test_a_view_angle_out_of_range_at_run_time_is_named(rig):
    rig.camera.GetInputPort("view_angle").FixValue(rig.camera_context, [math.radians(120)])
    rig.requests += 1
    rig.camera.GetInputPort("capture").FixValue(rig.camera_context, [rig.requests])
    with pytest.raises(ValueError, match="view_angle"):
        rig.tick()
    rig.capture()  # and the camera works again with a good angle


def test_no_request_no_capture_and_continuous_mode_in_a_simulation():
    # On request with nothing connected: never.
    quiet = Rig(CameraSettings(color=False))
    simulator = Simulator(quiet.diagram, quiet.context)
    simulator.AdvanceTo(0.12)
    assert quiet.read("capture_count")[0] == 0
    assert np.all(np.isnan(quiet.read("points")))
    assert not quiet.camera.HasOutputPort("color_image")
    # Continuous, view angle unconnected (the settings' 45 deg): each period, ticks.SENSORS_S in.
    busy = Rig(CameraSettings(color=False, mode="continuous"))
    simulator = Simulator(busy.diagram, busy.context)
    simulator.AdvanceTo(0.12)
    assert busy.read("capture_count")[0] == 3
    assert busy.read("capture_time")[0] == pytest.approx(0.10 + ticks.SENSORS_S)
    # The plant has moved a little in 0.12 s (the arm sags: no driver here), not the view.
    points, expected = busy.read("points").reshape(3, -1), expected_points(math.pi / 4, 0.0)
    seen = ~np.isnan(expected[0])
    assert np.nanmax(np.linalg.norm(points[:, seen] - expected[:, seen], axis=0)) < 0.01


def test_default_settings_are_the_course_rgbd_sensor():
    s = CameraSettings()
    assert (s.depth_width_px, s.depth_height_px, s.color_width_px, s.color_height_px) == (32, 32, 512, 512)
    assert s.view_angle_rad == pytest.approx(math.radians(45))
    assert (s.range_min_m, s.range_max_m, s.mode, s.period_s) == (0.01, 5.0, "on_request", 0.05)
    assert s.problems() == []
    assert CameraSettings(view_angle_rad=math.pi / 64).problems() == []


@pytest.mark.parametrize("field, value", [
    ("view_angle_rad", 0.0),
    ("view_angle_rad", math.pi / 128),
    ("view_angle_rad", math.radians(120)),
    ("view_angle_rad", math.nan),
    ("depth_width_px", 0),
    ("depth_height_px", 0),
    ("color_width_px", 0),
    ("color_height_px", -1),
    ("range_min_m", -0.01),
    ("range_max_m", 0.0),
    ("color", "yes"),
    ("mode", "sometimes"),
    ("period_s", 0.0),
])
def test_bad_settings_are_named(field, value):
    settings = CameraSettings(**{field: value})
    problems = settings.problems()
    assert [p[0] for p in problems] == [field], problems
    with pytest.raises(ValueError, match=field):  # before it looks at the plant
        RgbdCamera(None, None, None, settings)
