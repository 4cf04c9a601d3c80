"""The order of the robot's program's stages inside each 50 ms control period.

Discrete systems that update at the same instant all read each other's state from before
that instant, so a pipeline of four stages would see readings three ticks old. The stages
tick in order instead, a millisecond apart: the sensors sample at the start of the period,
then the estimator reads them, the mapper reads the estimate, and the mission decides on
the fresh map. The sensors sample half a millisecond after the period's start, after the
plant's step and the driver's update at that instant, so what they read is the world at the
period's start (the plant steps every 5 ms: nothing moves between the stages). The command
reaches the driver at the next period's start.
"""

SENSORS_S = 0.0005
ESTIMATOR_S = 0.001
MAPPER_S = 0.002
DECISION_S = 0.003
