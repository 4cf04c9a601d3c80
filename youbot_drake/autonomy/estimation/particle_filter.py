"""Monte Carlo localisation on beacon ranges, the compass and wheel odometry (1.ii, 1.iii).

A plain numpy particle filter over the base's planar pose (x, y, yaw), vectorised over the
particles. Each control step:
- `predict`: every particle moves by the odometry's increment (in the robot's frame at the
  previous step, see `relative_pose`) plus noise that grows with the travel and the rotation,
  with a floor so that a robot standing still keeps a spread of hypotheses;
- `update`: the compass sets the particles' yaw, the heard ranges weigh them (Gaussian in
  the 3-D range, the base centre sitting 0.046 m above the beacons; log-weights throughout),
  and with a range limit the beacons not heard weigh them too (the robot is beyond that limit);
- `resample`: systematic (low-variance) resampling when the effective sample size is low.

Modelling choices, and why they suit the course:
- Wheel slip: where the base rubs a wall or a table while it turns, the wheels spin but the
  base is pushed: the odometry then reports a pure rotation while the base slides (house_2022
  1.iii seed 1: 19 cm in 3 s beside a wall, the odometry's yaw rate twice the compass's). The
  compass shows it: `step` compares the odometry's yaw increment with the compass's and widens
  that step's translation noise by slip_translation_m_per_rad times the difference (a base
  turning about a point up to about half its length away). Off the walls the two agree within
  0.003 rad a step (the wheels' own slip), which widens the noise by about a millimetre.
- Compass: the course's compass is exact, so it is used as the yaw proposal: each update
  draws the particles' yaw from N(compass, compass_noise_std_rad). Their weights need no
  correction for it because the motion model's yaw spread is far wider than the compass's.
  The odometry's own yaw then only matters through each step's increment, never through its
  accumulated drift. Without a compass reading (NaN), the yaw follows the motion model.
- Not heard (NaN): with no range limit (1.ii) a missing range says nothing and is skipped; a
  step with no range at all leaves the weights as they were, so the estimate follows odometry.
  With a range limit (1.iii) a beacon not heard means it is further than the limit: a soft
  step of width range_limit_softness_m, log Phi((range - limit) / softness).
- Placing particles from readings, never from the true pose (`initialize`, recovery):
  3 beacons heard: a Gaussian around a trilateration (its covariance, widened); 2: around the
  two crossings of their range circles; 1: on its range ring; none: anywhere. Always inside
  `search_box` and outside the disks of the beacons not heard (with a range limit).
- `search_box`: the course says the house is a 15 x 15 m square (docs/robot.md), and its
  beacons stand inside it; with the house's sides along the world axes (the course's frame)
  the robot is then within [max(beacons) - 15, min(beacons) + 15] on each axis. In house_2022
  that is x in [-7.7, 7.7], y in [-10, 7.7]: it holds for any layout of the beacons inside the
  house. (A 15 m square around the beacons' centroid would be tighter, but in house_2022 it
  stops at y = 6.73 and leaves out the north of the house, where a robot may stand.)
  At house_2022's start only Beacon1 is heard: while the robot drives along a line, a point
  on the ring and its mirror image across the line through the beacon stay equally likely;
  once the path bends, odometry with the compass tells them apart.
- Range likelihood: Gaussian, range_likelihood_inflation (3) times wider than the sensor's
  0.01 m noise. At the true width a 1000-particle cloud keeps too few particles in each
  hypothesis and loses the true one now and then (see the setting's comment for the figures).
- Recovery: the filter counts itself lost when the heard ranges are unlikely under the whole
  cloud, i.e. the weighted mean likelihood is below that of a miss by lost_residual_sigmas
  likelihood widths on every heard beacon, for lost_steps steps running. It then replaces
  its least likely recovery_fraction of particles with fresh ones placed from the readings
  (with one beacon: half of them the cloud's own particles moved radially onto the heard ring,
  half anywhere on it) and weighs the whole set afresh.
- Every draw comes from the Generator it is given: a seed fixes the run.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from scipy.special import log_ndtr

from youbot_drake.autonomy.estimation.trilateration import (
    circle_intersections, horizontal_ranges, predicted_ranges, trilaterate,
)
from youbot_drake.autonomy.values import shallow_copy
from youbot_drake.youbot_model import BASE_HEIGHT_M
from youbot_drake.planar import relative, wrap_angle  # wrap_angle: also this module's API


@dc.dataclass
class ParticleFilterSettings:
    n_particles: int = 1000
    # Motion model: the error of one step's odometry increment, as standard deviations.
    # The odometry's wheel slip (3 % of each wheel's travel) makes about 1.5 % of the base's.
    translation_noise_fraction: float = 0.03  # of the step's travel, along and across (m/m)
    translation_noise_floor_m: float = 0.001  # per step, standing still too: keeps particles apart
    rotation_noise_fraction: float = 0.05  # of the step's rotation (rad/rad)
    rotation_noise_per_m: float = 0.05  # slip turns the base as it drives (rad per m of travel)
    rotation_noise_floor_rad: float = 0.001  # per step
    # Slip against the world (see the module): translation noise per rad of disagreement
    # between the odometry's and the compass's yaw increments (m/rad).
    slip_translation_m_per_rad: float = 0.4
    # Measurement models.
    beacon_noise_std_m: float = 0.01  # the sensor's (docs/robot.md)
    # The range likelihood is this many times wider than the sensor's noise: a 1 cm likelihood
    # leaves too few particles in each hypothesis, and the filter then loses the true one
    # (measured on a 1.iii drive from the one-beacon start, 40 runs: 15 % lost it at 1x, none at
    # 2x or 3x; on a 1.ii drive the error shrank too, 3.4 -> 2.2 mm RMSE: less impoverishment).
    range_likelihood_inflation: float = 3.0
    compass_noise_std_rad: float = 0.001  # the course's compass is exact; a floor keeps yaws apart
    range_limit_softness_m: float = 0.05  # width of the "beyond the range limit" step
    # Resample when the effective sample size falls below this fraction of n_particles.
    resample_ess_fraction: float = 0.5
    # Particles placed from readings: spread = seed_spread_factor x the readings' own
    # uncertainty (trilateration covariance, or the range noise across a ring), at least the floor.
    seed_spread_factor: float = 3.0
    seed_spread_floor_m: float = 0.02
    house_size_m: float = 15.0  # the course's house: a closed 15 x 15 m square
    # Lost: the heard ranges miss the whole cloud by this many noise deviations, this many steps.
    lost_residual_sigmas: float = 5.0
    lost_steps: int = 3
    recovery_fraction: float = 0.2  # of the particles, placed afresh when lost

    def problems(self) -> list[tuple[str, str, object]]:
        out = []
        if not (isinstance(self.n_particles, int) and self.n_particles >= 2):
            out.append(("n_particles", "an integer >= 2", self.n_particles))
        for key in ("translation_noise_fraction", "translation_noise_floor_m", "rotation_noise_fraction",
                    "rotation_noise_per_m", "rotation_noise_floor_rad", "slip_translation_m_per_rad"):
            if not getattr(self, key) >= 0:
                out.append((key, "a standard deviation >= 0", getattr(self, key)))
        for key in ("beacon_noise_std_m", "range_likelihood_inflation", "compass_noise_std_rad",
                    "range_limit_softness_m", "seed_spread_factor", "seed_spread_floor_m", "house_size_m",
                    "lost_residual_sigmas"):
            if not getattr(self, key) > 0:
                out.append((key, "a positive number", getattr(self, key)))
        if not 0 < self.resample_ess_fraction <= 1:
            out.append(("resample_ess_fraction", "a fraction in (0, 1]", self.resample_ess_fraction))
        if not (isinstance(self.lost_steps, int) and self.lost_steps >= 1):
            out.append(("lost_steps", "an integer >= 1", self.lost_steps))
        if not 0 < self.recovery_fraction <= 1:
            out.append(("recovery_fraction", "a fraction in (0, 1]", self.recovery_fraction))
        return out


def relative_pose(previous, current) -> np.ndarray:
    """The increment (dx, dy, dyaw) from pose previous to pose current, in previous' frame:
    planar.compose(previous, relative_pose(previous, current)) == current (yaw wrapped)."""
    increment = relative(previous, current)
    increment[2] = wrap_angle(increment[2])
    return increment


def search_box(beacons_xyz, house_size_m: float = 15.0) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) corners of where a robot can be in an axis-aligned square house of this
    size with every beacon inside it (see the module's docstring)."""
    xy = np.asarray(beacons_xyz, dtype=float).reshape(-1, 3)[:, :2]
    low, high = xy.max(axis=0) - house_size_m, xy.min(axis=0) + house_size_m
    # Beacons spread wider than the house: the house's size is wrong; fall back on their span.
    bad = low > high
    low[bad], high[bad] = xy.min(axis=0)[bad], xy.max(axis=0)[bad]
    return low, high


