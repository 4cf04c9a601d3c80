"""The MissionStateMachine system: the mission's phase and its data, as discrete updates.

Its abstract state is a `Mission`: the phase (see transitions.py for the table), each phase's
memory and the goal it gives the planner. Every control period, after the estimator and the
mapper and before the planner (ticks.py), it runs the current phase's handler on the
estimated pose, the map and the planner's status; a handler returns an event when its phase
is over, which the transition table turns into the next phase. It decides where the base
should be; the planner (planning/planner.py) plans and drives: localize asks it to wander,
explore to explore (the planner chooses the frontiers, and says "explored" when none is left),
the manipulation phases for poses. Its outputs are copies of its state, so the plant never
calls into Python.

With `manipulation` (the whole mission) it goes on after navigation_finished through the
manipulation phases (mission/manipulate.py): it then also gives the grasp controller
(manipulation/grasp_controller.py) its requests and reads its status, and it reads the depth
camera and steers it.
"""

import copy
import dataclasses as dc
import itertools
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from youbot_drake import ticks
from youbot_drake.autonomy.mission.localize import LocalizeSettings, is_localized
from youbot_drake.autonomy.mission.manipulate import Manipulation, Tools
from youbot_drake.autonomy.manipulation.grasp_controller import GraspRequest, GraspStatus
from youbot_drake.autonomy.mission.steps import CameraCommand
from youbot_drake.autonomy.mission.transitions import FINAL_PHASES, INITIAL_PHASE, next_phase
from youbot_drake.autonomy.planning.planner import PlannerGoal, PlannerStatus
from youbot_drake.autonomy.values import shallow_copy

MANIPULATION_PHASES = ("find_tables", "inspect_tables", "model_table", "fetch", "pick", "stage", "carry", "place",
                       "unstage")


@dc.dataclass
class Readings:
    """What the mission reads each tick: the estimate, the map, and the planner's status (of
    the last goal the planner has taken up: compare its goal_id with the goal's) and the grasp
    controller's (likewise)."""

    pose: np.ndarray
    covariance: np.ndarray
    grid: object
    status: PlannerStatus
    # The whole mission only: the grasp controller's status, the camera's encoder and points.
    grasp: GraspStatus = GraspStatus()
    camera_yaw: float = float("nan")
    camera_points: np.ndarray | None = None
    capture_count: float = 0.0
    # With the packed table (ManipulationSettings.tables "all" or "packed"): a function giving the camera's
    # colour image (the packed table's objects are told apart by colour), evaluated only when
    # a Look takes a frame.
    camera_color: object = None


@dc.dataclass(frozen=True)
class MissionView:
    """What the mission knows, for the harness's views: the phase, the tables found (their
    perception.tables.TableSighting), their roles (table index -> "target" | "spread" |
    "packed") and the source table's objects (perception.objects.ObjectEstimate; placed ones
    left out)."""

    phase: str
    tables: tuple = ()
    roles: tuple = ()  # (table index, role) pairs
    objects: tuple = ()


