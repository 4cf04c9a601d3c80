"""Milestone 1.i's estimator alone, through its ports: GPS position and compass yaw fixed on its
inputs, a Simulator of the estimator advanced past its tick, the pose and covariance read back."""

import numpy as np
from pydrake.systems.analysis import Simulator

from youbot_drake import ticks
from youbot_drake.autonomy.estimation.gps import GPS_VARIANCE, GpsPoseEstimator

PERIOD = 0.05
INPUTS = {"gps.position": 3, "compass.yaw": 1}
OUTPUTS = {"pose": 3, "covariance": 9, "tick_seconds": 1}


class Bench:
    def __init__(self, position=(1.5, -2.0, 0.096), yaw=0.7):
        self.estimator = GpsPoseEstimator(PERIOD)
        self.simulator = Simulator(self.estimator)
        self.context = self.simulator.get_mutable_context()
        self.read(position, yaw)
        self.simulator.Initialize()

    def read(self, position, yaw):
        self.estimator.GetInputPort("gps.position").FixValue(self.context, np.asarray(position, dtype=float))
        self.estimator.GetInputPort("compass.yaw").FixValue(self.context, [yaw])

    def output(self, name):
        return self.estimator.GetOutputPort(name).Eval(self.context).copy()


def test_ports_and_outputs_come_from_state_only():
    estimator = GpsPoseEstimator(PERIOD)
    assert {estimator.get_input_port(i).get_name(): estimator.get_input_port(i).size()
            for i in range(estimator.num_input_ports())} == INPUTS
    assert {estimator.get_output_port(j).get_name(): estimator.get_output_port(j).size()
            for j in range(estimator.num_output_ports())} == OUTPUTS
    for i in range(estimator.num_input_ports()):
        for j in range(estimator.num_output_ports()):
            assert not estimator.HasDirectFeedthrough(i, j)


def test_the_pose_is_the_first_reading_from_the_start():
    bench = Bench((1.5, -2.0, 0.096), 0.7)
    np.testing.assert_array_equal(bench.output("pose"), [1.5, -2.0, 0.7])  # GPS height dropped


def test_a_new_reading_shows_only_after_the_estimators_tick():
    bench = Bench()
    bench.read((-3.0, 4.0, 0.096), -2.5)
    bench.simulator.AdvanceTo(ticks.ESTIMATOR_S - 1e-4)
    np.testing.assert_array_equal(bench.output("pose"), [1.5, -2.0, 0.7])
    bench.simulator.AdvanceTo(ticks.ESTIMATOR_S + 1e-4)
    np.testing.assert_array_equal(bench.output("pose"), [-3.0, 4.0, -2.5])
    bench.read((0.0, 0.0, 0.096), 0.0)  # held until the next period's tick
    bench.simulator.AdvanceTo(PERIOD + ticks.ESTIMATOR_S - 1e-4)
    np.testing.assert_array_equal(bench.output("pose"), [-3.0, 4.0, -2.5])
    bench.simulator.AdvanceTo(PERIOD + ticks.ESTIMATOR_S + 1e-4)
    np.testing.assert_array_equal(bench.output("pose"), [0.0, 0.0, 0.0])


def test_the_covariance_is_a_small_positive_diagonal():
    bench = Bench()
    covariance = bench.output("covariance").reshape(3, 3)
    np.testing.assert_array_equal(covariance, np.diag(GPS_VARIANCE))
    assert np.all(np.linalg.eigvalsh(covariance) > 0)
    # Sharp enough for the mapper, which draws only below 0.15 m of position std.
    assert np.sqrt(covariance[0, 0] + covariance[1, 1]) < 0.01


def test_the_tick_time_is_recorded_on_its_port():
    estimator = GpsPoseEstimator(PERIOD)
    assert estimator.GetOutputPort("tick_seconds").Eval(estimator.CreateDefaultContext())[0] == 0.0
    bench = Bench()  # Initialize ran the initialisation update: a tick
    assert bench.output("tick_seconds")[0] > 0.0
