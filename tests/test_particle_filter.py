"""The particle filter core on synthetic drives: beacon ranges with the course's noise, the exact
compass, and odometry integrated from wheel travel with 3 % slip (as WheelOdometry does)."""

import copy
import dataclasses as dc
import math

import numpy as np
import pytest

from youbot_drake.station.driver import wheel_speeds
from youbot_drake.autonomy.estimation.particle_filter import (
    ParticleFilter, ParticleFilterSettings, relative_pose, search_box, wrap_angle,
)
from youbot_drake.autonomy.estimation.trilateration import predicted_ranges, trilaterate
from youbot_drake.station.sensors.beacons import beacon_ranges
from youbot_drake.planar import compose
from youbot_drake.station.sensors.odometry import integrate_wheels, twist_displacement

BEACONS = np.array([[0.0, -7.3, 0.05], [7.3, 0.0, 0.05], [-7.3, 5.0, 0.05]])  # house_2022
BASE_Z = 0.096
DT = 0.05
START = (-2.125, -4.975, -math.pi / 2)  # house_2022's start, facing -y

# 1.ii: a 42 s drive in the middle of the house (forward, turns, strafes, a pause, arcs).
MIDDLE_DRIVE = [((0.4, 0.0, 0.0), 5), ((0.0, 0.0, 0.5), math.pi), ((0.3, 0.1, 0.0), 6), ((0.0, 0.0, 0.0), 3),
                ((0.2, 0.0, 0.3), 8), ((0.0, -0.3, 0.0), 5), ((0.5, 0.0, 0.0), 4), ((0.0, 0.0, -0.5), 2),
                ((0.4, 0.0, 0.0), 6)]
# 1.iii: from the start (only Beacon1 heard), west into the south room's silent end and back,
# north through the west doorway, west across the silent south of the west room, then north
# until Beacon3 is heard. Walls are not simulated; the path keeps to house_2022's free floor.
WEST_DRIVE = [((0.0, 0.0, -0.5), math.pi), ((0.4, 0.0, 0.0), 9), ((-0.4, 0.0, 0.0), 8), ((0.0, -0.3, 0.0), 10),
              ((0.3, 0.0, 0.0), 10), ((0.0, -0.3, 0.0), 12), ((0.0, 0.0, 0.5), 2), ((0.3, 0.0, 0.0), 4)]


@dc.dataclass
class Drive:
    true: np.ndarray  # [T, 3] world poses
    odometry: np.ndarray  # [T, 3] from (0, 0, 0), with slip
    ranges: np.ndarray  # [T, 3], NaN = not heard
    compass: np.ndarray  # [T], wrapped


def synthetic_drive(segments, start, max_range_m=math.inf, seed=0, slip_fraction=0.03) -> Drive:
    """Body twists held for whole 50 ms steps; readings at every step, the first at the start."""
    rng = np.random.default_rng(seed)
    true, odometry = [np.array(start, dtype=float)], [np.zeros(3)]
    for twist, seconds in segments:
        for _ in range(round(seconds / DT)):
            true.append(compose(true[-1], twist_displacement(twist, DT)))
            travel = wheel_speeds(twist) * DT
            slip = rng.standard_normal(4) * slip_fraction * np.abs(travel)
            odometry.append(integrate_wheels(odometry[-1], travel + slip))
    true = np.array(true)
    base = np.column_stack([true[:, :2], np.full(len(true), BASE_Z)])
    ranges = np.array([beacon_ranges(p, BEACONS, rng.normal(0.0, 0.01, 3), max_range_m) for p in base])
    return Drive(true, np.array(odometry), ranges, wrap_angle(true[:, 2]))


def run_filter(drive: Drive, seed=0, settings=ParticleFilterSettings(), max_range_m=math.inf):
    """The filter's estimates [T, 3] and covariances [T, 3, 3] along the drive."""
    pf = ParticleFilter(settings, np.random.default_rng(seed), max_range_m)
    pf.initialize(drive.ranges[0], BEACONS, drive.compass[0])
    poses, covariances = [], []
    for k in range(len(drive.true)):
        if k:
            pf.step(relative_pose(drive.odometry[k - 1], drive.odometry[k]), drive.ranges[k], BEACONS, drive.compass[k])
        xy, yaw, covariance = pf.estimate()
        poses.append([xy[0], xy[1], yaw])
        covariances.append(covariance)
    return np.array(poses), np.array(covariances), pf


def position_errors(estimates, drive):
    return np.linalg.norm(estimates[:, :2] - drive.true[:, :2], axis=1)


