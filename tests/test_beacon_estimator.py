"""The beacon pose estimator system, driven alone through its ports (FixValue inputs)."""

import math

import numpy as np
from pydrake.systems.analysis import Simulator

from youbot_drake import ticks
from youbot_drake.autonomy.estimation.beacons import BeaconPoseEstimator
from youbot_drake.autonomy.estimation.particle_filter import ParticleFilterSettings
from youbot_drake.autonomy.estimation.trilateration import trilaterate
from youbot_drake.station.sensors.beacons import beacon_ranges
from youbot_drake.planar import compose

BEACONS = np.array([[0.0, -7.3, 0.05], [7.3, 0.0, 0.05], [-7.3, 5.0, 0.05]])  # house_2022
BASE_Z = 0.096
PERIOD = 0.05
INPUTS = {"beacons.ranges": 3, "beacons.positions": 9, "compass.yaw": 1, "odometry.pose": 3}
OUTPUTS = {"pose": 3, "covariance": 9, "trilateration": 2, "particles": 0, "tick_seconds": 1}  # particles: abstract


class Bench:
    """The estimator in a simulator, fed readings of a true pose one control period at a time."""

    def __init__(self, seed=0, max_range_m=math.inf, start=(1.0, -2.0, 0.3), ranges_at_start=True):
        self.estimator = BeaconPoseEstimator(PERIOD, ParticleFilterSettings(), max_range_m, seed)
        self.simulator = Simulator(self.estimator)
        self.context = self.simulator.get_mutable_context()
        self.max_range_m = max_range_m
        self.rng = np.random.default_rng(100)
        self.true = np.array(start, dtype=float)
        self.odometry = np.zeros(3)
        self.estimator.GetInputPort("beacons.positions").FixValue(self.context, BEACONS.ravel())
        self.read()
        if not ranges_at_start:  # as in a diagram: the beacons have not sampled yet
            self.fix("beacons.ranges", np.full(3, np.nan))
        self.simulator.Initialize()
        self.k = 0

    def fix(self, name, value):
        self.estimator.GetInputPort(name).FixValue(self.context, np.atleast_1d(value))

    def read(self):
        noise = self.rng.normal(0.0, 0.01, 3)
        self.fix("beacons.ranges", beacon_ranges([*self.true[:2], BASE_Z], BEACONS, noise, self.max_range_m))
        self.fix("compass.yaw", math.remainder(self.true[2], 2 * math.pi))
        self.fix("odometry.pose", self.odometry)

    def step(self, body_displacement=(0.0, 0.0, 0.0)):
        """The robot moves (odometry exact), the sensors read, the estimator ticks once."""
        self.true = compose(self.true, body_displacement)
        self.odometry = compose(self.odometry, body_displacement)
        self.read()
        self.k += 1
        self.simulator.AdvanceTo(self.k * PERIOD + ticks.ESTIMATOR_S + 1e-4)

    def output(self, name):
        return self.estimator.GetOutputPort(name).Eval(self.context).copy()


def test_ports_are_named_like_the_station_and_outputs_come_from_state_only():
    estimator = BeaconPoseEstimator(PERIOD)
    assert {estimator.get_input_port(i).get_name(): estimator.get_input_port(i).size()
            for i in range(estimator.num_input_ports())} == INPUTS
    assert {estimator.get_output_port(i).get_name(): estimator.get_output_port(i).size()
            for i in range(estimator.num_output_ports())} == OUTPUTS
    for i in range(estimator.num_input_ports()):
        for j in range(estimator.num_output_ports()):
            assert not estimator.HasDirectFeedthrough(i, j)


def test_the_particles_port_gives_the_cloud_the_pose_is_the_mean_of():
    bench = Bench()
    for _ in range(5):
        bench.step()
    cloud = bench.output("particles")
    assert cloud.shape == (ParticleFilterSettings().n_particles, 3)
    # The pose is the cloud's weighted mean: it lies inside the cloud's extent.
    pose = bench.output("pose")
    assert np.all(cloud[:, :2].min(axis=0) <= pose[:2]) and np.all(pose[:2] <= cloud[:, :2].max(axis=0))
    assert np.linalg.norm(np.median(cloud[:, :2], axis=0) - bench.true[:2]) < 0.1


def test_a_robot_standing_still_is_found_from_its_first_readings():
    bench = Bench()
    pose = bench.output("pose")  # initialised at the start: its inputs were there already
    assert np.linalg.norm(pose[:2] - bench.true[:2]) < 0.05 and abs(pose[2] - 0.3) < 0.01
    for _ in range(20):
        bench.step()
    pose, covariance = bench.output("pose"), bench.output("covariance").reshape(3, 3)
    assert np.linalg.norm(pose[:2] - bench.true[:2]) < 0.01
    np.testing.assert_allclose(covariance, covariance.T)
    assert np.all(np.linalg.eigvalsh(covariance) > 0) and np.sqrt(covariance[0, 0]) < 0.02
    fix = trilaterate(bench.estimator.GetInputPort("beacons.ranges").Eval(bench.context), BEACONS)
    np.testing.assert_allclose(bench.output("trilateration"), fix.xy)
    # The tick's wall time is in the context, on a port, for the run's metrics.
    assert bench.output("tick_seconds")[0] > 0


