"""The robot's manipulation core: its own arm kinematics and IK, and pick/place motion plans."""
