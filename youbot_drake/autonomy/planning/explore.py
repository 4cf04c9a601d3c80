"""Frontier exploration: drive for what the lidar will see until no reachable frontier is left.

The planner (planning/planner.py) runs this for an "explore" goal. Every replan period (or
when a goal is reached, given up or comes into view) it asks the grid planner for the next goal
(one Dijkstra from the robot prices every frontier; the goal is the first stop of the quickest
tour of them, planning/tour.py), smooths the path for the holonomic base and follows it.
With a plan latency (ExploreSettings.plan_latency_s) that plan (`route_to_next_goal`, 20-25
ms) runs on the plan worker, a second process (planning/plan_worker.py), and is taken that
long after it is asked for; so it is asked for that much ahead, planned from where the robot
will be by then (its last command held), and the robot keeps to its last plan meanwhile.
A frontier cell is done once it is in the lidar's view (planning/viewpoints.py): near enough,
inside the field of view and in the line of sight. The lidar has seen past it then, so the
robot turns to the next goal without driving there, and without stopping; a frontier cell
still there after being in view (the edge of a shadow, a wall's face seen both ways) is
remembered as seen and no longer counts as a frontier.
A goal the robot makes no progress towards for a while is blacklisted, so a frontier it cannot
reach (behind a gap narrower than the robot, say) does not hold the exploration up. A new goal
restarts that timer, but not a goal dropped for another a moment ago: a robot torn between two
goals (a frontier on a table's rim that the map shows reachable one second and not the next, and
one across the house) gets to neither, and going back and forth is no progress. Its memory
is small (cells and waypoints, no search results), so it sits in the planner system's state
cheaply.
"""

import copy
import dataclasses as dc
import math

import numpy as np

from youbot_drake.autonomy.mapping.mapper import sensor_pose
from youbot_drake.autonomy.planning import plan_worker
from youbot_drake.autonomy.planning.follower import AT_RIM_CAP, FollowerSettings, follow
from youbot_drake.autonomy.planning.frontiers import frontier_mask
from youbot_drake.autonomy.planning.goto import GoToSettings, hold
from youbot_drake.autonomy.planning.grid_planner import Blacklist, ExplorationSettings, next_goal
from youbot_drake.autonomy.planning.smoothing import roomy_cells, smooth_path, waypoints_to_world
from youbot_drake.autonomy.planning.viewpoints import in_view
from youbot_drake.autonomy.values import frozen, shallow_copy, unpacked
from youbot_drake.planar import compose


# Sliding out from too near a wall: slowly and gently (the wall is near and the lidar may not
# see it), as exploration was measured with.
ESCAPE = GoToSettings(gain_per_s=1.5, dock_speed_m_s=0.12)
# A plan's time to be taken is a tick's time plus the latency: a later tick's time may come out
# a rounding error short of it.
_TICK_ROUNDING_S = 1e-6


@dc.dataclass
class ExploreSettings:
    planner: ExplorationSettings = dc.field(default_factory=ExplorationSettings)
    follower: FollowerSettings = AT_RIM_CAP
    # Replan this often (s): the map grows as the robot drives, and frontiers close.
    replan_period_s: float = 1.0
    # 0: a plan is worked out in the planner's own tick. Above 0 (say 0.4): on the plan worker
    # (the second core, planning/plan_worker.py), and taken this long (s) after it is asked
    # for, on the map of that moment and from where the robot will be when it lands; the
    # robot keeps to its last plan meanwhile. A plan takes 20-25 ms of the worker's time, and
    # the simulation runs 0.4 s of a GPS exploration in 40-45 ms beside it (at 0.25 s it
    # waited for one plan in two). Faster in wall time (x0.85), but every run goes its own
    # way from the first plan on (docs/speed.md): so not the default.
    plan_latency_s: float = 0.0
    # A frontier cell is in view (done) within this range of the lidar (m; it sees 5 m, but far
    # out its rays fan apart and graze the floor's edges) ...
    in_view_range_m: float = 2.5
    # ... and this far to either side of its heading (rad; it sees 120 deg).
    in_view_half_fov_rad: float = math.radians(110)
    # The goal coming into view re-plans at once when it is this much (m, rad) inside the view:
    # a plan leaves the cells in view out, so the next goal often lies just outside it, and
    # without the margin one re-plan followed another tick after tick as the robot drove.
    retarget_margin_m: float = 0.5
    retarget_margin_rad: float = math.radians(10)
    # Smoothed segments keep this much more clearance (m) than the planner's radius where they
    # can: the follower cuts corners a little, and a shortcut hugs the corners it cuts.
    smoothing_margin_m: float = 0.1
    # A goal is given up when the robot has not come this much closer to it ...
    stuck_progress_m: float = 0.15
    # ... for this long (s).
    stuck_time_s: float = 8.0
    # A goal further than this (m) from the last is a new goal, and restarts that timer ...
    goal_switch_m: float = 0.5
    # ... unless it lies as near one dropped for another within this long (s): then the timer
    # runs on, and the goal's closest approach yet is the mark to beat.
    flip_window_s: float = 10.0


