"""Milestone 1.iv's scan matcher (estimation/slam_matching.py) on synthetic rooms: scans
ray-cast exactly against line-segment walls, maps drawn with update_scan at the true poses
(the helpers of test_scan_matching.py)."""

import math

import numpy as np
import pytest

from tests.test_scan_matching import ANGLES, CORRIDOR, CORRIDOR_TOUR, ROOM, ROOM_TOUR, box, cast
from youbot_drake.autonomy.estimation.scan_matching import (
    LikelihoodField, LikelihoodFieldSettings, scan_endpoints_base, scan_rays)
from youbot_drake.autonomy.estimation.slam_matching import MatchSettings, PooledField, correlative_search, match, refine
from youbot_drake.autonomy.mapping.mapper import sensor_pose
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid


def tracked_map(segments, tour, size_m=10.0):
    grid = OccupancyGrid(GridSettings(resolution_m=0.05, size_m=size_m, track_hits=True))
    for pose in tour:
        ranges, hit = cast(segments, pose)
        grid.update_scan(sensor_pose(pose), ANGLES, ranges, hit, 5.0)
    return grid


@pytest.fixture(scope="module")
def room():
    field = LikelihoodField(tracked_map(ROOM, ROOM_TOUR), LikelihoodFieldSettings(sigma_m=0.03))
    return PooledField(field, pool_cells=4, border_cells=12)


def endpoints_at(segments, pose, max_rays=128):
    ranges, hit = cast(segments, pose)
    return scan_endpoints_base(ANGLES, ranges, scan_rays(ANGLES, ranges, hit, max_rays))


@pytest.mark.parametrize("true", [(0.37, -0.21, 0.3), (-1.6, 1.1, -2.4), (1.9, -1.3, 1.2)])
def test_the_matcher_recovers_an_offset_of_10_cm_and_5_degrees(room, true):
    true = np.array(true)
    offset = np.array([0.1 * math.cos(0.7), 0.1 * math.sin(0.7), math.radians(5.0)])
    found = match(room, true + offset, endpoints_at(ROOM, true))
    assert np.hypot(*(found.pose[:2] - true[:2])) < 0.002
    assert abs(found.pose[2] - true[2]) < math.radians(0.05)
    # Endpoints on straight faces within 4 cm of theirs (corners, the pillar's edges: not counted).
    assert found.inlier_fraction > 0.7
    assert found.min_std_ratio > 0.3  # a room with corners holds the pose in every direction


def test_the_two_resolutions_find_what_an_exhaustive_search_finds_and_open_few_blocks(room):
    true = np.array([0.37, -0.21, 0.3])
    endpoints = endpoints_at(ROOM, true)
    guess = true + np.array([-0.12, 0.17, math.radians(-4.0)])
    best, score, searched, total = correlative_search(room, guess, endpoints, 0.3, math.radians(8), math.radians(0.5))
    # Exhaustive: every whole-cell shift and yaw step, scored with the same table.
    res = room.field.resolution_m
    shifts = np.arange(-6, 7)
    yaws = guess[2] + np.arange(-16, 17) * math.radians(0.5)
    scores = []
    for yaw in yaws:
        c, s = math.cos(yaw), math.sin(yaw)
        world = guess[:2] + endpoints @ np.array([[c, s], [-s, c]])
        for dy in shifts:
            for dx in shifts:
                rows, cols = room.cells(world + np.array([dx * res, dy * res]))
                scores.append(room.values[rows, cols].sum(dtype=np.float64))
    assert score == pytest.approx(max(scores), rel=1e-9)
    assert np.hypot(*(best[:2] - true[:2])) < 0.05 and abs(best[2] - true[2]) < math.radians(0.6)
    assert searched < total / 4


def test_in_a_corridor_the_prior_holds_the_pose_along_it_and_the_scan_across_it():
    field = LikelihoodField(tracked_map(CORRIDOR, CORRIDOR_TOUR, size_m=20.0), LikelihoodFieldSettings(sigma_m=0.03))
    pooled = PooledField(field, 4, 12)
    true = np.array([0.4, 0.1, 0.05])
    guess = true + np.array([0.08, -0.06, 0.02])
    found = match(pooled, guess, endpoints_at(CORRIDOR, true),
                  MatchSettings(prior_xy_std_m=0.05, prior_yaw_std_rad=math.radians(2.0)))
    assert abs(found.pose[1] - true[1]) < 0.005 and abs(found.pose[2] - true[2]) < math.radians(0.2)
    # The scan says little along it (without the prior the search went 25 cm off): the guess stands.
    assert abs(found.pose[0] - guess[0]) < 0.05
    assert found.min_std_ratio < 0.3


def test_a_window_wider_than_the_border_is_refused(room):
    with pytest.raises(ValueError, match="window_xy_m"):
        correlative_search(room, np.zeros(3), np.ones((3, 2)), 2.0, 0.1, 0.01)


def test_a_thin_diagonal_wall_seen_from_both_sides_explains_its_endpoints():
    # A wall 0.1 m thick at 35 deg, mapped from both sides: its staircase puts both faces' cells
    # in the same 3 x 3 blocks, where the map shows no straight face. At the true pose its
    # endpoints still count as explained (within 4 cm of a mapped hit point), so that tracking
    # does not take a good fit for a bad one.
    d = np.array([math.cos(math.radians(35)), math.sin(math.radians(35))])
    n = np.array([-d[1], d[0]])
    p0, q0 = np.array([-1.5, -1.0]), np.array([-1.5, -1.0]) + 0.1 * n
    p1, q1 = p0 + 3.0 * d, q0 + 3.0 * d
    room = box(-3.0, -2.0, 3.0, 2.0) + [(*p0, *p1), (*q0, *q1), (*p0, *q0), (*p1, *q1)]
    tour = [(0.5, -1.2, 2.0), (1.8, -0.5, 2.6), (-2.0, 1.0, -0.9), (-1.2, 1.5, -1.2), (1.0, -1.5, 1.5),
            (-2.3, 0.5, -0.5)]
    field = LikelihoodField(tracked_map(room, tour), LikelihoodFieldSettings(sigma_m=0.03))
    for true in [(0.6, -1.0, 2.3), (-1.8, 1.2, -1.0), (0.2, -0.2, 2.2)]:
        true = np.array(true)
        pose, _, inliers = refine(field, true, endpoints_at(room, true, 96),
                                MatchSettings(refine_iterations=0, point_inlier_m=0.04))
        assert inliers > 0.9, (true, inliers)
