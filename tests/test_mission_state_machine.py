"""The MissionStateMachine system, driven alone through its ports: the estimate, the map and
the planner's status in, the planner's goal out."""

import numpy as np
from pydrake.systems.analysis import Simulator

from youbot_drake import ticks
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.mission.state_machine import MissionStateMachine
from youbot_drake.autonomy.planning.planner import PlannerStatus

PERIOD = 0.05
SHARP = np.diag([1e-4, 1e-4, 1e-6]).ravel()
RING = np.diag([2.0, 2.0, 1e-6]).ravel()


class Bench:
    """The mission in a simulator; the test plays the estimator, the mapper and the planner."""

    def __init__(self, covariance):
        self.mission = MissionStateMachine(PERIOD)
        self.simulator = Simulator(self.mission)
        self.context = self.simulator.get_mutable_context()
        self.fix("pose", np.array([0.0, 0.0, 0.0]))
        self.fix("covariance", covariance)
        self.fix("grid", OccupancyGrid(GridSettings(size_m=4.0)))
        self.fix("status", PlannerStatus(0, "idle"))
        self.simulator.Initialize()
        self.k = 0

    def fix(self, name, value):
        self.mission.GetInputPort(name).FixValue(self.context, value)

    def tick(self):
        self.simulator.AdvanceTo(self.k * PERIOD + ticks.DECISION_S + 1e-4)
        self.k += 1
        return self.goal()

    def goal(self):
        return self.mission.GetOutputPort("goal").Eval(self.context)

    def phase(self):
        return self.mission.mission(self.context).phase


def test_outputs_come_from_state_only():
    from youbot_drake.autonomy.manipulation.kinematics import YoubotKinematics
    from youbot_drake.autonomy.mission.manipulate import Tools

    for mission in (MissionStateMachine(PERIOD), MissionStateMachine(PERIOD, manipulation=Tools(YoubotKinematics()))):
        assert mission.num_output_ports() > 1
        for i in range(mission.num_input_ports()):
            for j in range(mission.num_output_ports()):
                assert not mission.HasDirectFeedthrough(i, j), (mission.get_input_port(i).get_name(),
                                                                mission.get_output_port(j).get_name())


def test_it_wanders_until_the_estimate_is_sharp_then_asks_the_planner_to_explore():
    bench = Bench(RING)
    first = bench.goal()
    assert first.kind == "wander"
    assert bench.tick() == first and bench.phase() == "localize"
    bench.fix("covariance", SHARP)
    goal = bench.tick()
    assert bench.phase() == "explore"
    assert goal.kind == "explore" and goal.id != first.id


def test_explored_for_the_current_goal_ends_navigation_and_an_older_goal_s_status_is_ignored():
    bench = Bench(SHARP)
    explore = bench.tick()
    assert explore.kind == "explore"
    bench.fix("status", PlannerStatus(explore.id - 1, "explored"))  # about the wander before
    bench.tick()
    assert bench.phase() == "explore"
    bench.fix("status", PlannerStatus(explore.id, "moving"))
    bench.tick()
    assert bench.phase() == "explore"
    bench.fix("status", PlannerStatus(explore.id, "explored"))
    goal = bench.tick()
    assert bench.phase() == "navigation_finished"
    assert bench.mission.mission(bench.context).finished
    assert goal.kind == "stop" and goal.id > explore.id
    assert [p for _, p in bench.mission.mission(bench.context).history] == ["localize", "explore",
                                                                            "navigation_finished"]


def test_a_stop_goal_is_not_renewed_while_the_mission_stands_still():
    bench = Bench(SHARP)
    explore = bench.tick()
    bench.fix("status", PlannerStatus(explore.id, "explored"))
    stop = bench.tick()
    assert bench.tick() == stop and bench.tick() == stop


def test_a_copy_of_the_mission_is_its_own():
    """Drake's copies of the state share what never changes in place, and nothing else: a copy
    changed leaves the original as it was, and the other way round."""
    import copy

    from youbot_drake.autonomy.mission.state_machine import Mission

    original = Mission(manipulate=True)
    original.manipulation.log.append((1.0, "seen two tables"))
    original.manipulation.roles[0] = "target"
    twin = copy.deepcopy(original)
    assert twin.history == original.history and twin.manipulation.log == original.manipulation.log
    twin.history.append((2.0, "explore"))
    twin.manipulation.log.append((2.0, "picked"))
    twin.manipulation.roles[1] = "spread"
    twin.camera.yaw_rad = 1.0
    twin.go((1.0, 2.0, 0.0))
    assert original.history == [(0.0, "localize")]
    assert original.manipulation.log == [(1.0, "seen two tables")]
    assert original.manipulation.roles == {0: "target"}
    assert original.camera.yaw_rad == 0.0 and original.goal.kind == "wander"
    original.manipulation.log.append((3.0, "placed"))
    assert twin.manipulation.log == [(1.0, "seen two tables"), (2.0, "picked")]
