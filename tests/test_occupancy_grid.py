"""The occupancy grid: scans against known walls, clamps, the costmap, ROS map files."""

import copy
import pickle
import math

import numpy as np
import pytest
from scipy import ndimage

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid, surface_margin

RES = 0.05


def lidar_angles(pixels=256, fov_deg=120.0, yaws_deg=(60.0, -60.0)):
    """The course's two pinhole strips: rays not evenly spaced in angle."""
    focal = (pixels / 2) / math.tan(math.radians(fov_deg) / 2)
    x_over_z = (np.arange(pixels) + 0.5 - pixels / 2) / focal
    return np.sort(np.concatenate([math.radians(y) - np.arctan(x_over_z) for y in yaws_deg]))


def small_grid(size_m=8.0, center=(0.0, 0.0)) -> OccupancyGrid:
    return OccupancyGrid(GridSettings(resolution_m=RES, size_m=size_m), center)


def cell_centres(grid):
    rows, cols = np.indices(grid.shape)
    return grid.cell_to_world(np.stack([rows, cols], axis=-1))


def wall_scan(sensor_x=-2.0, sensor_y=0.013, wall_x=1.0, max_range=5.0):
    """A scan, facing +x, of an infinite wall x = wall_x."""
    angles = lidar_angles()
    with np.errstate(divide="ignore"):
        ranges = (wall_x - sensor_x) / np.cos(angles)
    ranges[np.cos(angles) <= 0] = np.inf
    hit = ranges <= max_range
    return (sensor_x, sensor_y, 0.0), angles, np.where(hit, ranges, max_range), hit


def test_cells_and_points_convert_both_ways():
    grid = small_grid(center=(1.0, -2.0))
    assert grid.shape == (160, 160) and grid.lower_left_xy == (-3.0, -6.0)
    np.testing.assert_array_equal(grid.world_to_cell([-3.0 + 1e-9, -6.0 + 1e-9]), [0, 0])
    np.testing.assert_allclose(grid.cell_to_world([0, 0]), [-2.975, -5.975])
    np.testing.assert_array_equal(grid.world_to_cell([[1.01, -1.96]]), [[80, 80]])  # [row = y, col = x]
    np.testing.assert_array_equal(grid.world_to_cell([1.06, -1.96]), [80, 81])
    cells = np.random.default_rng(0).integers(0, 160, size=(50, 2))
    np.testing.assert_array_equal(grid.world_to_cell(grid.cell_to_world(cells)), cells)
    assert grid.contains([[0, 0], [159, 159]]).all() and not grid.contains([[-1, 0], [0, 160]]).any()


def test_a_scan_of_a_straight_wall_marks_the_wall_and_frees_the_floor_before_it():
    grid = small_grid()
    pose, angles, ranges, hit = wall_scan()
    grid.update_scan(pose, angles, ranges, hit, 5.0)
    xy = cell_centres(grid)
    occupied = grid.occupied()
    # Every hit inside the grid ends within a cell of an occupied cell (the wall's surface lies on
    # a cell boundary), and every occupied cell is on the wall (within a cell).
    ends = np.array(pose[:2]) + ranges[hit, None] * np.stack([np.cos(angles[hit]), np.sin(angles[hit])], -1)
    ends_cells = grid.world_to_cell(ends)
    ends_cells = ends_cells[grid.contains(ends_cells)]
    assert len(ends_cells) > 200
    near_occupied = ndimage.binary_dilation(occupied, structure=np.ones((3, 3), bool))
    assert near_occupied[ends_cells[:, 0], ends_cells[:, 1]].all()
    assert np.all(np.abs(xy[occupied][:, 0] - 1.0) <= RES)
    # Where the rays fall on the wall less than a cell apart, every row of the wall is occupied.
    rows_near = np.abs(xy[:, 0, 1] - pose[1]) < 1.5
    assert occupied.any(axis=1)[rows_near].all()
    # The floor between sensor and wall, inside the fan (a cell's margin off its edges), is free
    # where the rays are less than a cell apart: a pinhole strip's rays are 0.78 deg apart on its
    # axis (here +-60 deg), i.e. 5 cm at 3.7 m.
    dx, dy = xy[..., 0] - pose[0], xy[..., 1] - pose[1]
    bearing, distance = np.arctan2(dy, dx), np.hypot(dx, dy)
    inside_fan = ((np.abs(bearing) < math.radians(52)) & (xy[..., 0] < 1.0 - 1.5 * RES)
                  & (distance > 2 * RES) & (distance < 3.5))
    assert grid.free()[inside_fan].all()
    # Nothing behind the wall or outside the fan is known.
    assert grid.unknown()[xy[..., 0] > 1.0 + 1.5 * RES].all()
    assert grid.unknown()[(np.abs(bearing) > math.radians(125)) & (distance > 0.5)].all()


