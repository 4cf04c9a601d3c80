"""Milestone 1.i's estimator: the GPS position and the compass yaw, passed through."""

import time

import numpy as np
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks

# The course's GPS and compass are exact; a small floor keeps consumers' maths well posed.
GPS_VARIANCE = (1e-6, 1e-6, 1e-6)


class GpsPoseEstimator(LeafSystem):
    """Inputs `gps.position` [x, y, z], `compass.yaw` [rad]. Outputs `pose`, `covariance`."""

    def __init__(self, period_s: float):
        super().__init__()
        self._gps = self.DeclareVectorInputPort("gps.position", 3)
        self._compass = self.DeclareVectorInputPort("compass.yaw", 1)
        self._pose = self.DeclareDiscreteState(3)
        self._timer = ticks.TickTimer(self)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, ticks.ESTIMATOR_S, self._update)
        self.DeclareStateOutputPort("pose", self._pose)
        self.DeclareVectorOutputPort(
            "covariance", 9, lambda c, out: out.SetFromVector(np.diag(GPS_VARIANCE).ravel()),
            prerequisites_of_calc={self.nothing_ticket()},
        )

    def _update(self, context, discrete_state):
        start = time.perf_counter()
        x, y, _ = self._gps.Eval(context)
        discrete_state.get_mutable_vector(self._pose).SetFromVector([x, y, self._compass.Eval(context)[0]])
        self._timer.record(discrete_state, start)
