"""GPS, compass, beacons and odometry: the course's readings and noise, seeded."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake.station.driver import wheel_speeds
from youbot_drake.station.scenario import ScenarioError, parse_scenario
from youbot_drake.station.sensors.beacons import BeaconRangeSensor, BeaconSettings
from youbot_drake.planar import compose
from youbot_drake.station.sensors.odometry import OdometrySettings, WheelOdometry
from youbot_drake.station.station import make_station

BEACONS = [[0.0, -7.3, 0.05], [7.3, 0.0, 0.05], [-7.3, 5.0, 0.05]]


def beacon_readings(position, steps, settings=BeaconSettings(), seed=0):
    sensor = BeaconRangeSensor(BEACONS, settings, seed)
    simulator = Simulator(sensor)
    context = simulator.get_mutable_context()
    sensor.GetInputPort("base_position").FixValue(context, position)
    readings = []
    for k in range(steps):
        simulator.AdvanceTo((k + 0.5) * settings.period_s)
        readings.append(sensor.GetOutputPort("ranges").Eval(context).copy())
    return np.array(readings)


def test_beacon_noise_is_zero_mean_with_the_course_deviation():
    position = np.array([1.0, -2.0, 0.096])
    readings = beacon_readings(position, 2000)
    true = np.linalg.norm(np.array(BEACONS) - position, axis=1)
    errors = readings - true
    n = len(errors)
    # Sampling error: the mean within 4 standard errors, the deviation within 10 %.
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * 0.01 / math.sqrt(n))
    np.testing.assert_allclose(errors.std(axis=0), 0.01, rtol=0.1)
    assert abs(np.corrcoef(errors[:-1, 0], errors[1:, 0])[0, 1]) < 0.1  # a fresh draw every step


def test_short_range_beacons_beyond_5_m_are_not_heard():
    start = [-2.125, -4.975, 0.096]  # house_2022's start hears only Beacon1, ~3.15 m away
    readings = beacon_readings(start, 10, BeaconSettings(max_range_m=5.0))
    assert np.all(np.isfinite(readings[:, 0])) and np.all(np.isnan(readings[:, 1:]))
    assert np.abs(readings[:, 0].mean() - 3.15) < 0.02


def test_the_same_seed_repeats_the_readings():
    a, b = (beacon_readings([0.5, 0.5, 0.096], 20, seed=7) for _ in range(2))
    c = beacon_readings([0.5, 0.5, 0.096], 20, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_beacons_positions_are_published():
    sensor = BeaconRangeSensor(BEACONS, BeaconSettings(), 0)
    context = sensor.CreateDefaultContext()
    np.testing.assert_array_equal(sensor.GetOutputPort("positions").Eval(context), np.ravel(BEACONS))


def odometry_drift(slip_fraction, seed, steps=200, twist=(0.5, 0.0, 0.0), period=0.05):
    """Drives the odometry system alone with ideal wheel angles; returns its final error."""
    odometry = WheelOdometry(OdometrySettings(slip_fraction=slip_fraction), seed)
    simulator = Simulator(odometry)
    context = simulator.get_mutable_context()
    speeds = wheel_speeds(twist)
    port = odometry.GetInputPort("wheel_angles")
    port.FixValue(context, np.zeros(4))
    simulator.Initialize()
    truth = np.zeros(3)
    for k in range(1, steps + 1):
        port.FixValue(context, speeds * k * period)
        simulator.AdvanceTo(k * period)
        truth = compose(truth, np.array(twist) * period) if twist[2] == 0 else truth
    return odometry.GetOutputPort("pose").Eval(context) - truth


def test_odometry_slip_drifts_by_the_configured_amount():
    slip = 0.03
    errors = np.array([odometry_drift(slip, seed)[0] for seed in range(40)])
    # Each step each wheel turns d = 0.025 m / r = 0.5 rad; x = r/4 * sum of the four wheels,
    # so the x error after N steps has standard deviation r * slip * d * sqrt(N) / 2.
    expected = 0.05 * slip * 0.5 * math.sqrt(200) / 2
    assert 0.7 * expected < errors.std() < 1.3 * expected, (errors.std(), expected)
    np.testing.assert_allclose(odometry_drift(0.0, 0), 0.0, atol=1e-12)


@pytest.fixture(scope="module")
def open_floor():
    return parse_scenario(
        "name: open_floor\nhouse: {size_m: 30}\nrobot_start: {xy_m: [1.0, -2.0], yaw_deg: 150}\n"
        "sensors: {odometry: {slip_fraction: 0.0}}\n"
    )


def test_gps_compass_and_ideal_odometry_follow_the_true_motion_over_10_m(open_floor):
    station = make_station(open_floor)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    drive = station.GetInputPort("youbot.drive_command")
    read = lambda port: station.GetOutputPort(port).Eval(context).copy()  # noqa: E731
    start = read("ground_truth.youbot_pose")
    travelled, last = 0.0, start[:2]
    # A drive of curves, sideways runs and turns on the spot, then a stop.
    legs = [((0.5, 0.0, 0.3), 6.0), ((0.0, 0.4, 0.0), 4.0), ((0.4, -0.3, -0.5), 6.0),
            ((0.0, 0.0, 0.5), 4.0), ((0.5, 0.1, 0.2), 9.0), ((0.0, 0.0, 0.0), 2.0)]  # the accel cap: 1 s to stop
    t = 0.0
    for twist, duration in legs:
        drive.FixValue(context, twist)
        for _ in range(int(duration / 0.05)):
            t += 0.05
            simulator.AdvanceTo(t)
            pose = read("ground_truth.youbot_pose")
            travelled += np.linalg.norm(pose[:2] - last)
            last = pose[:2]
            np.testing.assert_allclose(read("gps.position"), [pose[0], pose[1], 0.096], atol=1e-12)
            assert read("compass.yaw")[0] == pytest.approx(math.remainder(pose[2], 2 * math.pi), abs=1e-12)
    assert travelled > 10.0
    true_pose = read("ground_truth.youbot_pose")
    odometry_pose = compose(start, read("odometry.pose"))
    assert np.linalg.norm(odometry_pose[:2] - true_pose[:2]) < 1e-3, (odometry_pose, true_pose)
    assert abs(odometry_pose[2] - true_pose[2]) < 1e-3


@pytest.mark.parametrize(
    "settings, key",
    [
        ("beacons: {noise_std_m: -0.01}", "sensors.beacons.noise_std_m"),
        ("beacons: {max_range_m: 0}", "sensors.beacons.max_range_m"),
        ("odometry: {slip_fraction: 1.5}", "sensors.odometry.slip_fraction"),
        ("odometry: {period_s: 0}", "sensors.odometry.period_s"),
    ],
)
def test_out_of_range_settings_name_the_setting(settings, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.") + ": expected"):
        parse_scenario(f"sensors: {{{settings}}}\n", source="s.yaml")
