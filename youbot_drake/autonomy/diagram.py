"""The robot's program as one Diagram, and which sensor ports each milestone lets it read.

`make_autonomy(localization, ...)` builds estimator -> mapper -> mission state machine ->
planner (the mission's goal in, the drive command out; the planner's status back to the
mission) and, for the whole mission, the grasp controller (the mission's grasp requests in,
the arm and gripper commands out; its status back to the mission) and the mission's camera
commands. Its input ports are named exactly like the station's sensor outputs they read (`hokuyo.ranges`,
`gps.position`, ...) and its outputs like the station's command inputs
(`youbot.drive_command`), so `connect_autonomy` wires the two by name, and
`check_wiring` refuses any input the milestone does not allow (ground truth never is).
"""

import copy
import dataclasses as dc
import math

from pydrake.systems.framework import DiagramBuilder

from youbot_drake.autonomy.estimation.beacons import BeaconPoseEstimator, ScanMatchingSettings
from youbot_drake.autonomy.estimation.gps import GpsPoseEstimator
from youbot_drake.autonomy.estimation.slam import SLAM_RAY_INTERLEAVE, SlamPoseEstimator, slam_grid_settings
from youbot_drake.autonomy.manipulation.grasp_controller import GraspController, GraspSettings
from youbot_drake.autonomy.manipulation.kinematics import YoubotKinematics
from youbot_drake.autonomy.mapping.mapper import Mapper, MapperSettings
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings, Tools
from youbot_drake.autonomy.mission.state_machine import MissionStateMachine
from youbot_drake.autonomy.planning.planner import Planner, PlannerSettings

LIDAR = ("hokuyo.ranges", "hokuyo.angles", "hokuyo.hit", "hokuyo.points")
ODOMETRY = ("odometry.pose", "odometry.wheel_angles")
ENCODERS = ("youbot.arm_position_measured", "youbot.gripper_opening_measured", "youbot.camera_yaw_measured")
BEACONS = ("beacons.ranges", "beacons.positions")
CAMERA = ("camera.points", "camera.capture_count", "camera.capture_time", "camera.color_image")

# docs/milestones.md: what the robot's software may read.
ALLOWED_SENSORS = {
    "1.i": {*LIDAR, "gps.position", "compass.yaw", *ODOMETRY, *ENCODERS},
    "1.ii": {*LIDAR, *BEACONS, "compass.yaw", *ODOMETRY, *ENCODERS},
    "1.iii": {*LIDAR, *BEACONS, "compass.yaw", *ODOMETRY, *ENCODERS},
    "1.iv": {*LIDAR, *ODOMETRY, *ENCODERS},  # SLAM: neither position nor orientation
}
# Manipulation (2.i, 2.ii) adds the RGB-D camera to the navigation milestone's sensors.
MANIPULATION_SENSORS = set(CAMERA)
LOCALIZATION_MILESTONE = {"gps": "1.i", "beacons": "1.ii", "beacons-5m": "1.iii", "slam": "1.iv"}
# How far a beacon is heard in each mode (m): the milestone's rule, for the world and the robot
# (in 1.iv the robot reads no beacon: the station's, unread, keep their default).
BEACON_RANGE_M = {"gps": math.inf, "beacons": math.inf, "beacons-5m": 5.0, "slam": math.inf}
# Modes whose map frame is the robot's start pose, not the house's (the grid is centred there).
START_FRAME_MODES = {"slam"}


class WiringError(RuntimeError):
    pass


