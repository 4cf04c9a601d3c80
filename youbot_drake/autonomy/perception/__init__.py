"""What the robot makes of its sensors: round tables in the map, objects in the depth points."""