def dead_reckoning(drive: Drive, k0: int, k1: int) -> np.ndarray:
    """Odometry increments with the compass's heading, from the true pose at k0: [k1 - k0 + 1, 2]."""
    xy = [drive.true[k0, :2]]
    for k in range(k0 + 1, k1 + 1):
        dx, dy, _ = relative_pose(drive.odometry[k - 1], drive.odometry[k])
        c, s = math.cos(drive.compass[k - 1]), math.sin(drive.compass[k - 1])
        xy.append(xy[-1] + [c * dx - s * dy, s * dx + c * dy])
    return np.array(xy)


@pytest.fixture(scope="module")
def middle_drive():
    return synthetic_drive(MIDDLE_DRIVE, (1.0, -2.0, 0.3), seed=1)


@pytest.fixture(scope="module")
def west_drive():
    return synthetic_drive(WEST_DRIVE, START, max_range_m=5.0, seed=0)


# --- helpers ---------------------------------------------------------------------------------


def test_relative_pose_undoes_compose():
    rng = np.random.default_rng(0)
    for _ in range(50):
        previous = rng.uniform([-5, -5, -10], [5, 5, 10])  # odometry's yaw is not wrapped
        delta = rng.uniform([-0.1, -0.1, -0.3], [0.1, 0.1, 0.3])
        current = compose(previous, delta)
        np.testing.assert_allclose(relative_pose(previous, current), delta, atol=1e-12)
    # Across the +-pi seam the increment is the short way round.
    np.testing.assert_allclose(relative_pose([0, 0, math.pi - 0.01], [0, 0, -math.pi + 0.01])[2], 0.02, atol=1e-12)


def test_the_search_box_holds_house_2022():
    low, high = search_box(BEACONS, 15.0)
    np.testing.assert_allclose(low, [-7.7, -10.0])
    np.testing.assert_allclose(high, [7.7, 7.7])
    assert np.all(low <= -7.5) and np.all(high >= 7.5)  # the whole 15 x 15 m floor is inside


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="n_particles"):
        ParticleFilter(ParticleFilterSettings(n_particles=1), 0)
    with pytest.raises(ValueError, match="resample_ess_fraction"):
        ParticleFilter(ParticleFilterSettings(resample_ess_fraction=0.0), 0)
    with pytest.raises(ValueError, match="Generator or a seed"):
        ParticleFilter(ParticleFilterSettings(), None)
    with pytest.raises(RuntimeError, match="initialize"):
        ParticleFilter(ParticleFilterSettings(), 0).predict([0.1, 0, 0])


# --- the steps ---------------------------------------------------------------------------------


def filter_at(xy, yaw=0.0, n=1000, seed=0, max_range_m=math.inf, **settings):
    pf = ParticleFilter(ParticleFilterSettings(n_particles=n, **settings), seed, max_range_m)
    pf.initialize(predicted_ranges(xy, BEACONS), BEACONS, yaw)
    return pf


def test_initialisation_from_three_beacons_surrounds_the_trilateration():
    rng = np.random.default_rng(3)
    xy = np.array([1.0, -2.0])
    ranges = predicted_ranges(xy, BEACONS) + rng.normal(0, 0.01, 3)
    pf = ParticleFilter(ParticleFilterSettings(), 0)
    pf.initialize(ranges, BEACONS, 0.4)
    mean, yaw, covariance = pf.estimate()
    assert np.linalg.norm(mean - trilaterate(ranges, BEACONS).xy) < 0.01
    assert np.linalg.norm(mean - xy) < 0.05
    assert abs(yaw - 0.4) < 0.01 and np.all(np.linalg.eigvalsh(covariance) > 0)


def test_initialisation_from_one_beacon_is_a_ring_inside_the_box_outside_the_silent_disks():
    ranges = beacon_ranges([*START[:2], BASE_Z], BEACONS, np.zeros(3), 5.0)
    assert np.isfinite(ranges[0]) and np.all(np.isnan(ranges[1:]))
    pf = ParticleFilter(ParticleFilterSettings(), 0, max_range_m=5.0)
    pf.initialize(ranges, BEACONS, START[2])
    predicted = predicted_ranges(pf.xy, BEACONS)
    assert np.abs(predicted[:, 0] - ranges[0]).max() < 0.15  # on the ring, a few noise widths thick
    assert np.all(predicted[:, 1:] > 5.0)
    low, high = search_box(BEACONS)
    assert np.all((pf.xy >= low) & (pf.xy <= high))
    angles = np.arctan2(*(pf.xy - BEACONS[0, :2]).T[::-1])
    assert np.ptp(angles) > 5.0  # all around the ring: one range does not say where on it