def make_estimator(localization: str, period_s: float, seed: int = 0, num_beacons: int = 3,
                   scan_matching: bool | None = None):
    """GPS pass-through (1.i), the particle filter on beacons, compass and odometry (1.ii,
    1.iii), or SLAM on the lidar and odometry (1.iv, estimation/slam.py). `scan_matching`
    (default: on for 1.iii): where no beacon is heard, the lidar against the estimator's own
    map weighs the particles too (estimation/beacons.py has what was measured)."""
    if localization == "gps":
        return GpsPoseEstimator(period_s)
    if localization == "slam":
        return SlamPoseEstimator(period_s)
    if scan_matching is None:
        scan_matching = localization == "beacons-5m"
    scan_matching = ScanMatchingSettings() if scan_matching else None
    return BeaconPoseEstimator(period_s, max_range_m=BEACON_RANGE_M[localization], seed=seed, num_beacons=num_beacons,
                               scan_matching=scan_matching)


def make_autonomy(localization: str, period_s: float, mapper: MapperSettings = MapperSettings(),
                  planner: PlannerSettings = PlannerSettings(), center_xy=(0.0, 0.0), seed: int = 0,
                  num_beacons: int = 3, scan_matching: bool | None = None, manipulation=None,
                  num_camera_points: int = 32 * 32, initial_grid=None, grasp: GraspSettings = GraspSettings()):
    """The robot's program for a localization mode; see LOCALIZATION_MILESTONE for the modes.
    With `manipulation` (True, or mission.manipulate.ManipulationSettings) it is the whole
    mission: after exploring, it finds the tables and moves the objects with the arm (the
    grasp controller, with `grasp`).
    `initial_grid`: a map to start from (the mapper goes on updating it)."""
    if localization not in LOCALIZATION_MILESTONE:
        raise ValueError(f"unknown localization {localization!r} (expected one of: {', '.join(LOCALIZATION_MILESTONE)})")
    builder = DiagramBuilder()
    estimator = builder.AddNamedSystem("estimator", make_estimator(localization, period_s, seed, num_beacons,
                                                                   scan_matching))
    slam = estimator.HasOutputPort("keyframes")
    if localization in START_FRAME_MODES:
        # The map frame is the start pose: the grid is centred there, wide enough for the house
        # wherever the robot starts in it, and drawn with the SLAM map's surface margin.
        center_xy = (0.0, 0.0)
        slam_grid = slam_grid_settings()
        mapper = dc.replace(mapper, grid=dc.replace(mapper.grid, size_m=max(mapper.grid.size_m, slam_grid.size_m),
                                                    surface_margin_cells=slam_grid.surface_margin_cells))
        if initial_grid is not None:  # a saved map, read with the default settings, goes on with the margin
            initial_grid = copy.deepcopy(initial_grid)  # copy on write: the caller's grid stays its own
            initial_grid.settings = dc.replace(initial_grid.settings,
                                               surface_margin_cells=slam_grid.surface_margin_cells)
    if slam:
        mapper = dc.replace(mapper, ray_interleave=SLAM_RAY_INTERLEAVE)
    mapping = builder.AddNamedSystem("mapper", Mapper(period_s, center_xy, mapper, initial_grid=initial_grid,
                                                      keyframes=slam))
    tools = None
    if manipulation:
        settings = manipulation if isinstance(manipulation, ManipulationSettings) else ManipulationSettings()
        tools = Tools(YoubotKinematics(), settings)
    mission = builder.AddNamedSystem("mission", MissionStateMachine(period_s, manipulation=tools,
                                                                    num_camera_points=num_camera_points))
    planning = builder.AddNamedSystem("planner", Planner(period_s, planner))
    stages = [estimator, mapping, mission, planning]
    if tools is not None:
        arm = builder.AddNamedSystem("grasp_controller", GraspController(period_s, tools.kinematics, grasp))
        builder.Connect(mission.GetOutputPort("grasp_request"), arm.GetInputPort("request"))
        builder.Connect(arm.GetOutputPort("status"), mission.GetInputPort("grasp_status"))
        stages.append(arm)
    for port in ("pose", "covariance"):
        builder.Connect(estimator.GetOutputPort(port), mapping.GetInputPort(port))
        builder.Connect(estimator.GetOutputPort(port), mission.GetInputPort(port))
    builder.Connect(estimator.GetOutputPort("pose"), planning.GetInputPort("pose"))
    builder.Connect(mapping.GetOutputPort("grid"), mission.GetInputPort("grid"))
    builder.Connect(mapping.GetOutputPort("grid"), planning.GetInputPort("grid"))
    builder.Connect(mission.GetOutputPort("goal"), planning.GetInputPort("goal"))
    builder.Connect(planning.GetOutputPort("status"), mission.GetInputPort("status"))
    if slam:  # after a loop closure the mapper redraws its grid from the corrected keyframes
        builder.Connect(estimator.GetOutputPort("keyframes"), mapping.GetInputPort("keyframes"))
    if estimator.HasInputPort("grid"):  # scan matching: the mapper's grid gives the estimator's map its frame
        builder.Connect(mapping.GetOutputPort("grid"), estimator.GetInputPort("grid"))
    export_sensor_inputs(builder, stages)
    builder.ExportOutput(estimator.GetOutputPort("pose"), "estimate.pose")
    builder.ExportOutput(estimator.GetOutputPort("covariance"), "estimate.covariance")
    if estimator.HasOutputPort("trilateration"):
        builder.ExportOutput(estimator.GetOutputPort("trilateration"), "estimate.trilateration")
    builder.ExportOutput(mapping.GetOutputPort("grid"), "map.grid")
    # For the harness's views (overlays.py): the planner's path and target, what the mission knows.
    builder.ExportOutput(planning.GetOutputPort("status"), "planner.status")
    builder.ExportOutput(mission.GetOutputPort("view"), "mission.view")
    if estimator.HasOutputPort("particles"):
        builder.ExportOutput(estimator.GetOutputPort("particles"), "estimate.particles")
    for system in stages[2:]:  # the commands, named like the station's inputs
        for i in range(system.num_output_ports()):
            port = system.get_output_port(i)
            if "." in port.get_name():
                builder.ExportOutput(port, port.get_name())
    for system in stages:  # each stage's wall time per tick, for the metrics
        builder.ExportOutput(system.GetOutputPort("tick_seconds"), f"{system.get_name()}.tick_seconds")
    diagram = builder.Build()
    diagram.set_name("autonomy")
    return diagram


