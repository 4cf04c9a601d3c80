"""The path follower, closed around an ideal base (no simulator)."""

import math

import numpy as np
import pytest

from youbot_drake.station.driver import body_twist, next_wheel_speeds
from youbot_drake.autonomy.planning.explore import ExploreSettings
from youbot_drake.autonomy.planning.follower import AT_RIM_CAP, FollowerSettings, follow, remaining_m
from youbot_drake.youbot_model import BASE_LEVER_M, BASE_MAX_RIM_SPEED_M_S


def drive(path, pose, steps=1500, dt=0.05):
    """Closes the loop: follower -> the driver's caps -> exact kinematics. Returns the trace."""
    speeds = np.zeros(4)
    trace = [np.array(pose, float)]
    for _ in range(steps):
        twist, arrived = follow(path, trace[-1])
        if arrived:
            return np.array(trace), True
        speeds = next_wheel_speeds(speeds, twist)
        vx, vy, wz = body_twist(speeds)
        x, y, yaw = trace[-1]
        c, s = math.cos(yaw), math.sin(yaw)
        trace.append(np.array([x + (c * vx - s * vy) * dt, y + (s * vx + c * vy) * dt, yaw + wz * dt]))
    return np.array(trace), False


def distance_to_polyline(points, path):
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("kij,ij->ki", points[:, None] - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    nearest = a + t[..., None] * ab
    return np.min(np.linalg.norm(points[:, None] - nearest, axis=2), axis=1)


def test_reaches_the_end_of_an_l_shaped_path_staying_close_to_it():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]])
    trace, arrived = drive(path, (0.0, 0.0, 0.0))
    assert arrived
    assert np.linalg.norm(trace[-1, :2] - path[-1]) < FollowerSettings().goal_tolerance_m
    assert np.max(distance_to_polyline(trace[:, :2], path)) < 0.25


def test_turns_to_face_a_path_behind_it_before_driving_blind():
    path = np.array([[0.0, 0.0], [-2.0, 0.0]])
    twist, _ = follow(path, (0.0, 0.0, 0.0))
    assert twist[2] == pytest.approx(0.5) or twist[2] == pytest.approx(-0.5)
    assert np.hypot(twist[0], twist[1]) == 0.0  # the way is outside the lidar's view
    trace, arrived = drive(path, (0.0, 0.0, 0.0))
    assert arrived
    # While it moved, the way ahead was within the lidar's view.
    moving = np.linalg.norm(np.diff(trace[:, :2], axis=0), axis=1) > 1e-4
    headings = np.arctan2(*np.diff(trace[:, :2], axis=0)[moving][:, ::-1].T)
    errors = np.abs((headings - trace[:-1][moving, 2] + np.pi) % (2 * np.pi) - np.pi)
    assert np.max(errors) < math.radians(110)


def test_respects_the_speed_and_yaw_caps():
    path = np.array([[0.0, 0.0], [10.0, 5.0]])
    for pose in [(0, 0, 0), (0, 0, 2.0), (5, 1, -1.0)]:
        twist, _ = follow(path, pose)
        assert np.hypot(twist[0], twist[1]) <= FollowerSettings().max_speed_m_s + 1e-12
        assert abs(twist[2]) <= FollowerSettings().max_yaw_rate_rad_s + 1e-12


def test_the_turn_takes_its_share_of_the_wheels_rim_speed_first():
    fast = ExploreSettings().follower  # exploration's: at the rim cap
    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    straight, _ = follow(path, (0.0, 0.0, 0.0), fast)
    assert straight == pytest.approx([BASE_MAX_RIM_SPEED_M_S, 0.0, 0.0])
    for pose in [(0, 0, 0.3), (0, 0, -0.6), (2, 0.5, 1.2), (1, -0.2, 0.05)]:
        twist, _ = follow(path, pose, fast)
        rim = abs(twist[0]) + abs(twist[1]) + BASE_LEVER_M * abs(twist[2])
        assert rim <= BASE_MAX_RIM_SPEED_M_S + 1e-9
    # A 0.3 rad heading error: the turn at 0.5 rad/s leaves 0.6 - 0.386 * 0.5 m/s of rim for
    # a translation 0.3 rad off the body's axis.
    twist, _ = follow(path, (0.0, 0.0, 0.3), fast)
    assert np.hypot(twist[0], twist[1]) == pytest.approx((0.6 - 0.386 * 0.5) / (math.cos(0.3) + math.sin(0.3)), rel=0.02)


def test_with_a_final_yaw_it_turns_to_that_and_keeps_its_speed_whichever_way_it_faces():
    """GoTo's last stretch: facing across the way (90 deg off), it holds that yaw and drives
    sideways at the rim cap; facing the way is what slows it without one (the lidar's view)."""
    path = np.array([[0.0, 0.0], [3.0, 0.0]])
    across = (0.0, 0.0, math.pi / 2)
    held, _ = follow(path, across, AT_RIM_CAP, final_yaw=math.pi / 2)
    assert held == pytest.approx([0.0, -BASE_MAX_RIM_SPEED_M_S, 0.0], abs=1e-9)
    facing_the_way, _ = follow(path, across, AT_RIM_CAP)
    assert np.hypot(*facing_the_way[:2]) < 0.5 * BASE_MAX_RIM_SPEED_M_S
    turning, _ = follow(path, (0.0, 0.0, 0.0), AT_RIM_CAP, final_yaw=math.pi / 2)
    assert turning[2] == pytest.approx(AT_RIM_CAP.max_yaw_rate_rad_s)


def test_the_route_left_is_measured_along_the_path():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]])
    assert remaining_m(path, (1.0, 0.1)) == pytest.approx(5.0)
    assert remaining_m(path, (3.1, 2.5)) == pytest.approx(0.5)
    assert remaining_m(path[:1], (0.0, 0.5)) == pytest.approx(0.5)
