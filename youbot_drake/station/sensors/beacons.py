"""Radio beacons (the course's `youbot_beacon`): noisy 3-D ranges to known beacons.

Each control step the sensor returns the distance from the robot's base centre to every
beacon plus independent N(0, noise_std_m) noise; with a range limit (milestone 1.iii) a beacon
further away returns NaN (not heard). The beacons' positions are published too: the course
lets the robot read them. The noise stream is numeric discrete state (noise.py).
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from youbot_drake import ticks
from youbot_drake.station.sensors.noise import NoiseStream, stream_state


@dc.dataclass
class BeaconSettings:
    noise_std_m: float = 0.01
    # Beyond this range (m) a beacon is not heard; inf: always heard (1.ii). 1.iii uses 5.
    max_range_m: float = math.inf
    period_s: float = 0.05

    def problems(self) -> list[tuple[str, str, object]]:
        out = []
        if not self.noise_std_m >= 0:
            out.append(("noise_std_m", "a standard deviation >= 0", self.noise_std_m))
        if not self.max_range_m > 0:
            out.append(("max_range_m", "a positive range (.inf for unlimited)", self.max_range_m))
        if not self.period_s > 0:
            out.append(("period_s", "a positive period", self.period_s))
        return out


def beacon_ranges(base_xyz, beacons_xyz, noise, max_range_m: float) -> np.ndarray:
    """True 3-D ranges plus the given noise draws; NaN for beacons beyond max_range_m."""
    true = np.linalg.norm(np.asarray(beacons_xyz) - np.asarray(base_xyz), axis=1)
    return np.where(true <= max_range_m, true + noise, np.nan)


class BeaconRangeSensor(LeafSystem):
    """Input `base_position` [x, y, z] of the base centre (world). Outputs `ranges` [n]
    (m, NaN = not heard) and `positions` [3 n] (the beacons' x, y, z, beacon after beacon)."""

    def __init__(self, beacons_xyz, settings: BeaconSettings, seed: int):
        super().__init__()
        self._beacons = np.array(beacons_xyz, dtype=float).reshape(-1, 3)
        self._settings = settings
        n = len(self._beacons)
        self._position = self.DeclareVectorInputPort("base_position", 3)
        self._noise = NoiseStream()
        self._rng = self.DeclareDiscreteState(stream_state(seed))
        self._ranges = self.DeclareDiscreteState(BasicVector(np.full(n, np.nan)))
        self.DeclarePeriodicDiscreteUpdateEvent(settings.period_s, ticks.SENSORS_S, self._update)
        self.DeclareVectorOutputPort(
            "ranges", n, self._calc_ranges, prerequisites_of_calc={self.discrete_state_ticket(self._ranges)}
        )
        self.DeclareVectorOutputPort(
            "positions", 3 * n, lambda context, out: out.SetFromVector(self._beacons.ravel()),
            prerequisites_of_calc={self.nothing_ticket()},
        )

    def _update(self, context, discrete_state):
        rng = self._noise.load(context.get_discrete_state(self._rng).value())
        noise = rng.normal(0.0, self._settings.noise_std_m, len(self._beacons))
        discrete_state.get_mutable_vector(self._rng).SetFromVector(self._noise.store())
        ranges = beacon_ranges(self._position.Eval(context), self._beacons, noise, self._settings.max_range_m)
        discrete_state.get_mutable_vector(self._ranges).SetFromVector(ranges)

    def _calc_ranges(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._ranges).value())
