"""Where the base stands on the map for the manipulation phases: view points around a table,
docked poses beside it (within the arm's reach of an object or of a place spot), the straight
docking move's staging point, and the chassis' clearance from everything mapped.

The planner's costmap keeps the base's centre PLANNING_RADIUS_M from anything mapped; a docked
pose is nearer the table than that, so it is checked with the chassis rectangle itself
(`footprint_clearance_m`) and reached by a straight move from a staging point on passable floor
(planning/goto.py).
"""

import math

import numpy as np

from youbot_drake.autonomy.manipulation import base_placement
from youbot_drake.autonomy.planning.grid_planner import PLANNING_RADIUS_M, cost_to_go
from youbot_drake.planar import rotate, to_local, wrap_angle
from youbot_drake.youbot_model import CHASSIS_HALF_LENGTH_M, CHASSIS_HALF_WIDTH_M


def passable_floor(grid) -> np.ndarray:
    """Bool per cell: the planner's costmap lets the base's centre be there."""
    return np.isfinite(grid.costmap(PLANNING_RADIUS_M))


def costs_from(grid, pose) -> np.ndarray:
    """The planner's cost to go from the base's cell to every cell (np.inf: unreachable)."""
    return cost_to_go(grid.costmap(PLANNING_RADIUS_M), grid.world_to_cell(pose[:2]), grid.resolution_m).costs


def footprint_clearance_m(grid, pose, max_m: float = 0.5) -> float:
    """The smallest distance (m) from the chassis rectangle at pose to an occupied cell of the
    map (up to max_m; negative inside)."""
    occupied = grid.cell_to_world(np.argwhere(grid.occupied()))
    if len(occupied) == 0:
        return max_m
    near = np.abs(occupied - np.asarray(pose[:2], dtype=float)).max(axis=1) < max_m + CHASSIS_HALF_LENGTH_M
    local = to_local(pose, occupied[near])
    if len(local) == 0:
        return max_m
    outside = np.abs(local) - (CHASSIS_HALF_LENGTH_M, CHASSIS_HALF_WIDTH_M)
    distance = np.linalg.norm(np.maximum(outside, 0.0), axis=1) + np.minimum(outside.max(axis=1), 0.0)
    return float(min(distance.min() - grid.resolution_m / 2, max_m))


def around(table_xy, distance_m: float, count: int = 24) -> np.ndarray:
    """Points evenly around a table's centre, `distance_m` from it."""
    a = np.linspace(-math.pi, math.pi, count, endpoint=False)
    return np.asarray(table_xy) + distance_m * np.stack([np.cos(a), np.sin(a)], axis=1)


def cheapest(grid, costs, points):
    """The point of the cheapest reachable cell and its cost, or (None, inf)."""
    cells = grid.world_to_cell(points)
    inside = grid.contains(cells)
    cost = np.full(len(points), math.inf)
    cost[inside] = costs[cells[inside, 0], cells[inside, 1]]
    best = int(np.argmin(cost))
    return (points[best], float(cost[best])) if np.isfinite(cost[best]) else (None, math.inf)


def facing(p, table_xy) -> np.ndarray:
    """The pose at point p facing the table's centre."""
    return np.array([p[0], p[1], math.atan2(table_xy[1] - p[1], table_xy[0] - p[0])])


def model_view_poses(grid, pose, table_xy, view_distance_m: float, views: int) -> list:
    """View poses at the other sides of a table (`views` evenly around it, counting the one
    where the robot is), those on reachable floor."""
    costs = costs_from(grid, pose)
    a0 = math.atan2(pose[1] - table_xy[1], pose[0] - table_xy[0])
    poses = []
    for k in range(1, views):
        for da in (0.0, 0.3, -0.3, 0.6, -0.6):  # the side itself, or as near it as is reachable
            a = a0 + 2 * math.pi * k / views + da
            p = np.asarray(table_xy) + view_distance_m * np.array([math.cos(a), math.sin(a)])
            if cheapest(grid, costs, p[None])[0] is not None:
                poses.append(facing(p, table_xy))
                break
    return poses


def docking(grid, passable, base, table_xy, staging_m: float, min_clearance_m: float):
    """Where the base turns before it docks at `base` (x, y, yaw) beside a table: a point on
    passable floor (the route can end there and the base can turn there), `staging_m` or a
    little more out, from which the straight docking move keeps the chassis, at the docked
    yaw, `min_clearance_m` from everything mapped. Straight out from the table first; beside a
    wall, out at a slant or along the table's side (a sideways or a forward docking move).
    None if none is clear."""
    out = np.asarray(base[:2]) - np.asarray(table_xy)
    out /= np.linalg.norm(out)
    for turn in np.radians([0, 45, -45, 90, -90]):
        direction = rotate(out, turn)
        for distance in (staging_m, staging_m + 0.1, staging_m + 0.2, staging_m + 0.3):
            staging = np.asarray(base[:2]) + distance * direction
            cell = grid.world_to_cell(staging)
            if not (grid.contains(cell) and passable[tuple(cell)]):
                continue
            line = [np.array([*(base[:2] + k / 4 * (staging - base[:2])), base[2]]) for k in range(5)]
            if min(footprint_clearance_m(grid, p) for p in line) >= min_clearance_m:
                return staging
    return None


def docked_pose(grid, passable, table_xy, object_xy, approach_yaws, staging_m: float, min_clearance_m: float):
    """A base pose (x, y, yaw) beside the table from which the arm reaches object_xy sideways
    along one of `approach_yaws` (tried in order, left side then right), and its staging
    point (see `docking`); None if none is clear."""
    for yaw in approach_yaws:
        for side in ("left", "right"):
            try:
                base = base_placement.base_pose_beside(table_xy, object_xy, yaw, side=side)
            except ValueError:
                continue
            pose = base.as_array()
            staging = docking(grid, passable, pose, table_xy, staging_m, min_clearance_m)
            if staging is not None:
                return pose, staging
    return None


def grasp_approaches(obj, table_xy) -> list[float]:
    """Approach yaws for an object, the best first: a box along one of its face normals (the
    nearest to the table's centre first), a cylinder towards the table's centre or up to 40
    deg either side of it (a wall may stand behind the straight way)."""
    first = base_placement.approach_yaw(obj.center_xyz[:2], obj.shape, obj.yaw_rad, table_xy)
    if obj.shape == "box":
        return sorted((first + k * math.pi / 2 for k in range(4)),
                      key=lambda a: abs(wrap_angle(a - base_placement.approach_yaw(obj.center_xyz[:2], "cylinder", None,
                                                                             table_xy))))[:3]
    return [first + math.radians(d) for d in (0, 20, -20, 40, -40)]


def place_plan(grid, passable, table_xy, count: int, place_radius_m: float, staging_m: float,
               min_clearance_m: float) -> list:
    """(spot, approach yaw, base pose, staging) for up to `count` objects on the target table:
    spots spread evenly round it, `place_radius_m` from its centre (base_placement.place_spots), the
    pattern turned so that as many as can be have a clear docked pose (walls may stand near a
    side of the table)."""
    best = []
    for k in range(12):
        plan = []
        for spot in base_placement.place_spots(table_xy, count, place_radius_m, first_bearing_rad=2 * math.pi * k / (12 * count)):
            yaw = math.atan2(table_xy[1] - spot[1], table_xy[0] - spot[0])
            docked = docked_pose(grid, passable, table_xy, spot, [yaw], staging_m, min_clearance_m)
            if docked is not None:
                plan.append((np.asarray(spot, dtype=float), yaw, *docked))
        if len(plan) > len(best):
            best = plan
        if len(best) == count:
            break
    return best
