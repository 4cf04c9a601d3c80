"""The place plan (mission/place_plan.py): spots on the target table, none touching, each with
a clear docked base pose the arm reaches it from, filled in an order in which no place reaches
over an earlier one; on a table with room all round and on corner_table's, whose rim is 0.3 m
from two walls. The maps are the scenarios' true maps, as the robot's grid."""

import math

import numpy as np
import pytest

from youbot_drake.autonomy.manipulation.base_placement import BasePose, base_pose_beside, chassis_clearance_m
from youbot_drake.autonomy.manipulation.pick_and_place import carry_configuration, plan_place
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.mission.base_poses import Surroundings, footprint_clearance_m, passable_floor
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.autonomy.mission.place_plan import (
    PlaceSettings,
    PlaceSpot,
    place_order,
    place_plan,
    reaches_over,
    segment_distance,
    sweep_start,
    touching,
)
from youbot_drake.evaluation.true_map import true_map
from youbot_drake.station.scenario import load_scenario

S = ManipulationSettings()
P = PlaceSettings()
TOP_Z = 0.185


def robot_map(scenario) -> OccupancyGrid:
    """The scenario's true map as the robot's occupancy grid: walls and tables occupied, the
    house's floor free."""
    truth = true_map(scenario, size_m=16.0, resolution_m=0.05)
    grid = OccupancyGrid(GridSettings(size_m=16.0, resolution_m=0.05))
    grid.logodds[truth.reachable_free] = grid.settings.min_logodds
    grid.logodds[truth.occupied] = grid.settings.max_logodds
    return grid


def target_xy(scenario) -> np.ndarray:
    return np.array(next(t.center_xy for t in scenario.house.tables if t.role == "target"))


@pytest.fixture(scope="module")
def corner():
    scenario = load_scenario("corner_table")
    grid = robot_map(scenario)
    table = target_xy(scenario)
    return grid, table, place_plan(grid, passable_floor(grid), table, 10, S.staging_m, S.min_clearance_m)


def check_plan(grid, table, plan, kin):
    """What every plan must hold: spots on the top, apart, clear base poses and staging points,
    the arm's place motions solved from each, and an order without reaching over."""
    free = passable_floor(grid)
    carry = carry_configuration(kin)
    for p in plan:
        assert np.linalg.norm(p.spot_xy - table) + 0.07 < 0.4 - 0.02  # even a lying 0.14 m box stays on
        assert footprint_clearance_m(grid, p.base) > 0  # clear of the walls (and not in the table's cells)
        assert chassis_clearance_m(BasePose(*p.base), table, 0.4) >= S.min_clearance_m
        assert free[tuple(grid.world_to_cell(p.staging_xy))]
        for height_m in (0.05, 0.06, 0.12):  # a lying box, the short and the tall upright objects
            plan_place(kin, p.base, [*p.spot_xy, TOP_Z + height_m / 2], p.approach_yaw_rad, TOP_Z, carry)
    for i, a in enumerate(plan):
        for b in plan[i + 1:]:
            assert not touching(a, b)
            assert not reaches_over(b, a), "a later place reaches over an earlier spot"


def test_a_corner_table_takes_ten_spots_on_the_part_of_its_rim_the_base_reaches(corner, kin):
    grid, table, plan = corner
    assert len(plan) == 10
    check_plan(grid, table, plan, kin)
    # Every base pose stands on the open side: south or west of the table (walls north and east).
    for p in plan:
        assert p.base[0] < table[0] + 0.1 or p.base[1] < table[1] + 0.1
    # None of them from between the table and a wall: the chassis (0.38 m wide) has no room there.
    bearings = np.degrees([math.atan2(*(p.spot_xy - table)[::-1]) for p in plan])
    assert not np.any((bearings > 20) & (bearings < 70))  # the corner's own quarter of the rim


def test_the_corner_table_holds_eleven_spots_at_most(corner):
    """What the geometry allows: with footprints a lying box needs, the reachable part of the rim
    (about 210 deg of the outer ring, with slanted approaches) holds 11; the inner rings have
    no room between them."""
    grid, table, _ = corner
    plan = place_plan(grid, passable_floor(grid), table, 40, S.staging_m, S.min_clearance_m)
    assert len(plan) == 11


