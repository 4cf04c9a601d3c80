"""The mecanum mix and the course's caps, as plain functions."""

import numpy as np
import pytest

from youbot_drake.station.driver import BaseLimits, body_twist, next_wheel_speeds, wheel_speeds

LIMITS = BaseLimits()


def test_mix_matches_youbot_md():
    vx, vy, wz = 0.2, -0.1, 0.3
    r, L = 0.05, 0.228 + 0.158
    expected = [(vx - vy - L * wz) / r, (vx + vy + L * wz) / r, (vx + vy - L * wz) / r, (vx - vy + L * wz) / r]
    np.testing.assert_allclose(wheel_speeds((vx, vy, wz)), expected)


@pytest.mark.parametrize("twist", [(0.3, 0, 0), (0, 0.3, 0), (0, 0, 0.5), (0.2, -0.1, 0.3)])
def test_forward_mix_inverts_the_mix(twist):
    np.testing.assert_allclose(body_twist(wheel_speeds(twist)), twist, atol=1e-12)


def settle(command, steps=200):
    speeds = np.zeros(4)
    for _ in range(steps):
        speeds = next_wheel_speeds(speeds, command)
    return speeds


def test_reachable_command_is_reached_exactly():
    np.testing.assert_allclose(body_twist(settle((0.3, 0.0, 0.5))), (0.3, 0.0, 0.5), atol=1e-12)


def test_wheel_cap_scales_the_whole_command():
    # 1 m/s forward and 1 m/s leftward: wheels fr and rl would need 40 rad/s.
    speeds = settle((1.0, 1.0, 0.0))
    assert np.max(np.abs(speeds)) == pytest.approx(LIMITS.max_wheel_speed_rad_s)
    np.testing.assert_allclose(body_twist(speeds), (0.3, 0.3, 0.0), atol=1e-12)  # direction kept


def test_yaw_rate_cap():
    np.testing.assert_allclose(body_twist(settle((0.0, 0.0, 2.0))), (0.0, 0.0, 0.5), atol=1e-12)


def test_forward_cap_is_the_wheel_rim_speed():
    np.testing.assert_allclose(body_twist(settle((5.0, 0.0, 0.0))), (0.6, 0.0, 0.0), atol=1e-12)


def test_acceleration_cap_limits_every_step():
    speeds = np.zeros(4)
    rng = np.random.default_rng(0)
    for _ in range(300):
        command = rng.uniform([-1, -1, -1], [1, 1, 1])
        new = next_wheel_speeds(speeds, command)
        assert np.max(np.abs(new - speeds)) <= LIMITS.max_wheel_speed_step_rad_s + 1e-12
        assert np.max(np.abs(new)) <= LIMITS.max_wheel_speed_rad_s + 1e-12
        speeds = new
