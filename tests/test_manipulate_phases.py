"""Where the manipulation phases stand the base (mission/base_poses.py), on synthetic maps."""

import math

import numpy as np

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.mission.base_poses import (
    docked_pose,
    footprint_clearance_m,
    grasp_approaches,
    passable_floor,
)
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.autonomy.mission.place_plan import place_plan
from youbot_drake.autonomy.perception.objects import ObjectEstimate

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