def test_no_hit_rays_clear_free_space_up_to_the_maximum_range():
    grid = small_grid()
    angles = lidar_angles()
    grid.update_scan((0.0, 0.0, 0.5), angles, np.full(angles.size, 2.0), np.zeros(angles.size), 2.0)
    xy = cell_centres(grid)
    bearing = np.arctan2(xy[..., 1], xy[..., 0]) - 0.5
    bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
    distance = np.hypot(xy[..., 0], xy[..., 1])
    assert not grid.occupied().any()
    assert grid.free()[(np.abs(bearing) < math.radians(118)) & (distance < 2.0 - RES)].all()
    assert grid.unknown()[distance > 2.0 + RES].all()
    # A hit beyond max_range_m counts as no hit.
    grid2 = small_grid()
    grid2.update_scan((0.0, 0.0, 0.5), angles, np.full(angles.size, 3.0), np.ones(angles.size), 2.0)
    np.testing.assert_array_equal(grid2.logodds, grid.logodds)


def test_each_cell_changes_once_per_scan_and_repeated_scans_saturate_at_the_clamps():
    grid = small_grid()
    s = grid.settings
    scan = wall_scan()
    grid.update_scan(*scan, 5.0)
    # Hundreds of rays cross the cells near the sensor: still one free increment each.
    values = np.unique(grid.logodds)
    np.testing.assert_allclose(values, [s.free_logodds, 0.0, s.hit_logodds], rtol=1e-6)
    for _ in range(30):
        grid.update_scan(*scan, 5.0)
    assert grid.logodds.min() == pytest.approx(s.min_logodds)
    assert grid.logodds.max() == pytest.approx(s.max_logodds)
    assert set(np.unique(grid.logodds)) <= {np.float32(s.min_logodds), np.float32(0.0), np.float32(s.max_logodds)}


