"""Milestones 1.ii and 1.iii's estimator: the particle filter on beacon ranges, compass and odometry.

A thin system around `ParticleFilter` (particle_filter.py): every control period it moves the
particles by the odometry's increment since the previous period, weighs them by the beacons'
ranges and sets their yaw from the compass, and publishes the filter's mean and covariance.
Beside them it publishes one-step trilateration, the baseline the filter is measured against.

The filter lives in the abstract state, numpy Generator included, and changes only through the
`state` argument of unrestricted updates (docs/architecture.md, deterministic), so a seed fixes the run.
It starts from the first readings it gets: at the simulation's start if a beacon is heard
there already (a beacon sensor fixed by hand in a test), otherwise at the first period, once
the sensors have sampled (in a diagram, initialisation events all read the state from before
initialisation, when the beacons' ranges are still NaN). Until then `pose` is NaN; the mapper
and the mission tick after the estimator, so they never see it.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake.autonomy.estimation.particle_filter import ParticleFilter, ParticleFilterSettings, relative_pose
from youbot_drake.autonomy.estimation.scan_matching import LikelihoodField, LikelihoodFieldSettings, scan_log_likelihood
from youbot_drake.autonomy.estimation.trilateration import trilaterate
from youbot_drake.autonomy.mapping.mapper import sensor_pose
from youbot_drake.autonomy.mapping.occupancy_grid import OccupancyGrid
from youbot_drake.autonomy.values import shallow_copy
from youbot_drake.planar import position_std
from youbot_drake.youbot_model import BASE_HEIGHT_M


@dc.dataclass
class ScanMatchingSettings:
    """Weighing the particles by the lidar against the map (scan_matching.py), where no beacon
    is heard.

    The map is drawn from this filter's own estimates, so the lidar against it tells where the
    robot is relative to those estimates, not in the world: where a beacon is heard it adds
    no absolute information, only the map's errors, and it held them (house_2022 1.iii seed 0:
    weighing from the first sharp tick collapsed the cloud's spread from 12.8 to 1.6 cm in one
    tick while its error was 7 cm, against walls drawn the half second before from that very
    estimate; the error then stayed and grew to 10-16 cm, the beacon's pull a few nats against
    the scan's twenty). Where none is heard it carries the pose across on walls drawn while
    beacons held it. Not the mapper's walls, though: the mapper draws from a spread of 15 cm
    on, to have a map to plan on, and the walls it drew while the filter was converging (house_2022
    seed 2: 8-10 cm off for 15 s) held the pose 3 cm off once no beacon was heard. The scans
    are matched against the estimator's own map instead, drawn only from estimates within
    draw_position_std_m. Three more things pulled the pose even against a good map (each
    measured, see scan_matching.py): the never-seen cells right behind a wall's face, the ripple
    of point distances along a wall, and walls seen edge-on. And a map's error is the same for
    every tick that sees it, so a tick's scan counts as one independent ray (effective_rays;
    8 let the map's noise along a long wall drag the pose).
    """

    # Distances to wall faces through where their hits fell (the mapper tracks hits when
    # asked). sigma 3 cm: in offline replays of house_2022 seeds 0 and 1 closer than 5 cm.
    field: LikelihoodFieldSettings = dc.field(default_factory=lambda: LikelihoodFieldSettings(sigma_m=0.03))
    # Rebuild the likelihood field from the map this often (s): about 8 ms a build on the whole house.
    rebuild_period_s: float = 1.0
    max_rays: int = 32  # 64 gave no better estimate (offline replays of seeds 0, 1) for twice the time
    # Rays meeting their wall at a shallower angle are left out (scan_matching.scan_rays).
    min_incidence_rad: float = math.radians(20.0)
    effective_rays: float = 1.0
    # "surface": distances to where walls were seen in their cells (bilinear, on cell centres,
    # pulled the estimate half a cell into faces that lie on cell edges).
    interpolation: str = "surface"
    # Weigh only while the estimate is this sharp (m, position std): the scan refines a pose,
    # it does not choose between places (a cloud 5 cm wide, a wall's two faces 10 cm apart).
    max_position_std_m: float = 0.05
    # The estimator's map: a scan every draw_every_ticks control periods, drawn at the estimate
    # when it is this sharp (m, position std).
    draw_position_std_m: float = 0.05
    draw_every_ticks: int = 4
    # A map with fewer occupied cells than this says too little to weigh by.
    min_occupied_cells: int = 200
    # Also while a beacon is heard (see above: off).
    while_beacon_heard: bool = False


class _SharedUntilWritten:
    """An object that the copies of the abstract state share until one of them writes it.
    Drake copies a system's abstract state at each of its unrestricted updates; the
    estimator's map (1.2 MB with its hits) and likelihood field (2 MB) would otherwise be
    copied twenty times a second though they change a few times a second or once."""

    def __init__(self, value):
        self.value, self._shared = value, False

    def __deepcopy__(self, memo):
        self._shared = True
        other = _SharedUntilWritten(self.value)
        other._shared = True
        return other

    def writable(self):
        """The value, copied first if another state still holds it."""
        if self._shared:
            self.value, self._shared = copy.deepcopy(self.value), False
        return self.value


@dc.dataclass
class BeaconEstimate:
    """The abstract state: the filter and the odometry pose it last moved by. (What it
    publishes is numeric state of the system: pose, covariance, trilateration.)"""

    filter: ParticleFilter
    last_odometry: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    # Scan matching only: the estimator's map (an OccupancyGrid), the lidar's likelihood field
    # of it and when that was built, and the control periods counted since the start.
    reference: _SharedUntilWritten | None = None
    field: _SharedUntilWritten | None = None
    field_built_at: float = -math.inf
    ticks: int = 0

    # Drake copies this state twice a tick: the filter copies itself cheaply, the map and the
    # field are shared until written, and last_odometry is replaced, never written in place.
    def __deepcopy__(self, memo):
        twin = shallow_copy(self)
        twin.filter = copy.deepcopy(self.filter, memo)
        twin.reference = copy.deepcopy(self.reference, memo)
        twin.field = copy.deepcopy(self.field, memo)
        return twin


class BeaconPoseEstimator(LeafSystem):
    """Inputs `beacons.ranges` [n] (NaN = not heard), `beacons.positions` [3 n], `compass.yaw`
    [1], `odometry.pose` [3]. Outputs `pose` [x, y, yaw], `covariance` [9] (3 x 3 row-major),
    `trilateration` [x, y] (NaN when fewer than 3 beacons are heard) and `particles` (an (N, 3)
    array of the cloud's x, y, yaw; empty until the filter starts), for the harness's views."""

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
            # The lidar against a map (milestone 1.iii: where no beacon is heard, odometry alone
            # would drift): the scan, and the mapper's `grid`, whose size and place the
            # estimator's own map takes (see ScanMatchingSettings).
            self._grid = self.DeclareAbstractInputPort("grid", AbstractValue.Make(object()))
            self._scan = [self.DeclareVectorInputPort(f"hokuyo.{n}", num_rays) for n in ("angles", "ranges", "hit")]
        model = BeaconEstimate(ParticleFilter(settings, np.random.default_rng(seed), max_range_m, BASE_HEIGHT_M))
        self._estimate = self.DeclareAbstractState(AbstractValue.Make(model))
        self._timer = ticks.TickTimer(self)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.ESTIMATOR_S, self._update)
        ticket = {self.abstract_state_ticket(self._estimate)}
        # The estimate's outputs, copies of numeric state written at each update.
        self._outputs = {name: self.DeclareDiscreteState(np.full(size, np.nan))
                         for name, size in (("pose", 3), ("covariance", 9), ("trilateration", 2))}
        for name, index in self._outputs.items():
            self.DeclareStateOutputPort(name, index)
        # Computed only when read (a view reads it a few times a second), not copied every tick.
        self.DeclareAbstractOutputPort("particles", lambda: AbstractValue.Make(np.zeros((0, 3))),
                                       self._particles, prerequisites_of_calc=ticket)

    def _readings(self, context):
        return (self._ranges.Eval(context), self._positions.Eval(context).reshape(-1, 3),
                float(self._compass.Eval(context)[0]), self._odometry.Eval(context).copy())

    def _start(self, context, state):
        estimate = state.get_mutable_abstract_state(self._estimate).get_value()
        ranges, beacons, yaw, odometry = self._readings(context)
        estimate.last_odometry = odometry
        if np.isfinite(ranges).any():
            estimate.filter.initialize(ranges, beacons, yaw)
            self._publish(estimate, ranges, beacons, state)

    def _update(self, context, state):
        start = time.perf_counter()
        estimate = state.get_mutable_abstract_state(self._estimate).get_value()
        ranges, beacons, yaw, odometry = self._readings(context)
        pf = estimate.filter
        if pf.initialized:
            pf.step(relative_pose(estimate.last_odometry, odometry), ranges, beacons, yaw)
            if self._scan_matching is not None and (self._scan_matching.while_beacon_heard
                                                    or not np.isfinite(ranges).any()):
                self._weigh_by_scan(context, estimate)
        else:
            pf.initialize(ranges, beacons, yaw)
        estimate.last_odometry = odometry
        pose, covariance = self._publish(estimate, ranges, beacons, state)
        if self._scan_matching is not None and pf.initialized:
            self._draw(context, estimate, pose, covariance)
        self._timer.record(state, start)

    def _weigh_by_scan(self, context, estimate: BeaconEstimate) -> None:
        """Weighs the particles by how well the scan fits the estimator's map from each, while
        the estimate is sharp (see ScanMatchingSettings)."""
        s = self._scan_matching
        _, _, covariance = estimate.filter.estimate()
        if position_std(covariance) > s.max_position_std_m or estimate.reference is None:
            return
        t = context.get_time()
        if t - estimate.field_built_at >= s.rebuild_period_s:
            grid = estimate.reference.value
            if grid.occupied().sum() < s.min_occupied_cells:
                return
            estimate.field, estimate.field_built_at = _SharedUntilWritten(LikelihoodField(grid, s.field)), t
        if estimate.field is None:
            return
        pf = estimate.filter
        poses = np.column_stack([pf.xy, pf.yaw])
        angles, ranges, hit = (port.Eval(context) for port in self._scan)
        pf.weigh(scan_log_likelihood(estimate.field.value, poses, angles, ranges, hit > 0.5,
                                     max_rays=s.max_rays, effective_rays=s.effective_rays,
                                     interpolation=s.interpolation, min_incidence_rad=s.min_incidence_rad))

    def _draw(self, context, estimate: BeaconEstimate, pose, covariance) -> None:
        """Every draw_every_ticks periods, adds the scan to the estimator's map at the estimate
        just published, if that is sharp enough."""
        s = self._scan_matching
        estimate.ticks += 1
        if estimate.ticks % s.draw_every_ticks or position_std(covariance) > s.draw_position_std_m:
            return
        if estimate.reference is None:
            like = self._grid.Eval(context)  # the mapper's grid: its cells, size and place
            estimate.reference = _SharedUntilWritten(
                OccupancyGrid(dc.replace(like.settings, track_hits=True), like.center_xy))
        angles, ranges, hit = (port.Eval(context) for port in self._scan)
        estimate.reference.writable().update_scan(sensor_pose(pose), angles, ranges, hit > 0.5,
                                                  s.field.range_max_m)

    def _publish(self, estimate: BeaconEstimate, ranges, beacons, state):
        """Writes the filter's estimate and the trilateration baseline into the output state;
        returns (pose, covariance)."""
        xy, yaw, covariance = estimate.filter.estimate()
        fix = trilaterate(ranges, beacons, BASE_HEIGHT_M, range_std_m=self._settings.beacon_noise_std_m)
        published = {"pose": np.array([xy[0], xy[1], yaw]), "covariance": covariance.ravel(),
                     "trilateration": np.full(2, np.nan) if fix is None else fix.xy}
        for name, index in self._outputs.items():
            state.get_mutable_discrete_state(index).SetFromVector(published[name])
        return published["pose"], published["covariance"]

    def _particles(self, context, output):
        pf = context.get_abstract_state(self._estimate).get_value().filter
        output.set_value(np.column_stack([pf.xy, pf.yaw]) if pf.initialized else np.zeros((0, 3)))
