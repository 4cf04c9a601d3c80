"""Small planar helpers shared by the estimator, the planner and the evaluator."""

import numpy as np


def wrap_angle(angle):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def position_std(covariance) -> float:
    """The position standard deviation (m) of a pose covariance [3 x 3 or 9, x y yaw]."""
    c = np.asarray(covariance, dtype=float).reshape(3, 3)
    return float(np.sqrt(max(c[0, 0] + c[1, 1], 0.0)))
