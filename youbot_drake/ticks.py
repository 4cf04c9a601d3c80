"""The order of the robot's program's stages inside each 50 ms control period.

Discrete systems that update at the same instant all read each other's state from before
that instant, so a pipeline of four stages would see readings three ticks old. The stages
tick in order instead, a millisecond apart: the sensors sample at the start of the period,
then the estimator reads them, the mapper reads the estimate, and the mission decides on
the fresh map. The plant steps every 5 ms, so every stage sees the world as it was at the
period's start, and the command reaches the driver at the next period's start.
"""

SENSORS_S = 0.0
ESTIMATOR_S = 0.001
MAPPER_S = 0.002
DECISION_S = 0.003
