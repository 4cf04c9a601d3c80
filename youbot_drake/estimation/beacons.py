"""Milestones 1.ii and 1.iii's estimator: the particle filter on beacon ranges, compass and odometry.

A thin system around `ParticleFilter` (particle_filter.py): every control period it moves the
particles by the odometry's increment since the previous period, weighs them by the beacons'
ranges and sets their yaw from the compass, and publishes the filter's mean and covariance.
Beside them it publishes one-step trilateration, the baseline the filter is measured against.

The filter lives in the abstract state, numpy Generator included, and changes only through the
`state` argument of unrestricted updates (DESIGN.md, principle 5), so a seed fixes the run.
It starts from the first readings it gets: at the simulation's start if a beacon is heard
there already (a beacon sensor fixed by hand in a test), otherwise at the first period, once
the sensors have sampled (in a diagram, initialisation events all read the state from before
initialisation, when the beacons' ranges are still NaN). Until then `pose` is NaN; the mapper
and the mission tick after the estimator, so they never see it.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.estimation.particle_filter import ParticleFilter, ParticleFilterSettings, relative_pose
from youbot_drake.estimation.scan_matching import LikelihoodField, LikelihoodFieldSettings, scan_log_likelihood
from youbot_drake.estimation.trilateration import trilaterate
from youbot_drake.planar import position_std
from youbot_drake.youbot_model import BASE_HEIGHT_M


@dc.dataclass
class ScanMatchingSettings:
    """Weighing the particles by the lidar against the map (scan_matching.py)."""

    field: LikelihoodFieldSettings = dc.field(default_factory=LikelihoodFieldSettings)
    # Rebuild the likelihood field from the map this often (s): about 4 ms a build.
    rebuild_period_s: float = 1.0
    max_rays: int = 32
    effective_rays: float = 8.0
    # 32 rays: 64 cost the control tick 2 ms more (median 5.7 ms, over the 5 ms budget).
    # "surface": distances to where walls were seen in their cells (bilinear, on cell centres,
    # pulled the estimate half a cell into faces that lie on cell edges).
    interpolation: str = "surface"
    # Only once the estimate is this sharp (m, position std), as the mapper.
    max_position_std_m: float = 0.15
    # A map with fewer occupied cells than this says too little to weigh by.
    min_occupied_cells: int = 200


@dc.dataclass
class BeaconEstimate:
    """The abstract state: the filter, the odometry pose it last moved by, and its outputs."""

    filter: ParticleFilter
    last_odometry: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    pose: np.ndarray = dc.field(default_factory=lambda: np.full(3, np.nan))
    covariance: np.ndarray = dc.field(default_factory=lambda: np.full(9, np.nan))
    trilateration: np.ndarray = dc.field(default_factory=lambda: np.full(2, np.nan))
    # The lidar's likelihood field of the map, and when it was built (scan matching only).
    field: LikelihoodField | None = None
    field_built_at: float = -math.inf


class BeaconPoseEstimator(LeafSystem):
    """Inputs `beacons.ranges` [n] (NaN = not heard), `beacons.positions` [3 n], `compass.yaw`
    [1], `odometry.pose` [3]. Outputs `pose` [x, y, yaw], `covariance` [9] (3 x 3 row-major)
    and `trilateration` [x, y] (NaN when fewer than 3 beacons are heard)."""

    def __init__(self, period_s: float, settings: ParticleFilterSettings = ParticleFilterSettings(),
                 max_range_m: float = math.inf, seed: int = 0, num_beacons: int = 3,
                 scan_matching: ScanMatchingSettings | None = None, num_rays: int = 512):
        super().__init__()
        self._settings = settings
        self._scan_matching = scan_matching
        self._ranges = self.DeclareVectorInputPort("beacons.ranges", num_beacons)
        self._positions = self.DeclareVectorInputPort("beacons.positions", 3 * num_beacons)
        self._compass = self.DeclareVectorInputPort("compass.yaw", 1)
        self._odometry = self.DeclareVectorInputPort("odometry.pose", 3)
        if scan_matching is not None:
            # The lidar against the map built so far (milestone 1.iii: where no beacon is heard,
            # odometry alone would drift): the map's `grid` and the scan.
            self._grid = self.DeclareAbstractInputPort("grid", AbstractValue.Make(object()))
            self._scan = [self.DeclareVectorInputPort(f"hokuyo.{n}", num_rays) for n in ("angles", "ranges", "hit")]
        model = BeaconEstimate(ParticleFilter(settings, np.random.default_rng(seed), max_range_m, BASE_HEIGHT_M))
        self._estimate = self.DeclareAbstractState(AbstractValue.Make(model))
        self.update_seconds: list[float] = []  # wall time of each periodic update, for the tick metrics
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.ESTIMATOR_S, self._update)
        ticket = {self.abstract_state_ticket(self._estimate)}
        for name, size, field in (("pose", 3, "pose"), ("covariance", 9, "covariance"),
                                  ("trilateration", 2, "trilateration")):
            self.DeclareVectorOutputPort(name, size, self._output(field), prerequisites_of_calc=ticket)

    def _readings(self, context):
        return (self._ranges.Eval(context), self._positions.Eval(context).reshape(-1, 3),
                float(self._compass.Eval(context)[0]), self._odometry.Eval(context).copy())

    def _start(self, context, state):
        estimate = state.get_mutable_abstract_state(self._estimate).get_value()
        ranges, beacons, yaw, odometry = self._readings(context)
        estimate.last_odometry = odometry
        if np.isfinite(ranges).any():
            estimate.filter.initialize(ranges, beacons, yaw)
            self._publish(estimate, ranges, beacons)

    def _update(self, context, state):
        start = time.perf_counter()
        estimate = state.get_mutable_abstract_state(self._estimate).get_value()
        ranges, beacons, yaw, odometry = self._readings(context)
        pf = estimate.filter
        if pf.initialized:
            pf.step(relative_pose(estimate.last_odometry, odometry), ranges, beacons, yaw)
            if self._scan_matching is not None:
                self._weigh_by_scan(context, estimate)
        else:
            pf.initialize(ranges, beacons, yaw)
        estimate.last_odometry = odometry
        self._publish(estimate, ranges, beacons)
        self.update_seconds.append(time.perf_counter() - start)

    def _weigh_by_scan(self, context, estimate: BeaconEstimate) -> None:
        """Weighs the particles by how well the scan fits the map from each, once the estimate
        is sharp enough for the map to mean anything (the mapper draws only then, too)."""
        s = self._scan_matching
        _, _, covariance = estimate.filter.estimate()
        if position_std(covariance) > s.max_position_std_m:
            return
        t = context.get_time()
        if t - estimate.field_built_at >= s.rebuild_period_s:
            grid = self._grid.Eval(context)
            if grid.occupied().sum() < s.min_occupied_cells:
                return
            estimate.field, estimate.field_built_at = LikelihoodField(grid, s.field), t
        if estimate.field is None:
            return
        pf = estimate.filter
        poses = np.column_stack([pf.xy, pf.yaw])
        angles, ranges, hit = (port.Eval(context) for port in self._scan)
        pf.weigh(scan_log_likelihood(estimate.field, poses, angles, ranges, hit > 0.5,
                                     max_rays=s.max_rays, effective_rays=s.effective_rays,
                                     interpolation=s.interpolation))

    def _publish(self, estimate: BeaconEstimate, ranges, beacons):
        xy, yaw, covariance = estimate.filter.estimate()
        estimate.pose = np.array([xy[0], xy[1], yaw])
        estimate.covariance = covariance.ravel()
        fix = trilaterate(ranges, beacons, BASE_HEIGHT_M, range_std_m=self._settings.beacon_noise_std_m)
        estimate.trilateration = np.full(2, np.nan) if fix is None else fix.xy

    def _output(self, field: str):
        def calc(context, output):
            output.SetFromVector(getattr(context.get_abstract_state(self._estimate).get_value(), field))
        return calc
