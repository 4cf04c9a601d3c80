"""The MissionStateMachine system: the mission's phase and its data, as discrete updates.

Its abstract state is a `Mission`: the phase (see transitions.py for the table) and each
phase's memory. Every control period, after the estimator and the mapper (ticks.py), it runs
the current phase's handler on the estimated pose and the map; a handler returns the command
and, when its phase is over, an event, which the transition table turns into the next phase.
The commands are outputs of its state, so the plant never calls into Python.
"""

import dataclasses as dc
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.mission.explore import Explorer, ExploreSettings
from youbot_drake.mission.localize import is_localized, wander
from youbot_drake.mission.transitions import INITIAL_PHASE, next_phase


@dc.dataclass
class Readings:
    """What the mission reads each tick: the estimate, the map and the raw scan."""

    pose: np.ndarray
    covariance: np.ndarray
    grid: object
    angles: np.ndarray
    ranges: np.ndarray
    hit: np.ndarray


class Mission:
    """The phase, the phases' memory, the last command, and a log of phase changes."""

    def __init__(self, explore: ExploreSettings, resolution_m: float):
        self.phase = INITIAL_PHASE
        self.explorer = Explorer(explore, resolution_m)
        self.drive = np.zeros(3)
        self.history = [(0.0, INITIAL_PHASE)]

    @property
    def finished(self) -> bool:
        return self.phase == "navigation_finished"

    def tick(self, t: float, readings: Readings, settings: ExploreSettings) -> None:
        handler = getattr(self, f"_{self.phase}")
        event = handler(t, readings, settings)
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
        return None


class MissionStateMachine(LeafSystem):
    """Inputs `pose` [x, y, yaw], `covariance` [9], `grid` (the mapper's) and the lidar's
    `hokuyo.angles`, `hokuyo.ranges`, `hokuyo.hit`. Output `youbot.drive_command`."""

    def __init__(self, period_s: float, resolution_m: float, explore: ExploreSettings = ExploreSettings(),
                 num_rays: int = 512):
        super().__init__()
        self._settings = explore
        self._pose = self.DeclareVectorInputPort("pose", 3)
        self._covariance = self.DeclareVectorInputPort("covariance", 9)
        self._grid = self.DeclareAbstractInputPort("grid", AbstractValue.Make(object()))
        self._scan = [self.DeclareVectorInputPort(f"hokuyo.{n}", num_rays) for n in ("angles", "ranges", "hit")]
        self._mission = self.DeclareAbstractState(AbstractValue.Make(Mission(explore, resolution_m)))
        self.update_seconds: list[float] = []  # wall time of each tick, for the metrics
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.DECISION_S, self._update)
        self.DeclareVectorOutputPort(
            "youbot.drive_command", 3,
            lambda context, out: out.SetFromVector(self.mission(context).drive),
            prerequisites_of_calc={self.abstract_state_ticket(self._mission)},
        )

    def mission(self, context) -> Mission:
        """The mission's state in a context (for progress reports and tests; read only)."""
        return context.get_abstract_state(self._mission).get_value()

    def _update(self, context, state):
        start = time.perf_counter()
        mission = state.get_mutable_abstract_state(self._mission).get_value()
        readings = Readings(self._pose.Eval(context), self._covariance.Eval(context), self._grid.Eval(context),
                            *(port.Eval(context) for port in self._scan))
        mission.tick(context.get_time(), readings, self._settings)
        self.update_seconds.append(time.perf_counter() - start)
