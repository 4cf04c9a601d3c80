"""The MissionStateMachine system: the mission's phase and its data, as discrete updates.

Its abstract state is a `Mission`: the phase (see transitions.py for the table) and each
phase's memory. Every control period, after the estimator and the mapper (ticks.py), it runs
the current phase's handler on the estimated pose and the map; a handler returns the command
and, when its phase is over, an event, which the transition table turns into the next phase.
The commands are outputs of its state, so the plant never calls into Python.

With `manipulation` (the whole mission) it goes on after navigation_finished through the
manipulation phases (mission/manipulate.py): it then also reads the arm's and gripper's
encoders and the depth camera, and commands the arm, the gripper and the camera.
"""

import dataclasses as dc
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.autonomy.mission.explore import Explorer, ExploreSettings
from youbot_drake.autonomy.mission.localize import is_localized, wander
from youbot_drake.autonomy.mission.manipulate import Commands, Manipulation, Tools
from youbot_drake.autonomy.mission.transitions import FINAL_PHASES, INITIAL_PHASE, next_phase

MANIPULATION_PHASES = ("find_tables", "inspect_tables", "model_table", "fetch", "pick", "carry", "place")


@dc.dataclass
class Readings:
    """What the mission reads each tick: the estimate, the map and the raw scan."""

    pose: np.ndarray
    covariance: np.ndarray
    grid: object
    angles: np.ndarray
    ranges: np.ndarray
    hit: np.ndarray
    # The whole mission only: encoders and the depth camera.
    arm_q: np.ndarray | None = None
    gripper_opening: float = float("nan")
    camera_yaw: float = float("nan")
    camera_points: np.ndarray | None = None
    capture_count: float = 0.0


class Mission:
    """The phase, the phases' memory, the last command, and a log of phase changes."""

    def __init__(self, explore: ExploreSettings, resolution_m: float, manipulate: bool = False):
        self.phase = INITIAL_PHASE
        self.explorer = Explorer(explore, resolution_m)
        self.drive = np.zeros(3)
        self.history = [(0.0, INITIAL_PHASE)]
        self.manipulate = manipulate
        # Only the whole mission carries these: Drake deep-copies this state every tick.
        self.manipulation = Manipulation() if manipulate else None
        self.commands = Commands() if manipulate else None

    @property
    def finished(self) -> bool:
        if self.phase == "navigation_finished":
            return not self.manipulate
        return self.phase in FINAL_PHASES

    def tick(self, t: float, readings: Readings, settings: ExploreSettings, tools: Tools | None = None) -> None:
        if self.phase in MANIPULATION_PHASES:
            handler = getattr(self.manipulation, self.phase)
            self.drive, event = handler(t, readings, self.commands, tools)
        else:
            event = getattr(self, f"_{self.phase}")(t, readings, settings)
        if event is not None:
            self.phase = next_phase(self.phase, event)
            self.history.append((t, self.phase))

    def _localize(self, t, r: Readings, settings):
        if is_localized(r.pose, r.covariance, settings.localize):
            self.drive = np.zeros(3)
            return "localized"
        self.drive = wander(r.angles, r.ranges, r.hit, settings.localize)
        return None

    def _explore(self, t, r: Readings, settings):
        self.drive, finished = self.explorer.step(r.grid, r.pose, t, settings)
        return "no_reachable_frontier" if finished else None

    def _navigation_finished(self, t, r: Readings, settings):
        self.drive = np.zeros(3)
        return "manipulate" if self.manipulate else None

    def _done(self, t, r: Readings, settings):
        self.drive = np.zeros(3)
        return None

    _failed = _done


class MissionStateMachine(LeafSystem):
    """Inputs `pose` [x, y, yaw], `covariance` [9], `grid` (the mapper's) and the lidar's
    `hokuyo.angles`, `hokuyo.ranges`, `hokuyo.hit`. Output `youbot.drive_command`.

    With `manipulation` (a mission.manipulate.Tools), also inputs
    `youbot.arm_position_measured` [5], `youbot.gripper_opening_measured` [1],
    `youbot.camera_yaw_measured` [1], `camera.points` [3 N], `camera.capture_count` [1], and
    outputs `youbot.arm_command` [5], `youbot.gripper_command` [1], `youbot.camera_yaw_command`
    [1], `camera.view_angle` [1], `camera.capture` [1]."""

    def __init__(self, period_s: float, resolution_m: float, explore: ExploreSettings = ExploreSettings(),
                 num_rays: int = 512, manipulation: Tools | None = None, num_camera_points: int = 32 * 32):
        super().__init__()
        self._settings = explore
        self._tools = manipulation
        self._pose = self.DeclareVectorInputPort("pose", 3)
        self._covariance = self.DeclareVectorInputPort("covariance", 9)
        self._grid = self.DeclareAbstractInputPort("grid", AbstractValue.Make(object()))
        self._scan = [self.DeclareVectorInputPort(f"hokuyo.{n}", num_rays) for n in ("angles", "ranges", "hit")]
        mission = Mission(explore, resolution_m, manipulate=manipulation is not None)
        self._mission = self.DeclareAbstractState(AbstractValue.Make(mission))
        self._timer = ticks.TickTimer(self)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.DECISION_S, self._update)
        state = {self.abstract_state_ticket(self._mission)}
        self.DeclareVectorOutputPort("youbot.drive_command", 3,
                                     lambda context, out: out.SetFromVector(self.mission(context).drive),
                                     prerequisites_of_calc=state)
        self._encoders = []
        if manipulation is None:
            return
        self._encoders = [self.DeclareVectorInputPort(name, size) for name, size in (
            ("youbot.arm_position_measured", 5), ("youbot.gripper_opening_measured", 1),
            ("youbot.camera_yaw_measured", 1), ("camera.points", 3 * num_camera_points),
            ("camera.capture_count", 1))]
        outputs = {
            "youbot.arm_command": (5, lambda c: c.arm),
            "youbot.gripper_command": (1, lambda c: [c.gripper_m]),
            "youbot.camera_yaw_command": (1, lambda c: [c.camera.yaw_rad]),
            "camera.view_angle": (1, lambda c: [c.camera.view_angle_rad]),
            "camera.capture": (1, lambda c: [c.camera.capture]),
        }
        for name, (size, value) in outputs.items():
            self.DeclareVectorOutputPort(
                name, size, lambda context, out, value=value: out.SetFromVector(value(self.mission(context).commands)),
                prerequisites_of_calc=state)

    def mission(self, context) -> Mission:
        """The mission's state in a context (for progress reports and tests; read only)."""
        return context.get_abstract_state(self._mission).get_value()

    def _update(self, context, state):
        start = time.perf_counter()
        mission = state.get_mutable_abstract_state(self._mission).get_value()
        readings = Readings(self._pose.Eval(context), self._covariance.Eval(context), self._grid.Eval(context),
                            *(port.Eval(context) for port in self._scan))
        if self._encoders and mission.phase in MANIPULATION_PHASES:
            arm, gripper, camera_yaw, points, count = (port.Eval(context) for port in self._encoders)
            readings = dc.replace(readings, arm_q=arm, gripper_opening=float(gripper[0]), camera_yaw=float(camera_yaw[0]),
                                  camera_points=points, capture_count=float(count[0]))
        mission.tick(context.get_time(), readings, self._settings, self._tools)
        self._timer.record(state, start)
