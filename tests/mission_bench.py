"""A bench for the mission's manipulation phases stepped alone on a synthetic map (the room
with a table of synthetic_maps): the test plays the planner and the grasp controller."""

from types import SimpleNamespace

import numpy as np

from youbot_drake.autonomy.manipulation.grasp_controller import GraspStatus
from youbot_drake.autonomy.mission.state_machine import Mission, Readings
from youbot_drake.autonomy.planning.planner import PlannerStatus
from synthetic_maps import room_with_table


class MissionBench:
    """The mission in `phase`, the robot standing still at `pose` (x, y, yaw); a subclass sets
    the manipulation's memory (tables, source, target, objects) it starts from."""

    def __init__(self, phase: str, settings, pose):
        self.grid = room_with_table()
        self.mission = Mission(manipulate=True)
        self.mission.phase = phase
        self.tools = SimpleNamespace(settings=settings, kinematics=None)
        self.pose = np.asarray(pose, dtype=float)
        self.t = 0.0
        self.planner = PlannerStatus(0, "idle")
        self.arm = GraspStatus()

    @property
    def m(self):
        return self.mission.manipulation

    def tick(self):
        r = Readings(self.pose, np.zeros(9), self.grid, self.planner, grasp=self.arm)
        self.mission.tick(self.t, r, None, self.tools)
        self.t += 0.05
        return self.mission.phase

    def planner_says(self, state):
        self.planner = PlannerStatus(self.mission.goal.id, state)

    def arm_says(self, state, message=""):
        self.arm = GraspStatus(self.mission.grasp_request.id, state, message)
