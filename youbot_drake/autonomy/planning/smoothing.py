"""Path smoothing for the holonomic base: line-of-sight shortcuts over a grid path.

The grid planner's paths are 8-connected staircases. The base drives sideways as well as
forwards, so a straight segment between two path cells is as good as the cells between them if
it stays on passable cells. From each waypoint the smoother takes the path's cells in order and
jumps to the last one before the first cell it cannot see (greedy line of sight), then goes on
from there. A segment is clear when every cell it touches is passable: its supercover, i.e.
the cells on both sides of every grid line it crosses and all four cells around a grid corner
it passes through, so no segment clips an impassable cell, not even at a corner. Consecutive
path cells are always kept when nothing better is visible (the planner's own step).
"""

import math

import numpy as np

from youbot_drake.autonomy.mapping.occupancy_grid import SOFT_COST_DECAY_M, SOFT_COST_WEIGHT

# Candidate points checked per batch from one waypoint.
_BATCH = 32
# Cells on both sides of a crossing point: the point is nudged this far (cells) each way.
_NUDGE = 1e-6


def segments_clear(a, bs, passable: np.ndarray) -> np.ndarray:
    """Bool per cell b of bs (k, 2): every cell the segment from cell a's centre to b's touches is
    passable (a itself is not checked). Cells are (row, col); centres at integer coordinates."""
    a = np.asarray(a, dtype=np.int64).reshape(2)
    bs = np.asarray(bs, dtype=np.int64).reshape(-1, 2)
    d = bs - a
    n_row, n_col = np.abs(d[:, 0]), np.abs(d[:, 1])
    counts = n_row + n_col  # grid lines crossed: between rows, then between columns
    segment = np.repeat(np.arange(len(bs)), counts)
    j = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    rows_first = j < n_row[segment]
    t = np.where(rows_first, (j + 0.5) / np.maximum(n_row, 1)[segment],
                 (j - n_row[segment] + 0.5) / np.maximum(n_col, 1)[segment])
    points = a + t[:, None] * d[segment]
    blocked = np.zeros(len(points), dtype=bool)
    for nudge in ((-_NUDGE, -_NUDGE), (-_NUDGE, _NUDGE), (_NUDGE, -_NUDGE), (_NUDGE, _NUDGE)):
        cells = np.floor(points + 0.5 + nudge).astype(np.int64)
        blocked |= ~passable[cells[:, 0], cells[:, 1]]
    hidden = np.bincount(segment, weights=blocked, minlength=len(bs)) > 0
    return ~hidden & passable[bs[:, 0], bs[:, 1]]


def smooth_path(cells, passable_mask: np.ndarray) -> np.ndarray:
    """Waypoints int (m, 2) (row, col): the first and last cells of the path and the corners in
    between; each segment between consecutive waypoints is clear (segments_clear) unless it is
    one of the path's own steps (which the planner took through passable cells)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) <= 2:
        return cells.copy()
    passable = np.asarray(passable_mask, dtype=bool)
    kept = [0]
    i = 0
    while i < len(cells) - 1:
        best = i + 1
        j = i + 1
        while j < len(cells):
            batch = np.arange(j, min(j + _BATCH, len(cells)))
            clear = segments_clear(cells[i], cells[batch], passable)
            if clear.all():
                best, j = int(batch[-1]), int(batch[-1]) + 1
                continue
            first_hidden = int(np.argmin(clear))
            if first_hidden > 0:
                best = int(batch[first_hidden - 1])
            break
        kept.append(best)
        i = best
    return cells[kept]


def waypoints_to_world(cells, grid) -> np.ndarray:
    """float (m, 2) (x, y) of the waypoints' cell centres on grid (an OccupancyGrid)."""
    return grid.cell_to_world(np.asarray(cells))


def roomy_cells(costmap: np.ndarray, margin_m: float, soft_cost_weight: float = SOFT_COST_WEIGHT,
                soft_cost_decay_m: float = SOFT_COST_DECAY_M) -> np.ndarray:
    """The cells of an OccupancyGrid.costmap (same weight and decay) whose clearance exceeds the
    impassable band by more than margin_m: the costmap's soft cost falls with clearance, so
    they are the cells cheaper than its value at that clearance. Smooth over these, and the
    shortcuts keep the margin where they can (the follower cuts corners a little)."""
    return costmap <= 1.0 + soft_cost_weight * math.exp(-margin_m / soft_cost_decay_m)
