"""Milestone 1.iv's SLAM system (estimation/slam.py), its wiring, and the map window it tracks on."""

import math

import numpy as np
import pytest

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid


def test_a_window_holds_the_grids_cells_and_hits_where_they_are():
    grid = OccupancyGrid(GridSettings(size_m=4.0, track_hits=True))
    angles = np.linspace(-2.0, 2.0, 200)
    grid.update_scan((0.1, -0.2, 0.3), angles, np.full(200, 1.3), np.ones(200, bool), 5.0)
    part = grid.window((0.6, -0.1), 2.0)
    assert part.shape == (40, 40)
    points = grid.cell_to_world(np.argwhere(grid.occupied()))
    inside = np.all(np.abs(points - np.array(part.lower_left_xy) - 1.0) < 1.0, axis=1)
    assert 0 < inside.sum() < len(points)
    np.testing.assert_allclose(part.cell_to_world(np.argwhere(part.occupied())), points[inside])
    np.testing.assert_allclose(part.hit_points()[part.occupied()], grid.hit_points()[grid.occupied()][inside])
    edge = grid.window((1.9, 1.9), 2.0)  # half of it past the grid's corner: unknown there
    assert edge.logodds[-5:, -5:].max() == 0 and edge.shape == (40, 40)
