"""The order of the robot's program's stages inside each 50 ms control period.

Discrete systems that update at the same instant all read each other's state from before
that instant, so a pipeline of four stages would see readings three ticks old. The stages
tick in order instead, a millisecond apart: the sensors sample at the start of the period,
then the estimator reads them, the mapper reads the estimate, and the mission decides on
the fresh map; last the planner and the grasp controller act on the mission's requests. The
sensors sample half a millisecond after the period's start, after the
plant's step and the driver's update at that instant, so what they read is the world at the
period's start (the plant steps every 5 ms: nothing moves between the stages). The command
reaches the driver at the next period's start.
"""

import time

SENSORS_S = 0.0005
ESTIMATOR_S = 0.001
MAPPER_S = 0.002
DECISION_S = 0.003
ACTION_S = 0.004


class TickTimer:
    """The wall time (s) of a system's last control tick, in its context: a discrete state and an
    output port, both `tick_seconds` [1]. The run logs the port; keeping the figure in the context
    (not in a list on the system) gives two simulators of one diagram their own timings.

        timer = TickTimer(self)                      # in the constructor
        start = time.perf_counter()                  # at the top of the tick's update
        ...
        timer.record(state, start)                   # at its end (state: State or DiscreteValues)
    """

    def __init__(self, system):
        self.index = system.DeclareDiscreteState(1)
        system.DeclareStateOutputPort("tick_seconds", self.index)

    def record(self, state, start: float) -> None:
        elapsed = time.perf_counter() - start
        if hasattr(state, "get_mutable_discrete_state"):  # an unrestricted update's State
            state.get_mutable_discrete_state(self.index).SetAtIndex(0, elapsed)
        else:  # a discrete update's DiscreteValues
            state.get_mutable_vector(self.index).SetAtIndex(0, elapsed)
