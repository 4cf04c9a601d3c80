"""The Planner system, driven alone through its ports: goals in, drive command and status out.

The pose input follows the drive command kinematically (an ideal base): each control period
the planner ticks, and the pose advances by the commanded body twist over the period.
"""

import copy
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake import ticks
from youbot_drake.autonomy.planning.planner import Navigation, Planner, PlannerGoal, PlannerSettings
from youbot_drake.planar import rotate, wrap_angle
from synthetic_maps import TABLE_XY, room_with_table

PERIOD = 0.05
ANGLES = np.linspace(-2 * math.pi / 3, 2 * math.pi / 3, 512)


class Bench:
    """The planner in a simulator on a fixed map; the pose follows the drive command."""

    def __init__(self, grid, pose):
        self.planner = Planner(PERIOD)
        self.simulator = Simulator(self.planner)
        self.context = self.simulator.get_mutable_context()
        self.pose = np.asarray(pose, dtype=float)
        self.fix("grid", grid)
        self.fix("pose", self.pose)
        self.fix("goal", PlannerGoal(0, "stop"))
        self.scan(np.full(512, 5.0), np.ones(512))
        self.simulator.Initialize()
        self.k = 0

    def fix(self, name, value):
        self.planner.GetInputPort(name).FixValue(self.context, value)

    def scan(self, ranges, hit):
        self.fix("hokuyo.angles", ANGLES)
        self.fix("hokuyo.ranges", ranges)
        self.fix("hokuyo.hit", hit)

    def tick(self):
        """The planner ticks once; then the base moves by its command for one period."""
        self.simulator.AdvanceTo(self.k * PERIOD + ticks.ACTION_S + 1e-4)
        self.k += 1
        twist = self.drive()
        self.pose = self.pose + PERIOD * np.array([*rotate(twist[:2], self.pose[2]), twist[2]])
        self.fix("pose", self.pose)
        return self.status()

    def drive(self):
        return self.planner.GetOutputPort("youbot.drive_command").Eval(self.context).copy()

    def status(self):
        return self.planner.GetOutputPort("status").Eval(self.context)

    def run(self, goal, max_s=120.0):
        """Ticks until the goal's status is final; returns the status and the poses driven."""
        self.fix("goal", goal)
        poses = [self.pose.copy()]
        for _ in range(int(max_s / PERIOD)):
            status = self.tick()
            poses.append(self.pose.copy())
            if status.goal_id == goal.id and status.state not in ("moving", "idle"):
                return status, np.array(poses)
        return self.status(), np.array(poses)


def test_outputs_come_from_state_only():
    planner = Planner(PERIOD)
    outputs = {planner.get_output_port(j).get_name() for j in range(planner.num_output_ports())}
    assert outputs == {"youbot.drive_command", "status", "tick_seconds"}
    for i in range(planner.num_input_ports()):
        for j in range(planner.num_output_ports()):
            assert not planner.HasDirectFeedthrough(i, j)


def test_a_pose_goal_is_reached_within_a_centimetre_and_a_degree():
    bench = Bench(room_with_table(), [-2.0, 1.5, 2.0])
    goal = PlannerGoal(1, "pose", pose=(1.0, -0.78, 0.0), staging_xy=(1.0, -1.1))
    bench.fix("goal", goal)
    first = bench.tick()
    assert first.goal_id == 1 and first.state == "moving"
    assert np.linalg.norm(bench.drive()) > 0.0 and first.path_xy is not None
    status, poses = bench.run(goal)
    assert status.state == "arrived"
    assert np.linalg.norm(poses[-1, :2] - goal.pose[:2]) < 0.01
    assert abs(wrap_angle(poses[-1, 2] - goal.pose[2])) < math.radians(1.0)
    assert np.linalg.norm(poses[:, :2] - TABLE_XY, axis=1).min() > 0.4 + 0.19  # never over the table
    bench.tick()
    assert bench.status().state == "arrived" and np.all(bench.drive() == 0.0)  # and it stays


