"""Frontier exploration: drive to the next frontier until no reachable frontier is left.

The planner (planning/planner.py) runs this for an "explore" goal. Every replan period (or
when a goal is reached or given up) it asks the grid planner for the next goal (one Dijkstra
from the robot prices every frontier), smooths the path for the holonomic base and follows it.
A goal the robot makes no progress towards for a while is blacklisted, so a frontier it cannot
reach (behind a gap narrower than the robot, say) does not hold the exploration up. Its memory
is small (cells and waypoints, no search results), so it sits in the planner system's state
cheaply.
"""

import dataclasses as dc

import numpy as np

from youbot_drake.autonomy.planning.follower import FollowerSettings, follow
from youbot_drake.autonomy.planning.goto import GoToSettings, hold
from youbot_drake.autonomy.planning.grid_planner import Blacklist, ExplorationSettings, next_goal
from youbot_drake.autonomy.planning.smoothing import roomy_cells, smooth_path, waypoints_to_world


# Sliding out from too near a wall: slowly, as a docking move.
ESCAPE = GoToSettings()


@dc.dataclass
class ExploreSettings:
    planner: ExplorationSettings = dc.field(default_factory=ExplorationSettings)
    follower: FollowerSettings = dc.field(default_factory=FollowerSettings)
    # Replan this often (s): the map grows as the robot drives, and frontiers close.
    replan_period_s: float = 1.0
    # Smoothed segments keep this much more clearance (m) than the planner's radius where they
    # can: the follower cuts corners a little, and a shortcut hugs the corners it cuts.
    smoothing_margin_m: float = 0.1
    # A goal is given up when the robot has not come this much closer to it ...
    stuck_progress_m: float = 0.15
    # ... for this long (s).
    stuck_time_s: float = 8.0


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
        self.plans = 0
        # Where a start too near a wall escapes to (the plan's entry cell), if it is.
        self.escape_xy = None

    def step(self, grid, pose, t: float, s: ExploreSettings):
        """One control tick: (body twist, finished)."""
        if self.goal_cell is None or t - self.planned_at >= s.replan_period_s:
            if not self._plan(grid, pose, t, s):
                return np.zeros(3), True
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
        if arrived:
            self.goal_cell = None
        return twist, False

    def _plan(self, grid, pose, t: float, s: ExploreSettings) -> bool:
        goal = next_goal(grid, pose[:2], s.planner, self.blacklist)
        self.planned_at = t
        self.plans += 1
        if goal is None:
            self.goal_cell = None
            return False
        p = s.planner
        cells = smooth_path(goal.path, roomy_cells(goal.costmap, s.smoothing_margin_m, p.soft_cost_weight,
                                                   p.soft_cost_decay_m))
        waypoints = waypoints_to_world(cells, grid)
        waypoints[0] = pose[:2]  # start from where the robot is, not its cell's centre
        plan = goal.plan
        self.escape_xy = grid.cell_to_world(plan.entry_cell) if plan.entry_cell != plan.start_cell else None
        if self.goal_xy is None or np.linalg.norm(goal.xy - self.goal_xy) > 0.5:
            self.best_distance, self.progress_at = np.inf, t
        self.goal_cell, self.goal_xy, self.waypoints = goal.cell, goal.xy, waypoints
        return True