@dc.dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Route:
    """A plan's outcome: the goal cell and its centre (m), the smoothed waypoints from the
    robot's position to it (k, 2, world, m), and where a start too near a wall escapes to
    first (the search's entry cell), if it does."""

    goal_cell: tuple[int, int]
    goal_xy: np.ndarray
    waypoints: np.ndarray
    escape_xy: np.ndarray | None


def route_to_next_goal(grid, pose, s: ExploreSettings, blacklist, frontier, previous_cell) -> Route | None:
    """The next goal (grid_planner.next_goal on `frontier`) and the smoothed route to it, or None
    when no goal is left. A plain function of its arguments, so the plan worker can run it."""
    goal = next_goal(grid, pose[:2], s.planner, blacklist, robot_yaw=float(pose[2]), frontier=frontier,
                     previous_cell=previous_cell)
    if goal is None:
        return None
    p = s.planner
    cells = smooth_path(goal.path, roomy_cells(goal.costmap, s.smoothing_margin_m, p.soft_cost_weight,
                                               p.soft_cost_decay_m))
    waypoints = waypoints_to_world(cells, grid)
    waypoints[0] = pose[:2]  # start from where the robot is, not its cell's centre
    plan = goal.plan
    escape_xy = grid.cell_to_world(plan.entry_cell) if plan.entry_cell != plan.start_cell else None
    return Route(goal.cell, goal.xy.copy(), waypoints, escape_xy)


def _route_job(classes, pose, s: ExploreSettings, blacklist, frontier_bits, previous_cell) -> Route | None:
    """route_to_next_goal on the plan worker, from the map's classes and the frontier's bits (what
    the planner reads of them, in a few tens of kilobytes: a pipe takes them at once)."""
    grid = classes.grid()
    return route_to_next_goal(grid, pose, s, blacklist, unpacked(frontier_bits, grid.shape), previous_cell)


