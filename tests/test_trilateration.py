"""Trilateration: exact on exact ranges, its covariance true to the noise, None when not fixed."""

import math

import numpy as np
import pytest

from youbot_drake.autonomy.estimation.trilateration import (
    circle_intersections, horizontal_ranges, predicted_ranges, trilaterate,
)

BEACONS = np.array([[0.0, -7.3, 0.05], [7.3, 0.0, 0.05], [-7.3, 5.0, 0.05]])  # house_2022
BASE_Z = 0.096


def true_ranges(xy, beacons=BEACONS):
    return np.linalg.norm(beacons - np.array([xy[0], xy[1], BASE_Z]), axis=1)


@pytest.mark.parametrize("xy", [(-2.125, -4.975), (0.0, 0.0), (6.5, 6.5), (-7.0, -7.0)])
def test_exact_ranges_give_the_exact_position(xy):
    fix = trilaterate(true_ranges(xy), BEACONS)
    np.testing.assert_allclose(fix.xy, xy, atol=1e-9)
    assert fix.residual_rms_m < 1e-9


def test_the_height_offset_is_corrected():
    xy = np.array([-2.125, -4.975])
    ranges = true_ranges(xy)
    np.testing.assert_allclose(horizontal_ranges(ranges, BEACONS), np.linalg.norm(BEACONS[:, :2] - xy, axis=1))
    np.testing.assert_allclose(predicted_ranges(xy, BEACONS), ranges)
    # Solved as if the base were at the beacons' height, the same ranges miss the position.
    biased = trilaterate(ranges, BEACONS, base_height_m=0.05)
    assert np.linalg.norm(biased.xy - xy) > 1e-4


def test_the_covariance_matches_the_scatter_under_the_course_noise():
    rng = np.random.default_rng(0)
    xy = np.array([1.0, -2.0])
    ranges = true_ranges(xy)
    fixes = [trilaterate(ranges + rng.normal(0.0, 0.01, 3), BEACONS) for _ in range(2000)]
    errors = np.array([f.xy for f in fixes]) - xy
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * errors.std(axis=0) / math.sqrt(len(errors)))  # unbiased
    np.testing.assert_allclose(np.cov(errors.T), fixes[0].covariance, rtol=0.15, atol=1e-6)


def test_fewer_than_three_beacons_fix_nothing_without_a_guess():
    ranges = true_ranges((1.0, -2.0))
    assert trilaterate(np.full(3, np.nan), BEACONS) is None
    assert trilaterate([ranges[0], np.nan, np.nan], BEACONS) is None
    assert trilaterate([ranges[0], ranges[1], np.nan], BEACONS) is None
    assert trilaterate([ranges[0], np.nan, np.nan], BEACONS, guess_xy=(1.0, -2.0)) is None


def test_two_beacons_and_a_guess_pick_the_nearer_crossing():
    xy = np.array([1.0, -2.0])
    ranges = true_ranges(xy)
    ranges[2] = np.nan
    # The other crossing of the two circles: the mirror image across the line between them.
    b0, b1 = BEACONS[0, :2], BEACONS[1, :2]
    u = (b1 - b0) / np.linalg.norm(b1 - b0)
    mirror = b0 + 2 * np.dot(xy - b0, u) * u - (xy - b0)
    near = trilaterate(ranges, BEACONS, guess_xy=xy + [0.3, 0.2])
    far = trilaterate(ranges, BEACONS, guess_xy=mirror + [0.3, -0.2])
    np.testing.assert_allclose(near.xy, xy, atol=1e-9)
    np.testing.assert_allclose(far.xy, mirror, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(near.covariance) > 0)


def test_beacons_in_a_line_fix_nothing():
    beacons = np.array([[0.0, 0.0, 0.05], [1.0, 0.0, 0.05], [3.0, 0.0, 0.05]])
    assert trilaterate(true_ranges((1.0, 2.0), beacons), beacons) is None


def test_circle_intersections():
    crossings = circle_intersections((0.0, 0.0), 5.0, (8.0, 0.0), 5.0)
    np.testing.assert_allclose(sorted(map(tuple, crossings)), [(4.0, -3.0), (4.0, 3.0)], atol=1e-12)
    # Circles that miss (noise): the closest approach, twice.
    np.testing.assert_allclose(circle_intersections((0.0, 0.0), 1.0, (3.0, 0.0), 1.0), [[1.5, 0.0], [1.5, 0.0]])
    with pytest.raises(ValueError, match="same place"):
        circle_intersections((1.0, 1.0), 1.0, (1.0, 1.0), 2.0)


def test_more_beacons_than_three_are_used():
    beacons = np.vstack([BEACONS, [[7.3, 7.3, 0.05]]])
    rng = np.random.default_rng(1)
    xy = np.array([2.0, 1.0])
    fix = trilaterate(true_ranges(xy, beacons) + rng.normal(0, 0.01, 4), beacons)
    assert np.linalg.norm(fix.xy - xy) < 0.05
    assert 0 < fix.residual_rms_m < 0.03
