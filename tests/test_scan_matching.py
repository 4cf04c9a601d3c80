"""The lidar against the map: the likelihood field, scan scores for many poses, the scan matcher.

Maps are made the robot's way: scans ray-cast exactly against a few line-segment walls, added to
an OccupancyGrid with update_scan at the true sensor poses.
"""

import math

import numpy as np
import pytest
from scipy import ndimage

from youbot_drake.autonomy.estimation.scan_matching import (
    LikelihoodField,
    LikelihoodFieldSettings,
    match_scan,
    scan_log_likelihood,
    scan_rays,
)
from youbot_drake.autonomy.mapping.mapper import sensor_pose
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid

RANGE_M = 5.0


def lidar_angles(pixels=256, fov_deg=120.0, yaws_deg=(60.0, -60.0)):
    """The course's two pinhole strips: 512 rays over 240 deg, not evenly spaced."""
    focal = (pixels / 2) / math.tan(math.radians(fov_deg) / 2)
    x_over_z = (np.arange(pixels) + 0.5 - pixels / 2) / focal
    return np.sort(np.concatenate([math.radians(y) - np.arctan(x_over_z) for y in yaws_deg]))


ANGLES = lidar_angles()


def box(x0, y0, x1, y1):
    """The four sides of an axis-aligned rectangle, as segments (x0, y0, x1, y1)."""
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]


def cast(segments, base_pose, angles=ANGLES):
    """An exact scan from the lidar of a base at base_pose: (ranges, hit), no-hit rays at RANGE_M."""
    sx, sy, yaw = sensor_pose(base_pose)
    seg = np.asarray(segments, dtype=float)
    p0, e = seg[:, :2], seg[:, 2:] - seg[:, :2]
    d = np.stack([np.cos(yaw + angles), np.sin(yaw + angles)], axis=-1)
    w = p0 - np.array([sx, sy])

    def cross(a, b):
        return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]

    denom = cross(d[:, None], e[None])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(w[None], e[None]) / denom
        u = cross(w[None], d[:, None]) / denom
    t = np.where((denom != 0) & (t > 0) & (u >= 0) & (u <= 1), t, np.inf).min(axis=1)
    hit = t <= RANGE_M
    return np.where(hit, t, RANGE_M), hit


def mapped(segments, base_poses, size_m=10.0):
    grid = OccupancyGrid(GridSettings(resolution_m=0.05, size_m=size_m))
    for pose in base_poses:
        ranges, hit = cast(segments, pose)
        grid.update_scan(sensor_pose(pose), ANGLES, ranges, hit, RANGE_M)
    return grid


# The grids' cells are 0.05 m with a corner at (0, 0), so their centres lie at 0.025 + k 0.05.
# The walls' faces are put on cell centres: an endpoint then lands on its occupied cell's centre,
# and the map holds each wall where it is. (A face anywhere else in a cell is mapped at that
# cell's centre, up to half a cell off; the matcher can only be as exact as the map, see
# test_match_is_as_exact_as_the_map_when_walls_fall_anywhere_in_their_cells.)
CENTRE = 0.025


def shifted(segments, d):
    return [tuple(v + d for v in s) for s in segments]


# A 6 x 4 m room with a pillar and a wall stub: corners everywhere, no symmetry.
ROOM_ON_BOUNDARIES = box(-3.0, -2.0, 3.0, 2.0) + box(1.0, 0.6, 1.5, 1.1) + [(-1.2, -2.0, -1.2, -0.8)]
ROOM = shifted(ROOM_ON_BOUNDARIES, CENTRE)
ROOM_TOUR = [(-2.0, 0.5, 0.0), (0.0, -1.0, 2.0), (2.0, -1.0, 2.5), (0.0, 1.0, -1.5), (-2.0, -1.2, 1.0),
             (2.3, 1.5, -2.5), (-2.3, 1.4, -0.5)]
# A corridor 1.5 m wide and 19 m long: beyond the lidar's 5 m both ways, so its length is unseen.
CORRIDOR = shifted([(-9.5, -0.75, 9.5, -0.75), (-9.5, 0.75, 9.5, 0.75)], CENTRE)
CORRIDOR_TOUR = [(x, 0.0, yaw) for x in range(-6, 7, 2) for yaw in (0.0, math.pi)]


