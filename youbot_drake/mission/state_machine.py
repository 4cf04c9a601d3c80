"""The MissionStateMachine system: the mission's phase and its data, as discrete updates.

Its abstract state is a `Mission`: the phase (see transitions.py for the table) and each
phase's memory. Every control period, after the estimator and the mapper (ticks.py), it runs
the current phase's handler on the estimated pose and the map; a handler returns the command
and, when its phase is over, an event, which the transition table turns into the next phase.
The commands are outputs of its state, so the plant never calls into Python.
"""

import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.mission.explore import Explorer, ExploreSettings
from youbot_drake.mission.transitions import INITIAL_PHASE, next_phase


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

    def tick(self, t: float, pose, grid, settings: ExploreSettings) -> None:
        handler = getattr(self, f"_{self.phase}")
        event = handler(t, pose, grid, settings)
        if event is not None:
            self.phase = next_phase(self.phase, event)
            self.history.append((t, self.phase))

    def _explore(self, t, pose, grid, settings):
        self.drive, finished = self.explorer.step(grid, pose, t, settings)
        return "no_reachable_frontier" if finished else None

    def _navigation_finished(self, t, pose, grid, settings):
        self.drive = np.zeros(3)
        return None


class MissionStateMachine(LeafSystem):
    """Inputs `pose` [x, y, yaw] and `grid` (the mapper's). Output `youbot.drive_command`."""

    def __init__(self, period_s: float, resolution_m: float, explore: ExploreSettings = ExploreSettings()):
        super().__init__()
        self._settings = explore
        self._pose = self.DeclareVectorInputPort("pose", 3)
        self._grid = self.DeclareAbstractInputPort("grid", AbstractValue.Make(object()))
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
        mission.tick(context.get_time(), self._pose.Eval(context), self._grid.Eval(context), self._settings)
        self.update_seconds.append(time.perf_counter() - start)
