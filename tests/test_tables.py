"""Table detection on occupancy grids drawn from the scenarios' walls and tables (and clutter).

The maps are drawn as a lidar would leave them: walls and table rims occupied (the cells their
surfaces pass through), the floor around them known free, a table's interior unknown (the lidar
never sees into it). Only these tests read the scenarios; the detector sees the grid alone.
"""

import math

import numpy as np
import pytest

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.perception.tables import (
    TABLE_DIAMETER_M,
    TableDetectionError,
    find_tables,
    table_sightings,
)
from youbot_drake.station.scenario import load_scenario

RADIUS = TABLE_DIAMETER_M / 2
TOLERANCE_M = 0.03


def mark(grid, xy, logodds=None):
    """Cells holding the points (k, 2) made occupied (or given the log-odds value)."""
    cells = grid.world_to_cell(np.asarray(xy, float).reshape(-1, 2))
    cells = cells[grid.contains(cells)]
    grid.logodds[cells[:, 0], cells[:, 1]] = grid.settings.max_logodds if logodds is None else logodds


def rim_points(center, start_deg=0.0, span_deg=360.0, radius=RADIUS):
    t = np.radians(np.linspace(start_deg, start_deg + span_deg, int(span_deg * 4) + 1))
    return np.asarray(center) + radius * np.column_stack([np.cos(t), np.sin(t)])


