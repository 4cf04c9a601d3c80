"""Pose estimators: every one outputs `pose` [x, y, yaw] and `covariance` [3 x 3, row-major]."""
