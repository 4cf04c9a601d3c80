"""Where the manipulation phases stand the base (mission/base_poses.py), on synthetic maps, and
the carry and place phases stepped alone (the planner and the grasp controller played by the test)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from youbot_drake.autonomy.manipulation.base_placement import BasePose, base_pose_beside
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.mission.base_poses import (
    docked_pose,
    footprint_clearance_m,
    grasp_approaches,
    passable_floor,
)
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.autonomy.mission.place_plan import PlaceSpot, place_plan
from youbot_drake.autonomy.mission.state_machine import Mission, Readings
from youbot_drake.autonomy.perception.objects import ObjectEstimate
from youbot_drake.autonomy.planning.planner import PlannerStatus
from mission_bench import MissionBench
from synthetic_maps import TABLE_XY

S = ManipulationSettings()


def corner_room(table_xy) -> OccupancyGrid:
    """A 5 x 5 m room, walls mapped, a 0.8 m table ring at table_xy; the rest free."""
    grid = OccupancyGrid(GridSettings(size_m=6.0))
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))
    inside = (np.abs(xy[..., 0]) < 2.5) & (np.abs(xy[..., 1]) < 2.5)
    wall = inside & ((np.abs(xy[..., 0]) > 2.4) | (np.abs(xy[..., 1]) > 2.4))
    ring = np.abs(np.linalg.norm(xy - table_xy, axis=-1) - 0.4) < 0.03
    grid.logodds[inside] = grid.settings.min_logodds
    grid.logodds[wall | ring] = grid.settings.max_logodds
    return grid


def passable(grid):
    return passable_floor(grid)


def test_place_spots_in_a_corner_turn_away_from_the_walls_and_every_base_pose_is_clear():
    table = np.array([-1.2, 1.2])  # its edge 0.8 m from two walls, as house_diagonal's target
    grid = corner_room(table)
    plan = place_plan(grid, passable(grid), table, 5, S.staging_m, S.min_clearance_m, S.place)
    assert len(plan) == 5
    spots = np.array([spot for spot, *_ in plan])
    gaps = np.linalg.norm(spots[:, None] - spots[None], axis=2) + np.eye(5)
    assert gaps.min() > 0.3  # spread, none touching
    free = passable(grid)
    for spot, yaw, base, staging in plan:
        assert footprint_clearance_m(grid, base) >= S.min_clearance_m
        assert free[tuple(grid.world_to_cell(staging))]
        assert abs(math.remainder(yaw - math.atan2(*(table - spot)[::-1]), 2 * math.pi)) < 1e-9


def test_an_object_on_the_wall_side_is_reached_from_an_approach_the_walls_leave_room_for():
    table = np.array([-1.2, 1.2])
    grid = corner_room(table)
    obj = ObjectEstimate(np.array([-1.2, 1.53, 0.215]), 0.06, (0.05, 0.05), "cylinder", 0.0, 100)
    pose, staging = docked_pose(grid, passable(grid), table, obj.center_xyz[:2], grasp_approaches(obj, table),
                                 S.staging_m, S.min_clearance_m)
    assert footprint_clearance_m(grid, pose) >= S.min_clearance_m
    assert passable(grid)[tuple(grid.world_to_cell(staging))]


def test_a_box_is_approached_along_its_face_normals_the_nearest_to_the_table_centre_first():
    table = np.array([0.0, 0.0])
    box = ObjectEstimate(np.array([0.3, 0.0, 0.215]), 0.06, (0.05, 0.05), "box", math.radians(20), 100)
    yaws = grasp_approaches(box, table)
    assert len(yaws) == 3
    for a in yaws:  # each along a face normal
        assert abs(math.remainder(a - math.radians(20), math.pi / 2)) < 1e-9
    assert abs(math.remainder(yaws[0] - math.pi, 2 * math.pi)) < math.pi / 4  # inwards first


# ---------------------------------------------------------------- the carry and place phases


class PlaceBench(MissionBench):
    """The mission in its carry and place phases alone, holding object `held` of two on the
    source table (synthetic_maps' table); the test plays the planner and the grasp controller.
    The place plan is given: `spots` PlaceSpots on a target table elsewhere."""

    def __init__(self, spots, held=0):
        super().__init__("carry", S, [0.0, -2.0, 0.0])
        m = self.m
        m.tables = [SimpleNamespace(center_xy=TABLE_XY), SimpleNamespace(center_xy=np.array([-1.5, 1.5]))]
        m.source, m.target = 0, 1
        m.objects = [ObjectEstimate(np.array([*(TABLE_XY + [0.3, 0.0]), 0.215]), 0.06, (0.05, 0.05), "cylinder", 0.0, 100),
                     ObjectEstimate(np.array([*(TABLE_XY + [0.0, -0.3]), 0.235]), 0.10, (0.05, 0.05), "cylinder", 0.0,
                                    100)]
        m._spots, m._object = list(spots), held


def a_spot(xy):
    xy = np.asarray(xy, dtype=float)
    yaw = math.atan2(*(np.array([-1.5, 1.5]) - xy)[::-1])
    base = base_pose_beside([-1.5, 1.5], xy, yaw).as_array()
    return PlaceSpot(xy, yaw, base, base[:2] + [0.0, -0.3])


def test_an_object_is_driven_to_its_spot_and_placed_there():
    spot = a_spot([-1.2, 1.5])
    bench = PlaceBench([spot])
    assert bench.tick() == "carry"
    assert bench.mission.goal.kind == "pose" and np.allclose(bench.mission.goal.pose, spot.base)
    bench.planner_says("arrived")
    assert bench.tick() == "place"
    bench.tick()
    request = bench.mission.grasp_request
    assert request.kind == "place" and np.allclose(request.target_xyz[:2], spot.spot_xy)
    bench.arm_says("placed")
    assert bench.tick() == "fetch"
    assert bench.m.placed == 1 and bench.m.given_up[0] == "placed" and bench.m.objects[0] is None


def test_with_no_spot_left_the_object_goes_back_where_it_was_and_the_mission_ends_saying_so():
    bench = PlaceBench([], held=1)
    assert bench.tick() == "carry"
    goal = bench.mission.goal
    assert goal.kind == "pose"
    held = bench.m.objects[1]
    # Docked beside the source table, from where the arm reaches the object's old spot.
    arm = BasePose(*goal.pose).arm_base_xy()
    assert np.linalg.norm(arm - held.center_xyz[:2]) == pytest.approx(0.44, abs=1e-6)
    bench.planner_says("arrived")
    assert bench.tick() == "place"
    bench.tick()
    request = bench.mission.grasp_request
    assert request.kind == "place" and np.allclose(request.target_xyz[:2], held.center_xyz[:2])
    assert request.target_xyz[2] == pytest.approx(0.185 + held.height_m / 2)
    bench.arm_says("placed")
    assert bench.tick() == "fetch"
    assert bench.m.placed == 0 and bench.m.put_back == [1]
    bench.arm_says("at_rest")  # the rest request after the place
    for _ in range(3):
        bench.tick()
    assert bench.mission.phase == "done" and bench.m.failure is None
    log = " | ".join(text for _, text in bench.m.log)
    assert "no place spot left on the target table: object 1 goes back" in log
    assert "no place spot left on the target table: 1 objects stay" in log
    assert bench.m.given_up[0] == "no place spot left on the target table"


def test_a_spot_the_arm_cannot_reach_is_passed_over_for_the_next():
    first, second = a_spot([-1.2, 1.5]), a_spot([-1.5, 1.2])
    bench = PlaceBench([first, second])
    bench.tick()
    bench.planner_says("arrived")
    bench.tick()
    bench.tick()
    bench.arm_says("failed", "no arm motion for the place: out of reach")
    assert bench.tick() == "place"
    bench.tick()
    assert np.allclose(bench.mission.goal.pose, second.base)  # on to the next spot
    bench.planner_says("arrived")
    bench.tick()
    assert bench.mission.grasp_request.kind == "place"
    assert np.allclose(bench.mission.grasp_request.target_xyz[:2], second.spot_xy)
    bench.arm_says("placed")
    assert bench.tick() == "fetch" and bench.m.placed == 1


def test_an_unreachable_place_pose_is_passed_over_and_at_the_end_the_object_goes_back():
    bench = PlaceBench([a_spot([-1.2, 1.5])])
    bench.tick()
    bench.planner_says("unreachable")
    bench.tick()
    assert bench.tick() == "carry"
    back = bench.mission.goal
    assert np.linalg.norm(np.asarray(back.pose[:2]) - [1.0, 0.0]) < 1.0  # beside the source table
    bench.planner_says("unreachable")
    assert bench.tick() == "failed"
    assert "still held" in bench.m.failure


def _find_tables_on(grid):
    mission = Mission(manipulate=True)
    m = mission.manipulation
    r = Readings(np.zeros(3), np.eye(3), grid, PlannerStatus(0, "idle"))
    return m, m.find_tables(0.0, r, SimpleNamespace(settings=S), mission)


def test_two_tables_on_the_map_are_inspected_and_one_is_not_enough():
    grid = corner_room(np.array([-1.2, 1.2]))
    rows, cols = np.indices(grid.shape)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))

    def table(center):  # a rim the lidar saw, its inside never seen
        distance = np.linalg.norm(xy - center, axis=-1)
        grid.logodds[distance < 0.36] = 0.0
        grid.logodds[np.abs(distance - 0.4) < 0.03] = grid.settings.max_logodds

    table([-1.2, 1.2])
    m, event = _find_tables_on(grid)
    assert event == "no_tables" and "fewer than 2 tables" in m.failure
    table([1.0, -1.0])
    m, event = _find_tables_on(grid)
    assert event == "tables_found" and len(m.tables) == 2 and m.failure is None
    assert any("only 2 tables" in message for _, message in m.log)


def test_with_three_tables_one_spread_and_one_packed_the_third_is_the_target_unvisited():
    m = Mission(manipulate=True).manipulation
    m.tables = [SimpleNamespace(center_xy=np.array(xy)) for xy in ([0.0, 0.0], [3.0, 0.0], [0.0, 3.0])]
    m._todo = [2, 1]
    m.roles = {0: "packed"}
    m._target_by_elimination(1.0)
    assert m.target is None  # two tables unseen
    m.roles[2], m._todo = "spread", [1]
    m._target_by_elimination(2.0)
    assert m.target == 1 and m._todo == [] and m.roles[1] == "empty"
    assert "table 1 at (3.00, 0.00): the target, the only table not seen" in m.log[-1][1]
    # Two seen spread: the third may be packed, or the target: it is looked at.
    m = Mission(manipulate=True).manipulation
    m.tables, m.roles, m._todo = [SimpleNamespace(center_xy=np.zeros(2))] * 3, {0: "spread", 2: "spread"}, [1]
    m._target_by_elimination(1.0)
    assert m.target is None and m._todo == [1]
    # Two tables on the map: nothing to eliminate.
    m.tables, m.roles = m.tables[:2], {0: "packed"}
    m._target_by_elimination(1.0)
    assert m.target is None