def test_prediction_noise_grows_with_the_motion_and_has_a_floor():
    spreads = []
    for delta in ([0, 0, 0], [0.02, 0, 0], [0.2, 0, 0]):
        pf = filter_at([1.0, -2.0], yaw=0.7)
        before = pf.xy.copy()
        pf.predict(delta)
        moved = pf.xy - before
        c, s = math.cos(0.7), math.sin(0.7)
        np.testing.assert_allclose(moved.mean(axis=0), [c * delta[0], s * delta[0]], atol=1e-3)
        spreads.append(moved.std(axis=0).mean())
    assert 0 < spreads[0] < spreads[1] < spreads[2]
    np.testing.assert_allclose(spreads[0], 0.001, rtol=0.1)  # translation_noise_floor_m
    np.testing.assert_allclose(spreads[2], 0.001 + 0.03 * 0.2, rtol=0.1)


def test_a_step_with_no_beacon_heard_leaves_the_weights_alone():
    pf = filter_at([1.0, -2.0])
    pf.predict([0.1, 0.0, 0.0])
    pf.update(predicted_ranges([1.1, -2.0], BEACONS), BEACONS, 0.0)
    weights = pf.log_weights.copy()
    pf.update(np.full(3, np.nan), BEACONS, 0.0)
    np.testing.assert_array_equal(pf.log_weights, weights)


def test_a_silent_beacon_pushes_particles_out_of_its_range_with_a_range_limit():
    # Particles on a line across Beacon1's 5 m circle; with a 5 m limit its silence (and the
    # others') says "further than 5 m".
    xy = np.column_stack([np.zeros(200), np.linspace(-2.0, -3.0, 200)])
    d = predicted_ranges(xy, BEACONS)[:, 0]
    assert d.min() < 4.5 and d.max() > 5.2
    for max_range_m in (5.0, math.inf):
        pf = filter_at([0.0, -2.5], n=200, max_range_m=max_range_m)
        pf.xy, pf.log_weights = xy.copy(), np.full(200, -math.log(200))
        pf.update([np.nan, np.nan, np.nan], BEACONS, 0.0)
        w = np.exp(pf.log_weights)
        if max_range_m == 5.0:
            assert w[d < 4.85].sum() < 0.01 and w[d > 5.15].min() > 0.99 * w.max()
        else:  # without a limit, the same silence says nothing
            np.testing.assert_array_equal(pf.log_weights, np.full(200, -math.log(200)))


def test_the_compass_sets_the_yaw():
    pf = filter_at([1.0, -2.0], yaw=0.0)
    pf.predict([0.0, 0.0, 0.3])  # odometry turned 0.3, the compass says 0.25: the compass wins
    pf.update(predicted_ranges([1.0, -2.0], BEACONS), BEACONS, 0.25)
    assert abs(pf.estimate()[1] - 0.25) < 1e-3 and pf.yaw.std() < 2e-3


def test_systematic_resampling_keeps_each_particle_in_proportion_to_its_weight():
    pf = filter_at([1.0, -2.0], n=100)
    rng = np.random.default_rng(0)
    w = rng.random(100) ** 4
    w /= w.sum()
    pf.log_weights = np.log(w)
    pf.xy = np.column_stack([np.arange(100.0), np.zeros(100)])
    assert pf.resample(force=True)
    counts = np.bincount(pf.xy[:, 0].astype(int), minlength=100)
    assert np.all(np.abs(counts - 100 * w) < 1.0 + 1e-9)
    assert not pf.resample()  # equal weights now: nothing to do


def test_the_yaw_mean_is_circular():
    pf = filter_at([1.0, -2.0], n=4)
    pf.yaw = np.array([math.pi - 0.1, -math.pi + 0.1, math.pi - 0.05, -math.pi + 0.05])
    pf.log_weights = np.full(4, -math.log(4))
    _, yaw, covariance = pf.estimate()
    assert abs(abs(yaw) - math.pi) < 1e-9
    np.testing.assert_allclose(covariance[2, 2], np.mean(np.array([0.1, 0.1, 0.05, 0.05]) ** 2))


# --- along synthetic drives -----------------------------------------------------------------


def test_it_converges_from_the_first_readings_with_three_beacons(middle_drive):
    estimates, _, _ = run_filter(middle_drive)
    errors = position_errors(estimates, middle_drive)
    assert np.all(errors[:3] < 0.1)
    assert np.all(errors[5:] < 0.03)
    assert np.all(np.abs(wrap_angle(estimates[:, 2] - middle_drive.true[:, 2])) < 0.01)