def export_sensor_inputs(builder, systems) -> None:
    """Exports the systems' sensor inputs (named `{model}.{port}`) not wired inside, each name
    once: systems reading the same sensor share the diagram's input of that name."""
    exported = set()
    for system in systems:
        for i in range(system.num_input_ports()):
            port = system.get_input_port(i)
            name = port.get_name()
            if "." not in name or builder.IsConnectedOrExported(port):
                continue
            if name in exported:
                builder.ConnectInput(name, port)
            else:
                builder.ExportInput(port, name)
                exported.add(name)


def check_wiring(autonomy, milestone: str, manipulation: bool = False) -> None:
    """Raises WiringError if the autonomy reads a port the milestone does not allow (with
    `manipulation`, the navigation milestone's sensors and the camera)."""
    allowed = ALLOWED_SENSORS[milestone] | (MANIPULATION_SENSORS if manipulation else set())
    for i in range(autonomy.num_input_ports()):
        name = autonomy.get_input_port(i).get_name()
        if name not in allowed:
            raise WiringError(f"milestone {milestone} does not let the robot read {name!r}")


def connect_autonomy(builder, station, autonomy, milestone: str, manipulation: bool = False) -> None:
    """Wires the autonomy's inputs to the station's outputs of the same names, and back."""
    check_wiring(autonomy, milestone, manipulation)
    for i in range(autonomy.num_input_ports()):
        port = autonomy.get_input_port(i)
        builder.Connect(station.GetOutputPort(port.get_name()), port)
    for i in range(autonomy.num_output_ports()):
        port = autonomy.get_output_port(i)
        if station.HasInputPort(port.get_name()):
            builder.Connect(port, station.GetInputPort(port.get_name()))
