"""The beacon, odometry and GPS/compass sensor systems through their own ports: when they
sample, what they hold between samples, and what they read. (tests/test_pose_sensors.py has
their noise, their range limit, their seeds and a drive of the whole station.)"""

import math

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from youbot_drake import ticks
from youbot_drake import youbot_model as ym
from youbot_drake.station.driver import wheel_speeds
from youbot_drake.station.sensors.beacons import BeaconRangeSensor, BeaconSettings
from youbot_drake.station.sensors.gps import gps_and_compass
from youbot_drake.station.sensors.odometry import OdometrySettings, WheelOdometry

BEACONS = np.array([[0.0, -7.3, 0.05], [7.3, 0.0, 0.05], [-7.3, 5.0, 0.05]])
PERIOD = 0.05


def no_direct_feedthrough(system) -> bool:
    return not any(system.HasDirectFeedthrough(i, j)
                   for i in range(system.num_input_ports()) for j in range(system.num_output_ports()))


# --- beacons ---

def test_beacon_ranges_are_sampled_at_the_sensors_instant_and_held():
    sensor = BeaconRangeSensor(BEACONS, BeaconSettings(noise_std_m=0.0), seed=0)
    assert no_direct_feedthrough(sensor)
    simulator = Simulator(sensor)
    context = simulator.get_mutable_context()
    position = sensor.GetInputPort("base_position")
    ranges = lambda: sensor.GetOutputPort("ranges").Eval(context).copy()  # noqa: E731
    here, there = np.array([1.0, -2.0, 0.096]), np.array([-3.0, 1.0, 0.096])
    position.FixValue(context, here)
    simulator.Initialize()
    assert np.isnan(ranges()).all()  # nothing heard before the first sample
    simulator.AdvanceTo(ticks.SENSORS_S + 1e-4)
    np.testing.assert_allclose(ranges(), np.linalg.norm(BEACONS - here, axis=1))
    position.FixValue(context, there)  # the robot moves: the reading waits for the next sample
    simulator.AdvanceTo(PERIOD + ticks.SENSORS_S - 1e-4)
    np.testing.assert_allclose(ranges(), np.linalg.norm(BEACONS - here, axis=1))
    simulator.AdvanceTo(PERIOD + ticks.SENSORS_S + 1e-4)
    np.testing.assert_allclose(ranges(), np.linalg.norm(BEACONS - there, axis=1))


# --- odometry ---

class OdometryBench:
    def __init__(self, start_angles, slip_fraction=0.0):
        self.odometry = WheelOdometry(OdometrySettings(slip_fraction=slip_fraction), seed=0)
        self.simulator = Simulator(self.odometry)
        self.context = self.simulator.get_mutable_context()
        self.odometry.GetInputPort("wheel_angles").FixValue(self.context, np.asarray(start_angles, dtype=float))
        self.simulator.Initialize()

    def wheels(self, angles):
        self.odometry.GetInputPort("wheel_angles").FixValue(self.context, np.asarray(angles, dtype=float))

    def output(self, name):
        return self.odometry.GetOutputPort(name).Eval(self.context).copy()


def test_odometry_counts_the_wheels_angles_at_the_start_as_zero_travel():
    start = np.array([3.0, -1.0, 2.0, 0.5])  # wheels already turned before the run
    bench = OdometryBench(start)
    assert no_direct_feedthrough(bench.odometry)
    bench.simulator.AdvanceTo(3 * PERIOD)
    np.testing.assert_array_equal(bench.output("pose"), np.zeros(3))
    np.testing.assert_array_equal(bench.output("wheel_angles"), np.zeros(4))


def test_odometry_samples_at_the_sensors_instant_and_integrates_the_travel():
    start = np.array([3.0, -1.0, 2.0, 0.5])
    bench = OdometryBench(start)
    bench.simulator.AdvanceTo(ticks.SENSORS_S + 1e-4)
    # A quarter turn on the spot: the wheels' travel for yaw = pi/2 by the mecanum mix.
    travel = wheel_speeds((0.0, 0.0, math.pi / 2))
    bench.wheels(start + travel)
    bench.simulator.AdvanceTo(PERIOD + ticks.SENSORS_S - 1e-4)
    np.testing.assert_array_equal(bench.output("pose"), np.zeros(3))  # not sampled yet
    bench.simulator.AdvanceTo(PERIOD + ticks.SENSORS_S + 1e-4)
    np.testing.assert_allclose(bench.output("wheel_angles"), travel, atol=1e-12)
    np.testing.assert_allclose(bench.output("pose"), [0.0, 0.0, math.pi / 2], atol=1e-12)
    # Then 1 m forward in the turned frame: world +y.
    bench.wheels(start + travel + wheel_speeds((1.0, 0.0, 0.0)))
    bench.simulator.AdvanceTo(2 * PERIOD + ticks.SENSORS_S + 1e-4)
    np.testing.assert_allclose(bench.output("pose"), [0.0, 1.0, math.pi / 2], atol=1e-12)


def test_odometry_with_slip_measures_a_travel_other_than_the_true_one():
    start = np.zeros(4)
    bench = OdometryBench(start, slip_fraction=0.03)
    travel = wheel_speeds((1.0, 0.0, 0.0))
    bench.wheels(travel)
    bench.simulator.AdvanceTo(PERIOD + ticks.SENSORS_S + 1e-4)
    measured = bench.output("wheel_angles")
    assert not np.allclose(measured, travel, atol=1e-6)
    np.testing.assert_allclose(measured, travel, rtol=0.2)  # 3 % a wheel: 20 % is 6.7 std


# --- GPS and compass ---

def test_gps_and_compass_read_the_base_joints_wrapped_and_at_the_base_height():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.005, discrete_contact_approximation="sap"),
                                 builder)
    youbot = ym.add_youbot(plant)
    plant.Finalize()
    gps, compass = gps_and_compass(builder, plant, youbot)
    builder.ExportOutput(gps, "gps.position")
    builder.ExportOutput(compass, "compass.yaw")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for x, y, yaw in ((2.0, -1.0, 0.4), (-6.5, 7.0, 3.5), (0.3, 0.2, -4.0), (0.0, 0.0, 7.0)):
        q = plant.GetPositions(plant_context, youbot).copy()
        for joint, value in zip(ym.BASE_JOINTS, (x, y, yaw)):
            q[ym.instance_position_index(plant, youbot, joint)] = value
        plant.SetPositions(plant_context, youbot, q)
        # Compiled on the plant's state: read at once, no sampling of its own.
        np.testing.assert_allclose(diagram.GetOutputPort("gps.position").Eval(context), [x, y, ym.BASE_HEIGHT_M],
                                   atol=1e-12)
        reading = diagram.GetOutputPort("compass.yaw").Eval(context)[0]
        assert -math.pi < reading <= math.pi
        assert reading == pytest.approx(math.remainder(yaw, 2 * math.pi), abs=1e-12)
