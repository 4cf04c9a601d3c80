"""The explorer gives up on goals it makes no progress towards, also when it goes back and forth
between two of them (planning/explore.py)."""

import math

import numpy as np

from synthetic_maps import TABLE_XY, room_with_table
from youbot_drake.autonomy.planning.explore import Explorer, ExploreSettings


def flickering_table():
    """The synthetic room, its north-west corner unseen and the table's top unseen, twice: with
    the ring's west half mapped free (the table's top a frontier within reach), and whole (the
    top out of reach). A grazed table's rim flickers between the two from scan to scan."""
    opened, closed = room_with_table(unknown_corner=True), room_with_table(unknown_corner=True)
    xy = opened.cell_to_world(np.stack(np.indices(opened.shape), axis=-1))
    d = np.linalg.norm(xy - TABLE_XY, axis=-1)
    for grid in (opened, closed):
        grid.logodds[d < 0.37] = 0.0
    opened.logodds[(np.abs(d - 0.4) < 0.03) & (xy[..., 0] < TABLE_XY[0])] = opened.settings.min_logodds
    return opened, closed


def explore_flickering(s: ExploreSettings, seconds: float):
    """Steps an explorer standing still (facing away from both frontiers, so that neither comes
    into view) while the table's rim flickers every 3 s: (finished at, s, or None; the goals in
    the order they were driven to)."""
    opened, closed = flickering_table()
    pose = np.array([-0.5, -1.0, -math.pi / 2])
    explorer = Explorer(s, opened.resolution_m)
    goals = []
    for k in range(int(seconds / 0.05)):
        t = k * 0.05
        grid = opened if int(t // 3) % 2 == 0 else closed
        _, finished = explorer.step(grid, pose, t, s)
        if finished:
            return t, goals
        if not goals or np.linalg.norm(goals[-1] - explorer.goal_xy) > s.goal_switch_m:
            goals.append(explorer.goal_xy.copy())
    return None, goals


def test_going_back_and_forth_between_two_goals_does_not_hold_the_exploration_up():
    s = ExploreSettings()
    # Without the flip window (every goal switch restarts the stuck timer), the robot is torn
    # between the table's top and the unseen corner for as long as the rim flickers.
    finished, goals = explore_flickering(ExploreSettings(flip_window_s=0.0), 60.0)
    assert finished is None
    near_table = [np.linalg.norm(g - TABLE_XY) < 1.0 for g in goals]
    assert sum(near_table) >= 5 and len(goals) - sum(near_table) >= 5
    # With it, the timer runs on across the switches: the goals are given up in turn, and the
    # exploration ends (standing still, nothing else is done) within a few stuck times.
    finished, goals = explore_flickering(s, 60.0)
    assert finished is not None and finished < 4 * s.stuck_time_s
