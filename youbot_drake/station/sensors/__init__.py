"""The youBot's sensors as Drake systems: what the robot's program may read about the world."""
