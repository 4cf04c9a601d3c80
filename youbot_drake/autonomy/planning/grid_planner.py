"""Cost-weighted shortest paths on the costmap, and the choice of the next frontier to explore.

One single-source Dijkstra (skimage.graph.MCP_Geometric.find_costs) from the robot's cell gives
the cost to go to every cell at once, so every frontier is priced by one query; paths are traced
back from the same search. MCP_Geometric's convention: 8-connected moves, a move between two
cells costs the mean of their costs times the step length (resolution, or resolution * sqrt 2 on a
diagonal); the start cell costs 0; cells of infinite (or negative) cost are never entered. With
the costmap of OccupancyGrid.costmap (1 on open floor) a cost is a path length in metres
weighted by the soft cost near walls: never less than the length.

Exploration is over when `next_goal` returns None: no frontier cell is left that the robot can
reach and that is not blacklisted.
"""

# No `from __future__ import annotations`: yaml_load_typed reads ExplorationSettings' real field types.

import dataclasses as dc
import math

import numpy as np
from skimage.graph import MCP_Geometric

from youbot_drake.autonomy.mapping.occupancy_grid import SOFT_COST_DECAY_M, SOFT_COST_WEIGHT, OccupancyGrid
from youbot_drake.planar import wrap_angle
from youbot_drake.youbot_model import BASE_MAX_RIM_SPEED_M_S, BASE_MAX_YAW_RATE_RAD_S, CHASSIS_RADIUS_M
from youbot_drake.autonomy.planning.frontiers import Frontier, frontier_mask, frontier_regions
from youbot_drake.autonomy.planning.tour import coarse_passable, leg_lengths, tour_seconds


# The costmap keeps the base's centre this far (m) from anything mapped: 5 cm more than the
# disc the chassis sweeps when it turns. The course's doorways and corridors are 1.9-2 m wide
# and there is room around every table, so the margin costs no route.
PLANNING_RADIUS_M = CHASSIS_RADIUS_M + 0.05


@dc.dataclass
class ExplorationSettings:
    """What the exploration planner weighs; lengths and costs in m (costs: weighted metres)."""

    # The costmap's clearance (OccupancyGrid.costmap).
    robot_radius_m: float = PLANNING_RADIUS_M
    soft_cost_weight: float = SOFT_COST_WEIGHT
    soft_cost_decay_m: float = SOFT_COST_DECAY_M
    # Frontier regions smaller than this are ignored (0.4 m of frontier at 0.05 m).
    min_frontier_cells: int = 8
    # The goal choice (choose_goal): the first stop of the quickest tour of the frontiers
    # (planning/tour.py), in seconds: the path at the base's rim speed and the turn towards the
    # first goal at its yaw rate cap (youbot_model).
    speed_m_s: float = BASE_MAX_RIM_SPEED_M_S
    yaw_rate_rad_s: float = BASE_MAX_YAW_RATE_RAD_S
    # The tour takes the nearest this many frontiers (one coarse Dijkstra each), and runs its
    # legs between them on blocks of this many cells a side (0.2 m at 0.05 m).
    tour_candidates: int = 8
    tour_block_cells: int = 4
    # The frontier being driven to keeps its goal unless another's tour is this much quicker
    # (s): two nearly equal tours would otherwise swap at every re-plan. A frontier is the one
    # being driven to when it has a usable cell within commitment_radius_m of the last goal
    # (frontiers recede as the lidar sees into them).
    commitment_s: float = 3.0
    commitment_radius_m: float = 1.5
    # Goals cheaper than this (about: nearer along the path) are taken only when nothing else is
    # left: driving 0.2 m to the frontier just behind the robot shows little.
    min_goal_cost_m: float = 0.5
    # A goal that proved unreachable blacklists the frontier cells within this radius.
    blacklist_radius_m: float = 0.5
    # When the robot's own cell is impassable (it came too near a wall, or stands on unknown
    # cells), paths start at the nearest passable cell within this distance.
    max_escape_m: float = 0.5


