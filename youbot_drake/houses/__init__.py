"""Random houses that follow the course's assumptions (`youbot-drake houses`): floor plans
(layout.py), tables, objects, beacons and a start (furnish.py), the measured checks
(checks.py), scenario files (generate.py). Harness side: ground truth for runs and sweeps."""