def test_it_beats_trilateration_on_the_same_readings(middle_drive):
    estimates, covariances, _ = run_filter(middle_drive)
    filter_rmse = math.sqrt(np.mean(position_errors(estimates, middle_drive) ** 2))
    fixes = np.array([trilaterate(r, BEACONS).xy for r in middle_drive.ranges])
    baseline_rmse = math.sqrt(np.mean(np.sum((fixes - middle_drive.true[:, :2]) ** 2, axis=1)))
    print(f"1.ii position RMSE: filter {filter_rmse * 1000:.1f} mm, trilateration {baseline_rmse * 1000:.1f} mm")
    # Measured: 2.2 mm against 12.4 mm (0.18 x). The target is 0.5 x.
    assert filter_rmse <= 0.3 * baseline_rmse
    # Its covariance is honest: the errors are within a few of its standard deviations.
    sigma = np.sqrt(np.trace(covariances[:, :2, :2], axis1=1, axis2=2))
    assert np.mean(position_errors(estimates, middle_drive) < 3 * sigma) > 0.9


def test_steps_without_beacons_follow_odometry(middle_drive):
    drive = dc.replace(middle_drive, ranges=middle_drive.ranges.copy())
    drive.ranges[200:400] = np.nan  # 10 s of silence (1.ii has no range limit: no information)
    estimates, covariances, pf = run_filter(drive)
    errors = position_errors(estimates, drive)
    drift = np.linalg.norm(dead_reckoning(drive, 199, 399) - drive.true[199:400, :2], axis=1)
    assert np.all(errors[200:400] < errors[199] + 3 * drift[1:] + 0.01)
    assert covariances[399, 0, 0] > covariances[199, 0, 0]  # the cloud spreads in the silence
    assert errors[420] < 0.02 and pf.recoveries == 0


def test_the_same_seed_repeats_the_estimates_and_another_does_not(middle_drive):
    short = dc.replace(middle_drive, true=middle_drive.true[:100], odometry=middle_drive.odometry[:100],
                       ranges=middle_drive.ranges[:100], compass=middle_drive.compass[:100])
    a, b, c = (run_filter(short, seed)[0] for seed in (4, 4, 5))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_it_recovers_a_kidnapped_robot_with_three_beacons(middle_drive):
    true = middle_drive.true.copy()
    true[200:, :2] += [1.5, -1.0]  # carried away unseen by odometry
    base = np.column_stack([true[:, :2], np.full(len(true), BASE_Z)])
    rng = np.random.default_rng(9)
    ranges = np.array([beacon_ranges(p, BEACONS, rng.normal(0, 0.01, 3), math.inf) for p in base])
    drive = dc.replace(middle_drive, true=true, ranges=ranges)
    estimates, _, pf = run_filter(drive)
    errors = position_errors(estimates, drive)
    assert pf.recoveries >= 1
    assert np.all(errors[210:] < 0.03)


def test_short_range_beacons_the_error_stays_within_odometry_drift(west_drive):
    """1.iii: one beacon at the start, silent stretches; full accuracy needs the lidar (later)."""
    heard = np.isfinite(west_drive.ranges).any(axis=1)
    assert heard[0] and np.isfinite(west_drive.ranges[0]).sum() == 1 and not heard.all()
    estimates, covariances, pf = run_filter(west_drive, max_range_m=5.0)
    errors = position_errors(estimates, west_drive)
    # The path bends (north through the doorway, at 20-23 s) while Beacon1 is heard: from then
    # on one ring's two sides are told apart.
    settled = int(23 / DT)
    silent = np.flatnonzero(~heard[settled:]) + settled
    first, last = silent[0], silent[-1]
    reckoned = dead_reckoning(west_drive, first - 1, last)
    drift = np.linalg.norm(reckoned - west_drive.true[first - 1:last + 1, :2], axis=1)
    print(f"1.iii: error at the start {errors[0]:.2f} m (one ring), max after {settled * DT:.0f} s "
          f"{errors[settled:].max() * 100:.1f} cm; over the {(last - first) * DT:.0f} s silent stretch "
          f"{errors[first:last + 1].max() * 100:.1f} cm (entering at {errors[first - 1] * 100:.1f} cm), "
          f"dead reckoning drifts {drift.max() * 100:.1f} cm there")
    assert errors[0] > 1.0  # at the start one ring does not fix the position ...
    assert covariances[0, 0, 0] + covariances[0, 1, 1] > 1.0  # ... and the covariance says so
    assert errors[settled:].max() < 0.1
    assert np.all(errors[first:last + 1] <= errors[first - 1] + 2 * drift[1:] + 0.03)


