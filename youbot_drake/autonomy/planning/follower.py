"""Path following for the omnidirectional base: a pure-pursuit carrot within the course's caps.

The base can drive sideways, but the lidar sees only the 240 deg in front, so the follower
turns to face the way it is going and slows down while the way is outside its view. The
command is the course's body twist (forward, leftward, yaw rate) and one the wheels can drive:
a mecanum wheel's rim turns at |forward| + |leftward| + lever * |yaw rate| (youbot_model), so
the turn takes its share of the rim speed cap first and the translation gets the rest, which is
the most along the body's axes (driving at 45 deg to them costs a factor sqrt 2).
"""

import dataclasses as dc
import math

import numpy as np

from youbot_drake.planar import rotate, wrap_angle
from youbot_drake.youbot_model import BASE_LEVER_M, BASE_MAX_RIM_SPEED_M_S, BASE_MAX_YAW_RATE_RAD_S


@dc.dataclass(frozen=True)
class FollowerSettings:
    max_speed_m_s: float = 0.5
    lookahead_m: float = 0.35
    # The heading aims at the path this far ahead (m), at least lookahead_m: further out, it
    # turns into a corner before the base reaches it, and wobbles less on a straight.
    heading_lookahead_m: float = 0.35
    goal_tolerance_m: float = 0.12
    # Slow down within this distance of the path's end (m).
    slow_radius_m: float = 0.6
    yaw_gain_per_s: float = 2.0
    max_yaw_rate_rad_s: float = BASE_MAX_YAW_RATE_RAD_S
    # Full speed while the way ahead is within this angle of the heading (rad) ...
    full_speed_heading_rad: float = math.radians(30)
    # ... and none beyond this one (the lidar is blind behind its 240 deg).
    blind_heading_rad: float = math.radians(100)


# At the rim speed cap while the way ahead is within 45 deg of the heading: the base is
# omnidirectional and the lidar sees 120 deg to either side, so it turns while it drives,
# aiming 1 m down the path. How exploration and the mission's drives follow their paths (the
# wheels' acceleration cap is the same at any top speed: objects held or staged on the
# platform feel no more than at a lower one).
AT_RIM_CAP = FollowerSettings(max_speed_m_s=BASE_MAX_RIM_SPEED_M_S, heading_lookahead_m=1.0,
                              full_speed_heading_rad=math.radians(45), blind_heading_rad=math.radians(110))


def _closest_arclength(path: np.ndarray, xy: np.ndarray) -> tuple[float, np.ndarray]:
    """Arc length along the polyline of its point nearest xy, and the segment lengths."""
    a, b = path[:-1], path[1:]
    ab = b - a
    lengths = np.linalg.norm(ab, axis=1)
    t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(lengths**2, 1e-12), 0.0, 1.0)
    nearest = a + t[:, None] * ab
    i = int(np.argmin(np.linalg.norm(nearest - xy, axis=1)))
    return float(np.sum(lengths[:i]) + t[i] * lengths[i]), lengths


def remaining_m(path_xy, xy) -> float:
    """The length (m) of the path from its point nearest xy to its end."""
    path = np.asarray(path_xy, dtype=float).reshape(-1, 2)
    if len(path) == 1:
        return float(np.linalg.norm(path[0] - np.asarray(xy, dtype=float)))
    s, lengths = _closest_arclength(path, np.asarray(xy, dtype=float))
    return float(np.sum(lengths) - s)


def point_at(path: np.ndarray, s: float, lengths: np.ndarray) -> np.ndarray:
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    s = min(max(s, 0.0), cumulative[-1])
    i = min(int(np.searchsorted(cumulative, s, side="right")) - 1, len(lengths) - 1)
    t = (s - cumulative[i]) / max(lengths[i], 1e-12)
    return path[i] + t * (path[i + 1] - path[i])


def follow(path_xy, pose, settings: FollowerSettings = FollowerSettings(), final_yaw: float | None = None):
    """The body twist that takes the base along path_xy from pose (x, y, yaw).

    Returns (twist, arrived): arrived when the base is within goal_tolerance_m of the end.
    With `final_yaw` (rad) the base turns to it instead of facing the way, at full speed
    whichever way it faces: for the last stretch to a pose, whose floor is mapped (GoTo).
    """
    path = np.asarray(path_xy, dtype=float).reshape(-1, 2)
    xy, yaw = np.asarray(pose[:2], dtype=float), float(pose[2])
    goal = path[-1]
    to_goal = np.linalg.norm(goal - xy)
    if to_goal < settings.goal_tolerance_m:
        return np.zeros(3), True
    if len(path) == 1:
        carrot = aim = goal
    else:
        s, lengths = _closest_arclength(path, xy)
        carrot = point_at(path, s + settings.lookahead_m, lengths)
        aim = point_at(path, s + max(settings.heading_lookahead_m, settings.lookahead_m), lengths)
    way = carrot - xy
    if np.linalg.norm(way) < 1e-9:
        way = goal - xy
    look = aim - xy if np.linalg.norm(aim - xy) > 1e-9 else way
    heading = math.atan2(look[1], look[0])
    error = float(wrap_angle((heading if final_yaw is None else final_yaw) - yaw))
    yaw_rate = float(np.clip(settings.yaw_gain_per_s * error, -settings.max_yaw_rate_rad_s, settings.max_yaw_rate_rad_s))
    lo, hi = settings.full_speed_heading_rad, settings.blind_heading_rad
    view = 1.0 if final_yaw is not None else float(np.clip((hi - abs(error)) / (hi - lo), 0.0, 1.0))
    speed = settings.max_speed_m_s * view * min(1.0, to_goal / settings.slow_radius_m)
    speed = max(speed, 0.05 * view)  # creep to the goal rather than stall short of it
    direction = way / np.linalg.norm(way)
    forward, leftward = rotate(direction, -yaw)
    # What the turn leaves of the rim speed cap (max_yaw_rate_rad_s is within the yaw cap, so
    # something is left), for a translation in this direction.
    rim_left = max(BASE_MAX_RIM_SPEED_M_S - BASE_LEVER_M * abs(yaw_rate), 0.0)
    speed = min(speed, rim_left / (abs(forward) + abs(leftward)))
    return np.array([speed * forward, speed * leftward, yaw_rate]), False