def test_rays_are_cut_at_the_grid_edge():
    grid = small_grid(size_m=4.0)  # [-2, 2]^2
    angles = lidar_angles()
    # A wall 3 m away, beyond the grid's edge 1.5 m away: free up to the edge, no hit recorded.
    grid.update_scan((0.5, 0.0, 0.0), angles, 3.0 / np.maximum(np.cos(angles), 1e-3),
                     np.abs(angles) < 0.3, 5.0)
    assert not grid.occupied().any()
    assert grid.free()[grid.shape[0] // 2, -1]  # the last column, straight ahead
    # A sensor outside the grid, looking in: the rays' inside parts count.
    outside = small_grid(size_m=4.0)
    outside.update_scan((-3.0, 0.0, 0.0), angles, np.full(angles.size, 5.0), np.zeros(angles.size), 5.0)
    assert outside.free()[grid.shape[0] // 2, :].all() and not outside.occupied().any()
    # A sensor far away, looking away: nothing changes.
    away = small_grid(size_m=4.0)
    away.update_scan((-10.0, 0.0, np.pi), angles, np.full(angles.size, 5.0), np.zeros(angles.size), 5.0)
    assert away.unknown().all()


def _spared(grid, pose, angles, ranges, hit, max_range):
    """update_scan's surface margin written plainly, ray by ray: how far (cells) before its end
    point each hit ray frees nothing (0 for the others)."""
    s, res = grid.settings, grid.resolution_m
    x, y, yaw = pose
    hit = [bool(h) and np.isfinite(r) and r <= max_range for r, h in zip(ranges, hit)]
    ends = [np.array([x + r * math.cos(yaw + a), y + r * math.sin(yaw + a)]) / res for a, r in zip(angles, ranges)]
    spared = np.zeros(len(angles))
    for i, angle in enumerate(angles):
        if not hit[i]:
            continue
        direction = np.array([math.cos(yaw + angle), math.sin(yaw + angle)])
        sin = 1.0
        for j in (i - 1, i + 1):  # the surface runs to a neighbour's end point
            if 0 <= j < len(angles) and hit[j]:
                along = ends[j] - ends[i]
                sin = min(sin, abs(direction[0] * along[1] - direction[1] * along[0]) / np.linalg.norm(along))
        max_cells = s.max_surface_margin_m / res
        if s.surface_margin_cells > 0:
            spared[i] = min(s.surface_margin_cells / sin if sin > 0 else np.inf, max_cells)
    return spared


def _sampled_cells(grid, pose, angles, ranges, hit, max_range):
    """update_scan's cells written plainly, ray by ray and sample by sample (the same float32
    samples every half cell, a hit ray's up to its surface margin): the free cells and the end
    cells, as sets of (row, col)."""
    res, (n_rows, n_cols) = grid.resolution_m, grid.shape
    x, y, yaw = pose
    u0, v0 = np.float32((x - grid.lower_left_xy[0]) / res), np.float32((y - grid.lower_left_xy[1]) / res)
    free, ends = set(), set()
    for angle, r, h, spared in zip(angles, ranges, hit, _spared(grid, pose, angles, ranges, hit, max_range)):
        h = bool(h) and np.isfinite(r) and r <= max_range
        reach = (r if h else max_range) / res
        du, dv = math.cos(yaw + angle), math.sin(yaw + angle)
        for j in range(int(math.ceil(reach / 0.5)) + 1):
            t = np.float32(j * 0.5)
            if t >= np.float32(reach - spared):
                break
            u, v = np.float32(du) * t + u0, np.float32(dv) * t + v0
            if 0 <= u < n_cols and 0 <= v < n_rows:
                free.add((int(v), int(u)))
        if h:
            hu, hv = float(u0) + du * reach, float(v0) + dv * reach
            if 0 <= hu < n_cols and 0 <= hv < n_rows:
                ends.add((int(hv), int(hu)))
    return free - ends, ends


@pytest.mark.parametrize("margin", [0.0, 0.5])
@pytest.mark.parametrize("pose", [(0.3, -0.2, 0.4), (1.9, 1.7, 0.8), (-1.95, 0.1, 3.0), (-2.6, 0.3, 0.2)])
def test_a_scan_changes_the_cells_its_rays_sample_once_each(pose, margin):
    # Inside the grid, rays running off its edge, a sensor on the edge, and one outside it;
    # without and with a surface margin.
    grid = OccupancyGrid(GridSettings(resolution_m=RES, size_m=4.0, surface_margin_cells=margin))
    rng = np.random.default_rng(7)
    angles = lidar_angles()
    ranges = rng.uniform(0.05, 4.0, angles.size)
    hit = rng.random(angles.size) < 0.7
    grid.update_scan(pose, angles, ranges, hit, 3.0)
    free, ends = _sampled_cells(grid, pose, angles, ranges, hit, 3.0)
    s = grid.settings
    expected = np.zeros(grid.shape, np.float32)
    for cells, value in ((free, s.free_logodds), (ends, s.hit_logodds)):
        if cells:
            expected[tuple(np.array(sorted(cells)).T)] = value
    np.testing.assert_array_equal(grid.logodds, expected)


def test_clear_disc_frees_the_robot_footprint():
    grid = small_grid()
    grid.clear_disc((0.3, -0.2), 0.35)
    xy = cell_centres(grid)
    inside = np.hypot(xy[..., 0] - 0.3, xy[..., 1] + 0.2) <= 0.35
    np.testing.assert_array_equal(grid.free(), inside)
    grid.clear_disc((3.95, 3.95), 0.5)  # at the corner: clipped to the grid
    assert grid.free()[-1, -1]


def test_costmap_is_impassable_near_obstacles_and_on_unknown_cells_and_soft_elsewhere():
    grid = small_grid(size_m=4.0)
    grid.logodds[:] = grid.settings.min_logodds  # all free ...
    grid.logodds[40, 40] = grid.settings.max_logodds  # ... but one obstacle cell at the centre
    grid.logodds[:5, :] = 0.0  # ... and an unknown band at the bottom
    cost = grid.costmap(0.35, soft_cost_weight=2.0, soft_cost_decay_m=0.25)
    rows, cols = np.indices(grid.shape)
    distance = np.hypot(rows - 40, cols - 40) * RES
    np.testing.assert_array_equal(np.isinf(cost), (distance < 0.35 + RES / 2) | (rows < 5))
    finite = np.isfinite(cost)
    clearance = distance[finite] - 0.375
    soft = np.where(clearance <= 6 * 0.25, 2.0 * np.exp(-clearance / 0.25), 0.0)  # cut off at 6 decays
    np.testing.assert_allclose(cost[finite], 1 + soft, rtol=1e-9)
    assert cost[finite].max() <= 3.0 and cost[39, 79] == 1.0  # far away: base cost 1


def test_the_costmap_of_a_partly_explored_grid_equals_the_whole_grid_computation():
    rng = np.random.default_rng(5)
    grid = small_grid(size_m=8.0)
    s = grid.settings
    known = np.zeros(grid.shape, bool)
    known[100:140, 20:70] = True  # the explored part, off-centre ...
    grid.logodds[known] = s.min_logodds
    grid.logodds[known & (rng.random(grid.shape) < 0.002)] = s.max_logodds
    grid.logodds[:, 75] = s.max_logodds  # ... and walls seen beyond it, near and far
    grid.logodds[10, :] = s.max_logodds
    cost = grid.costmap(0.3, soft_cost_weight=2.0, soft_cost_decay_m=0.25)
    clearance = ndimage.distance_transform_edt(~grid.occupied(), sampling=RES) - (0.3 + RES / 2)
    expected = 1 + np.where(clearance <= 1.5, 2.0 * np.exp(-np.maximum(clearance, 0) / 0.25), 0.0)
    expected[(clearance < 0) | ~grid.free()] = np.inf
    np.testing.assert_allclose(cost, expected, rtol=1e-12)
    assert np.isfinite(cost).sum() > 1000
    assert np.isinf(small_grid().costmap(0.3)).all()  # nothing known: nothing passable


def test_ros_map_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    grid = OccupancyGrid(GridSettings(resolution_m=0.1, size_m=6.0), center_xy=(1.5, -0.5))
    grid.logodds[:] = rng.choice([-2.0, -0.1, 0.0, 0.2, 3.5], size=grid.shape).astype(np.float32)
    pgm, yml = grid.to_ros_map(tmp_path / "maps" / "house")
    assert pgm.name == "house.pgm" and yml.name == "house.yaml"
    text = yml.read_text()
    assert "image: house.pgm" in text and "origin: [-1.5, -3.5, 0.0]" in text and "resolution: 0.1" in text
    # The image's top row is the grid's highest y; trinary values 0 / 254 / 205.
    pixels = np.frombuffer(pgm.read_bytes()[-60 * 60:], np.uint8).reshape(60, 60)
    expected_top = np.where(grid.occupied()[-1], 0, np.where(grid.free()[-1], 254, 205))
    np.testing.assert_array_equal(pixels[0], expected_top)

    back = OccupancyGrid.from_ros_map(tmp_path / "maps" / "house")
    assert back.shape == grid.shape and back.resolution_m == 0.1
    np.testing.assert_allclose(back.lower_left_xy, grid.lower_left_xy)
    np.testing.assert_allclose(back.center_xy, grid.center_xy)
    for mask in ("occupied", "free", "unknown"):
        np.testing.assert_array_equal(getattr(back, mask)(), getattr(grid, mask)(), err_msg=mask)


def write_map(tmp_path, yaml_text=None, pgm_bytes=None):
    grid = small_grid(size_m=1.0)
    grid.logodds[:3] = 3.5
    pgm, yml = grid.to_ros_map(tmp_path / "m")
    if yaml_text is not None:
        yml.write_text(yaml_text)
    if pgm_bytes is not None:
        pgm.write_bytes(pgm_bytes)
    return tmp_path / "m", pgm, yml


@pytest.mark.parametrize("yaml_text, pgm_bytes, bad_file, message", [
    ("image: [unclosed\n", None, "yaml", "not valid YAML"),
    ("- just\n- a list\n", None, "yaml", "expected a mapping"),
    ("image: m.pgm\nresolution: 0.05\n", None, "yaml", "missing key(s) origin"),
    ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", None, "yaml", "resolution"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n", None, "yaml", "origin"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0.5]\n", None, "yaml", "yaw 0"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nmode: scale\n", None, "yaml", "trinary"),
    ("image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n", None, "gone.pgm", "no such map image"),
    (None, b"P2\n20 20\n255\n0 0 0", "pgm", "not a binary PGM"),
    (None, b"P5\n20 twenty\n255\n", "pgm", "unreadable PGM header"),
    (None, b"P5\n20 20\n255\n" + bytes(100), "pgm", "truncated"),
    (None, b"P5\n20 20\n65535\n" + bytes(800), "pgm", "8-bit"),
    (None, b"P5\n# comment\n20 10\n255\n" + bytes(200), "pgm", "square"),
])
def test_a_corrupt_map_file_raises_a_value_error_naming_the_file(tmp_path, yaml_text, pgm_bytes, bad_file, message):
    stem, pgm, yml = write_map(tmp_path, yaml_text, pgm_bytes)
    with pytest.raises(ValueError) as error:
        OccupancyGrid.from_ros_map(stem)
    name = {"yaml": yml.name, "pgm": pgm.name}.get(bad_file, bad_file)
    assert name in str(error.value) and message in str(error.value)


