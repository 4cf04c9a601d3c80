"""The order of the frontiers: which one to drive to first so that the tour of them all is short.

Driving to the best frontier one at a time leaves the small ones near the robot (the floor
behind a table, a corner of the room) for later, and later is a trip back across the house.
So the goal is the first stop of a short tour: for each candidate first stop, the tour's time
is the time to get there plus a nearest-neighbour tour of the others from it, and the shortest
wins. The legs between frontiers run on a coarse grid (coarse_passable) on which unknown cells
count as floor: two frontiers of the same unseen room are joined through it, as the robot will
find them joined. One Dijkstra per candidate on that grid, so the candidates are few.
"""

import numpy as np
from skimage.graph import MCP_Geometric


def coarse_passable(occupied: np.ndarray, factor: int) -> np.ndarray:
    """Bool grid of factor x factor blocks (the grid's edge padded as free) holding no occupied cell."""
    rows, cols = occupied.shape
    r, c = -(-rows // factor) * factor, -(-cols // factor) * factor
    padded = np.zeros((r, c), dtype=bool)
    padded[:rows, :cols] = occupied
    return ~padded.reshape(r // factor, factor, c // factor, factor).any(axis=(1, 3))


def leg_lengths(passable: np.ndarray, cells, block_m: float) -> np.ndarray:
    """(k, k) lengths (m) of the shortest 8-connected ways between the coarse cells (k, 2) over
    passable blocks (a cell itself is always entered); the straight distance times 2 where
    there is none (a frontier the coarse grid cannot tell apart from a wall)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    k = len(cells)
    costs = np.where(passable, 1.0, np.inf)
    costs[cells[:, 0], cells[:, 1]] = 1.0
    out = np.zeros((k, k))
    straight = np.hypot(*(cells[:, None, :] - cells[None, :, :]).transpose(2, 0, 1)) * block_m
    # One search object for the k searches (its set-up costs about as much as a search;
    # find_costs starts each search afresh), and each search stops once it has settled every
    # cell of `cells` (Dijkstra: their costs are final then), not after the whole grid.
    mcp = MCP_Geometric(costs, sampling=(block_m, block_m))
    ends = [tuple(cell) for cell in cells]
    for i in range(k):
        found, _ = mcp.find_costs([ends[i]], ends=ends)
        out[i] = found[cells[:, 0], cells[:, 1]]
    return np.where(np.isfinite(out), out, 2.0 * straight)


def tour_seconds(first_s: np.ndarray, legs_s: np.ndarray) -> np.ndarray:
    """Per candidate i: first_s[i] (getting to it) plus a nearest-neighbour tour of all the
    others from it over legs_s (k, k) seconds."""
    k = len(first_s)
    out = np.array(first_s, dtype=float)
    for i in range(k):
        left = np.ones(k, dtype=bool)
        left[i] = False
        here = i
        while left.any():
            j = int(np.argmin(np.where(left, legs_s[here], np.inf)))
            out[i] += legs_s[here, j]
            left[j] = False
            here = j
    return out