def wall_points(center, yaw_deg, length_m, thickness_m=0.1, step_m=0.01):
    """The surface of a wall's footprint (a rectangle), every step_m."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    u = np.arange(-length_m / 2, length_m / 2 + 1e-9, step_m)
    v = np.arange(-thickness_m / 2, thickness_m / 2 + 1e-9, step_m)
    uu, vv = np.meshgrid(u, v)
    uu, vv = uu.ravel(), vv.ravel()
    return np.column_stack([center[0] + c * uu - s * vv, center[1] + s * uu + c * vv])


def house_grid(scenario, tables=None) -> OccupancyGrid:
    """The explored map of a scenario's house: free floor, occupied walls and table rims.

    tables: (center, start_deg, span_deg) rims to draw instead of the scenario's full rings.
    """
    grid = OccupancyGrid(GridSettings())  # 16 m at 5 cm: 320 x 320, centred on the house
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))
    half = scenario.house.size_m / 2
    inside = (np.abs(xy[..., 0]) < half) & (np.abs(xy[..., 1]) < half)
    for table in scenario.house.tables:
        inside &= ~table.contains(xy[..., 0], xy[..., 1])
    grid.logodds[inside] = grid.settings.min_logodds
    for wall in scenario.house.walls:
        mark(grid, wall_points(wall.center_xy, wall.yaw_deg, wall.length_m, wall.thickness_m))
    if tables is None:
        tables = [(t.center_xy, 0.0, 360.0) for t in scenario.house.tables]
    for center, start, span in tables:
        mark(grid, rim_points(center, start, span))
    return grid


def assert_found(sightings, centers, tolerance_m=TOLERANCE_M, radius_tolerance_m=TOLERANCE_M):
    assert len(sightings) == len(centers)
    for center in centers:
        nearest = min(sightings, key=lambda s: np.hypot(*(s.center_xy - center)))
        error = np.hypot(*(nearest.center_xy - center))
        assert error <= tolerance_m, f"table at {center}: nearest sighting {nearest.center_xy}, {error:.3f} m"
        assert abs(nearest.radius_m - RADIUS) <= radius_tolerance_m, nearest


@pytest.fixture(scope="module")
def house_2022():
    return load_scenario("house_2022")


def test_finds_the_three_tables_of_house_2022(house_2022):
    grid = house_grid(house_2022)
    sightings = find_tables(grid)
    assert_found(sightings, [t.center_xy for t in house_2022.house.tables])
    for s in sightings:  # full rings
        assert s.arc_deg == 360.0 and s.fit_rms_m < 0.025 and s.num_cells > 40
    # The walls, corners and door frames of the house are not tables.
    assert len(table_sightings(grid)) == 3


def test_finds_the_tables_of_the_house_with_a_diagonal_wall():
    scenario = load_scenario("house_diagonal")
    sightings = find_tables(house_grid(scenario))
    assert_found(sightings, [t.center_xy for t in scenario.house.tables])


def test_finds_the_tables_among_clutter(house_2022):
    """Stray cells, short wall stubs and a wall corner piece (one stub 0.5 m from a table), a
    ring broken into two arcs farther apart than the join gap, and a table seen from one side."""
    t1, t2, target = (np.array(t.center_xy) for t in house_2022.house.tables)
    grid = house_grid(house_2022, tables=[
        (t1, 0.0, 360.0),
        (t2, 20.0, 150.0), (t2, 200.0, 140.0),  # gaps of 30 and 40 deg (0.21 and 0.28 m)
        (target, -60.0, 130.0),  # seen from the east only
    ])
    rng = np.random.default_rng(7)
    free = np.argwhere(grid.free())
    stray = free[rng.choice(len(free), 300, replace=False)]
    grid.logodds[stray[:, 0], stray[:, 1]] = grid.settings.max_logodds
    stubs = [((-3.0, -5.05), 0.0, 0.6),  # a wall stub 0.5 m north of table 1's rim
             ((3.0, -5.5), 30.0, 0.5), ((5.5, -1.0), 90.0, 0.4), ((-6.0, -1.0), 60.0, 0.8),
             ((0.0, -1.5), 10.0, 0.3)]
    for center, yaw, length in stubs:
        mark(grid, wall_points(center, yaw, length))
    corner = (4.0, 5.5)
    mark(grid, wall_points((corner[0] + 0.25, corner[1]), 0.0, 0.5))
    mark(grid, wall_points((corner[0], corner[1] + 0.25), 90.0, 0.5))
    sightings = find_tables(grid)
    # The arc seen from one side fits with the radius fixed: its radius is the table's.
    assert_found(sightings, [t1, t2, target])
    assert len(table_sightings(grid)) == 3
    assert sightings[0].arc_deg == 360.0 and sightings[-1].arc_deg < 180.0  # most rim seen first


def lidar_map(center, poses, pose_error=(0.0, 0.0), seed=0) -> OccupancyGrid:
    """A map made by the mapper's own scan updates of one table, from the given (x, y, yaw)
    poses, each scan drawn at a pose off by normal errors of pose_error (m, deg)."""
    grid = OccupancyGrid(GridSettings(size_m=8.0))
    rng = np.random.default_rng(seed)
    angles = np.linspace(-math.radians(120), math.radians(120), 512)
    for x, y, yaw in poses:
        d = np.column_stack([np.cos(yaw + angles), np.sin(yaw + angles)])
        o = np.array([x, y]) - center
        b = d @ o
        disc = b ** 2 - (o @ o - RADIUS ** 2)
        with np.errstate(invalid="ignore"):
            ranges = -b - np.sqrt(disc)
        hit = (disc > 0) & (ranges > 0) & (ranges < 5.0)
        ex, ey = rng.normal(0.0, pose_error[0], 2)
        eyaw = math.radians(rng.normal(0.0, pose_error[1]))
        grid.update_scan((x + ex, y + ey, yaw + eyaw), angles, np.where(hit, ranges, 5.0), hit, 5.0)
    return grid


def test_a_table_scanned_from_one_side_by_the_lidar_is_found():
    """The robot looks at a table from 1 m and 1.3 m away: an arc of about 130 deg."""
    center = np.array([0.37, -0.21])
    grid = lidar_map(center, [(-1.0, 0.2, -0.2), (-0.9, -1.0, 0.6), (-1.3, -0.3, 0.0)])
    (sighting,) = find_tables(grid, count=1)
    assert np.hypot(*(sighting.center_xy - center)) <= TOLERANCE_M
    assert sighting.radius_m == RADIUS and 90.0 <= sighting.arc_deg < 180.0


def test_a_table_mapped_all_round_from_noisy_poses_is_found():
    """Forty scans from all round, each at a pose off by 2 cm and 1 deg (rms): a blurred ring."""
    center = np.array([-0.12, 0.25])
    rng = np.random.default_rng(3)
    bearings = rng.uniform(0.0, 2 * math.pi, 40)
    distances = rng.uniform(0.9, 1.6, 40)
    poses = [(*(center + d * np.array([math.cos(a), math.sin(a)])), a + math.pi + rng.normal(0.0, 0.3))
             for a, d in zip(bearings, distances)]
    (sighting,) = find_tables(lidar_map(center, poses, pose_error=(0.02, 1.0)), count=1)
    assert np.hypot(*(sighting.center_xy - center)) <= TOLERANCE_M
    assert abs(sighting.radius_m - RADIUS) <= TOLERANCE_M and sighting.arc_deg == 360.0


def test_a_wall_corner_seen_from_inside_the_room_is_not_a_table():
    """One face of each wall of a corner, 0.65 m arms: a circle of the table's radius fits it
    nearly as well as a blurred rim, but the robot saw the floor inside that circle."""
    grid = OccupancyGrid(GridSettings(size_m=4.0))
    grid.logodds[:] = grid.settings.min_logodds  # all free
    arm = np.linspace(0.0, 0.65, 100)
    mark(grid, np.column_stack([arm, np.zeros_like(arm)]))
    mark(grid, np.column_stack([np.zeros_like(arm), arm]))
    assert table_sightings(grid) == []


def test_two_tables_are_not_three(house_2022):
    t1, t2, _ = house_2022.house.tables
    grid = house_grid(house_2022, tables=[(t1.center_xy, 0.0, 360.0), (t2.center_xy, 0.0, 360.0)])
    with pytest.raises(TableDetectionError, match=r"found 2 table-like shape\(s\).*expected 3"):
        find_tables(grid)
    assert len(find_tables(grid, count=2)) == 2


def test_walls_alone_hold_no_table(house_2022):
    grid = house_grid(house_2022, tables=[])
    assert table_sightings(grid) == []
    with pytest.raises(TableDetectionError, match="found 0"):
        find_tables(grid, count=1)


def test_a_table_nearer_a_wall_than_the_join_gap_is_found():
    """A room's wall, and a full ring whose rim is 0.16 m from the wall's face (as the target
    table of a random house): joined to the wall across the gap, the rim is part of a group
    far too long for a table; grouped again with a smaller join, it stands apart."""
    grid = OccupancyGrid(GridSettings(size_m=6.0))
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))
    center = np.array([0.05 + 0.16 + RADIUS, 0.3])  # the wall's face at x = 0.05
    grid.logodds[np.hypot(*(xy - center).transpose(2, 0, 1)) > RADIUS] = grid.settings.min_logodds
    mark(grid, wall_points((0.0, 0.0), 90.0, 5.0))
    mark(grid, wall_points((-1.2, 1.0), 0.0, 2.4))  # a room's corner: the wall goes on
    mark(grid, rim_points(center))
    (sighting,) = find_tables(grid, count=1)
    assert np.hypot(*(sighting.center_xy - center)) <= TOLERANCE_M and sighting.arc_deg == 360.0
    assert len(table_sightings(grid)) == 1