class Plan:
    """The result of one search: `costs` to go from start_cell to every cell (np.inf where
    unreachable; 0 at the start) and the paths back to it."""

    def __init__(self, costs: np.ndarray, start_cell, entry_cell=None, mcp=None, offset=(0, 0)):
        self.costs = costs
        self.start_cell = tuple(int(v) for v in start_cell)
        # Where the search started: the start, or the passable cell the robot escapes to.
        self.entry_cell = self.start_cell if entry_cell is None else tuple(int(v) for v in entry_cell)
        self._mcp = mcp
        self._offset = np.asarray(offset, dtype=np.int64)

    def reachable(self, cell) -> bool:
        r, c = (int(v) for v in cell)
        return bool(0 <= r < self.costs.shape[0] and 0 <= c < self.costs.shape[1] and np.isfinite(self.costs[r, c]))

    def path_to(self, cell) -> np.ndarray:
        """int (k, 2) (row, col) from the start to cell, 8-connected; ValueError when unreachable."""
        cell = tuple(int(v) for v in cell)
        if cell == self.start_cell:
            return np.array([cell], dtype=np.int64)
        if not self.reachable(cell):
            raise ValueError(f"no path from cell {self.start_cell} to cell {cell}: it is not reachable")
        local = tuple(int(v) for v in np.asarray(cell) - self._offset)
        path = np.asarray(self._mcp.traceback(local), dtype=np.int64).reshape(-1, 2) + self._offset
        if self.entry_cell != self.start_cell:
            path = np.vstack([np.asarray(self.start_cell)[None], path])
        return path