@pytest.fixture(scope="module")
def room_field():
    return LikelihoodField(mapped(ROOM, ROOM_TOUR), LikelihoodFieldSettings(sigma_m=0.05))


@pytest.fixture(scope="module")
def corridor_field():
    return LikelihoodField(mapped(CORRIDOR, CORRIDOR_TOUR, size_m=20.0), LikelihoodFieldSettings(sigma_m=0.05))


def test_field_values_the_model_on_seen_cells_and_the_floor_elsewhere(room_field):
    grid = mapped(ROOM, ROOM_TOUR)
    settings = room_field.settings
    distance = ndimage.distance_transform_edt(~grid.occupied(), sampling=grid.resolution_m)
    near_or_seen = (grid.logodds != 0) | (distance < settings.unseen_band_m)
    expected = np.where(near_or_seen, settings.log_likelihood_at(distance), room_field.floor)
    assert room_field.log_likelihood.dtype == np.float32
    np.testing.assert_allclose(room_field.log_likelihood, expected, rtol=1e-6, atol=1e-5)
    assert room_field.log_likelihood.max() == pytest.approx(settings.log_likelihood_at(0.0), rel=1e-6)
    # Off the grid, and behind the room's walls beyond the band (never seen): the floor.
    outside = np.array([[40.0, 0.0], [0.0, -40.0], [3.5, 0.0], [-3.4, 1.0]])
    np.testing.assert_allclose(room_field.lookup(outside), room_field.floor, rtol=1e-6)
    np.testing.assert_allclose(room_field.lookup(outside, "nearest"), room_field.floor, rtol=1e-6)
    # At a cell's centre both interpolations read that cell.
    centres = grid.cell_to_world(np.array([[40, 17], [100, 100], [60, 139]]))
    cells = grid.world_to_cell(centres)
    np.testing.assert_allclose(room_field.lookup(centres), room_field.log_likelihood[cells[:, 0], cells[:, 1]],
                               rtol=1e-5)
    np.testing.assert_allclose(room_field.lookup(centres, "nearest"),
                               room_field.log_likelihood[cells[:, 0], cells[:, 1]])


def test_rays_are_spread_evenly_in_angle_not_in_index():
    ranges = np.full(ANGLES.size, 2.0)
    rays = scan_rays(ANGLES, ranges, np.ones(ANGLES.size, bool), 64)
    assert rays.size == 64
    gaps = np.diff(ANGLES[rays])
    assert gaps.max() < 1.2 * gaps.mean() and gaps.min() > 0.8 * gaps.mean()
    # Only hit rays are used; fewer hits than max_rays: all of them.
    hit = np.zeros(ANGLES.size, bool)
    hit[::20] = True
    np.testing.assert_array_equal(scan_rays(ANGLES, ranges, hit, 64), np.flatnonzero(hit))


def test_scan_scores_higher_at_its_pose_than_a_little_off(room_field):
    true = np.array([0.37, -0.21, 0.3])
    ranges, hit = cast(ROOM, true)
    offsets = [(0.1 * math.cos(a), 0.1 * math.sin(a), 0.0) for a in np.arange(8) * math.pi / 4]
    offsets += [(0.0, 0.0, math.radians(3)), (0.0, 0.0, -math.radians(3))]
    poses = np.vstack([true, true + np.array(offsets)])
    for effective_rays in (8.0, None):
        scores = scan_log_likelihood(room_field, poses, ANGLES, ranges, hit, effective_rays=effective_rays)
        assert np.all(scores[0] > scores[1:] + 1.0), scores


def test_many_poses_score_as_one_at_a_time(room_field):
    rng = np.random.default_rng(3)
    poses = np.array([0.0, 0.0, 0.0]) + rng.normal(0, [0.5, 0.5, 0.3], size=(50, 3))
    ranges, hit = cast(ROOM, (0.1, 0.2, 0.4))
    together = scan_log_likelihood(room_field, poses, ANGLES, ranges, hit)
    one_by_one = np.concatenate([scan_log_likelihood(room_field, p[None], ANGLES, ranges, hit) for p in poses])
    assert together.shape == (50,)
    np.testing.assert_allclose(together, one_by_one, rtol=1e-12)


