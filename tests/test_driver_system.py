"""The YoubotDriver system alone, through its ports: commands fixed on its inputs, a Simulator of
the driver advanced tick by tick, its outputs read back. (tests/test_driver_core.py tests the
mecanum mix and the caps as plain functions.)"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake.station.driver import BaseLimits, YoubotDriver, wheel_speeds

PERIOD = 0.05
ARM = np.array([0.0, 0.5, 0.9, 1.2, 0.0])
GRIPPER_M = 0.07
CAMERA_RAD = 0.3
INPUTS = {"drive_command": 3, "arm_command": 5, "gripper_command": 1, "camera_yaw_command": 1}
OUTPUTS = {"body_twist": 3, "wheel_speeds": 4, "wheel_angles": 4, "joint_targets": 7}
LIMITS = BaseLimits()


class Bench:
    def __init__(self):
        self.driver = YoubotDriver(PERIOD, ARM, GRIPPER_M, CAMERA_RAD)
        self.simulator = Simulator(self.driver)
        self.context = self.simulator.get_mutable_context()
        self.simulator.Initialize()
        self.ticks = 0  # ticks done: the k-th tick is at (k - 1) * PERIOD

    def fix(self, name, value):
        self.driver.GetInputPort(name).FixValue(self.context, np.atleast_1d(np.asarray(value, dtype=float)))

    def tick(self, n=1):
        for _ in range(n):
            self.simulator.AdvanceTo(self.ticks * PERIOD + 1e-4)
            self.ticks += 1

    def output(self, name):
        return self.driver.GetOutputPort(name).Eval(self.context).copy()


def test_ports_and_outputs_come_from_state_only():
    driver = YoubotDriver(PERIOD, ARM, GRIPPER_M)
    assert {driver.get_input_port(i).get_name(): driver.get_input_port(i).size()
            for i in range(driver.num_input_ports())} == INPUTS
    assert {driver.get_output_port(j).get_name(): driver.get_output_port(j).size()
            for j in range(driver.num_output_ports())} == OUTPUTS
    for i in range(driver.num_input_ports()):
        for j in range(driver.num_output_ports()):
            assert not driver.HasDirectFeedthrough(i, j)


def test_with_nothing_connected_it_stands_still_and_holds_its_start_targets():
    bench = Bench()
    bench.tick(20)
    np.testing.assert_array_equal(bench.output("body_twist"), np.zeros(3))
    np.testing.assert_array_equal(bench.output("wheel_angles"), np.zeros(4))
    np.testing.assert_array_equal(bench.output("joint_targets"), [*ARM, GRIPPER_M, CAMERA_RAD])


def test_a_command_is_taken_at_the_tick_and_held_until_the_next():
    bench = Bench()
    bench.fix("drive_command", (0.5, 0.0, 0.0))
    np.testing.assert_array_equal(bench.output("wheel_speeds"), np.zeros(4))  # no tick yet
    bench.tick()
    step = LIMITS.max_wheel_speed_step_rad_s
    np.testing.assert_allclose(bench.output("wheel_speeds"), np.full(4, step))  # the accel cap
    bench.fix("drive_command", (0.0, 0.0, 0.0))  # between ticks: not seen yet
    bench.simulator.AdvanceTo(bench.ticks * PERIOD - 1e-3)
    np.testing.assert_allclose(bench.output("wheel_speeds"), np.full(4, step))
    bench.tick()
    np.testing.assert_allclose(bench.output("wheel_speeds"), np.zeros(4), atol=1e-12)


@pytest.mark.parametrize("command, reached", [
    ((0.5, 0.0, 0.0), (0.5, 0.0, 0.0)),  # within the caps: reached
    ((2.0, 0.0, 0.0), (0.6, 0.0, 0.0)),  # the wheel cap: 12 rad/s, 0.6 m/s at the rim
    ((0.0, 0.0, 2.0), (0.0, 0.0, 0.5)),  # the yaw cap
    ((1.0, 1.0, 0.0), (0.3, 0.3, 0.0)),  # the wheel cap scales the whole command: 45 deg kept
])
def test_the_body_twist_it_drives_is_the_capped_command(command, reached):
    bench = Bench()
    bench.fix("drive_command", command)
    # 0.6 rad/s per tick: 12 rad/s is 20 ticks away.
    bench.tick(25)
    np.testing.assert_allclose(bench.output("body_twist"), reached, atol=1e-12)
    assert np.max(np.abs(bench.output("wheel_speeds"))) <= LIMITS.max_wheel_speed_rad_s + 1e-12


def test_the_wheel_angles_integrate_the_speeds_held_over_each_period():
    bench = Bench()
    bench.fix("drive_command", (0.2, -0.1, 0.3))
    expected = np.zeros(4)
    for _ in range(30):
        speeds = bench.output("wheel_speeds")
        bench.tick()
        expected += speeds * PERIOD  # the speeds held over the period just ended
        np.testing.assert_allclose(bench.output("wheel_angles"), expected, atol=1e-12)
    np.testing.assert_allclose(bench.output("wheel_speeds"), wheel_speeds((0.2, -0.1, 0.3)), atol=1e-12)


def test_arm_gripper_and_camera_commands_become_the_joint_targets_at_the_tick():
    bench = Bench()
    bench.tick()
    arm = [0.1, -0.2, 0.3, -0.4, 0.5]
    bench.fix("arm_command", arm)
    bench.fix("gripper_command", 0.0)
    np.testing.assert_array_equal(bench.output("joint_targets"), [*ARM, GRIPPER_M, CAMERA_RAD])
    bench.tick()
    np.testing.assert_allclose(bench.output("joint_targets"), [*arm, 0.0, CAMERA_RAD])  # camera held
    bench.fix("camera_yaw_command", -1.0)
    bench.tick()
    np.testing.assert_allclose(bench.output("joint_targets"), [*arm, 0.0, -1.0])