def test_an_unreachable_goal_is_reported_until_a_new_goal_restarts_the_planner():
    bench = Bench(room_with_table(), [-2.0, 1.5, 0.0])
    status, _ = bench.run(PlannerGoal(1, "pose", pose=(3.5, 3.5, 0.0)))  # outside the room
    assert status.goal_id == 1 and status.state == "unreachable"
    assert np.all(bench.drive() == 0.0)
    assert bench.tick().state == "unreachable"  # the same goal goes on where it was
    bench.fix("goal", PlannerGoal(2, "pose", pose=(-1.0, -1.0, 0.0)))
    status = bench.tick()
    assert status.goal_id == 2 and status.state == "moving"
    status, poses = bench.run(PlannerGoal(2, "pose", pose=(-1.0, -1.0, 0.0)))
    assert status.state == "arrived" and np.linalg.norm(poses[-1, :2] - (-1.0, -1.0)) < 0.01


def test_exploring_a_fully_known_map_is_over_at_once_and_a_map_with_unknown_floor_is_not():
    bench = Bench(room_with_table(unknown_corner=True), [0.0, -1.5, 0.0])
    bench.fix("goal", PlannerGoal(1, "explore"))
    status = bench.tick()
    assert status.state == "moving" and np.linalg.norm(bench.drive()) > 0.0
    assert status.target_xy is not None and status.target_xy[0] < -1.0 and status.target_xy[1] > 1.0
    assert bench.planner.navigation(bench.context).explorer.plans == 1
    bench.fix("grid", room_with_table())
    bench.fix("goal", PlannerGoal(2, "explore"))
    status = bench.tick()
    assert status.goal_id == 2 and status.state == "explored"
    assert np.all(bench.drive() == 0.0)


def test_wander_drives_on_the_scan_and_stop_stops():
    bench = Bench(room_with_table(), [0.0, -1.5, 0.0])
    bench.fix("goal", PlannerGoal(1, "wander"))
    bench.scan(np.full(512, 5.0), np.zeros(512))  # nothing near
    status = bench.tick()
    assert status.state == "moving" and bench.drive()[0] > 0.0
    bench.scan(np.where(np.abs(ANGLES) < 0.6, 0.5, 5.0), np.ones(512))  # a wall just ahead
    bench.tick()
    assert bench.drive()[0] == 0.0 and bench.drive()[2] > 0.0  # turns on the spot
    bench.fix("goal", PlannerGoal(2, "stop"))
    status = bench.tick()
    assert status.goal_id == 2 and status.state == "idle"
    assert np.all(bench.drive() == 0.0)


def test_an_unknown_goal_kind_is_refused():
    with pytest.raises(ValueError, match="'fly'.*stop, wander, explore, pose"):
        PlannerGoal(1, "fly")


def test_a_copy_of_the_planners_memory_is_its_own():
    # Drake copies the planner's state twice a tick; the copies share the arrays, which are
    # read-only, and every change binds new ones (Navigation.__deepcopy__).
    grid = room_with_table(unknown_corner=True)
    settings = PlannerSettings()
    memory = Navigation()
    pose = np.array([0.0, -1.5, 0.0])
    memory.step(PlannerGoal(1, "explore"), 0.0, pose, lambda: grid, None, settings)
    explorer = memory.explorer
    waypoints, plans = explorer.waypoints.copy(), explorer.plans
    with pytest.raises(ValueError):
        explorer.waypoints[0, 0] = 1.0
    twin = copy.deepcopy(memory)
    assert twin.explorer is not explorer and twin.explorer.waypoints is explorer.waypoints
    twin.explorer.blacklist.add(twin.explorer.goal_cell)
    twin.step(PlannerGoal(1, "explore"), 5.0, pose + [0.3, 0.2, 0.5], lambda: grid, None, settings)  # re-plans
    assert twin.explorer.plans == plans + 1 and len(twin.explorer.blacklist) == 1
    assert explorer.plans == plans and len(explorer.blacklist) == 0
    assert np.array_equal(explorer.waypoints, waypoints)
    memory.step(PlannerGoal(2, "pose", pose=(1.0, -0.78, 0.0)), 6.0, pose, lambda: grid, None, settings)
    twin = copy.deepcopy(memory)
    twin.goto.stage = "dock"
    assert memory.goto.stage == "route" and twin.goal is memory.goal
