"""A careful wander on the raw scan: slowly towards the most open direction ahead.

While the estimate is not sharp (the mission's localize phase) there is no map to plan on,
and a map drawn at a wrong pose would be wrong for good, so the planner drives on the lidar's
scan alone for a "wander" goal: towards the most open direction of the scan, turning away from
anything near ahead. That bends the robot's path, which lets a single beacon's range and the
odometry pin the pose down (1.iii).
"""

import dataclasses as dc

import numpy as np

from youbot_drake.planar import wrap_angle


@dc.dataclass(frozen=True)
class WanderSettings:
    speed_m_s: float = 0.2
    yaw_gain_per_s: float = 1.5
    max_yaw_rate_rad_s: float = 0.5
    # Keep this much free range (m) in a cone of +/- cone_rad ahead, or turn on the spot.
    clearance_m: float = 0.9
    cone_rad: float = 0.5
    # The open direction is chosen among rays within this angle of straight ahead (rad): the
    # robot bends its path, but never so far that it turns back into what blocked it (a wider
    # search dithered: turned away from a table, then back to the open side behind it).
    search_rad: float = 0.8


def wander(angles, ranges, hit, settings: WanderSettings = WanderSettings()) -> np.ndarray:
    """A body twist towards the most open direction ahead, slow, stopping short of obstacles."""
    angles, ranges = np.asarray(angles), np.asarray(ranges)
    free = np.where(np.asarray(hit) > 0.5, ranges, ranges.max(initial=0.0))
    ahead = np.abs(angles) < settings.cone_rad
    nearest_ahead = float(free[ahead].min()) if ahead.any() else 0.0
    window = np.abs(angles) < settings.search_rad
    # Smooth over a few neighbours so one long ray through a gap does not decide.
    smooth = np.convolve(free, np.ones(9) / 9, mode="same")
    heading = float(angles[window][np.argmax(smooth[window])]) if window.any() else 0.0
    yaw_rate = float(np.clip(settings.yaw_gain_per_s * wrap_angle(heading), -settings.max_yaw_rate_rad_s,
                             settings.max_yaw_rate_rad_s))
    if nearest_ahead < settings.clearance_m:
        # Always the same way: turning towards the open side dithers left and right where
        # that side flips as the robot turns (measured: stuck for good beside a table).
        return np.array([0.0, 0.0, settings.max_yaw_rate_rad_s])
    return np.array([settings.speed_m_s * max(float(np.cos(heading)), 0.0), 0.0, yaw_rate])
