"""What the lidar has in view (planning/viewpoints.py), and exploration's use of it: a frontier
already in view is done, and not driven to."""

import math

import numpy as np

from synthetic_maps import room_with_table
from youbot_drake.autonomy.planning.explore import Explorer, ExploreSettings
from youbot_drake.autonomy.planning.frontiers import frontier_mask
from youbot_drake.autonomy.planning.grid_planner import next_goal
from youbot_drake.autonomy.planning.viewpoints import in_view


def test_a_cell_is_in_view_within_range_and_field_of_view_with_free_cells_between():
    free = np.ones((100, 100), dtype=bool)
    free[40:60, 70] = False  # a wall east of the sensor
    sensor = (50, 50)
    cells = np.array([(50, 65),   # 15 cells east: in view
                      (50, 80),   # behind the wall
                      (50, 35),   # west: behind the sensor, outside +/- 110 deg
                      (80, 50),   # 30 cells north: in the field of view, beyond 25 cells' range
                      (65, 60)])  # north-east, 18 cells: in view
    seen = in_view(cells, free, sensor, 0.0, 25.0, math.radians(110))
    np.testing.assert_array_equal(seen, [True, False, False, False, True])
    # Facing west, the west cell is in view and the east ones are not.
    np.testing.assert_array_equal(in_view(cells, free, sensor, math.pi, 25.0, math.radians(110)),
                                  [False, False, True, False, False])


def room_with_a_door():
    """The synthetic room, its north-west corner unseen, and a 1.4 m door in its east wall onto
    the unseen outside: the door's cells are a frontier."""
    grid = room_with_table(unknown_corner=True)
    xy = grid.cell_to_world(np.stack(np.indices(grid.shape), axis=-1))
    door = (xy[..., 0] > 2.85) & (xy[..., 0] < 3.0) & (np.abs(xy[..., 1]) < 0.7)
    grid.logodds[door] = grid.settings.min_logodds
    return grid, door


def test_a_frontier_already_in_view_is_not_driven_to():
    grid, door = room_with_a_door()
    pose = np.array([1.3, -1.2, 0.5])  # 1.5 m from the door, facing it
    s = ExploreSettings()
    frontier = frontier_mask(grid)
    assert frontier[door].any()
    # Without the lidar's view the door is the nearest frontier, and the goal.
    nearest = next_goal(grid, pose[:2], s.planner, robot_yaw=float(pose[2]))
    assert door[tuple(nearest.cell)]
    explorer = Explorer(s, grid.resolution_m)
    twist, finished = explorer.step(grid, pose, 0.0, s)
    assert not finished
    # The door is in view: done (the lidar sees through it). The goal is the unseen corner.
    assert explorer.goal_xy[0] < -1.3 and explorer.goal_xy[1] > 1.3
    seen = explorer.seen(grid.shape)
    assert seen[frontier & door].all()
    assert not seen[frontier & ~door].any()
    # A frontier in view is no frontier: from where the robot stands, the corner is all that is left.
    assert next_goal(grid, pose[:2], s.planner, robot_yaw=float(pose[2]), frontier=frontier & ~seen).cell == explorer.goal_cell
