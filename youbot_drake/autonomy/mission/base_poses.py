"""Where the base stands on the map for the manipulation phases: view points around a table,
docked poses beside it (within the arm's reach of an object or of a place spot), the straight
docking move's staging point, and the chassis' clearance from everything mapped.

The planner's costmap keeps the base's centre PLANNING_RADIUS_M from anything mapped; a docked
pose is nearer the table than that, so it is checked with the chassis rectangle itself
(`footprint_clearance_m`) and reached by a straight move from a staging point on passable floor
(planning/goto.py).
"""

import dataclasses as dc
import math

import numpy as np

from youbot_drake.autonomy.manipulation import base_placement
from youbot_drake.autonomy.perception.tables import TABLE_DIAMETER_M
from youbot_drake.autonomy.planning.grid_planner import PLANNING_RADIUS_M, cost_to_go
from youbot_drake.planar import rotate, to_local, wrap_angle
from youbot_drake.youbot_model import CHASSIS_HALF_LENGTH_M, CHASSIS_HALF_WIDTH_M


def passable_floor(grid) -> np.ndarray:
    """Bool per cell: the planner's costmap lets the base's centre be there."""
    return np.isfinite(grid.costmap(PLANNING_RADIUS_M))


def costs_from(grid, pose) -> np.ndarray:
    """The planner's cost to go from the base's cell to every cell (np.inf: unreachable)."""
    return cost_to_go(grid.costmap(PLANNING_RADIUS_M), grid.world_to_cell(pose[:2]), grid.resolution_m).costs


def chassis_distance_m(pose, points_xy, max_m: float = 0.5) -> float:
    """The smallest distance (m) from the chassis rectangle at pose to the points (world xy;
    up to max_m, negative inside)."""
    offsets = np.asarray(points_xy, dtype=float).reshape(-1, 2) - np.asarray(pose[:2], dtype=float)
    offsets = offsets[np.abs(offsets).max(axis=1) < max_m + CHASSIS_HALF_LENGTH_M]
    if len(offsets) == 0:
        return max_m
    c, s = math.cos(pose[2]), math.sin(pose[2])
    local = offsets @ np.array([[c, -s], [s, c]])  # into the base frame (planar.to_local, inlined: a hot loop)
    outside = np.abs(local) - (CHASSIS_HALF_LENGTH_M, CHASSIS_HALF_WIDTH_M)
    distance = np.linalg.norm(np.maximum(outside, 0.0), axis=1) + np.minimum(outside.max(axis=1), 0.0)
    return float(min(distance.min(), max_m))


def footprint_clearance_m(grid, pose, max_m: float = 0.5) -> float:
    """The smallest distance (m) from the chassis rectangle at pose to an occupied cell of the
    map (up to max_m; negative inside)."""
    occupied = grid.cell_to_world(np.argwhere(grid.occupied()))
    if len(occupied) == 0:
        return max_m
    return min(chassis_distance_m(pose, occupied, max_m + grid.resolution_m / 2) - grid.resolution_m / 2, max_m)


@dc.dataclass(frozen=True)
class Surroundings:
    """What the chassis must keep clear of beside one round table: the map's occupied cells
    near it but the table's own rim (`points_xy`, world, m; each a cell `cell_m` wide), and the
    table as the disc it is (`table_xy`, `table_radius_m`). Why the disc: the lidar's hits on
    the rim fill cells up to a cell and a half outside it, which would keep the base further
    off the table than the arm reaches a spot 0.2 m inside it."""

    points_xy: np.ndarray
    cell_m: float
    table_xy: np.ndarray
    table_radius_m: float = TABLE_DIAMETER_M / 2

    @classmethod
    def beside(cls, grid, table_xy, table_radius_m: float = TABLE_DIAMETER_M / 2, within_m: float = 2.0):
        """The map's cells within `within_m` of the table's centre, those of its rim (up to
        1.5 cells outside it) left out."""
        table_xy = np.asarray(table_xy, dtype=float)[:2]
        occupied = grid.cell_to_world(np.argwhere(grid.occupied())).reshape(-1, 2)
        d = np.linalg.norm(occupied - table_xy, axis=1)
        keep = (d < within_m) & (d > table_radius_m + 1.5 * grid.resolution_m)
        return cls(occupied[keep], grid.resolution_m, table_xy, table_radius_m)

    def clearance_m(self, pose, max_m: float = 0.5) -> float:
        """The chassis' smallest gap (m) at pose to the mapped cells and to the table."""
        cells = chassis_distance_m(pose, self.points_xy, max_m + self.cell_m / 2) - self.cell_m / 2
        table = chassis_distance_m(pose, self.table_xy, max_m + self.table_radius_m) - self.table_radius_m
        return float(min(cells, table, max_m))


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


def model_view_poses(grid, pose, table_xy, view_distance_m: float, views: int, here: bool = False) -> list:
    """View poses at the other sides of a table (`views` evenly around it, counting the one
    where the robot is; with `here`, that one first too), those on reachable floor."""
    costs = costs_from(grid, pose)
    a0 = math.atan2(pose[1] - table_xy[1], pose[0] - table_xy[0])
    poses = []
    for k in range(0 if here else 1, views):
        for da in (0.0, 0.3, -0.3, 0.6, -0.6):  # the side itself, or as near it as is reachable
            a = a0 + 2 * math.pi * k / views + da
            p = np.asarray(table_xy) + view_distance_m * np.array([math.cos(a), math.sin(a)])
            if cheapest(grid, costs, p[None])[0] is not None:
                poses.append(facing(p, table_xy))
                break
    return poses


def docking(grid, passable, base, table_xy, staging_m: float, min_clearance_m: float, surroundings=None):
    """Where the base turns before it docks at `base` (x, y, yaw) beside a table: a point on
    passable floor (the route can end there and the base can turn there), `staging_m` or a
    little more out, from which the straight docking move keeps the chassis, at the docked
    yaw, `min_clearance_m` from everything mapped. Straight out from the table first; beside a
    wall, out at a slant or along the table's side (a sideways or a forward docking move).
    The clearance is `surroundings.clearance_m` if given (a Surroundings), else
    `footprint_clearance_m` on the map. None if none is clear."""
    clearance = (lambda p: footprint_clearance_m(grid, p)) if surroundings is None else surroundings.clearance_m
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
            if min(clearance(p) for p in line) >= min_clearance_m:
                return staging
    return None


def docked_pose(grid, passable, table_xy, object_xy, approach_yaws, staging_m: float, min_clearance_m: float,
                reach_m: float = base_placement.SIDE_REACH_M, surroundings=None):
    """A base pose (x, y, yaw) beside the table from which the arm reaches object_xy sideways
    along one of `approach_yaws` (tried in order, left side then right), its J0 axis `reach_m`
    from it, and its staging point (see `docking`, its clearance `surroundings`'s if given);
    None if none is clear."""
    for yaw in approach_yaws:
        for side in ("left", "right"):
            try:
                base = base_placement.base_pose_beside(table_xy, object_xy, yaw, reach_m=reach_m, side=side)
            except ValueError:
                continue
            pose = base.as_array()
            staging = docking(grid, passable, pose, table_xy, staging_m, min_clearance_m, surroundings)
            if staging is not None:
                return pose, staging
    return None


def docked_reaching_back(grid, passable, table_xy, object_xy, approach_yaw: float, staging_m: float,
                         min_clearance_m: float, reach_m: float, surroundings=None):
    """A base pose (x, y, yaw) beside the table from which the arm reaches object_xy back over
    the chassis' rear along `approach_yaw`, its J0 axis `reach_m` from it
    (base_placement.base_pose_reaching_back), and its staging point (see `docking`: its
    docking line, the pose included, keeps the chassis `min_clearance_m` from the table as the
    disc it is and from the map's other cells, `surroundings` or `Surroundings.beside`: the
    rim's cells would take up the few cm this pose leaves); None if none is clear."""
    try:
        base = base_placement.base_pose_reaching_back(table_xy, object_xy, approach_yaw, reach_m,
                                                      table_radius_m=TABLE_DIAMETER_M / 2,
                                                      min_clearance_m=min_clearance_m)
    except ValueError:
        return None
    pose = base.as_array()
    staging = docking(grid, passable, pose, table_xy, staging_m, min_clearance_m,
                      surroundings or Surroundings.beside(grid, table_xy))
    return None if staging is None else (pose, staging)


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
