"""The grid planner: costs against a brute-force Dijkstra, paths off inflated obstacles, the
frontier choice, the blacklist and the end of exploration."""

import heapq
import math

import numpy as np
import pytest
from scipy import ndimage

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.planning.frontiers import Frontier, frontier_mask
from youbot_drake.autonomy.planning.grid_planner import (
    Blacklist,
    ExplorationSettings,
    choose_goal,
    cost_to_go,
    is_path_blocked,
    next_goal,
)

RES = 0.05


def dijkstra(cost: np.ndarray, start, step_m: float) -> np.ndarray:
    """Plain 8-connected Dijkstra with MCP_Geometric's edge cost: the mean of the two cells'
    costs times the step length (step_m, or step_m * sqrt 2 diagonally); inf cells never entered."""
    out = np.full(cost.shape, np.inf)
    out[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > out[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < cost.shape[0] and 0 <= cc < cost.shape[1]):
                    continue
                if not np.isfinite(cost[rr, cc]):
                    continue
                nd = d + (cost[r, c] + cost[rr, cc]) / 2 * step_m * math.hypot(dr, dc)
                if nd < out[rr, cc]:
                    out[rr, cc] = nd
                    heapq.heappush(heap, (nd, (rr, cc)))
    return out


def open_grid(size_m=4.0) -> OccupancyGrid:
    grid = OccupancyGrid(GridSettings(resolution_m=RES, size_m=size_m))
    grid.logodds[:] = grid.settings.min_logodds
    return grid


def path_cost(path, cost, step_m):
    a, b = path[:-1], path[1:]
    steps = np.hypot(*(b - a).T) * step_m
    return float(np.sum((cost[a[:, 0], a[:, 1]] + cost[b[:, 0], b[:, 1]]) / 2 * steps))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_costs_match_a_brute_force_dijkstra_and_paths_realise_them(seed):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(1.0, 4.0, size=(23, 27))
    cost[rng.random(cost.shape) < 0.25] = np.inf
    start = (11, 13)
    cost[start] = 1.0
    plan = cost_to_go(cost, start, RES)
    expected = dijkstra(cost, start, RES)
    np.testing.assert_array_equal(np.isinf(plan.costs), np.isinf(expected))
    np.testing.assert_allclose(plan.costs[np.isfinite(expected)], expected[np.isfinite(expected)], rtol=1e-9)
    reachable = np.argwhere(np.isfinite(expected))
    for goal in reachable[rng.choice(len(reachable), 10, replace=False)]:
        path = plan.path_to(goal)
        assert tuple(path[0]) == start and tuple(path[-1]) == tuple(goal)
        assert np.abs(np.diff(path, axis=0)).max() <= 1  # 8-connected
        assert np.isfinite(cost[path[:, 0], path[:, 1]]).all()
        assert path_cost(path, cost, RES) == pytest.approx(plan.costs[tuple(goal)], rel=1e-9)
    unreachable = np.argwhere(np.isinf(expected) & np.isfinite(cost))
    if len(unreachable):
        with pytest.raises(ValueError, match="not reachable"):
            plan.path_to(unreachable[0])


def test_the_path_goes_through_the_doorway_and_keeps_off_the_inflated_walls():
    grid = open_grid()  # [-2, 2]^2
    wall = np.zeros(grid.shape, bool)
    wall[38:42, :] = True  # a wall along y = 0 ...
    wall[38:42, 60:76] = False  # ... with a 0.8 m doorway around x = 1.4
    grid.logodds[wall] = grid.settings.max_logodds
    radius = 0.3
    costmap = grid.costmap(radius)
    start, goal = tuple(grid.world_to_cell((-1.5, -1.5))), tuple(grid.world_to_cell((-1.5, 1.5)))
    path = cost_to_go(costmap, start, RES).path_to(goal)
    clearance = ndimage.distance_transform_edt(~wall, sampling=RES)[path[:, 0], path[:, 1]]
    assert clearance.min() >= radius + RES / 2
    xy = grid.cell_to_world(path)
    crossing = xy[np.argmin(np.abs(xy[:, 1]))]
    assert 1.0 < crossing[0] < 1.8  # through the doorway
    # Where there is room the soft cost keeps the path off the walls: mid-doorway.
    assert abs(crossing[0] - 1.4) < 0.1


def test_a_start_too_near_a_wall_escapes_to_the_nearest_passable_cell():
    grid = open_grid()
    grid.logodds[:, 40:42] = grid.settings.max_logodds  # a wall along x = 0
    costmap = grid.costmap(0.35)
    start = tuple(grid.world_to_cell((-0.25, 0.0)))  # 0.25 m from the wall: impassable
    assert np.isinf(costmap[start])
    plan = cost_to_go(costmap, start, RES, max_escape_m=0.5)
    goal = tuple(grid.world_to_cell((-1.5, 1.0)))
    path = plan.path_to(goal)
    assert tuple(path[0]) == start and np.isfinite(costmap[tuple(path[1])])
    assert np.isfinite(costmap[path[1:, 0], path[1:, 1]]).all()
    assert plan.costs[start] == 0 and plan.costs[goal] > 0
    # With no passable cell within reach only the start is reachable.
    stuck = cost_to_go(costmap, start, RES, max_escape_m=0.05)
    assert np.isfinite(stuck.costs).sum() == 1
    np.testing.assert_array_equal(stuck.path_to(start), [start])


def frontier_at(cells) -> Frontier:
    cells = np.asarray(cells)
    centroid = cells.mean(axis=0)
    return Frontier(cells, len(cells), tuple(centroid), tuple(cells[len(cells) // 2]))


def line_frontier(row, col0, length) -> Frontier:
    return frontier_at([(row, c) for c in range(col0, col0 + length)])


def choose(frontiers, costs, robot_cell, blacklist=None, settings=None, previous_cell=None, robot_yaw=0.0):
    occupied = np.zeros(costs.shape, dtype=bool)
    return choose_goal(frontiers, costs, occupied, robot_cell, robot_yaw, RES, blacklist, settings, previous_cell)


def distance_costs(shape, robot_cell):
    """Costs to go on an open floor (m): the straight distance from robot_cell."""
    rows, cols = np.indices(shape)
    return np.hypot(rows - robot_cell[0], cols - robot_cell[1]) * RES


def test_the_goal_is_the_first_stop_of_the_quickest_tour_not_the_nearest_frontier():
    robot = (50, 150)
    costs = distance_costs((100, 300), robot)
    east = line_frontier(50, 190, 5)    # 2 m east
    west = line_frontier(50, 96, 5)     # 2.5 m west (its cheapest cell: column 100)
    far_east = line_frontier(50, 250, 5)  # 5 m east
    settings = ExplorationSettings(min_goal_cost_m=0.0)
    # Facing north, both near ones a quarter turn away. East first, the tour would come back
    # past the robot to the west: west first, then east and on.
    choice = choose([east, west, far_east], costs, robot, settings=settings, robot_yaw=math.pi / 2)
    assert choice.frontier is west and choice.goal_cell == (50, 100)
    assert choice.cost_m == pytest.approx(2.5)
    # Without the far one there is nothing to go on to: the nearer is first.
    assert choose([east, west], costs, robot, settings=settings, robot_yaw=math.pi / 2).frontier is east
    # The turn counts: facing west, west wins that one too.
    assert choose([east, west], costs, robot, settings=settings, robot_yaw=math.pi).frontier is west
    # Unreachable cells are not goals; a frontier with none reachable is skipped.
    walled = costs.copy()
    walled[:, :120] = np.inf
    assert choose([east, west, far_east], walled, robot, settings=settings, robot_yaw=math.pi / 2).frontier is east
    assert choose([west], walled, robot, settings=settings) is None


def test_the_frontier_being_driven_to_keeps_the_goal_against_a_barely_quicker_one():
    robot = (50, 150)
    costs = distance_costs((100, 300), robot)
    east = line_frontier(50, 190, 5)   # 2 m
    west = line_frontier(50, 106, 5)   # 2.1 m (column 110)
    settings = ExplorationSettings(min_goal_cost_m=0.0)
    north = math.pi / 2
    assert choose([east, west], costs, robot, settings=settings, robot_yaw=north).frontier is east
    assert choose([east, west], costs, robot, settings=settings, robot_yaw=north, previous_cell=(50, 112)).frontier is west
    # Beyond the commitment's radius the last goal is another frontier's.
    assert choose([east, west], costs, robot, settings=settings, robot_yaw=north, previous_cell=(50, 60)).frontier is east


def test_goals_nearer_than_the_minimum_are_taken_only_when_nothing_else_is_left():
    costs = np.tile(np.arange(100, dtype=float) * RES, (100, 1))
    settings = ExplorationSettings(min_goal_cost_m=0.5)
    near = line_frontier(10, 2, 4)  # costs 0.1 .. 0.25
    spanning = line_frontier(20, 5, 10)  # costs 0.25 .. 0.7: its goal is its first cell >= 0.5
    far = line_frontier(30, 40, 3)
    robot = (20, 0)
    assert choose([near, spanning, far], costs, robot, settings=settings).goal_cell == (20, 10)
    assert choose([near, far], costs, robot, settings=settings).frontier is far
    assert choose([near], costs, robot, settings=settings).goal_cell == (10, 2)


def test_blacklisted_goals_and_their_neighbours_are_skipped():
    costs = np.tile(np.arange(100, dtype=float) * RES, (100, 1))
    settings = ExplorationSettings(min_goal_cost_m=0.0)
    first = line_frontier(10, 20, 30)
    second = line_frontier(60, 35, 5)
    robot = (10, 0)
    blacklist = Blacklist(radius_m=0.5, resolution_m=RES)  # 10 cells
    assert choose([first, second], costs, robot, blacklist, settings).goal_cell == (10, 20)
    blacklist.add((10, 20))
    # Cells 20..30 of the first frontier are within 10 cells of the blacklisted goal.
    assert choose([first, second], costs, robot, blacklist, settings).goal_cell == (10, 31)
    blacklist.add((10, 31))
    blacklist.add((10, 42))
    assert len(blacklist) == 3
    assert choose([first, second], costs, robot, blacklist, settings).goal_cell == (60, 35)
    np.testing.assert_array_equal(blacklist.covers([(10, 10), (10, 9), (20, 20), (21, 20)]),
                                  [True, False, True, False])


def test_a_blocked_path_is_noticed():
    grid = open_grid()
    path = np.array([(20, c) for c in range(10, 60)])
    assert not is_path_blocked(path, grid.costmap(0.3))
    grid.logodds[22, 40] = grid.settings.max_logodds  # an obstacle appears beside the path
    costmap = grid.costmap(0.3)
    assert is_path_blocked(path, costmap)
    assert not is_path_blocked(path, costmap, from_index=50 - 10)  # already past it
    assert is_path_blocked([(20, 10), (-1, 10)], costmap)  # off the map


def room_grid(door_m: float) -> OccupancyGrid:
    """A free 2 x 2 m room in unknown surroundings, its walls known, one doorway of door_m
    in its east wall; beyond the doorway free floor, then unknown."""
    grid = OccupancyGrid(GridSettings(resolution_m=RES, size_m=4.0))
    s = grid.settings
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], -1))
    x, y = xy[..., 0], xy[..., 1]
    inside = (np.abs(x) < 1.0) & (np.abs(y) < 1.0)
    walls = (np.abs(x) < 1.1) & (np.abs(y) < 1.1) & ~inside
    door = (x > 0.95) & (x < 1.15) & (np.abs(y) < door_m / 2)
    outside_strip = (x > 1.1) & (x < 1.5) & (np.abs(y) < door_m / 2)
    grid.logodds[inside | door | outside_strip] = s.min_logodds
    grid.logodds[walls & ~door] = s.max_logodds
    return grid


def test_next_goal_goes_through_a_wide_doorway_and_is_none_when_everything_known_is_closed_off():
    settings = ExplorationSettings(robot_radius_m=0.3)
    goal = next_goal(room_grid(door_m=1.2), (-0.5, 0.0), settings)
    assert goal is not None
    assert goal.xy[0] > 1.1  # the frontier past the doorway
    assert tuple(goal.path[0]) == tuple(room_grid(1.2).world_to_cell((-0.5, 0.0)))
    assert tuple(goal.path[-1]) == goal.cell
    # A doorway narrower than the robot: the frontier beyond is unreachable, so exploration is over.
    assert next_goal(room_grid(door_m=0.5), (-0.5, 0.0), settings) is None
    # A closed room: no frontier at all.
    closed = room_grid(door_m=0.0)
    assert not frontier_mask(closed).any()
    assert next_goal(closed, (-0.5, 0.0), settings) is None
    # Blacklisting the only goal ends exploration too.
    grid = room_grid(door_m=1.2)
    blacklist = Blacklist(radius_m=1.0, resolution_m=RES)
    while (goal := next_goal(grid, (-0.5, 0.0), settings, blacklist)) is not None:
        blacklist.add(goal.cell)
        assert len(blacklist) < 20
    with pytest.raises(ValueError, match="outside the grid"):
        next_goal(grid, (5.0, 0.0), settings)
