"""Driving to a pose: a route on the costmap to a staging point, a turn, a straight docking move.

The poses manipulation needs (the base beside a table, within the arm's reach of an object)
lie closer to the table than the planner's clearance (the costmap keeps the base centre
grid_planner.PLANNING_RADIUS_M from anything seen). So the route ends at a staging point further out, where the base
has room to turn; it turns to the goal's yaw there, then docks: a slow straight move (the base
is holonomic) that the caller has checked beforehand (mission/base_poses.py).
"""

import dataclasses as dc
import math

import numpy as np

from youbot_drake.planar import rotate, wrap_angle
from youbot_drake.autonomy.planning.follower import AT_RIM_CAP, FollowerSettings, follow, remaining_m
from youbot_drake.autonomy.planning.grid_planner import PLANNING_RADIUS_M, cost_to_go, nearest_passable
from youbot_drake.autonomy.planning.smoothing import roomy_cells, smooth_path, waypoints_to_world
from youbot_drake.autonomy.values import shallow_copy


@dc.dataclass(frozen=True)
class GoToSettings:
    follower: FollowerSettings = AT_RIM_CAP
    # The route's clearance (m), as exploration's, and the smoothed route's extra margin.
    robot_radius_m: float = PLANNING_RADIUS_M
    smoothing_margin_m: float = 0.1
    # A staging point off the passable floor is replaced by the nearest passable cell this near.
    staging_search_m: float = 0.4
    replan_period_s: float = 2.0
    # On the route's last metre (m of route left, not of straight line: near a wall the way
    # round a table to a point 0.9 m off is 5 m long) the base turns to the goal's yaw as it
    # drives on: the route keeps it clear of the disc it sweeps as it turns, and it has no
    # turn left to make on the spot.
    turn_on_the_way_m: float = 1.0
    # A docking line is 0.6 m long at most (mission/base_poses.docking): farther than this
    # from the point to back out to, the base is not docked there (the drive there failed)
    # and routes from where it stands.
    max_undock_m: float = 0.7
    # Turning on the spot and docking: proportional gains (1/s), speed caps, tolerances. At
    # 3/s the last 7 cm of a dock take 0.7 s to come within the tolerance (at 1.5/s the last
    # 13 cm took 1.9 s); the deceleration asked is at most 3/s x 0.2 m/s, the wheels' 0.6 m/s^2.
    gain_per_s: float = 3.0
    dock_speed_m_s: float = 0.2
    max_yaw_rate_rad_s: float = 0.5
    turn_tolerance_rad: float = math.radians(3.0)
    position_tolerance_m: float = 0.008
    yaw_tolerance_rad: float = math.radians(1.0)
    # Give up a goal that is not reached in this long (s): across the course's house takes
    # about 35 s, house_diagonal's 40 s.
    timeout_s: float = 90.0


class GoTo:
    """Drives to `goal` (x, y, yaw) through `staging_xy` (default: the goal itself). `step` gives
    the body twist and a status: None while driving, "arrived" or "unreachable".

    From a docked pose (beside a table, too near it to turn) it first backs straight out to
    `undock_xy` without turning: the docking move in reverse."""

    def __init__(self, goal, staging_xy=None, undock_xy=None):
        self.goal = np.asarray(goal, dtype=float)
        self.staging_xy = self.goal[:2].copy() if staging_xy is None else np.asarray(staging_xy, dtype=float)
        self.undock_xy = None if undock_xy is None else np.asarray(undock_xy, dtype=float)
        self.undock_yaw = None
        self.stage = "route" if undock_xy is None else "undock"
        self.waypoints = None
        self.planned_at = -math.inf
        self.started_at = None

    # Drake deep-copies the diagram's abstract state several times a control period: a copy
    # shares the arrays, which are never written in place (a new route binds a new array).
    def __deepcopy__(self, memo):
        return shallow_copy(self)

    def step(self, grid, pose, t: float, s: GoToSettings = GoToSettings()):
        pose = np.asarray(pose, dtype=float)
        if self.started_at is None:
            self.started_at = t
        if t - self.started_at > s.timeout_s:
            return np.zeros(3), "unreachable"
        if self.stage == "undock":
            away = np.linalg.norm(self.undock_xy - pose[:2])
            if self.undock_yaw is None:
                self.undock_yaw = float(pose[2])
                if away > s.max_undock_m:
                    away = 0.0  # not docked there: nothing to back out of
            if away > s.follower.goal_tolerance_m / 2:
                return hold(pose, self.undock_xy, self.undock_yaw, s), None
            self.stage = "route"
        if self.stage == "route":
            if np.linalg.norm(self.staging_xy - pose[:2]) < s.follower.goal_tolerance_m:
                self.stage = "turn"
            else:
                if self.waypoints is None or t - self.planned_at >= s.replan_period_s:
                    self.planned_at = t
                    self.waypoints = route(grid, pose[:2], self.staging_xy, s)
                    if self.waypoints is None:
                        return np.zeros(3), "unreachable"
                near = remaining_m(self.waypoints, pose[:2]) < s.turn_on_the_way_m
                twist, arrived = follow(self.waypoints, pose, s.follower, self.goal[2] if near else None)
                if not arrived:
                    return twist, None
                self.stage = "turn"
        if self.stage == "turn":
            twist = hold(pose, self.staging_xy, self.goal[2], s)
            if abs(wrap_angle(self.goal[2] - pose[2])) > s.turn_tolerance_rad:
                return twist, None
            self.stage = "dock"
        twist = hold(pose, self.goal[:2], self.goal[2], s)
        close = np.linalg.norm(self.goal[:2] - pose[:2]) < s.position_tolerance_m
        if close and abs(wrap_angle(self.goal[2] - pose[2])) < s.yaw_tolerance_rad:
            return np.zeros(3), "arrived"
        return twist, None


def hold(pose, xy, yaw: float, s: GoToSettings) -> np.ndarray:
    """The body twist that moves the base straight towards (xy, yaw), capped."""
    error = np.asarray(xy, dtype=float) - pose[:2]
    velocity = s.gain_per_s * error
    speed = np.linalg.norm(velocity)
    if speed > s.dock_speed_m_s:
        velocity *= s.dock_speed_m_s / speed
    yaw_rate = float(np.clip(s.gain_per_s * 2.0 * wrap_angle(yaw - pose[2]), -s.max_yaw_rate_rad_s, s.max_yaw_rate_rad_s))
    return np.array([*rotate(velocity, -pose[2]), yaw_rate])


def route(grid, start_xy, goal_xy, s: GoToSettings):
    """Smoothed waypoints (world, m) from start to goal over the passable floor, or None."""
    costmap = grid.costmap(s.robot_radius_m)
    plan = cost_to_go(costmap, grid.world_to_cell(start_xy), grid.resolution_m)
    goal = grid.world_to_cell(goal_xy)
    reachable = plan.reachable(goal)
    if not reachable:
        goal = nearest_passable(np.isfinite(plan.costs), goal, s.staging_search_m / grid.resolution_m)
        if goal is None:
            return None
    cells = smooth_path(plan.path_to(goal), roomy_cells(costmap, s.smoothing_margin_m))
    waypoints = waypoints_to_world(cells, grid)
    waypoints[0] = start_xy
    if reachable:
        waypoints[-1] = goal_xy
    return waypoints