class ParticleFilter:
    """Particles `xy` [N, 2], `yaw` [N] and normalised `log_weights` [N]; see the module."""

    def __init__(self, settings: ParticleFilterSettings, rng, max_range_m: float = math.inf,
                 base_height_m: float = BASE_HEIGHT_M):
        problems = settings.problems()
        if problems:
            raise ValueError("ParticleFilterSettings: "
                             + "; ".join(f"{k}: expected {e}, got {v!r}" for k, e, v in problems))
        self.settings = settings
        # A Generator, or a seed for one; never fresh entropy: the run must repeat.
        if rng is None:
            raise ValueError("ParticleFilter needs a numpy Generator or a seed")
        self.rng = np.random.default_rng(rng)
        self.max_range_m = float(max_range_m)
        self.base_height_m = float(base_height_m)
        n = settings.n_particles
        self.xy = np.zeros((n, 2))
        self.yaw = np.zeros(n)
        self.log_weights = np.full(n, -math.log(n))
        self.initialized = False
        self.lost_count = 0  # steps running with the heard ranges unlikely under the cloud
        self.recoveries = 0
        self.last_compass_yaw = math.nan  # the last update's compass reading, for the slip

    def __deepcopy__(self, memo):
        """A copy whose steps draw what this filter's would. Drake copies the estimator's
        state twice a tick: the copy shares the particles' arrays, which the filter never
        writes in place (each step binds new ones; shared ones are made read-only, so that a
        write in place fails instead of changing both), and moves the generator's state into
        a new generator (~20 us, where deepcopy's pickle of the generator took ~55 us). The
        settings are shared: the filter never changes them."""
        twin = shallow_copy(self)
        for value in self.__dict__.values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        bits = type(self.rng.bit_generator)(0)
        bits.state = self.rng.bit_generator.state
        twin.rng = np.random.Generator(bits)
        return twin

    # --- the filter's steps -------------------------------------------------------------

    def initialize(self, ranges, beacons_xyz, yaw) -> None:
        """Particles placed from the first readings (ranges [n], NaN = not heard; yaw, NaN = none)."""
        ranges, beacons, heard = self._readings(ranges, beacons_xyz)
        n = self.settings.n_particles
        self.xy = self._seed(n, ranges, beacons, heard, from_cloud=False)
        if np.isfinite(yaw):
            self.yaw = wrap_angle(yaw + self.settings.compass_noise_std_rad * self.rng.standard_normal(n))
        else:
            self.yaw = self.rng.uniform(-np.pi, np.pi, n)
        self.initialized = True
        self.lost_count = 0
        self.last_compass_yaw = float(yaw)
        log_likelihood, _ = self._log_likelihood(ranges, beacons, heard)
        self.log_weights = _normalised(log_likelihood)
        self.resample()

    def predict(self, odometry_delta_xyyaw, slip_rad: float = 0.0) -> None:
        """Moves every particle by the odometry increment (dx, dy, dyaw, in the robot's frame
        at the previous step) with noise proportional to the motion, and to slip_rad, how far
        (rad) the odometry's yaw increment is from the true one (the compass's; see the module)."""
        self._require_initialized()
        dx, dy, dyaw = np.asarray(odometry_delta_xyyaw, dtype=float)
        s = self.settings
        travel = math.hypot(dx, dy)
        translation_std = (s.translation_noise_floor_m + s.translation_noise_fraction * travel
                           + s.slip_translation_m_per_rad * abs(slip_rad))
        rotation_std = (s.rotation_noise_floor_rad + s.rotation_noise_fraction * abs(dyaw)
                        + s.rotation_noise_per_m * travel)
        noise = self.rng.standard_normal((len(self.yaw), 3))
        step_x = dx + translation_std * noise[:, 0]
        step_y = dy + translation_std * noise[:, 1]
        c, sn = np.cos(self.yaw), np.sin(self.yaw)
        xy = self.xy.copy()  # a new array: copies of the filter may share the old one
        xy[:, 0] += c * step_x - sn * step_y
        xy[:, 1] += sn * step_x + c * step_y
        self.xy = xy
        self.yaw = wrap_angle(self.yaw + dyaw + rotation_std * noise[:, 2])

    def update(self, ranges, beacons_xyz, yaw) -> None:
        """Weighs the particles by one step's readings; recovers when lost (see the module)."""
        self._require_initialized()
        ranges, beacons, heard = self._readings(ranges, beacons_xyz)
        s = self.settings
        self.last_compass_yaw = float(yaw)
        if np.isfinite(yaw):
            self.yaw = wrap_angle(yaw + s.compass_noise_std_rad * self.rng.standard_normal(len(self.yaw)))
        n_heard = int(heard.sum())
        if n_heard == 0 and not math.isfinite(self.max_range_m):
            return
        log_likelihood, heard_log_likelihood = self._log_likelihood(ranges, beacons, heard)
        if n_heard:
            # log of the heard ranges' likelihood averaged over the cloud (the same units as
            # the particles' log-likelihoods: the Gaussian's constant left out on both sides).
            log_mean = logsumexp(self.log_weights + heard_log_likelihood)
            lost = log_mean < -0.5 * s.lost_residual_sigmas**2 * n_heard
            self.lost_count = self.lost_count + 1 if lost else 0
        self.log_weights = _normalised(self.log_weights + log_likelihood)
        if self.lost_count >= s.lost_steps:
            self._recover(ranges, beacons, heard, yaw)

    def weigh(self, log_likelihood) -> None:
        """Weighs the particles by any other reading's log-likelihood [N] (the lidar against
        the map, say), then resamples if the weights have grown uneven."""
        self._require_initialized()
        self.log_weights = _normalised(self.log_weights + np.asarray(log_likelihood, dtype=float))
        self.resample()

    def effective_sample_size(self) -> float:
        return float(1.0 / np.sum(np.exp(2.0 * self.log_weights)))

    def resample(self, force: bool = False) -> bool:
        """Systematic resampling when the effective sample size is below the threshold (or
        force); returns whether it resampled."""
        n = len(self.yaw)
        if not force and self.effective_sample_size() >= self.settings.resample_ess_fraction * n:
            return False
        cumulative = np.cumsum(np.exp(self.log_weights))
        positions = (self.rng.random() + np.arange(n)) / n * cumulative[-1]
        index = np.minimum(np.searchsorted(cumulative, positions), n - 1)
        self.xy = self.xy[index]
        self.yaw = self.yaw[index]
        self.log_weights = np.full(n, -math.log(n))
        return True

    def step(self, odometry_delta_xyyaw, ranges, beacons_xyz, yaw) -> None:
        """predict, update, resample: one control step. The slip is the odometry's yaw
        increment minus the compass's since the previous step (0 without both readings)."""
        slip = 0.0
        if np.isfinite(yaw) and np.isfinite(self.last_compass_yaw):
            slip = float(wrap_angle(odometry_delta_xyyaw[2] - (yaw - self.last_compass_yaw)))
        self.predict(odometry_delta_xyyaw, slip)
        self.update(ranges, beacons_xyz, yaw)
        self.resample()

    def estimate(self) -> tuple[np.ndarray, float, np.ndarray]:
        """(weighted mean xy [2], circular mean yaw, covariance [3, 3] of x, y, yaw)."""
        self._require_initialized()
        w = np.exp(self.log_weights)
        xy = w @ self.xy
        yaw = math.atan2(w @ np.sin(self.yaw), w @ np.cos(self.yaw))
        deviation = np.column_stack([self.xy - xy, wrap_angle(self.yaw - yaw)])
        covariance = (deviation * w[:, None]).T @ deviation
        return xy, yaw, covariance

    # --- placing particles from readings -------------------------------------------------

    def _seed(self, m: int, ranges, beacons, heard, from_cloud: bool) -> np.ndarray:
        """m positions [m, 2] drawn from what the readings allow (see the module)."""
        s = self.settings
        rng = self.rng
        centres, rho = beacons[heard, :2], horizontal_ranges(ranges[heard], beacons[heard], self.base_height_m)
        low, high = search_box(beacons, s.house_size_m)
        count = 4 * m  # candidates: those outside the box or in a silent beacon's disk are dropped
        candidates = None
        if len(rho) >= 3:
            fix = trilaterate(ranges, beacons, self.base_height_m, range_std_m=s.beacon_noise_std_m)
            if fix is not None:
                candidates = self._gaussian(fix.xy, fix.covariance, count)
        elif len(rho) == 2:
            crossings = circle_intersections(centres[0], rho[0], centres[1], rho[1])
            fixes = [trilaterate(ranges, beacons, self.base_height_m, guess_xy=c, range_std_m=s.beacon_noise_std_m)
                     for c in crossings]
            fixes = [f for f in fixes if f is not None]
            if fixes:
                which = rng.integers(0, len(fixes), count)
                draws = [self._gaussian(f.xy, f.covariance, count) for f in fixes]
                candidates = np.stack(draws)[which, np.arange(count)]
        if candidates is None and len(rho) >= 1:
            nearest = int(np.argmin(rho))  # the shortest ring: the densest particles
            centre, radius = centres[nearest], rho[nearest]
            radial_std = max(s.seed_spread_factor * s.beacon_noise_std_m, s.seed_spread_floor_m)
            angles = rng.uniform(-np.pi, np.pi, count)
            if from_cloud:
                # Half: the cloud's own particles, moved radially onto the ring.
                picks = rng.choice(len(self.yaw), count // 2, p=np.exp(self.log_weights - logsumexp(self.log_weights)))
                offset = self.xy[picks] - centre
                angles[: count // 2] = np.arctan2(offset[:, 1], offset[:, 0])
            radii = radius + radial_std * rng.standard_normal(count)
            candidates = centre + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
            candidates = candidates[rng.permutation(count)]
        if candidates is None:
            candidates = rng.uniform(low, high, (count, 2))
        return self._admissible(candidates, m, beacons, heard, low, high)

    def _gaussian(self, mean, covariance, count: int) -> np.ndarray:
        s = self.settings
        spread = s.seed_spread_factor**2 * covariance + s.seed_spread_floor_m**2 * np.eye(2)
        return mean + self.rng.standard_normal((count, 2)) @ np.linalg.cholesky(spread).T

    def _admissible(self, candidates, m: int, beacons, heard, low, high) -> np.ndarray:
        """The first m candidates inside the box and outside the silent beacons' disks."""
        ok = np.all((candidates >= low) & (candidates <= high), axis=1)
        if math.isfinite(self.max_range_m) and not heard.all():
            predicted = predicted_ranges(candidates, beacons[~heard], self.base_height_m)
            ok &= np.all(predicted > self.max_range_m, axis=1)
        index = np.flatnonzero(ok)
        if len(index) >= m:
            return candidates[index[:m]]
        if len(index):
            return candidates[self.rng.choice(index, m)]
        return candidates[:m]  # nothing fits the assumptions: trust the ranges alone

    def _recover(self, ranges, beacons, heard, yaw) -> None:
        n = len(self.yaw)
        m = max(1, round(self.settings.recovery_fraction * n))
        worst = np.argsort(self.log_weights, kind="stable")[:m]
        fresh = self._seed(m, ranges, beacons, heard, from_cloud=True)
        if not np.isfinite(yaw):
            _, mean_yaw, _ = self.estimate()
            yaw = mean_yaw
        xy, yaws = self.xy.copy(), self.yaw.copy()  # new arrays: copies may share the old ones
        xy[worst] = fresh
        yaws[worst] = wrap_angle(yaw + self.settings.compass_noise_std_rad * self.rng.standard_normal(m))
        self.xy, self.yaw = xy, yaws
        log_likelihood, _ = self._log_likelihood(ranges, beacons, heard)
        self.log_weights = _normalised(log_likelihood)
        self.lost_count = 0
        self.recoveries += 1

    # --- models -----------------------------------------------------------------------------

    def _log_likelihood(self, ranges, beacons, heard, xy=None):
        """(log-likelihood [N] of all readings, of the heard ranges alone), constants left out."""
        s = self.settings
        predicted = predicted_ranges(self.xy if xy is None else xy, beacons, self.base_height_m)
        z = (predicted[:, heard] - ranges[heard]) / (s.beacon_noise_std_m * s.range_likelihood_inflation)
        heard_log_likelihood = -0.5 * np.einsum("ij,ij->i", z, z)
        if math.isfinite(self.max_range_m) and not heard.all():
            beyond = (predicted[:, ~heard] - self.max_range_m) / s.range_limit_softness_m
            return heard_log_likelihood + log_ndtr(beyond).sum(axis=1), heard_log_likelihood
        return heard_log_likelihood, heard_log_likelihood

    @staticmethod
    def _readings(ranges, beacons_xyz):
        ranges = np.asarray(ranges, dtype=float).ravel()
        beacons = np.asarray(beacons_xyz, dtype=float).reshape(-1, 3)
        if len(ranges) != len(beacons):
            raise ValueError(f"{len(ranges)} ranges for {len(beacons)} beacons")
        return ranges, beacons, np.isfinite(ranges)

    def _require_initialized(self):
        if not self.initialized:
            raise RuntimeError("ParticleFilter: initialize() from the first readings before anything else")


def logsumexp(values: np.ndarray) -> float:
    """log(sum(exp(values))) without overflow; -inf when every value is -inf. scipy.special's
    takes ~130 us on 1000 values (its array-API dispatch), this ~10 us, twice a tick."""
    top = np.max(values)
    if not np.isfinite(top):
        return float(top)
    return float(top + np.log(np.sum(np.exp(values - top))))


def _normalised(log_weights: np.ndarray) -> np.ndarray:
    total = logsumexp(log_weights)
    if not np.isfinite(total):  # every particle impossible: start again from equal weights
        return np.full(len(log_weights), -math.log(len(log_weights)))
    return log_weights - total