def test_a_missing_map_file_raises_a_value_error_naming_it(tmp_path):
    with pytest.raises(ValueError, match="nowhere.yaml: no such map file"):
        OccupancyGrid.from_ros_map(tmp_path / "nowhere")


def test_bad_settings_are_refused_with_the_field_named():
    with pytest.raises(ValueError, match="size_m"):
        OccupancyGrid(GridSettings(resolution_m=0.05, size_m=16.01))
    with pytest.raises(ValueError, match="free_logodds"):
        OccupancyGrid(GridSettings(free_logodds=0.3))
    with pytest.raises(ValueError, match="surface_margin_cells"):
        OccupancyGrid(GridSettings(surface_margin_cells=-0.5))


def test_a_copy_is_independent_and_shares_the_cells_until_one_writes():
    # Drake clones abstract state with deepcopy at every update: a copy must be cheap and whole.
    grid = OccupancyGrid(GridSettings(resolution_m=RES, size_m=8.0, track_hits=True))
    scan = wall_scan()
    grid.update_scan(*scan, 5.0)
    before = grid.logodds.copy()
    twin = copy.deepcopy(grid)
    assert twin._logodds is grid._logodds  # nothing copied yet
    np.testing.assert_array_equal(twin.occupied(), grid.occupied())
    twin.update_scan(*scan, 5.0)  # the twin writes: its own cells now
    np.testing.assert_array_equal(grid.logodds, before)
    assert not np.array_equal(twin.logodds, before)
    grid.update_scan(*scan, 5.0)
    np.testing.assert_array_equal(twin.logodds, grid.logodds)
    np.testing.assert_array_equal(twin.hit_points(), grid.hit_points())
    # Written from outside, through `logodds`: the other keeps its cells.
    third = copy.deepcopy(grid)
    third.logodds[:] = 0.0
    assert grid.occupied().any() and not third.occupied().any()
    third.clear_disc((0.0, 0.0), 0.3)
    assert np.array_equal(grid.logodds, twin.logodds)
    assert not grid._touched.any()