def cost_to_go(costmap: np.ndarray, start_cell, resolution_m: float, max_escape_m: float = 0.5) -> Plan:
    """Costs from start_cell to every cell of costmap (MCP_Geometric's convention, above).

    The search runs on the bounding box of the passable cells only (the rest is impassable
    anyway). If the start cell itself is impassable, the search starts at the nearest passable
    cell within max_escape_m, and costs include that straight lead-in (its length times the
    entry cell's cost); if there is none, only the start is reachable.
    """
    costmap = np.asarray(costmap, dtype=float)
    start = tuple(int(v) for v in start_cell)
    if not (0 <= start[0] < costmap.shape[0] and 0 <= start[1] < costmap.shape[1]):
        raise ValueError(f"start cell {start} is outside the costmap of shape {costmap.shape}")
    passable = np.isfinite(costmap) & (costmap >= 0)
    entry, lead_in = start, 0.0
    if not passable[start]:
        entry = nearest_passable(passable, start, max_escape_m / resolution_m)
        if entry is None:
            costs = np.full(costmap.shape, np.inf)
            costs[start] = 0.0
            return Plan(costs, start)
        lead_in = math.hypot(entry[0] - start[0], entry[1] - start[1]) * resolution_m * costmap[entry]

    rows = np.flatnonzero(passable.any(axis=1))
    cols = np.flatnonzero(passable.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    mcp = MCP_Geometric(costmap[r0:r1, c0:c1], sampling=(resolution_m, resolution_m))
    local_costs, _ = mcp.find_costs([(entry[0] - r0, entry[1] - c0)])
    costs = np.full(costmap.shape, np.inf)
    costs[r0:r1, c0:c1] = local_costs + lead_in
    costs[start] = 0.0
    return Plan(costs, start, entry, mcp, (r0, c0))


def nearest_passable(passable: np.ndarray, cell, radius_cells: float):
    """The True cell of `passable` nearest `cell` within radius_cells (row, col), or None."""
    k = int(math.floor(radius_cells))
    r0, c0 = max(cell[0] - k, 0), max(cell[1] - k, 0)
    window = passable[r0:cell[0] + k + 1, c0:cell[1] + k + 1]
    candidates = np.argwhere(window) + (r0, c0)
    if len(candidates) == 0:
        return None
    d2 = np.sum((candidates - np.asarray(cell)) ** 2, axis=1)
    best = int(np.argmin(d2))
    if d2[best] > radius_cells**2:
        return None
    return tuple(int(v) for v in candidates[best])


class Blacklist:
    """Goal cells that proved unreachable; every cell within radius_m of one counts as blacklisted,
    so the neighbouring cells of the same frontier are not tried next."""

    def __init__(self, radius_m: float, resolution_m: float):
        self.radius_cells = radius_m / resolution_m
        self._cells = np.empty((0, 2), dtype=np.int64)

    def add(self, cell) -> None:
        self._cells = np.vstack([self._cells, np.asarray(cell, dtype=np.int64).reshape(1, 2)])

    @property
    def cells(self) -> np.ndarray:
        return self._cells.copy()

    def __len__(self) -> int:
        return len(self._cells)

    def covers(self, cells) -> np.ndarray:
        """Bool per (row, col) of cells (k, 2): within the radius of a blacklisted cell."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        if len(self._cells) == 0:
            return np.zeros(len(cells), dtype=bool)
        d2 = np.sum((cells[:, None, :] - self._cells[None, :, :]) ** 2, axis=-1)
        return d2.min(axis=1) <= self.radius_cells**2


@dc.dataclass(frozen=True)
class FrontierChoice:
    frontier: Frontier
    goal_cell: tuple[int, int]
    cost_m: float  # cost to go to goal_cell
    tour_s: float  # the tour's time with this goal first (less the commitment): the lowest wins


def choose_goal(frontiers: list[Frontier], costs: np.ndarray, occupied: np.ndarray, robot_cell, robot_yaw: float,
                resolution_m: float, blacklist: Blacklist | None = None, settings: ExplorationSettings | None = None,
                previous_cell=None) -> FrontierChoice | None:
    """The frontier to explore next, and the goal cell on it; None if no frontier cell is usable.

    A frontier's usable cells are those reachable (finite cost) and not blacklisted. Its goal is
    its cheapest usable cell, the near edge of the frontier: the lidar sees up to 5 m past it.
    Getting there takes cost / speed_m_s plus the turn from robot_yaw towards it /
    yaw_rate_rad_s. Of the tour_candidates quickest to get to, the goal is the first stop of the
    quickest tour (tour.py; legs on the coarse grid of `occupied`, at speed_m_s). The frontier
    with a usable cell within commitment_radius_m of previous_cell (the goal being driven to)
    has commitment_s taken off its tour. Ties: the lower cost. Cells cheaper than
    min_goal_cost_m are considered only if no frontier has a usable cell beyond it, so that
    exploration ends only when nothing usable is left.
    """
    settings = settings or ExplorationSettings()
    robot = np.asarray(robot_cell, dtype=float)
    candidates = []  # (near_ok, seconds to get there, cost, goal cell, frontier, committed)
    for frontier in frontiers:
        cell_costs = costs[frontier.cells[:, 0], frontier.cells[:, 1]]
        usable = np.isfinite(cell_costs)
        if blacklist is not None and len(blacklist):
            usable &= ~blacklist.covers(frontier.cells)
        if not usable.any():
            continue
        for near_ok in (False, True):
            allowed = usable if near_ok else usable & (cell_costs >= settings.min_goal_cost_m)
            if allowed.any():
                break
        i = int(np.argmin(np.where(allowed, cell_costs, np.inf)))
        goal = (int(frontier.cells[i, 0]), int(frontier.cells[i, 1]))
        cost = float(cell_costs[i])
        d = np.asarray(goal) - robot
        turn = abs(float(wrap_angle(math.atan2(d[0], d[1]) - robot_yaw))) if np.any(d) else 0.0
        seconds = cost / settings.speed_m_s + turn / settings.yaw_rate_rad_s
        committed = False
        if previous_cell is not None:
            d2 = np.sum((frontier.cells[usable] - np.asarray(previous_cell)) ** 2, axis=1)
            committed = bool(d2.min() <= (settings.commitment_radius_m / resolution_m) ** 2)
        candidates.append((near_ok, seconds, cost, goal, frontier, committed))
    if not candidates:
        return None
    near_ok = min(c[0] for c in candidates)
    candidates = sorted((c for c in candidates if c[0] == near_ok), key=lambda c: (c[1], c[2]))
    candidates = candidates[:settings.tour_candidates]
    first = np.array([c[1] for c in candidates])
    if len(candidates) > 1:
        f = settings.tour_block_cells
        blocks = np.array([c[3] for c in candidates]) // f
        legs = leg_lengths(coarse_passable(occupied, f), blocks, f * resolution_m) / settings.speed_m_s
        tours = tour_seconds(first, legs)
    else:
        tours = first.copy()
    tours -= np.array([settings.commitment_s if c[5] else 0.0 for c in candidates])
    best = min(range(len(candidates)), key=lambda i: (tours[i], candidates[i][2]))
    _, _, cost, goal, frontier, _ = candidates[best]
    return FrontierChoice(frontier, goal, cost, float(tours[best]))


def is_path_blocked(path_cells, costmap: np.ndarray, from_index: int = 0) -> bool:
    """True if a cell of the path from from_index on is impassable (or off the map) in costmap:
    the map has changed under the path, so replan."""
    cells = np.asarray(path_cells, dtype=np.int64).reshape(-1, 2)[from_index:]
    if len(cells) == 0:
        return False
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < costmap.shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < costmap.shape[1])
    if not inside.all():
        return True
    values = costmap[cells[:, 0], cells[:, 1]]
    return bool(np.any(~np.isfinite(values) | (values < 0)))


@dc.dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Goal:
    """Where exploration drives next: the goal cell, its centre, the grid path to it (from the
    robot's cell, 8-connected; smooth it with planning.smoothing.smooth_path), and what it came from."""

    cell: tuple[int, int]
    xy: np.ndarray
    path: np.ndarray
    cost_m: float
    frontier: Frontier
    plan: Plan
    costmap: np.ndarray


def next_goal(grid: OccupancyGrid, robot_xy, settings: ExplorationSettings | None = None,
              blacklist: Blacklist | None = None, robot_yaw: float = 0.0, frontier: np.ndarray | None = None,
              previous_cell=None) -> Goal | None:
    """The next exploration goal from the robot's position and heading, or None when exploration
    is over (no reachable, non-blacklisted frontier is left). `frontier` (bool, the grid's
    shape) is the frontier mask to explore, frontiers.frontier_mask(grid) by default (the
    explorer's leaves out the cells that are done). `previous_cell` is the goal being driven to
    (choose_goal's commitment)."""
    settings = settings or ExplorationSettings()
    costmap = grid.costmap(settings.robot_radius_m, settings.soft_cost_weight, settings.soft_cost_decay_m)
    start = grid.world_to_cell(robot_xy)
    if not grid.contains(start):
        raise ValueError(f"the robot at {tuple(robot_xy)} is outside the grid (lower-left corner "
                         f"{grid.lower_left_xy}, {grid.settings.size_m} m)")
    plan = cost_to_go(costmap, start, grid.resolution_m, settings.max_escape_m)
    mask = frontier_mask(grid) if frontier is None else frontier
    frontiers = frontier_regions(mask, settings.min_frontier_cells)
    choice = choose_goal(frontiers, plan.costs, grid.occupied(), start, robot_yaw, grid.resolution_m, blacklist,
                         settings, previous_cell)
    if choice is None:
        return None
    return Goal(choice.goal_cell, grid.cell_to_world(choice.goal_cell), plan.path_to(choice.goal_cell),
                choice.cost_m, choice.frontier, plan, costmap)
