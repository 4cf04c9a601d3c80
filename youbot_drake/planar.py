"""Planar geometry shared by the world and the robot's program: angles, 2-D poses (x, y, yaw)
and the rotations between a body's frame and the world's.

A pose (x, y, yaw) places a body frame in a parent frame. `to_world(pose, p)` takes points
given in the body frame into the parent frame, `to_local(pose, p)` the other way;
`compose(a, b)` is pose b (given in a's frame) seen from a's parent.
"""

import numpy as np


def wrap_angle(angle):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def position_std(covariance) -> float:
    """The position standard deviation (m) of a pose covariance [3 x 3 or 9, x y yaw]."""
    c = np.asarray(covariance, dtype=float).reshape(3, 3)
    return float(np.sqrt(max(c[0, 0] + c[1, 1], 0.0)))


def rotate(xy, yaw) -> np.ndarray:
    """Vectors xy (..., 2) turned by yaw (rad) counter-clockwise."""
    xy = np.asarray(xy, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def to_world(pose, xy_local) -> np.ndarray:
    """Points (..., 2) in the frame of pose (x, y, yaw), in pose's parent frame."""
    return np.asarray(pose[:2], dtype=float) + rotate(xy_local, pose[2])


def to_local(pose, xy_world) -> np.ndarray:
    """Points (..., 2) of pose's parent frame, in the frame of pose (x, y, yaw)."""
    return rotate(np.asarray(xy_world, dtype=float) - np.asarray(pose[:2], dtype=float), -pose[2])


def compose(a, b) -> np.ndarray:
    """Pose b (x, y, yaw), given in the frame of pose a, in a's parent frame. The yaw is not
    wrapped (odometry accumulates turns)."""
    return np.array([*to_world(a, b[:2]), a[2] + b[2]])


def inverse(pose) -> np.ndarray:
    """The parent frame's pose in the frame of `pose`: compose(pose, inverse(pose)) = 0."""
    return np.array([*to_local(pose, (0.0, 0.0)), -pose[2]])


def relative(a, b) -> np.ndarray:
    """Pose b seen from pose a (both in one parent frame): compose(a, relative(a, b)) = b."""
    return np.array([*to_local(a, b[:2]), b[2] - a[2]])
