"""The station through its ports: drive tracking, holding still, objects at rest."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake import youbot_model as ym
from youbot_drake.station.driver import BaseLimits
from youbot_drake.station.scenario import parse_scenario
from youbot_drake.station.station import make_station


@pytest.fixture(scope="module")
def open_floor():
    """A bare floor with room to drive in every direction."""
    return parse_scenario("name: open_floor\nhouse: {size_m: 30}\nrobot_start: {xy_m: [0, 0], yaw_deg: 30}\n")


class Run:
    """A station, its simulator, and a few readings of its ground truth."""

    def __init__(self, scenario):
        self.station = make_station(scenario)
        self.plant = self.station.GetSubsystemByName("plant")
        self.simulator = Simulator(self.station)
        self.context = self.simulator.get_mutable_context()
        self.youbot = self.plant.GetModelInstanceByName(ym.MODEL_NAME)

    def fix(self, port, value):
        self.station.GetInputPort(f"youbot.{port}").FixValue(self.context, np.atleast_1d(value))

    def advance(self, t):
        self.simulator.AdvanceTo(t)

    def read(self, port):
        return self.station.GetOutputPort(port).Eval(self.context).copy()

    def body_twist(self):
        """The base's true velocity in its own frame (forward, leftward, yaw rate)."""
        plant_context = self.plant.GetMyContextFromRoot(self.context)
        v = [self.plant.GetJointByName(j, self.youbot).GetOneVelocity(plant_context) for j in ym.BASE_JOINTS]
        yaw = self.read("ground_truth.youbot_pose")[2]
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])


def test_ports_are_named_model_dot_port(house):
    station = make_station(house)
    names = [station.get_input_port(i).get_name() for i in range(station.num_input_ports())]
    names += [station.get_output_port(i).get_name() for i in range(station.num_output_ports())]
    models = ("youbot", "ground_truth", "hokuyo", "camera", "gps", "compass", "beacons", "odometry")
    assert all(n.split(".")[0] in models for n in names), names
    assert "youbot.drive_command" in names and "ground_truth.youbot_pose" in names


def test_bare_station_stands_still(house):
    run = Run(house)
    start = run.read("ground_truth.youbot_pose")
    np.testing.assert_allclose(start, [-2.125, -4.975, -np.pi / 2], atol=1e-9)
    run.advance(1.0)
    np.testing.assert_allclose(run.read("ground_truth.youbot_pose"), start, atol=1e-4)
    np.testing.assert_allclose(run.read("youbot.arm_position_measured"), ym.REST_POSE_RAD, atol=1e-3)


def test_drive_tracks_forward_and_yaw(open_floor):
    run = Run(open_floor)
    run.fix("drive_command", [0.3, 0.0, 0.5])
    run.advance(2.0)  # the acceleration cap: 0.6 rad/s per 50 ms step
    samples = []
    for t in np.arange(2.05, 3.0, 0.05):
        run.advance(t)
        samples.append(run.body_twist())
    samples = np.array(samples)
    assert np.all(np.abs(samples[:, 0] - 0.3) < 0.02 * 0.3), samples[:, 0]
    assert np.all(np.abs(samples[:, 2] - 0.5) < 0.02 * 0.5), samples[:, 2]
    assert np.all(np.abs(samples[:, 1]) < 0.02 * 0.3), samples[:, 1]


def test_wheel_speeds_respect_the_caps(open_floor):
    run = Run(open_floor)
    run.fix("drive_command", [2.0, -1.0, 3.0])  # far beyond every cap
    limits = BaseLimits()
    previous = run.read("ground_truth.wheel_speeds")
    for k in range(60):
        run.advance((k + 0.5) * 0.05)  # between two driver updates: exactly one has passed
        speeds = run.read("ground_truth.wheel_speeds")
        assert np.max(np.abs(speeds - previous)) <= limits.max_wheel_speed_step_rad_s + 1e-9
        assert np.max(np.abs(speeds)) <= limits.max_wheel_speed_rad_s + 1e-9
        previous = speeds
    assert np.max(np.abs(speeds)) == pytest.approx(limits.max_wheel_speed_rad_s)
    # The true motion is what the capped wheels drive.
    from youbot_drake.station.driver import body_twist

    np.testing.assert_allclose(run.body_twist(), body_twist(speeds), atol=0.01)


def test_arm_holds_its_pose_while_the_base_drives(open_floor):
    run = Run(open_floor)
    target = np.radians([20.0, 40.0, 50.0, 60.0, 10.0])
    run.fix("arm_command", target)
    run.advance(2.0)
    run.fix("drive_command", [0.4, 0.2, 0.5])
    worst = 0.0
    for t in np.arange(2.05, 5.0, 0.05):
        run.advance(t)
        worst = max(worst, np.max(np.abs(run.read("youbot.arm_position_measured") - target)))
    assert worst < 1e-3, f"arm left its pose by {worst * 1e3:.2f} mrad"


def test_base_holds_still_while_the_arm_swings(house):
    run = Run(house)
    start = run.read("ground_truth.youbot_pose")
    worst = 0.0
    for i, t in enumerate(np.arange(0.5, 6.0, 0.5)):
        swing = np.radians([90.0, 40.0, -60.0, 50.0, 30.0]) if i % 2 else np.zeros(5)
        run.fix("arm_command", swing)
        for s in np.arange(t - 0.45, t + 0.01, 0.05):
            run.advance(s)
            worst = max(worst, np.linalg.norm(run.read("ground_truth.youbot_pose")[:2] - start[:2]))
    assert worst < 2e-3, f"base moved {worst * 1e3:.2f} mm"


def test_objects_rest_on_their_tables_for_10_s(house):
    run = Run(house)
    plant_context = run.plant.GetMyContextFromRoot(run.context)
    bodies = [run.plant.GetBodyByName(o.name) for o in house.house.objects]
    start = [run.plant.EvalBodyPoseInWorld(plant_context, b).translation() for b in bodies]
    run.advance(10.0)
    tables = {t.name: t for t in house.house.tables}
    for obj, body, x0 in zip(house.house.objects, bodies, start):
        x = run.plant.EvalBodyPoseInWorld(plant_context, body).translation()
        table = tables[obj.table]
        assert np.linalg.norm(x - x0) < 0.005, f"{obj.name} moved {np.linalg.norm(x - x0) * 1e3:.1f} mm"
        assert np.hypot(*(x[:2] - table.center_xy)) < table.diameter_m / 2
        assert x[2] > table.height_m, f"{obj.name} is below its table's top"