def test_a_table_with_room_all_round_is_spread_evenly_on_one_ring(kin):
    scenario = load_scenario("house_2022")
    grid = robot_map(scenario)
    table = target_xy(scenario)
    plan = place_plan(grid, passable_floor(grid), table, 10, S.staging_m, S.min_clearance_m)
    assert len(plan) == 10
    np.testing.assert_allclose([np.linalg.norm(p.spot_xy - table) for p in plan], P.spread_radius_m)
    spots = np.array([p.spot_xy for p in plan])
    apart = np.linalg.norm(spots[:, None] - spots[None], axis=2) + np.eye(10)
    assert apart.min() == pytest.approx(2 * P.spread_radius_m * math.sin(math.pi / 10), abs=1e-9)
    check_plan(grid, table, plan, kin)


def test_segment_distance():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert segment_distance(a, [[0.5, 0.2], [0.5, 1.0]]) == pytest.approx(0.2)
    assert segment_distance(a, [[0.5, -1.0], [0.5, 1.0]]) == 0.0  # crossing
    assert segment_distance(a, [[2.0, 0.0], [3.0, 0.0]]) == pytest.approx(1.0)  # on one line
    assert segment_distance(a, [[1.3, 0.4], [1.3, 0.4]]) == pytest.approx(0.5)  # a point


def spot(xy, yaw):
    """A PlaceSpot whose base stands where base_pose_beside puts it (left side; the table's
    clearance not checked: these tests are about the footprints and the arm's path)."""
    base = base_pose_beside([0.0, 0.0], xy, yaw, min_clearance_m=-1.0)
    return PlaceSpot(np.array(xy, dtype=float), yaw, base.as_array(), None)


def test_footprints_of_lying_boxes_along_their_approaches_do_not_touch_side_by_side_but_end_to_end():
    a = spot([0.3, 0.0], math.pi)
    assert not touching(a, spot([0.3, 0.095], math.pi))  # side by side: 0.095 m between the axes
    assert touching(a, spot([0.3, 0.085], math.pi))
    assert touching(a, spot([0.15, 0.0], math.pi))  # end to end: 0.14 m boxes 0.01 m apart


def test_a_spot_the_arm_reaches_over_is_filled_after():
    a = spot([0.30, 0.0], math.pi)
    b = spot([0.19, 0.16], math.atan2(0.16, -0.11))  # the arm moves in on b straight over a
    assert not touching(a, b)
    assert reaches_over(b, a) and not reaches_over(a, b)
    assert place_order([a, b], np.zeros(2)) == [1, 0]
    c = spot([0.0, 0.3], -math.pi / 2)
    assert place_order([a, c], np.zeros(2)) == [0, 1]  # no conflict: as listed (the same ring)


def test_a_sweep_starts_after_the_longest_unreachable_run():
    assert sweep_start([True, False, False, True, True, False]) == 3
    assert sweep_start([False, True, True, False, False, False]) == 1  # the run wraps round index 0
    assert sweep_start([True] * 4) == 0 and sweep_start([False] * 4) == 0


def test_the_surroundings_leave_out_the_tables_rim_cells_but_keep_the_table_and_the_walls():
    scenario = load_scenario("corner_table")
    grid, table = robot_map(scenario), target_xy(scenario)
    # The rim as the lidar maps it: cells up to 0.43 m from the centre.
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))
    grid.logodds[np.abs(np.linalg.norm(xy - table, axis=-1) - 0.4) < 0.03] = grid.settings.max_logodds
    around = Surroundings.beside(grid, table)
    assert len(around.points_xy) > 0  # the walls
    assert np.linalg.norm(around.points_xy - table, axis=1).min() > 0.4 + 0.05
    # Side-on to the table, its side 0.06 m off the rim: 0.06 m clear, where the rim's cells
    # would leave too little.
    base = base_pose_beside(table, table + [-0.21, 0.0], 0.0, min_clearance_m=0.0).as_array()
    assert around.clearance_m(base) == pytest.approx(0.06, abs=1e-9)
    assert footprint_clearance_m(grid, base) < S.min_clearance_m
    assert around.clearance_m([table[0] + 0.9, table[1], 0.0]) < 0  # in the east wall
