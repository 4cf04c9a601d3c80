"""The Planner system: a goal from the mission in, the base's drive command and a status out.

The mission decides where the base should be; the planner works out how to get there on the
map and drives it. A goal (`PlannerGoal`) is one of:
- "stop": stand still;
- "wander": the localize phase's careful drive on the raw scan (planning/wander.py), while
  there is no map to plan on;
- "explore": frontier exploration (planning/explore.py) until no reachable frontier is left.
  Choosing the next frontier is a search on the costmap, so it is the planner's: the mission
  only knows that it is exploring, and hears "explored" when it is over;
- "pose": a route to a staging point, a turn and a straight docking move to a pose (x, y, yaw)
  (planning/goto.py); with `undock_xy`, first a straight move back out of where the base is
  docked.
A goal with a new id starts afresh; the same id goes on where the last tick left it. The
status (`PlannerStatus`) says which goal it is about and how it stands: "idle" (stopped),
"moving", and the final states "arrived", "unreachable" and "explored", which hold (with the
base stopped) until the mission gives a new goal.

`Navigation` is the plain core (the goal being worked on and its memory); `Planner` wraps it:
it ticks after the mission (ticks.ACTION_S), so a goal set in a control period is acted on in
the same period, and its outputs are copies of its state.
"""

import dataclasses as dc
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.autonomy.planning import plan_worker
from youbot_drake.autonomy.planning.explore import Explorer, ExploreSettings
from youbot_drake.autonomy.planning.goto import GoTo, GoToSettings
from youbot_drake.autonomy.planning.wander import WanderSettings, wander
from youbot_drake.autonomy.values import Shared, read_only, shallow_copy

GOAL_KINDS = ("stop", "wander", "explore", "pose")
FINAL_STATES = ("arrived", "unreachable", "explored")


@dc.dataclass(frozen=True)
class PlannerGoal(Shared):  # of numbers and tuples
    """What the mission asks of the planner. `pose` (x, y, yaw), `staging_xy` and `undock_xy`
    (m, world) are for "pose" goals (see the module)."""

    id: int
    kind: str
    pose: tuple | None = None
    staging_xy: tuple | None = None
    undock_xy: tuple | None = None

    def __post_init__(self):
        if self.kind not in GOAL_KINDS:
            raise ValueError(f"unknown planner goal kind {self.kind!r} (expected one of: {', '.join(GOAL_KINDS)})")
        if self.kind == "pose" and self.pose is None:
            raise ValueError("a 'pose' goal needs its pose (x, y, yaw)")


@dc.dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class PlannerStatus(Shared):
    """How the goal `goal_id` stands: "idle", "moving", "arrived", "unreachable" or "explored".
    `path_xy` (k, 2) is the path being followed (world, m) and `target_xy` where it leads, if
    any: for pictures."""

    goal_id: int
    state: str
    path_xy: np.ndarray | None = None
    target_xy: np.ndarray | None = None

    def __post_init__(self):  # a value: the copies of the planner's state share it
        for name in ("path_xy", "target_xy"):
            object.__setattr__(self, name, read_only(getattr(self, name)))


@dc.dataclass
class PlannerSettings:
    explore: ExploreSettings = dc.field(default_factory=ExploreSettings)
    goto: GoToSettings = dc.field(default_factory=GoToSettings)
    wander: WanderSettings = dc.field(default_factory=WanderSettings)


@dc.dataclass
class Scan:
    """The lidar's scan, for the wander: ray angles (rad), ranges (m), hit flags."""

    angles: np.ndarray
    ranges: np.ndarray
    hit: np.ndarray


