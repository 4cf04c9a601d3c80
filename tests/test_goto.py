"""Driving to a pose beside a table: route, turn, dock (planning/goto.py), kinematically; the
chassis' clearance there (mission/base_poses.py) and the camera's sweep (mission/shots.py)."""

import math

import numpy as np
import pytest

from youbot_drake.autonomy.mission.base_poses import footprint_clearance_m
from youbot_drake.autonomy.mission.shots import sweep
from youbot_drake.autonomy.planning.goto import GoTo, GoToSettings
from youbot_drake.planar import rotate, wrap_angle
from synthetic_maps import room_with_table


def drive(goto: GoTo, grid, pose, dt=0.05, max_s=120.0):
    """Integrates the commanded body twist exactly (an ideal base); returns poses, status."""
    pose = np.asarray(pose, dtype=float)
    poses = [pose.copy()]
    for k in range(int(max_s / dt)):
        twist, status = goto.step(grid, pose, k * dt, GoToSettings())
        if status is not None:
            return np.array(poses), status
        pose = pose + dt * np.array([*rotate(twist[:2], pose[2]), twist[2]])
        poses.append(pose.copy())
    return np.array(poses), None


def test_it_docks_beside_the_table_within_a_centimetre_and_a_degree_without_touching_it():
    grid = room_with_table()
    goal = np.array([1.0, -0.78, 0.0])  # side-on, the chassis 0.19 m from the table's edge
    # The ring of cells reaches 0.43 m out, and a cell counts from its near edge.
    assert footprint_clearance_m(grid, goal) == pytest.approx(0.59 - 0.43 - 0.025, abs=0.01)
    poses, status = drive(GoTo(goal, staging_xy=[1.0, -1.1]), grid, [-2.0, 1.5, 2.0])
    assert status == "arrived"
    assert np.linalg.norm(poses[-1, :2] - goal[:2]) < 0.01
    assert abs(wrap_angle(poses[-1, 2] - goal[2])) < math.radians(1.0)
    assert min(footprint_clearance_m(grid, p) for p in poses) > 0.1


def test_the_chassis_clearance_is_negative_when_it_overlaps_the_table():
    grid = room_with_table()
    assert footprint_clearance_m(grid, [1.0, -0.5, 0.0]) < 0
    assert footprint_clearance_m(grid, [1.0, -0.5, math.pi / 2]) < 0


def test_an_unreachable_goal_is_reported():
    grid = room_with_table()
    poses, status = drive(GoTo([3.5, 3.5, 0.0]), grid, [-2.0, 1.5, 0.0])  # outside the room
    assert status == "unreachable"


def test_a_sweep_covers_the_width_asked_for_with_overlapping_shots():
    shots = sweep(0.2, math.radians(24), math.pi / 12)
    yaws = [s.camera_yaw_rad for s in shots]
    assert np.mean(yaws) == pytest.approx(0.2)
    assert yaws[0] - math.pi / 24 <= 0.2 - math.radians(24) + 1e-9
    assert yaws[-1] + math.pi / 24 >= 0.2 + math.radians(24) - 1e-9
    assert np.all(np.diff(yaws) < math.pi / 12)


def test_it_turns_to_the_docked_yaw_on_the_last_metre_of_its_route():
    """Side-on to the table at the end, the route's last metre makes the turn (the route clears
    the disc the chassis sweeps as it turns): at the staging point little is left to turn on
    the spot. Without turn_on_the_way_m it arrives 22 deg off (facing the way it came)."""
    grid = room_with_table()
    goal = np.array([1.0, -0.78, 0.0])
    left = {}
    for turn_m in (GoToSettings().turn_on_the_way_m, 0.0):
        goto, pose, k = GoTo(goal, staging_xy=[1.0, -1.1]), np.array([-2.0, 1.5, 2.0]), 0
        while goto.stage in ("undock", "route") and k < 2400:
            twist, status = goto.step(grid, pose, k * 0.05, GoToSettings(turn_on_the_way_m=turn_m))
            assert status is None
            pose = pose + 0.05 * np.array([*rotate(twist[:2], pose[2]), twist[2]])
            k += 1
        left[turn_m] = abs(wrap_angle(pose[2] - goal[2]))
    assert left[GoToSettings().turn_on_the_way_m] < math.radians(2) < math.radians(15) < left[0.0]


def test_it_backs_out_only_from_where_it_is_docked():
    """Sent on from a pose it never docked at (the drive there failed), the base does not make
    the docking move in reverse towards that pose's staging point: it routes from where it
    stands. From a docked pose it backs straight out first."""
    grid = room_with_table()
    goal = np.array([1.0, -0.78, 0.0])
    far = GoTo([-2.0, 1.5, 0.0], undock_xy=[1.0, -1.1])  # 3 m away: not docked there
    twist, status = far.step(grid, np.array([-1.0, 2.0, 0.0]), 0.0, GoToSettings())
    assert status is None and far.stage == "route"
    docked = GoTo([-2.0, 1.5, 0.0], undock_xy=[1.0, -1.1])
    twist, status = docked.step(grid, goal, 0.0, GoToSettings())
    assert docked.stage == "undock"
    assert np.hypot(*twist[:2]) > 0 and twist[1] < 0  # straight back out: the staging point is to its right
