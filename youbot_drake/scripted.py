"""Scripted motions for demonstrations, tests and benchmarks.

They may read ground truth (they stand in for a person at the controls); the robot's own
program never uses this module.
"""

import numpy as np

from youbot_drake import youbot_model as ym


def scripted_motion(t: float):
    """A short demonstration that fits any house: turn on the spot, raise and lower the arm,
    close and open the gripper. Returns (drive twist, arm angles rad, gripper opening m)."""
    rest = np.array(ym.REST_POSE_RAD)
    candle = np.zeros(5)
    drive = (0.0, 0.0, 0.5 if t < 8.0 else 0.0)
    blend = np.clip((t - 1.0) / 3.0, 0.0, 1.0) * np.clip((9.0 - t) / 3.0, 0.0, 1.0)
    arm = rest + blend * (candle - rest)
    gripper = ym.GRIPPER_CLOSED_M if 3.0 < t < 6.0 else ym.GRIPPER_OPEN_M
    return drive, arm, gripper