class Mission:
    """The phase, the phases' memory, the requests to the planner and the grasp controller and
    the camera's command, and a log of phase changes."""

    def __init__(self, manipulate: bool = False):
        self.phase = INITIAL_PHASE
        self.goal = PlannerGoal(1, "wander")  # localize: no map to plan on yet
        self.history = [(0.0, INITIAL_PHASE)]
        self.manipulate = manipulate
        # Only the whole mission carries these: Drake deep-copies this state every tick.
        self.manipulation = Manipulation() if manipulate else None
        self.grasp_request = GraspRequest()
        self.camera = CameraCommand()

    # Never changed in place: strings, booleans and frozen requests (replaced, not mutated).
    _SHARED = ("phase", "goal", "manipulate", "grasp_request")

    def __deepcopy__(self, memo):
        # Drake copies this state twice a tick (an unrestricted update), and a generic deep
        # copy cost more than the tick's own work. So: what never changes in place is
        # shared; the history, of (t, phase) tuples, and the camera's command, of numbers,
        # are copied one level deep; anything else is deep-copied, a list of tuples of
        # numbers and strings in it (the manipulation's log) as a new list of the same tuples.
        twin = object.__new__(type(self))
        for name, value in vars(self).items():
            if name in self._SHARED:
                setattr(twin, name, value)
            elif name == "history":
                setattr(twin, name, list(value))
            elif name == "camera":
                setattr(twin, name, shallow_copy(value))
            else:
                _seed_flat_lists(value, memo)
                setattr(twin, name, copy.deepcopy(value, memo))
        return twin

    @property
    def finished(self) -> bool:
        if self.phase == "navigation_finished":
            return not self.manipulate
        return self.phase in FINAL_PHASES

    def go(self, pose, staging_xy=None, undock_xy=None) -> int:
        """Gives the planner a new pose goal; returns its id."""
        self._request("pose", _as_tuple(pose), _as_tuple(staging_xy), _as_tuple(undock_xy))
        return self.goal.id

    def grasp(self, kind: str, base_pose=None, target_xyz=None, **request) -> int:
        """Gives the grasp controller a new request (manipulation.grasp_controller.GraspRequest's
        fields); returns its id."""
        self.grasp_request = GraspRequest(self.grasp_request.id + 1, kind, _as_tuple(base_pose), _as_tuple(target_xyz),
                                          **request)
        return self.grasp_request.id

    def view(self) -> MissionView:
        m = self.manipulation
        if m is None:
            return MissionView(self.phase)
        return MissionView(self.phase, tuple(m.tables), tuple(sorted(m.roles.items())),
                           tuple(o for o in m.objects if o is not None))

    def stop(self) -> None:
        if self.goal.kind != "stop":
            self._request("stop")

    def _request(self, kind: str, pose=None, staging_xy=None, undock_xy=None) -> None:
        self.goal = PlannerGoal(self.goal.id + 1, kind, pose, staging_xy, undock_xy)

    def tick(self, t: float, readings: Readings, settings: LocalizeSettings, tools: Tools | None = None) -> None:
        if self.phase in MANIPULATION_PHASES:
            event = getattr(self.manipulation, self.phase)(t, readings, tools, self)
        else:
            event = getattr(self, f"_{self.phase}")(readings, settings)
        if event is not None:
            self.phase = next_phase(self.phase, event)
            self.history.append((t, self.phase))
            if self.phase == "explore":
                self._request("explore")
            else:  # a manipulation phase asks for its poses itself
                self.stop()

    def _localize(self, r: Readings, settings):
        return "localized" if is_localized(r.pose, r.covariance, settings) else None

    def _explore(self, r: Readings, settings):
        explored = r.status.goal_id == self.goal.id and r.status.state == "explored"
        return "no_reachable_frontier" if explored else None

    def _navigation_finished(self, r: Readings, settings):
        return "manipulate" if self.manipulate else None

    def _done(self, r: Readings, settings):
        return None

    _failed = _done


_ATOMS = (str, int, float, bool, type(None))
_ATOM_TYPES = set(_ATOMS)


def _is_flat(items: list) -> bool:
    return (all(type(item) is tuple for item in items)
            and set(map(type, itertools.chain.from_iterable(items))) <= _ATOM_TYPES)


def _seed_flat_lists(value, memo) -> None:
    """For the lists among `value`'s attributes (or `value` itself) that hold only tuples of
    atoms, puts a new list of the same tuples in the deep copy's memo: the copy then takes it
    instead of copying tuple by tuple."""
    members = [value] if isinstance(value, list) else list(getattr(value, "__dict__", {}).values())
    for member in members:
        if isinstance(member, list) and member and id(member) not in memo and _is_flat(member):
            memo[id(member)] = list(member)
            memo.setdefault(id(memo), []).append(member)  # keeps it alive, as deepcopy does


def _as_tuple(values):
    return None if values is None else tuple(float(v) for v in values)