def test_tempering_scales_the_plain_sum(room_field):
    poses = np.array([[0.4, -0.2, 0.3], [0.5, -0.2, 0.3]])
    ranges, hit = cast(ROOM, poses[0])
    plain = scan_log_likelihood(room_field, poses, ANGLES, ranges, hit, effective_rays=None)
    tempered = scan_log_likelihood(room_field, poses, ANGLES, ranges, hit, effective_rays=4.0)
    np.testing.assert_allclose(tempered, plain * 4.0 / 64)


def test_match_recovers_the_pose_in_a_room_with_corners(room_field):
    true = np.array([0.37, -0.21, 0.3])
    ranges, hit = cast(ROOM, true)
    guess = true + np.array([0.2 * math.cos(2.3), 0.2 * math.sin(2.3), -math.radians(4)])
    match = match_scan(room_field, guess, ANGLES, ranges, hit)
    assert np.hypot(*(match.pose[:2] - true[:2])) < 0.02
    assert abs(match.pose[2] - true[2]) < math.radians(0.5)
    assert match.inlier_fraction > 0.95
    # Held in every direction: a few centimetres, and far tighter than the window's prior.
    assert match.xy_std_m[0] < 0.05 and match.xy_std_ratio < 3
    assert match.yaw_std_rad < math.radians(2)
    assert np.all(np.linalg.eigvalsh(match.covariance) > 0)


@pytest.mark.parametrize("shift_m", [0.0, 0.013, 0.037])
def test_match_is_as_exact_as_the_map_when_walls_fall_anywhere_in_their_cells(shift_m):
    # Every face of this room sits the same fraction of a cell off the cells' centres, so the
    # map holds the whole room shifted by up to half a cell in x and in y (0.0: faces on the
    # cells' edges, where update_scan's floor puts each in the cell on its +x / +y side, a
    # shift of exactly half a cell); the match follows the map.
    room = shifted(ROOM_ON_BOUNDARIES, shift_m)
    field = LikelihoodField(mapped(room, ROOM_TOUR))
    true = np.array([0.37, -0.21, 0.3])
    ranges, hit = cast(room, true)
    match = match_scan(field, true + np.array([-0.13, 0.15, math.radians(4)]), ANGLES, ranges, hit)
    assert np.hypot(*(match.pose[:2] - true[:2])) < math.hypot(0.025, 0.025) + 0.005
    assert abs(match.pose[2] - true[2]) < math.radians(0.5)


def test_the_scan_likelihood_is_not_pulled_off_the_walls_by_the_unseen_cells_behind_them():
    # Faces anywhere in their cells (not on centres), the map drawn at the true poses, hits
    # tracked: the likelihood's peak around the true pose, as a particle filter weighs it.
    # (Measured here: 0.09 cm off with the band, 1.1 cm with every unseen cell floored.)
    room = shifted(ROOM_ON_BOUNDARIES, 0.013)
    grid = OccupancyGrid(GridSettings(resolution_m=0.05, size_m=10.0, track_hits=True))
    for pose in ROOM_TOUR:
        grid.update_scan(sensor_pose(pose), ANGLES, *cast(room, pose), RANGE_M)
    offsets = np.stack(np.meshgrid(*[np.linspace(-0.06, 0.06, 25)] * 2, indexing="ij"), axis=-1).reshape(-1, 2)

    def peak_offsets(settings):
        field = LikelihoodField(grid, settings)
        out = []
        for true in ROOM_TOUR:
            poses = np.column_stack([true[0] + offsets[:, 0], true[1] + offsets[:, 1], np.full(len(offsets), true[2])])
            score = scan_log_likelihood(field, poses, ANGLES, *cast(room, true), max_rays=32, interpolation="surface")
            w = np.exp(score - score.max())
            out.append(np.hypot(*(w @ offsets / w.sum())))
        return np.array(out)

    banded = peak_offsets(LikelihoodFieldSettings())
    floored = peak_offsets(LikelihoodFieldSettings(unseen_band_m=0.0))
    assert np.median(banded) < 0.005 and np.median(floored) > 0.008