def test_a_pickled_grid_comes_back_whole():
    grid = small_grid()
    grid.update_scan(*wall_scan(), 5.0)
    back = pickle.loads(pickle.dumps(copy.deepcopy(grid)))
    np.testing.assert_array_equal(back.logodds, grid.logodds)
    back.update_scan(*wall_scan(), 5.0)
    assert not np.array_equal(back.logodds, grid.logodds)


def test_rays_grazing_a_wall_whose_face_lies_on_a_cell_boundary_keep_the_wall():
    # A wall's face on a cell boundary (x = 1.0), seen square on from 1 m, then along it from
    # 3-4 m back and 0.2 m beside it, the pose off by +-1 cm across the wall from scan to scan
    # (SLAM's error, a yaw error far out): a ray grazing the face then runs along the face's
    # cells for 20 cm before it ends, clearing cells that the few rays ending there (0.8 m apart
    # at 3 deg) do not hit.
    angles = lidar_angles()

    def scan(grid, x, y, yaw, error_m):
        heading = angles + yaw
        with np.errstate(divide="ignore"):
            ranges = (1.0 - x) / np.cos(heading)
        hit = (np.cos(heading) > 0) & (ranges <= 5.0)
        grid.update_scan((x + error_m, y, yaw), angles, np.where(hit, ranges, 5.0), hit, 5.0)

    def look(settings):
        grid = OccupancyGrid(settings, (0.0, 0.0))
        for k in range(4):
            scan(grid, 0.0, 0.5, 0.0, 0.01 if k % 2 else -0.01)
        for k, y in enumerate(np.linspace(-3.0, -2.0, 20)):
            scan(grid, 0.8, y, math.pi / 2, 0.01 if k % 2 else -0.01)
        return grid

    def wall_rows_kept(grid):
        """Of the rows of the stretch seen square on (y in [0.1, 0.9]), the share with an
        occupied cell within a cell of the face's cell (the recall's tolerance)."""
        xy = cell_centres(grid)
        near_face = np.abs(xy[..., 0] - 1.025) < 1.5 * RES
        rows = (xy[:, 0, 1] > 0.1) & (xy[:, 0, 1] < 0.9)
        return float((grid.occupied() & near_face).any(axis=1)[rows].mean())

    grid = look(GridSettings(resolution_m=RES, size_m=8.0, surface_margin_cells=0.5))
    assert wall_rows_kept(grid) == 1.0
    # The floor beside the wall is still free, up to the cell before the face's.
    xy = cell_centres(grid)
    floor = (xy[..., 0] > 0.82) & (xy[..., 0] < 1.0 - 1.5 * RES) & (xy[..., 1] > -2.0) & (xy[..., 1] < 0.9)
    assert floor.sum() > 50 and grid.free()[floor].all()
    # Freeing up to each ray's end (no surface margin), much of the stretch is lost.
    assert wall_rows_kept(look(GridSettings(resolution_m=RES, size_m=8.0, surface_margin_cells=0.0))) < 0.7


