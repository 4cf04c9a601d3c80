"""What the lidar has in view from a pose on the map.

Exploration drives for what the lidar will see, not to frontier cells: a frontier cell is done
once it is in view (within range, inside the field of view, with only free cells between it and
the sensor). `in_view` is one supercover line per cell (smoothing.segments_clear).
"""

import numpy as np

from youbot_drake.autonomy.planning.smoothing import segments_clear
from youbot_drake.planar import wrap_angle


def in_view(cells, free: np.ndarray, sensor_cell, sensor_yaw: float, range_cells: float,
            half_fov_rad: float) -> np.ndarray:
    """Bool per (row, col) of cells (k, 2): within range_cells of the sensor's cell, within
    half_fov_rad of its heading (world yaw, rad), and every cell on the segment from the sensor's
    cell to it free (the sensor's own cell is not checked: the robot stands there)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    sensor = np.asarray(sensor_cell, dtype=np.int64).reshape(2)
    d = cells - sensor
    near = np.hypot(d[:, 0], d[:, 1]) <= range_cells
    bearing = np.arctan2(d[:, 0], d[:, 1])  # rows are y, columns x
    ahead = np.abs(wrap_angle(bearing - sensor_yaw)) <= half_fov_rad
    out = near & ahead
    inside = (sensor >= 0).all() and sensor[0] < free.shape[0] and sensor[1] < free.shape[1]
    if out.any() and inside:
        out[out] = segments_clear(sensor, cells[out], free)
    else:
        out[:] = False
    return out
