"""The station: the simulated world (youBot, house, tables, objects) as one Drake Diagram.

`make_station(scenario)` builds it in named steps: the plant and scene graph from the
scenario's plant config, the models (youBot, house, objects, extra model directives), the
start pose, the driver, the exported ports, and optionally Meshcat.

Ports, named `{model}.{port}`:
- inputs (all optional; unconnected ones hold, so a bare station stands still):
  `youbot.drive_command` [forward m/s, leftward m/s, yaw rad/s], `youbot.arm_command` [5 rad],
  `youbot.gripper_command` [pad opening m], `youbot.camera_yaw_command` [rad];
- what the robot's own encoders read: `youbot.arm_position_measured` [5],
  `youbot.gripper_opening_measured` [1], `youbot.camera_yaw_measured` [1];
- the sensors (which of them the robot may read depends on the milestone):
  `hokuyo.ranges`, `hokuyo.angles`, `hokuyo.hit` [512], `hokuyo.points` [3 x 512] (sensors/lidar.py);
  `camera.points` [3 x 32 x 32], `camera.color_image` (if colour is on), `camera.capture_count`,
  `camera.capture_time`, with inputs `camera.view_angle` [rad] and `camera.capture`
  (sensors/camera.py); `gps.position` [x, y, z], `compass.yaw` [1], `beacons.ranges` [n, NaN = not heard],
  `beacons.positions` [3 n], `odometry.pose` [x, y, yaw from the start],
  `odometry.wheel_angles` [4, with slip];
- ground truth, for the evaluator, tests and visualisation only (never the autonomy):
  `ground_truth.youbot_pose` [x, y, yaw], `ground_truth.plant_state`,
  `ground_truth.body_poses`, `ground_truth.contact_results`, `ground_truth.query_object`,
  `ground_truth.wheel_angles`, `ground_truth.wheel_speeds` [4] (as driven, no slip).
"""

from __future__ import annotations

import math
import zlib

import numpy as np
from pydrake.geometry import (
    CollisionFilterDeclaration,
    GeometrySet,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import ModelDirectives, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer

from youbot_drake import youbot_model as ym
from youbot_drake.station.driver import YoubotDriver, desired_state_mixer
from youbot_drake.station.house import house_sdf, object_sdf, object_shape_collision_name
from youbot_drake.station.scenario import Scenario, ScenarioError
from youbot_drake.station.sensors.beacons import BeaconRangeSensor
from youbot_drake.station.sensors.camera import add_camera
from youbot_drake.station.sensors.lidar import add_lidar
from youbot_drake.station.sensors.gps import gps_and_compass
from youbot_drake.station.sensors.odometry import WheelOdometry
from youbot_drake.station.sensors.rendering import SensorRenderer


def add_world(plant, scenario: Scenario):
    """Adds the youBot, the house, the objects and the extra models; returns the youBot."""
    parser = ym.make_parser(plant)
    youbot = ym.add_youbot(plant, parser)
    parser.AddModelsFromString(house_sdf(scenario.house), "sdf")
    for obj in scenario.house.objects:
        (instance,) = parser.AddModelsFromString(object_sdf(obj), "sdf")
        body = plant.GetBodyByName(obj.name, instance)
        pose = RigidTransform(RollPitchYaw(np.radians(obj.rpy_deg)), obj.xyz_m)
        plant.SetDefaultFloatingBaseBodyPose(body, pose)
    if scenario.extra_models:
        try:
            ProcessModelDirectives(ModelDirectives(directives=scenario.extra_models), plant, parser)
        except Exception as e:
            raise ScenarioError(f"scenario {scenario.name!r}: extra_models: {e}") from None
    return youbot


def rest_objects_on_supports(plant, scene_graph, scenario: Scenario) -> None:
    """Only an object's support spheres touch the house and the youBot's platform pockets
    (see house.py for why)."""
    house = plant.GetModelInstanceByName("house")
    inspector = scene_graph.model_inspector()
    base = plant.GetBodyByName(ym.BASE_LINK, plant.GetModelInstanceByName(ym.MODEL_NAME))
    pockets = [g for g in plant.GetCollisionGeometriesForBody(base)
               if inspector.GetName(g).split("::")[-1].startswith(ym.PLATFORM_SLOT_FRAMES)]
    furniture = GeometrySet(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("house", house)) + pockets)
    manager = scene_graph.collision_filter_manager()
    for obj in scenario.house.objects:
        body = plant.GetBodyByName(obj.name)
        (shape,) = [g for g in plant.GetCollisionGeometriesForBody(body)
                    if inspector.GetName(g).endswith(object_shape_collision_name(obj))]
        manager.Apply(CollisionFilterDeclaration().ExcludeBetween(GeometrySet(shape), furniture))


