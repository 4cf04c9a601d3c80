"""Wheel odometry: the wheels' angles, with slip, integrated by the forward mecanum mix.

The driver knows how far each wheel turned; the floor does not always follow (the course
saw rotation odometry drift from wheel slip). Slip is modelled as noise on each wheel's
travel, with a standard deviation proportional to that travel (`slip_fraction`). The
integrated pose starts at (0, 0, 0) where the robot starts: odometry alone does not know
where that is in the house.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from youbot_drake import ticks
from youbot_drake.planar import compose
from youbot_drake.station.driver import BaseLimits, body_twist
from youbot_drake.station.sensors.noise import NoiseStream, stream_state


@dc.dataclass
class OdometrySettings:
    # Standard deviation of each wheel's slip as a fraction of its travel in a step.
    slip_fraction: float = 0.03
    period_s: float = 0.05

    def problems(self) -> list[tuple[str, str, object]]:
        out = []
        if not 0 <= self.slip_fraction < 1:
            out.append(("slip_fraction", "a fraction in [0, 1)", self.slip_fraction))
        if not self.period_s > 0:
            out.append(("period_s", "a positive period", self.period_s))
        return out


def twist_displacement(twist, dt: float) -> np.ndarray:
    """Where a body twist held for dt takes the body, in its starting frame (exact arc)."""
    vx, vy, wz = twist
    angle = wz * dt
    if abs(angle) < 1e-9:
        a, b = 1.0, 0.0
    else:
        a, b = np.sin(angle) / angle, (1.0 - np.cos(angle)) / angle
    return np.array([(a * vx - b * vy) * dt, (b * vx + a * vy) * dt, angle])


def integrate_wheels(pose, wheel_travel_rad, limits: BaseLimits = BaseLimits()) -> np.ndarray:
    """The pose after the wheels turned by wheel_travel_rad (fl, fr, rl, rr) at constant speed."""
    return compose(pose, twist_displacement(body_twist(wheel_travel_rad, limits), 1.0))


class WheelOdometry(LeafSystem):
    """Input `wheel_angles` [4] (rad, how far each wheel turned). Outputs `wheel_angles`
    [4] (as measured: with slip) and `pose` [x, y, yaw] (integrated from (0, 0, 0))."""

    def __init__(self, settings: OdometrySettings, seed: int, limits: BaseLimits = BaseLimits()):
        super().__init__()
        self._settings = settings
        self._limits = limits
        self._true = self.DeclareVectorInputPort("wheel_angles", 4)
        self._noise = NoiseStream()  # the slip's stream, in discrete state (noise.py)
        self._rng = self.DeclareDiscreteState(stream_state(seed))
        # [last true wheel angles (4), measured wheel angles (4), pose (3)]
        self._state = self.DeclareDiscreteState(BasicVector(np.zeros(11)))
        self.DeclareInitializationDiscreteUpdateEvent(self._start)
        self.DeclarePeriodicDiscreteUpdateEvent(settings.period_s, ticks.SENSORS_S, self._update)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "wheel_angles", 4, lambda c, out: out.SetFromVector(self._read(c)[4:8]), prerequisites_of_calc=ticket
        )
        self.DeclareVectorOutputPort(
            "pose", 3, lambda c, out: out.SetFromVector(self._read(c)[8:11]), prerequisites_of_calc=ticket
        )

    def _read(self, context):
        return context.get_discrete_state(self._state).value()

    def _start(self, context, discrete_state):
        """The wheels' angles when the simulation starts count as zero travel."""
        x = np.zeros(11)
        x[0:4] = self._true.Eval(context)
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)

    def _update(self, context, discrete_state):
        true_now = self._true.Eval(context)
        x = self._read(context).copy()
        travel = true_now - x[0:4]
        rng = self._noise.load(context.get_discrete_state(self._rng).value())
        measured = travel + rng.normal(0.0, 1.0, 4) * self._settings.slip_fraction * np.abs(travel)
        discrete_state.get_mutable_vector(self._rng).SetFromVector(self._noise.store())
        x[0:4] = true_now
        x[4:8] += measured
        x[8:11] = integrate_wheels(x[8:11], measured, self._limits)
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
