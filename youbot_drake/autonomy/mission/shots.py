"""Where the camera looks: shots (a camera yaw and a view angle) planned from where the base
stands, to sweep a table's top or to look closely at one object."""

import dataclasses as dc
import math

import numpy as np

from youbot_drake.autonomy.perception.tables import TABLE_DIAMETER_M
from youbot_drake.planar import to_local, wrap_angle

# The half width a sweep covers (m): the table's top and 5 cm beyond its rim.
TABLE_HALF_WIDTH_M = TABLE_DIAMETER_M / 2 + 0.05


@dc.dataclass(frozen=True)
class Shot:
    camera_yaw_rad: float
    view_angle_rad: float


def sweep(center_yaw_rad: float, half_width_rad: float, view_angle_rad: float) -> list[Shot]:
    """Shots side by side (a tenth overlapping) that cover center +/- half_width."""
    step = 0.9 * view_angle_rad
    n = max(1, int(math.ceil((2 * half_width_rad - view_angle_rad) / step)) + 1)
    first = center_yaw_rad - (n - 1) * step / 2
    return [Shot(float(first + k * step), view_angle_rad) for k in range(n)]


def table_shots(pose, table_xy, view_angle_rad: float) -> list[Shot]:
    """Narrow shots side by side across a table, from where the robot stands."""
    d = table_xy - np.asarray(pose[:2])
    distance = float(np.linalg.norm(d))
    bearing = wrap_angle(math.atan2(d[1], d[0]) - pose[2])
    half = math.asin(min(1.0, TABLE_HALF_WIDTH_M / max(distance, TABLE_HALF_WIDTH_M + 0.01)))
    return sweep(float(bearing), half, view_angle_rad)


def close_shots(pose, obj, kinematics, view_angle_rad: float) -> list[Shot]:
    """One narrow shot at an object, and one each side of it."""
    camera_B = kinematics.camera_in_base(0.0).translation()
    local = to_local(pose, obj.center_xyz[:2]) - camera_B[:2]
    yaw = math.atan2(local[1], local[0])
    a = view_angle_rad
    return [Shot(float(wrap_angle(yaw + k * 0.6 * a)), a) for k in (0, -1, 1)]
