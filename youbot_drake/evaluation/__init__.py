"""The evaluator's side: ground truth from the scenario, and the metrics of a run. Never the robot's."""