def test_a_ray_frees_nothing_within_its_margin_of_the_surface_it_hit():
    # Three rays from the origin onto the wall x = 1 at -10, 0 and +10 deg... (cells of 1 m)
    angles = np.radians([-10.0, 0.0, 10.0])
    reach = 1.0 / np.cos(angles)
    du, dv = np.cos(angles), np.sin(angles)
    hit = np.ones(3, bool)
    spared = surface_margin(du * reach, dv * reach, du, dv, hit, 0.5, 20.0)
    # ... the middle ray square to it; the outer ones at 80 deg to it.
    np.testing.assert_allclose(spared, [0.5 / math.sin(math.radians(80))] * 3 * np.array([1, 0, 1])
                               + np.array([0, 0.5, 0]), rtol=1e-9)
    # Along a wall (a ray at 5 deg to it, its neighbours on it), up to the cap; a lone hit: square.
    angles = np.radians([84.0, 85.0, 86.0])
    reach = 1.0 / np.cos(angles)
    du, dv = np.cos(angles), np.sin(angles)
    spared = surface_margin(du * reach, dv * reach, du, dv, hit, 0.5, 3.0)
    np.testing.assert_allclose(spared[1], min(0.5 / math.sin(math.radians(5.0)), 3.0))
    lone = surface_margin(du * reach, dv * reach, du, dv, np.array([False, True, False]), 0.5, 3.0)
    np.testing.assert_allclose(lone, [0.5, 0.5, 0.5])