def add_plant(builder, scenario: Scenario):
    """The scenario's world in a finalized plant and its scene graph, the objects on their
    supports and the youBot at its start; returns (plant, scene_graph, youbot)."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    youbot = add_world(plant, scenario)
    plant.Finalize()
    rest_objects_on_supports(plant, scene_graph, scenario)
    set_start_pose(plant, youbot, scenario)
    return plant, scene_graph, youbot


def set_start_pose(plant, youbot, scenario: Scenario) -> None:
    """The scenario's start: base pose, arm pose, gripper open, camera straight ahead."""
    start = scenario.robot_start
    defaults = {
        ym.BASE_X: start.xy_m[0],
        ym.BASE_Y: start.xy_m[1],
        ym.BASE_YAW: math.radians(start.yaw_deg),
        ym.FINGER_LEFT: ym.GRIPPER_OPEN_M / 2,
        ym.FINGER_RIGHT: ym.GRIPPER_OPEN_M / 2,
        ym.CAMERA_YAW: 0.0,
    }
    defaults.update(zip(ym.ARM_JOINTS, np.radians(start.arm_deg)))
    for name, value in defaults.items():
        plant.GetJointByName(name, youbot).set_default_positions([value])


def _selector(plant, youbot, joint_names) -> np.ndarray:
    """A matrix that picks the named joints' positions out of the youBot's state [q, v]."""
    n = plant.num_positions(youbot) + plant.num_velocities(youbot)
    rows = np.zeros((len(joint_names), n))
    for row, name in enumerate(joint_names):
        rows[row, ym.instance_position_index(plant, youbot, name)] = 1.0
    return rows


def sensor_seed(scenario: Scenario, sensor: str) -> np.random.SeedSequence:
    """Each sensor's own stream, from the scenario's seed and the sensor's name."""
    return np.random.SeedSequence([scenario.seed, zlib.crc32(sensor.encode())])


def add_sensors(builder, plant, scene_graph, youbot, driver, scenario: Scenario) -> None:
    """The lidar, the RGB-D camera, GPS, compass, beacons and odometry, with their ports exported.
    The lidar casts rays (sensors/ray_cast.py); the camera renders on a render engine of its own,
    not in the scene graph (see sensors/rendering.py), so the plant's steps do not keep a
    renderer's poses up to date."""
    settings = scenario.sensors
    renderer = SensorRenderer(plant, scene_graph, youbot)
    lidar = add_lidar(builder, plant, scene_graph, youbot, settings.lidar, name="hokuyo")
    camera = add_camera(builder, plant, scene_graph, youbot, settings.camera, name="camera", renderer=renderer)
    for port in ("view_angle", "capture"):
        builder.ExportInput(camera.GetInputPort(port), f"camera.{port}")
    camera_outputs = ["points", "capture_count", "capture_time"] + (["color_image"] if settings.camera.color else [])
    for system, port in [(lidar, p) for p in ("ranges", "angles", "hit", "points")] + [(camera, p) for p in camera_outputs]:
        builder.ExportOutput(system.GetOutputPort(port), f"{system.get_name()}.{port}")
    gps, compass = gps_and_compass(builder, plant, youbot)
    builder.ExportOutput(gps, "gps.position")
    builder.ExportOutput(compass, "compass.yaw")
    beacons = builder.AddNamedSystem(
        "beacons",
        BeaconRangeSensor([b.xyz_m for b in scenario.house.beacons], settings.beacons, sensor_seed(scenario, "beacons")),
    )
    builder.Connect(gps, beacons.GetInputPort("base_position"))
    odometry = builder.AddNamedSystem(
        "odometry", WheelOdometry(settings.odometry, sensor_seed(scenario, "odometry"))
    )
    builder.Connect(driver.GetOutputPort("wheel_angles"), odometry.GetInputPort("wheel_angles"))
    for system, port in ((beacons, "ranges"), (beacons, "positions"), (odometry, "pose"), (odometry, "wheel_angles")):
        builder.ExportOutput(system.GetOutputPort(port), f"{system.get_name()}.{port}")
    # What the wheels were driven to do, exactly: ground truth (odometry adds the slip).
    for port in ("wheel_angles", "wheel_speeds"):
        builder.ExportOutput(driver.GetOutputPort(port), f"ground_truth.{port}")


