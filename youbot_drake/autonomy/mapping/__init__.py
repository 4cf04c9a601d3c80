"""The robot's map: a log-odds occupancy grid built from lidar scans at the estimated pose."""