def test_without_readings_at_the_start_it_starts_at_the_first_period():
    bench = Bench(ranges_at_start=False)
    assert np.all(np.isnan(bench.output("pose")))
    bench.read()  # the sensors' first samples, as the estimator's first tick sees them
    bench.simulator.AdvanceTo(ticks.ESTIMATOR_S + 1e-4)
    assert np.linalg.norm(bench.output("pose")[:2] - bench.true[:2]) < 0.05


def test_it_tracks_a_drive():
    bench = Bench()
    errors = []
    for k in range(80):
        bench.step((0.02, 0.005, 0.02 if k < 40 else -0.01))
        errors.append(np.linalg.norm(bench.output("pose")[:2] - bench.true[:2]))
        assert abs(math.remainder(bench.output("pose")[2] - bench.true[2], 2 * math.pi)) < 0.01
    assert max(errors) < 0.02


def test_short_range_beacons_one_heard_no_trilateration_and_a_wide_covariance():
    bench = Bench(max_range_m=5.0, start=(-2.125, -4.975, -math.pi / 2))
    bench.step()
    assert np.all(np.isnan(bench.output("trilateration")))
    covariance = bench.output("covariance").reshape(3, 3)
    assert covariance[0, 0] + covariance[1, 1] > 1.0  # a ring around Beacon1: it says so


def run(seed, steps=30):
    bench = Bench(seed)
    poses = []
    for _ in range(steps):
        bench.step((0.02, 0.0, 0.01))
        poses.append(bench.output("pose"))
    return np.array(poses)


def test_the_same_seed_repeats_the_run_and_another_does_not():
    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_an_update_does_not_touch_an_earlier_context():
    bench = Bench()
    bench.step((0.02, 0.0, 0.0))
    before = bench.context.Clone()
    pose = bench.estimator.GetOutputPort("pose").Eval(before).copy()
    for _ in range(5):
        bench.step((0.02, 0.0, 0.0))
    np.testing.assert_array_equal(bench.estimator.GetOutputPort("pose").Eval(before), pose)
    assert not np.array_equal(bench.output("pose"), pose)


def test_with_scan_matching_the_lidar_holds_the_pose_where_no_beacon_is_heard():
    from youbot_drake.autonomy.estimation.beacons import ScanMatchingSettings
    from youbot_drake.autonomy.mapping.mapper import sensor_pose
    from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid

    beacons = np.array([[0.0, -1.9, 0.05], [1.9, 0.0, 0.05], [-1.9, 1.5, 0.05]])
    pose = np.array([0.3, -0.2, 0.4])
    angles = np.linspace(-2.0, 2.0, 512)

    def room_scan(base_pose):
        """Exact ranges to the walls of a 4 x 4 m room around the origin, with a 1 x 1 m pillar
        at its (+x, +y) corner, so that the scan holds the pose in x and in y."""
        x, y, yaw = sensor_pose(base_pose)
        d = np.stack([np.cos(yaw + angles), np.sin(yaw + angles)])
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(d[0] > 0, (2.0 - x) / d[0], (-2.0 - x) / d[0])
            ty = np.where(d[1] > 0, (2.0 - y) / d[1], (-2.0 - y) / d[1])
            px, py = (1.0 - x) / d[0], (1.0 - y) / d[1]  # the pillar's -x and -y faces
            px = np.where((px > 0) & (y + px * d[1] >= 1.0), px, np.inf)
            py = np.where((py > 0) & (x + py * d[0] >= 1.0), py, np.inf)
        return np.minimum.reduce([tx, ty, px, py])

    # The mapper's grid: the estimator's own map takes its size and place, nothing else (it is
    # left empty here: the scans the estimator matches are those it drew itself).
    grid = OccupancyGrid(GridSettings(), center_xy=(0.0, 0.0))

    def run(scan_matching):
        system = BeaconPoseEstimator(PERIOD, scan_matching=scan_matching, seed=2)
        context = system.CreateDefaultContext()
        fix = {"beacons.ranges": np.linalg.norm(beacons - [pose[0], pose[1], BASE_Z], axis=1),
               "beacons.positions": beacons.ravel(), "compass.yaw": [pose[2]], "odometry.pose": np.zeros(3)}
        if scan_matching is not None:
            fix |= {"grid": grid, "hokuyo.angles": angles, "hokuyo.ranges": room_scan(pose), "hokuyo.hit": np.ones(512)}
        for name, value in fix.items():
            system.GetInputPort(name).FixValue(context, value)
        simulator = Simulator(system, context)
        simulator.AdvanceTo(2.0)  # localized on the three beacons, the room drawn
        # Then none is heard, and the wheels slip: the odometry says 1 mm a tick forward, the
        # robot stands still (and its scan with it).
        system.GetInputPort("beacons.ranges").FixValue(context, np.full(3, np.nan))
        for k in range(1, 61):
            system.GetInputPort("odometry.pose").FixValue(context, [0.001 * k, 0.0, 0.0])
            simulator.AdvanceTo(2.0 + k * PERIOD)
        return np.linalg.norm(system.GetOutputPort("pose").Eval(context)[:2] - pose[:2])

    held = run(ScanMatchingSettings(min_occupied_cells=50))
    drifted = run(None)
    print(f"after 6 cm of odometry slip: {held * 100:.1f} cm off with the scan, {drifted * 100:.1f} cm without")
    assert not grid.occupied().any()
    # One tick's scan counts as one independent ray (the map's errors repeat from tick to
    # tick), and the map goes on being drawn from the estimate: against a slip this steady the
    # lidar holds back part of it, not all.
    assert drifted > 0.05 and held < 0.7 * drifted  # measured: 3.9 cm against 6.1