def make_station(scenario: Scenario, meshcat=None, meshcat_period_s: float | None = None):
    """Builds the station Diagram (named "station") for a scenario; see the module's ports.
    With a Meshcat, the scene is drawn every meshcat_period_s (default: the control period);
    a recorded replay holds one frame per drawing."""
    builder = DiagramBuilder()
    plant, scene_graph, youbot = add_plant(builder, scenario)

    driver = builder.AddNamedSystem(
        "youbot.driver",
        YoubotDriver(
            scenario.control_period_s,
            arm_rad=np.radians(scenario.robot_start.arm_deg),
            gripper_opening_m=ym.GRIPPER_OPEN_M,
        ),
    )
    youbot_state = plant.get_state_output_port(youbot)
    mux = builder.AddNamedSystem("youbot.driver_mux", Multiplexer([youbot_state.size(), 3, 7]))
    mixer = builder.AddNamedSystem("youbot.desired_state", desired_state_mixer(plant, youbot))
    builder.Connect(youbot_state, mux.get_input_port(0))
    builder.Connect(driver.GetOutputPort("body_twist"), mux.get_input_port(1))
    builder.Connect(driver.GetOutputPort("joint_targets"), mux.get_input_port(2))
    builder.Connect(mux.get_output_port(), mixer.get_input_port())
    builder.Connect(mixer.get_output_port(), plant.get_desired_state_input_port(youbot))

    for port in ("drive_command", "arm_command", "gripper_command", "camera_yaw_command"):
        builder.ExportInput(driver.GetInputPort(port), f"youbot.{port}")
    add_sensors(builder, plant, scene_graph, youbot, driver, scenario)

    fingers = _selector(plant, youbot, [ym.FINGER_LEFT, ym.FINGER_RIGHT]).sum(axis=0, keepdims=True)
    for name, matrix in (
        ("youbot.arm_position_measured", _selector(plant, youbot, ym.ARM_JOINTS)),
        ("youbot.gripper_opening_measured", fingers),
        ("youbot.camera_yaw_measured", _selector(plant, youbot, [ym.CAMERA_YAW])),
        ("ground_truth.youbot_pose", _selector(plant, youbot, ym.BASE_JOINTS)),
    ):
        gain = builder.AddNamedSystem(name, MatrixGain(matrix))
        builder.Connect(youbot_state, gain.get_input_port())
        builder.ExportOutput(gain.get_output_port(), name)
    builder.ExportOutput(plant.get_state_output_port(), "ground_truth.plant_state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "ground_truth.body_poses")
    builder.ExportOutput(plant.get_contact_results_output_port(), "ground_truth.contact_results")
    builder.ExportOutput(scene_graph.get_query_output_port(), "ground_truth.query_object")

    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration, prefix="scene", publish_period=meshcat_period_s or scenario.control_period_s)
        )
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram
