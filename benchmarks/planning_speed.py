"""Speed of the exploration cores on a house-sized grid (16 m at 0.05 m: 320 x 320 cells).

    python -m benchmarks.planning_speed [--repeats 30] [--size-m 16] [--out out/bench]

The house is drawn here (a 15 x 15 m house like the course's: rooms, doorways, a snake of
corridors, three 0.4 m-radius tables); scans are ray-cast against it with the course's lidar
(512 rays over 240 deg from two pinhole strips, 5 m) along a drive through the house. Measured,
as medians over the scans or over repeats:
- a scan update (OccupancyGrid.update_scan);
- a costmap (OccupancyGrid.costmap);
- a planning query: cost_to_go (one Dijkstra over the grid) + frontier mask, regions and choice;
- next_goal (costmap + planning query + the path) and smoothing that path;
on the map half-way through the drive (frontiers left) and at its end (the whole house known:
the Dijkstra's worst case). The control tick's budget is 50 ms. --size-m 30 measures the grid a
robot without a position needs (centred on its start, twice the house).
"""

import argparse
import math
import statistics
import time

import numpy as np
from scipy import ndimage

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.planning.frontiers import frontier_mask, frontier_regions
from youbot_drake.autonomy.planning.grid_planner import ExplorationSettings, choose_goal, cost_to_go, next_goal
from youbot_drake.autonomy.planning.smoothing import smooth_path

from benchmarks.report import write_report

# Walls: centre (x, y), length along the wall, vertical or not; 0.1 m thick.
WALLS = [
    ((0.0, 7.45), 15.0, False), ((0.0, -7.45), 15.0, False), ((7.45, 0.0), 15.0, True), ((-7.45, 0.0), 15.0, True),
    ((-5.5, -3.5), 4.0, False), ((-0.5, -3.5), 2.0, False), ((5.0, -3.5), 5.0, False),
    ((2.0, 0.5), 7.0, False), ((4.0, 3.5), 7.0, False), ((-1.5, 1.0), 9.0, True),
]
TABLES = [(-3.0, -6.0), (-1.0, -6.0), (-4.5, 2.0)]
TABLE_RADIUS_M = 0.4
# A drive through every room: south room, east snake, north corridor, west room.
ROUTE = [(-2.1, -5.0), (-5.5, -5.0), (4.5, -5.0), (1.5, -4.5), (1.5, -2.5), (6.5, -1.5), (6.5, 2.0),
         (-0.5, 2.0), (-0.5, 5.0), (6.0, 5.0), (5.0, 6.5), (-4.5, 6.5), (-3.0, 4.0), (-3.0, 0.0),
         (-6.0, -1.0), (-2.5, -2.5), (-2.0, -6.9)]
STEP_M = 0.25
RANGE_M = 5.0


def house_map(grid: OccupancyGrid) -> np.ndarray:
    """True where the drawn house stands on a cell's centre."""
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))
    x, y = xy[..., 0], xy[..., 1]
    occupied = np.zeros(grid.shape, bool)
    for (cx, cy), length, vertical in WALLS:
        half_x, half_y = (0.05, length / 2) if vertical else (length / 2, 0.05)
        occupied |= (np.abs(x - cx) <= half_x) & (np.abs(y - cy) <= half_y)
    for tx, ty in TABLES:
        occupied |= np.hypot(x - tx, y - ty) <= TABLE_RADIUS_M
    return occupied


def lidar_angles() -> np.ndarray:
    focal = 128 / math.tan(math.radians(60))
    x_over_z = (np.arange(256) + 0.5 - 128) / focal
    return np.sort(np.concatenate([math.radians(y) - np.arctan(x_over_z) for y in (60.0, -60.0)]))


def cast(truth: np.ndarray, grid: OccupancyGrid, pose, angles):
    """Ranges and hits of a scan against the true map (1 cm steps; input only, not timed)."""
    t = np.arange(1, int(RANGE_M / 0.01) + 1) * 0.01
    heading = pose[2] + angles
    points = np.asarray(pose[:2])[None, None] + t[None, :, None] * np.stack([np.cos(heading), np.sin(heading)], -1)[:, None]
    cells = grid.world_to_cell(points)
    inside = grid.contains(cells)
    blocked = np.zeros(inside.shape, bool)
    blocked[inside] = truth[cells[..., 0][inside], cells[..., 1][inside]]
    first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), -1)
    hit = first >= 0
    return np.where(hit, t[first], RANGE_M), hit


def route_poses():
    poses = []
    for (x0, y0), (x1, y1) in zip(ROUTE[:-1], ROUTE[1:]):
        n = max(int(math.hypot(x1 - x0, y1 - y0) / STEP_M), 1)
        yaw = math.atan2(y1 - y0, x1 - x0)
        poses += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n, yaw) for k in range(n)]
    return poses


