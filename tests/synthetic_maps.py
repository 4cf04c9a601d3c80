"""Synthetic occupancy maps shared by the planning tests."""

import numpy as np

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid

TABLE_XY = np.array([1.0, 0.0])


def room_with_table(unknown_corner: bool = False) -> OccupancyGrid:
    """A 6 x 6 m room (walls mapped) with a 0.8 m table ring at TABLE_XY; the rest free (or,
    with `unknown_corner`, one corner of the room not seen yet)."""
    grid = OccupancyGrid(GridSettings(size_m=8.0))
    s = grid.settings
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))
    inside = (np.abs(xy[..., 0]) < 3.0) & (np.abs(xy[..., 1]) < 3.0)
    wall = inside & ((np.abs(xy[..., 0]) > 2.9) | (np.abs(xy[..., 1]) > 2.9))
    ring = np.abs(np.linalg.norm(xy - TABLE_XY, axis=-1) - 0.4) < 0.03
    grid.logodds[inside] = s.min_logodds
    grid.logodds[wall | ring] = s.max_logodds
    if unknown_corner:
        grid.logodds[(xy[..., 0] < -1.5) & (xy[..., 1] > 1.5)] = 0.0
    return grid