def test_weigh_by_another_reading_moves_the_estimate_towards_it():
    pf = ParticleFilter(ParticleFilterSettings(n_particles=500), 3)
    pf.initialize(np.array([4.0, np.nan, np.nan]), np.array([[0, 0, 0.05], [9, 0, 0.05], [0, 9, 0.05]]), 0.0)
    target = pf.xy[0].copy()
    # A reading that likes particles near one point of the ring (a scan match, say).
    pf.weigh(-0.5 * np.sum((pf.xy - target) ** 2, axis=1) / 0.05**2)
    xy, _, covariance = pf.estimate()
    assert np.linalg.norm(xy - target) < 0.1 and covariance[0, 0] + covariance[1, 1] < 0.05


def test_wheel_slip_the_compass_shows_widens_the_motion_noise():
    """Beside a wall the wheels turn the base at twice the compass's rate and report no
    translation, while the wall pushes the base away from the one beacon heard (house_2022
    1.iii seed 1 measured 0.025 rad a step against 0.013 and 19 cm in 3 s): the filter follows
    the beacon's range only if its motion noise lets the cloud slide."""
    beacon = BEACONS[:1]
    true = np.array([-0.8, -5.4, 0.0])
    odometry = np.zeros(3)
    outward = (true[:2] - beacon[0, :2]) / np.linalg.norm(true[:2] - beacon[0, :2])
    rng = np.random.default_rng(5)

    def run(settings):
        pf = ParticleFilter(settings, np.random.default_rng(0), 5.0)
        pf.initialize(np.array([2.0]), beacon, 0.0)
        pf.xy = true[:2] + 0.02 * np.random.default_rng(1).standard_normal((settings.n_particles, 2))  # localized
        pose, odo = true.copy(), odometry.copy()
        errors = []
        for _ in range(60):
            odo_next = compose(odo, (0.0, 0.0, 0.025))
            pose = np.array([*(pose[:2] + 0.0032 * outward), pose[2] + 0.013])
            ranges = np.array([np.hypot(*(pose[:2] - beacon[0, :2])) + rng.normal(0.0, 0.01)])
            ranges = np.hypot(ranges, BASE_Z - beacon[0, 2])
            pf.step(relative_pose(odo, odo_next), ranges, beacon, wrap_angle(pose[2]))
            odo = odo_next
            errors.append(np.linalg.norm(pf.estimate()[0] - pose[:2]))
        return max(errors)

    with_slip = run(ParticleFilterSettings())
    without = run(dc.replace(ParticleFilterSettings(), slip_translation_m_per_rad=0.0))
    print(f"max error over a 19 cm push: {with_slip * 100:.1f} cm with the slip noise, {without * 100:.1f} cm without")
    assert with_slip < 0.05 and without > 2 * with_slip


def test_a_copy_steps_as_the_original_would_and_apart_from_it(middle_drive):
    # Drake copies the estimator's state (deepcopy) twice a tick; the copy takes the steps.
    d = middle_drive
    pf = filter_at(d.true[0][:2], d.compass[0])
    twin = copy.deepcopy(pf)
    assert twin.settings is pf.settings and twin.rng is not pf.rng
    # The two share the particles' arrays until a step binds new ones: read-only meanwhile.
    with pytest.raises(ValueError):
        twin.xy[0, 0] = 0.0
    before = pf.xy.copy()
    for k in range(1, 20):
        twin.step(relative_pose(d.odometry[k - 1], d.odometry[k]), d.ranges[k], BEACONS, d.compass[k])
    np.testing.assert_array_equal(pf.xy, before)  # the original is untouched
    for k in range(1, 20):
        pf.step(relative_pose(d.odometry[k - 1], d.odometry[k]), d.ranges[k], BEACONS, d.compass[k])
    np.testing.assert_array_equal(twin.xy, pf.xy)
    np.testing.assert_array_equal(twin.log_weights, pf.log_weights)
    assert twin.rng.random() == pf.rng.random()


def test_logsumexp_agrees_with_scipy_and_survives_extremes():
    from scipy.special import logsumexp as scipy_logsumexp

    from youbot_drake.autonomy.estimation.particle_filter import logsumexp

    rng = np.random.default_rng(1)
    for scale in (1.0, 30.0, 700.0):
        values = rng.normal(size=1000) * scale
        assert logsumexp(values) == pytest.approx(scipy_logsumexp(values), rel=1e-12)
    assert logsumexp(np.full(5, -np.inf)) == -np.inf
    assert logsumexp(np.array([-np.inf, 0.0])) == 0.0