class Navigation:
    """The planner's memory: the goal being worked on and how it stands. Settings are passed
    in, not kept (Drake copies this state every tick). `explorer` is the latest exploration's
    (its plan and blacklist counts are the run's metrics)."""

    def __init__(self):
        self.goal = PlannerGoal(0, "stop")
        self.state = "idle"
        self.explorer: Explorer | None = None
        self.goto: GoTo | None = None

    # Drake deep-copies the diagram's abstract state twice at each unrestricted update (four a
    # control period): the goal is frozen and shared, the explorer and the goto copy themselves
    # cheaply (sharing the arrays they never write in place).
    def __deepcopy__(self, memo):
        twin = shallow_copy(self)
        twin.explorer = None if self.explorer is None else self.explorer.__deepcopy__(memo)
        twin.goto = None if self.goto is None else self.goto.__deepcopy__(memo)
        return twin

    def step(self, goal: PlannerGoal, t: float, pose, grid, scan, s: PlannerSettings) -> np.ndarray:
        """One control tick towards `goal`: the body twist; `state` says how it stands. `grid`
        and `scan` are called for when the goal needs them (the map; the lidar's Scan)."""
        if goal.id != self.goal.id:
            self._start(goal, grid, s)
        if self.state in FINAL_STATES or goal.kind == "stop":
            return np.zeros(3)
        if goal.kind == "wander":
            scan = scan()
            return wander(scan.angles, scan.ranges, scan.hit, s.wander)
        if goal.kind == "explore":
            twist, finished = self.explorer.step(grid(), pose, t, s.explore)
            if finished:
                self.state = "explored"
            return twist
        twist, status = self.goto.step(grid(), pose, t, s.goto)
        if status is not None:
            self.state = status
            return np.zeros(3)
        return twist

    def _start(self, goal: PlannerGoal, grid, s: PlannerSettings) -> None:
        self.goal = goal
        self.state = "idle" if goal.kind == "stop" else "moving"
        self.goto = None
        if goal.kind == "explore":
            self.explorer = Explorer(s.explore, grid().resolution_m)
        elif goal.kind == "pose":
            self.goto = GoTo(goal.pose, goal.staging_xy, goal.undock_xy)

    def status(self) -> PlannerStatus:
        path = target = None
        if self.goal.kind == "explore" and self.explorer is not None and self.state == "moving":
            path, target = self.explorer.waypoints, self.explorer.goal_xy
        elif self.goto is not None and self.state == "moving":
            path, target = self.goto.waypoints, self.goto.goal[:2]
        return PlannerStatus(self.goal.id, self.state, path, target)  # which copies them


class Planner(LeafSystem):
    """Inputs `goal` (a PlannerGoal), `pose` [x, y, yaw], `grid` (the mapper's OccupancyGrid)
    and the lidar's `hokuyo.angles`, `hokuyo.ranges`, `hokuyo.hit` (for the wander). Outputs
    `youbot.drive_command` [3] (the body twist) and `status` (a PlannerStatus), both copies of
    its state, and `tick_seconds`."""

    def __init__(self, period_s: float, settings: PlannerSettings = PlannerSettings(), num_rays: int = 512):
        super().__init__()
        self._settings = settings
        if settings.explore.plan_latency_s > 0:
            plan_worker.shared()  # started now, so that it is ready by the first plan
        self._goal = self.DeclareAbstractInputPort("goal", AbstractValue.Make(PlannerGoal(0, "stop")))
        self._pose = self.DeclareVectorInputPort("pose", 3)
        self._grid = self.DeclareAbstractInputPort("grid", AbstractValue.Make(object()))
        self._scan = [self.DeclareVectorInputPort(f"hokuyo.{n}", num_rays) for n in ("angles", "ranges", "hit")]
        self._navigation = self.DeclareAbstractState(AbstractValue.Make(Navigation()))
        self._status = self.DeclareAbstractState(AbstractValue.Make(PlannerStatus(0, "idle")))
        self._drive = self.DeclareDiscreteState(3)
        self._timer = ticks.TickTimer(self)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.ACTION_S, self._update)
        self.DeclareStateOutputPort("youbot.drive_command", self._drive)
        self.DeclareStateOutputPort("status", self._status)

    def navigation(self, context) -> Navigation:
        """The planner's memory in a context (for metrics and tests; read only)."""
        return context.get_abstract_state(self._navigation).get_value()

    def _update(self, context, state):
        start = time.perf_counter()
        navigation = state.get_mutable_abstract_state(self._navigation).get_value()
        twist = navigation.step(self._goal.Eval(context), context.get_time(), self._pose.Eval(context),
                                lambda: self._grid.Eval(context),
                                lambda: Scan(*(port.Eval(context) for port in self._scan)), self._settings)
        state.get_mutable_discrete_state(self._drive).SetFromVector(twist)
        state.get_mutable_abstract_state(self._status).set_value(navigation.status())
        self._timer.record(state, start)
