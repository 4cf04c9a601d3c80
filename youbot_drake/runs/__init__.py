"""Runs: the station, the robot's program and the evaluator together, with their outputs."""