class MissionStateMachine(LeafSystem):
    """Inputs `pose` [x, y, yaw], `covariance` [9], `grid` (the mapper's) and `status` (the
    planner's PlannerStatus). Outputs `goal` (a PlannerGoal, for the planner) and `view` (a
MissionView, for the harness's views; computed from the state when read).

    With `manipulation` (a mission.manipulate.Tools), also inputs `grasp_status` (the grasp
    controller's GraspStatus), `youbot.camera_yaw_measured` [1], `camera.points` [3 N],
    `camera.capture_count` [1] (and, with the packed table, `camera.color_image`, an ImageRgba8U),
    and outputs `grasp_request` (a GraspRequest),
    `youbot.camera_yaw_command` [1], `camera.view_angle` [1], `camera.capture` [1]. Every output
    but `view` is a copy of its state."""

    def __init__(self, period_s: float, localize: LocalizeSettings = LocalizeSettings(),
                 manipulation: Tools | None = None, num_camera_points: int = 32 * 32):
        super().__init__()
        self._settings = localize
        self._tools = manipulation
        self._pose = self.DeclareVectorInputPort("pose", 3)
        self._covariance = self.DeclareVectorInputPort("covariance", 9)
        self._grid = self.DeclareAbstractInputPort("grid", AbstractValue.Make(object()))
        self._status = self.DeclareAbstractInputPort("status", AbstractValue.Make(PlannerStatus(0, "idle")))
        mission = Mission(manipulate=manipulation is not None)
        self._mission = self.DeclareAbstractState(AbstractValue.Make(mission))
        self._goal = self.DeclareAbstractState(AbstractValue.Make(mission.goal))
        self._timer = ticks.TickTimer(self)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.DECISION_S, self._update)
        self.DeclareStateOutputPort("goal", self._goal)
        self.DeclareAbstractOutputPort("view", lambda: AbstractValue.Make(MissionView(INITIAL_PHASE)),
                                       lambda context, output: output.set_value(self.mission(context).view()),
                                       prerequisites_of_calc={self.abstract_state_ticket(self._mission)})
        self._encoders = []
        if manipulation is None:
            return
        self._grasp_status = self.DeclareAbstractInputPort("grasp_status", AbstractValue.Make(GraspStatus()))
        self._encoders = [self.DeclareVectorInputPort(name, size) for name, size in (
            ("youbot.camera_yaw_measured", 1), ("camera.points", 3 * num_camera_points), ("camera.capture_count", 1))]
        self._grasp_request = self.DeclareAbstractState(AbstractValue.Make(mission.grasp_request))
        self.DeclareStateOutputPort("grasp_request", self._grasp_request)
        camera = CameraCommand()
        self._camera = {}  # port name -> (discrete state index, the CameraCommand field it holds)
        for name, field in (("youbot.camera_yaw_command", "yaw_rad"), ("camera.view_angle", "view_angle_rad"),
                            ("camera.capture", "capture")):
            index = self.DeclareDiscreteState([float(getattr(camera, field))])
            self.DeclareStateOutputPort(name, index)
            self._camera[name] = (index, field)
        self._color = None
        if manipulation.settings.tables != "easy":
            self._color = self.DeclareAbstractInputPort("camera.color_image", AbstractValue.Make(ImageRgba8U(1, 1)))

    def mission(self, context) -> Mission:
        """The mission's state in a context (for progress reports and tests; read only)."""
        return context.get_abstract_state(self._mission).get_value()

    def _update(self, context, state):
        start = time.perf_counter()
        mission = state.get_mutable_abstract_state(self._mission).get_value()
        readings = Readings(self._pose.Eval(context), self._covariance.Eval(context), self._grid.Eval(context),
                            self._status.Eval(context))
        if self._encoders and mission.phase in MANIPULATION_PHASES:
            camera_yaw, points, count = (port.Eval(context) for port in self._encoders)
            readings = dc.replace(readings, grasp=self._grasp_status.Eval(context), camera_yaw=float(camera_yaw[0]),
                                  camera_points=points, capture_count=float(count[0]))
            if self._color is not None:
                readings.camera_color = lambda: np.asarray(self._color.Eval(context).data)
        mission.tick(context.get_time(), readings, self._settings, self._tools)
        state.get_mutable_abstract_state(self._goal).set_value(mission.goal)
        if self._encoders:
            state.get_mutable_abstract_state(self._grasp_request).set_value(mission.grasp_request)
            for index, field in self._camera.values():
                state.get_mutable_discrete_state(index).SetAtIndex(0, float(getattr(mission.camera, field)))
        self._timer.record(state, start)