def test_corridor_match_is_loose_along_the_corridor_only(corridor_field):
    true = np.array([0.31, 0.12, 0.05])
    ranges, hit = cast(CORRIDOR, true)
    guess = true + np.array([0.1, -0.1, math.radians(3)])
    match = match_scan(corridor_field, guess, ANGLES, ranges, hit)
    # Across the corridor and in yaw the walls hold it ...
    assert abs(match.pose[1] - true[1]) < 0.02
    assert abs(match.pose[2] - true[2]) < math.radians(0.5)
    # ... along it nothing does: the covariance is the window's there, and its major axis is x.
    assert match.covariance[0, 0] > 25 * match.covariance[1, 1]
    assert match.xy_std_ratio > 5
    assert abs(math.sin(match.xy_major_axis_rad)) < 0.1
    assert match.information[0, 0] < 3e-3 * match.information[1, 1]


def test_empty_map_gives_a_flat_score_and_the_guess_back():
    grid = OccupancyGrid(GridSettings(resolution_m=0.05, size_m=8.0))
    # Free space seen, nothing occupied.
    grid.update_scan((0.0, 0.0, 0.0), ANGLES, np.full(ANGLES.size, RANGE_M), np.zeros(ANGLES.size, bool), RANGE_M)
    field = LikelihoodField(grid)
    assert np.all(field.log_likelihood == field.floor)
    ranges, hit = cast(ROOM, (0.0, 0.0, 0.0))
    poses = np.random.default_rng(0).normal(0, 1, size=(20, 3))
    scores = scan_log_likelihood(field, poses, ANGLES, ranges, hit)
    np.testing.assert_allclose(scores, scores[0])
    guess = np.array([0.3, -0.4, 0.2])
    match = match_scan(field, guess, ANGLES, ranges, hit, window_xy_m=0.3, window_yaw_rad=0.1)
    np.testing.assert_allclose(match.pose, guess)
    np.testing.assert_allclose(match.information, 0.0, atol=1e-9)
    np.testing.assert_allclose(match.covariance, np.diag([0.09, 0.09, 0.01]), rtol=1e-9)


def test_scan_without_hits_scores_zero(room_field):
    none = np.zeros(ANGLES.size, bool)
    scores = scan_log_likelihood(room_field, np.zeros((4, 3)), ANGLES, np.full(ANGLES.size, RANGE_M), none)
    np.testing.assert_array_equal(scores, 0.0)
    match = match_scan(room_field, (0.1, 0.2, 0.3), ANGLES, np.full(ANGLES.size, RANGE_M), none)
    np.testing.assert_allclose(match.pose, (0.1, 0.2, 0.3))
    assert match.rays == 0


def test_unusable_settings_are_named():
    with pytest.raises(ValueError, match="sigma_m"):
        LikelihoodField(OccupancyGrid(GridSettings(size_m=2.0)), LikelihoodFieldSettings(sigma_m=0.0))


def test_rays_that_graze_their_wall_are_left_out():
    # In the corridor, looking along it: the far rays meet the walls edge-on.
    ranges, hit = cast(CORRIDOR, (0.0, 0.0, 0.0))
    every = scan_rays(ANGLES, ranges, hit, max_rays=ANGLES.size)
    steep = scan_rays(ANGLES, ranges, hit, max_rays=ANGLES.size, min_incidence_rad=math.radians(20))
    assert set(steep) < set(every)
    # A ray at angle a from the sensor meets a wall along x at incidence |a| (the walls'
    # direction): the kept rays all meet theirs at 20 deg or more, and those that do are kept
    # (but for the last two before a gap).
    incidence = np.degrees(np.abs(np.arcsin(np.sin(ANGLES))))
    assert np.all(incidence[steep] >= 19.9)
    assert len(steep) >= 0.9 * np.sum((incidence >= 20.5) & hit)