def timed(fn, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3, result


def planning_figures(grid: OccupancyGrid, robot_xy, settings: ExplorationSettings, repeats: int) -> dict:
    costmap_ms, costmap = timed(lambda: grid.costmap(settings.robot_radius_m), repeats)
    start = grid.world_to_cell(robot_xy)
    dijkstra_ms, plan = timed(lambda: cost_to_go(costmap, start, grid.resolution_m), repeats)

    def choose():
        regions = frontier_regions(frontier_mask(grid), settings.min_frontier_cells)
        return regions, choose_goal(regions, plan.costs, grid.occupied(), start, 0.0, grid.resolution_m, None, settings)

    choice_ms, (regions, _) = timed(choose, repeats)
    query_ms, _ = timed(lambda: (cost_to_go(costmap, start, grid.resolution_m), choose()), repeats)
    goal_ms, goal = timed(lambda: next_goal(grid, robot_xy, settings), repeats)
    out = {
        "known_free_cells": int(grid.free().sum()),
        "reachable_cells": int(np.isfinite(plan.costs).sum()),
        "frontier_regions": len(regions),
        "costmap_ms": costmap_ms,
        "cost_to_go_ms": dijkstra_ms,
        "frontiers_and_choice_ms": choice_ms,
        "planning_query_ms": query_ms,
        "next_goal_ms": goal_ms,
    }
    if goal is not None:
        passable = np.isfinite(goal.costmap)
        out["smoothing_ms"], waypoints = timed(lambda: smooth_path(goal.path, passable), repeats)
        out["goal_path_cells"], out["goal_waypoints"] = len(goal.path), len(waypoints)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--size-m", type=float, default=16.0, help="the grid's side (m), centred on the house")
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)

    grid = OccupancyGrid(GridSettings(resolution_m=0.05, size_m=args.size_m), (0.0, 0.0))
    truth = house_map(grid)
    angles = lidar_angles()
    poses = route_poses()
    clearance = ndimage.distance_transform_edt(~truth, sampling=grid.resolution_m)
    on_route = grid.world_to_cell(np.array(poses)[:, :2])
    assert clearance[on_route[:, 0], on_route[:, 1]].min() >= 0.3, "the drive must keep off walls and tables"
    # The lidar 0.23 m ahead of the base centre.
    sensors = [(x + 0.23 * math.cos(yaw), y + 0.23 * math.sin(yaw), yaw) for x, y, yaw in poses]
    scans = [cast(truth, grid, sensor, angles) for sensor in sensors]
    settings = ExplorationSettings()

    scan_times, results = [], {}
    for k, (pose, sensor, (ranges, hit)) in enumerate(zip(poses, sensors, scans)):
        start = time.perf_counter()
        grid.update_scan(sensor, angles, ranges, hit, RANGE_M)
        scan_times.append(time.perf_counter() - start)
        grid.clear_disc(pose[:2], 0.3)
        if k == len(poses) // 2:
            results["half-way through the drive"] = planning_figures(grid, pose[:2], settings, args.repeats)
    results["the whole house known"] = planning_figures(grid, poses[-1][:2], settings, args.repeats)

    report = {
        "grid": {"size_m": args.size_m, "resolution_m": 0.05, "cells": list(grid.shape)},
        "scan": {"rays": int(angles.size), "range_m": RANGE_M, "scans": len(poses),
                 "hits_per_scan": float(np.mean([h.sum() for _, h in scans]))},
        "scan_update_ms": {"median": statistics.median(scan_times) * 1e3,
                           "p90": float(np.percentile(scan_times, 90) * 1e3)},
        "planning": results,
    }
    print(f"grid {grid.shape[0]} x {grid.shape[1]} ({args.size_m:g} m at 0.05 m); {len(poses)} scans of "
          f"{angles.size} rays along a drive through the house")
    print(f"  scan update: median {report['scan_update_ms']['median']:.2f} ms (p90 {report['scan_update_ms']['p90']:.2f} ms)")
    for label, r in results.items():
        print(f"  {label} ({r['known_free_cells']} free cells, {r['reachable_cells']} reachable, "
              f"{r['frontier_regions']} frontier regions), medians:")
        for key in ("costmap_ms", "cost_to_go_ms", "frontiers_and_choice_ms", "planning_query_ms", "next_goal_ms",
                    "smoothing_ms"):
            if key in r:
                print(f"    {key[:-3]:24s} {r[key]:7.2f} ms")
    write_report(args.out, "planning_speed" if args.size_m == 16.0 else f"planning_speed_{args.size_m:g}m", report)


if __name__ == "__main__":
    main()
