"""The planner's costmap from an occupancy grid: impassable where the robot's disc would touch
an occupied cell or leave the known free space, and a soft cost that keeps paths off walls."""

import functools
import math

import numpy as np
from scipy import ndimage

# The costmap's soft cost near obstacles (see costmap).
SOFT_COST_WEIGHT = 2.0
SOFT_COST_DECAY_M = 0.25
# Beyond this many decay lengths of clearance the soft cost is 0 (it would be below 0.25 % of it).
SOFT_COST_CUTOFF_DECAYS = 6.0


def costmap(grid, robot_radius_m: float, soft_cost_weight: float = SOFT_COST_WEIGHT,
            soft_cost_decay_m: float = SOFT_COST_DECAY_M) -> np.ndarray:
    """The cost of driving a unit distance through each cell of `grid` (an OccupancyGrid),
    for a round holonomic robot.

    - np.inf (impassable; skimage's MCP skips such cells) where the robot's disc would touch
      an occupied cell: the distance from the cell's centre to the nearest occupied cell's
      centre is below robot_radius_m + resolution / 2 (the wall's surface may lie anywhere
      in its cell, up to half a cell nearer than its centre);
    - np.inf on every cell that is not known free: unknown cells (never seen, or seen both
      ways) are not driven through, nor inflated. Frontier cells are free cells next to
      unknown ones, so an exploration goal there stays reachable, and a path reaches the
      unknown only at its end;
    - elsewhere 1 + soft_cost_weight * exp(-clearance / soft_cost_decay_m), clearance being
      how far the robot's disc is from the nearest occupied cell: 1 + weight at the edge of
      the impassable band, close to 1 a metre from any wall, so paths keep off walls where
      there is room; exactly 1 beyond SOFT_COST_CUTOFF_DECAYS decay lengths.
    float64, the grid's shape. The distance transform runs on the known free cells' bounding
    box, padded by the reach of the inflation and the soft cost (the result is the same as
    over the whole grid), so its time follows the explored area, not the grid's size.
    """
    res = grid.settings.resolution_m
    free = grid.free()
    cost = np.full(grid.shape, np.inf)
    rows, cols = np.flatnonzero(free.any(axis=1)), np.flatnonzero(free.any(axis=0))
    if rows.size == 0:
        return cost
    inflation_m = robot_radius_m + res / 2
    cutoff_m = SOFT_COST_CUTOFF_DECAYS * soft_cost_decay_m
    pad = int(math.ceil((inflation_m + cutoff_m) / res)) + 1
    window = (slice(max(rows[0] - pad, 0), rows[-1] + pad + 1), slice(max(cols[0] - pad, 0), cols[-1] + pad + 1))
    occupied = grid.occupied()[window]
    if occupied.any():
        # The nearest occupied cell of each cell (scipy's feature transform, as
        # distance_transform_edt finds it), and the cost by the offset to it from a table
        # (_cost_by_offset: the same arithmetic as distance_transform_edt's distances and the
        # soft cost on them, done once per offset rather than once per cell).
        nearest = ndimage.distance_transform_edt(~occupied, sampling=res, return_distances=False, return_indices=True)
        table = _cost_by_offset(pad, res, inflation_m, cutoff_m, soft_cost_weight, soft_cost_decay_m)
        dr = nearest[0] - np.arange(occupied.shape[0], dtype=np.int32)[:, None]
        dc = nearest[1] - np.arange(occupied.shape[1], dtype=np.int32)[None, :]
        # Offsets beyond the table are further than the soft cost reaches: its edge holds 1.
        np.clip(dr, -pad, pad, out=dr)
        np.clip(dc, -pad, pad, out=dc)
        local = table[dr + pad, dc + pad]
    else:
        local = np.ones(occupied.shape)
    local[~free[window]] = np.inf
    cost[window] = local
    return cost


@functools.lru_cache(maxsize=8)
def _cost_by_offset(pad: int, res: float, inflation_m: float, cutoff_m: float, soft_cost_weight: float,
                    soft_cost_decay_m: float) -> np.ndarray:
    """costmap's cost (2 pad + 1)^2 of a free cell by the offset (rows, cols) + pad from it to
    its nearest occupied cell: distance_transform_edt's distance (sqrt((dr res)^2 + (dc res)^2),
    its operations in its order) less inflation_m, then impassable below 0, the soft cost up to
    cutoff_m, 1 beyond (and on the table's edge, which lies beyond it). Read-only."""
    offsets = np.arange(-pad, pad + 1, dtype=np.float64)
    d = np.stack(np.broadcast_arrays(offsets[:, None], offsets[None, :]))  # (2, n, n) as (dr, dc)
    d = d.copy()
    d[0] *= res
    d[1] *= res
    np.multiply(d, d, d)
    clearance = np.sqrt(np.add.reduce(d, axis=0)) - inflation_m
    near = clearance <= cutoff_m
    near[[0, -1], :] = near[:, [0, -1]] = False
    table = np.ones(clearance.shape)
    table[near] += soft_cost_weight * np.exp(-np.maximum(clearance[near], 0.0) / soft_cost_decay_m)
    table[clearance < 0] = np.inf
    table.flags.writeable = False
    return table