class Explorer:
    """An exploration's memory. Settings are passed in, not kept: Drake copies this state
    every tick, so it holds only what changes."""

    def __init__(self, settings: ExploreSettings, resolution_m: float):
        self.blacklist = Blacklist(settings.planner.blacklist_radius_m, resolution_m)
        self.goal_cell = None
        self.goal_xy = None
        self.waypoints = None
        self.planned_at = -np.inf
        self.best_distance = np.inf
        self.progress_at = 0.0
        # Goals dropped for another within the flip window: (x, y, closest approach, when), m, s.
        self.dropped = np.empty((0, 4))
        self.plans = 0
        # Where a start too near a wall escapes to (the plan's entry cell), if it is.
        self.escape_xy = None
        # Frontier cells that were in view and stayed frontier cells (np.packbits of a bool
        # grid, so that Drake's copy of this state every tick stays small); None: none yet.
        self.seen_bits = None
        # The plan asked for and not yet taken: (its ticket on the plan worker, or the Route
        # itself when worked out at once; the time it is taken at), or None.
        self.pending = None
        # The body twist of the last tick (what the robot is taken to go on doing until a plan
        # asked for lands).
        self.twist = np.zeros(3)

    # Drake deep-copies the diagram's abstract state twice at each unrestricted update, four
    # times a control period: a copy shares this memory's arrays, which are never written in
    # place (every change binds a new array, made read-only so that a write in place fails),
    # and has its own blacklist (which binds a new array of cells for each cell added).
    def __deepcopy__(self, memo):
        twin = shallow_copy(self)
        twin.blacklist = copy.copy(self.blacklist)
        return twin

    def step(self, grid, pose, t: float, s: ExploreSettings):
        """One control tick: (body twist, finished)."""
        twist, finished = self._step(grid, np.asarray(pose, dtype=float), t, s)
        self.twist = twist
        return twist, finished

    def _step(self, grid, pose, t: float, s: ExploreSettings):
        # A plan asked for now is taken plan_latency_s later: it is planned from where the
        # robot will be then (its last command held), at the time the robot would have
        # re-planned with no latency (every replan period, or when the goal comes into view).
        ahead = compose(pose, self.twist * s.plan_latency_s) if s.plan_latency_s > 0 else pose
        if self.pending is None and (self.goal_cell is None
                                     or t + s.plan_latency_s - self.planned_at >= s.replan_period_s
                                     or self._goal_in_view(grid, ahead, s)):
            self._plan(grid, ahead, t, s)
        if self.pending is not None and t >= self.pending[1] - _TICK_ROUNDING_S:
            if not self._take(t, s):
                return np.zeros(3), True
        if self.goal_cell is None:  # the first plan, or the next after a goal reached or given up, is on its way
            return np.zeros(3), False
        if self.escape_xy is not None:
            # Too near a wall to turn on the spot (the chassis' corners sweep
            # youbot_model.CHASSIS_RADIUS_M): slide straight out first, without turning.
            if np.linalg.norm(self.escape_xy - np.asarray(pose[:2])) > 0.05:
                return hold(np.asarray(pose, dtype=float), self.escape_xy, float(pose[2]), ESCAPE), False
            self.escape_xy = None
        twist, arrived = follow(self.waypoints, pose, s.follower)
        distance = float(np.linalg.norm(self.goal_xy - np.asarray(pose[:2])))
        if distance < self.best_distance - s.stuck_progress_m:
            self.best_distance, self.progress_at = distance, t
        elif t - self.progress_at > s.stuck_time_s:
            self.blacklist.add(self.goal_cell)
            self.goal_cell = None
            self.dropped = self.dropped[:0]  # the next goal starts afresh
        if arrived:
            self.goal_cell = None
        return twist, False

    def _goal_in_view(self, grid, pose, s: ExploreSettings) -> bool:
        """The goal is in view, well inside (the margins)."""
        sensor = sensor_pose(pose)
        range_m = s.in_view_range_m - s.retarget_margin_m
        if np.linalg.norm(self.goal_xy - sensor[:2]) > range_m:  # the cheap test first
            return False
        return bool(self._in_view(grid, pose, np.array([self.goal_cell]), range_m,
                                  s.in_view_half_fov_rad - s.retarget_margin_rad)[0])

    def _in_view(self, grid, pose, cells, range_m: float, half_fov_rad: float) -> np.ndarray:
        sensor = sensor_pose(pose)
        return in_view(cells, grid.free(), grid.world_to_cell(sensor[:2]), float(sensor[2]),
                       range_m / grid.resolution_m, half_fov_rad)

    def seen(self, shape) -> np.ndarray:
        """Bool grid of the frontier cells that were in view and stayed frontier cells."""
        if self.seen_bits is None:
            return np.zeros(shape, dtype=bool)
        return unpacked(self.seen_bits, shape)

    def _plan(self, grid, pose, t: float, s: ExploreSettings) -> None:
        """Asks for the next goal from `pose` (where the robot will be when it lands): worked out
        now, or on the plan worker to be taken at t + plan_latency_s (`_take`)."""
        # The map holds this tick's scan already: a frontier cell in view now is one the lidar
        # has looked at and not seen past. (From where the robot will be when the plan lands:
        # one it will have looked at by then, well inside the lidar's 5 m and 120 deg.)
        seen = self.seen(grid.shape)
        frontier = frontier_mask(grid) & ~seen
        cells = np.argwhere(frontier)
        looked_at = cells[self._in_view(grid, pose, cells, s.in_view_range_m, s.in_view_half_fov_rad)]
        if len(looked_at):
            seen[looked_at[:, 0], looked_at[:, 1]] = True
            frontier[looked_at[:, 0], looked_at[:, 1]] = False
            self.seen_bits = frozen(np.packbits(seen))
        self.planned_at = t + s.plan_latency_s  # the time the plan is for
        self.plans += 1
        if s.plan_latency_s > 0:
            ticket = plan_worker.shared().submit(_route_job, grid.classes(), pose, s, self.blacklist,
                                                 np.packbits(frontier), self.goal_cell)
            self.pending = (ticket, t + s.plan_latency_s)
        else:
            self.pending = (route_to_next_goal(grid, pose, s, self.blacklist, frontier, self.goal_cell), t)

    def _take(self, t: float, s: ExploreSettings) -> bool:
        """The plan asked for, once its time has come: False if there is no goal left."""
        result, _ = self.pending
        self.pending = None
        route = plan_worker.shared().result(result) if s.plan_latency_s > 0 else result
        pursuing = self.goal_cell is not None  # not reached, nor given up
        if route is None:
            self.goal_cell = None
            return False
        self.escape_xy = None if route.escape_xy is None else frozen(route.escape_xy)
        if self.goal_xy is None or np.linalg.norm(route.goal_xy - self.goal_xy) > s.goal_switch_m:
            self._switch(route.goal_xy, pursuing, t, s)
        self.goal_cell, self.goal_xy, self.waypoints = route.goal_cell, frozen(route.goal_xy), frozen(route.waypoints)
        return True

    def _switch(self, xy, dropping: bool, t: float, s: ExploreSettings) -> None:
        """The stuck timer for a new goal at xy: restarted, unless xy is a goal dropped for
        another within the flip window (`dropping`: the goal driven to is dropped now, not
        reached or given up)."""
        dropped = self.dropped[t - self.dropped[:, 3] <= s.flip_window_s]
        if dropping:
            dropped = np.vstack([dropped, [*self.goal_xy, self.best_distance, t]])
        self.dropped = frozen(dropped)
        back = np.hypot(dropped[:, 0] - xy[0], dropped[:, 1] - xy[1]) <= s.goal_switch_m
        if back.any():
            self.best_distance = float(dropped[back, 2].min())
        else:
            self.best_distance, self.progress_at = np.inf, t
