"""Path smoothing: shortcuts where the way is clear, never through an obstacle."""

import numpy as np
import pytest

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.planning.grid_planner import cost_to_go
from youbot_drake.autonomy.planning.smoothing import segments_clear, smooth_path, waypoints_to_world


def dense_segment_clear(a, b, passable, per_cell=20) -> bool:
    """An independent check: points every 1/per_cell of a cell along a -> b, each in a passable cell."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = int(np.ceil(np.abs(b - a).max() * per_cell)) + 1
    points = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    cells = np.floor(points + 0.5).astype(int)
    return bool(passable[cells[:, 0], cells[:, 1]].all())


def random_map(rng, shape=(40, 48)) -> np.ndarray:
    passable = np.ones(shape, bool)
    rows, cols = np.indices(shape)
    for _ in range(rng.integers(3, 9)):
        r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        if rng.random() < 0.5:
            passable[r:r + rng.integers(1, 12), c:c + rng.integers(1, 12)] = False
        else:
            passable[np.hypot(rows - r, cols - c) < rng.uniform(1.0, 6.0)] = False
    passable[rng.random(shape) < 0.02] = False  # specks: single cells, corners to clip
    return passable


def test_a_clear_straight_way_becomes_one_segment_and_a_corner_keeps_its_corner():
    passable = np.ones((30, 30), bool)
    path = np.array([(5, c) for c in range(3, 25)] + [(r, 24) for r in range(6, 20)])
    np.testing.assert_array_equal(smooth_path(path[:22], passable), [(5, 3), (5, 24)])
    passable[6:, :24] = False  # an L-shaped corridor: the inside of the corner is blocked
    passable[:5, :] = False
    smoothed = smooth_path(path, passable)
    np.testing.assert_array_equal(smoothed, [(5, 3), (5, 24), (19, 24)])


def test_segments_touching_a_blocked_cell_even_at_a_corner_are_not_clear():
    passable = np.ones((10, 10), bool)
    passable[4, 5] = passable[5, 4] = False
    # The diagonal from (3, 3) to (6, 6) passes exactly through the corner the blocked cells share.
    assert not segments_clear((3, 3), [(6, 6)], passable)[0]
    assert segments_clear((3, 3), [(3, 9), (9, 3)], passable).all()
    passable = np.ones((41, 41), bool)
    passable[5, 6] = False
    # Near the corner (5.5, 5.5) of cell (5, 6): (0, 0) -> (39, 40) clips 0.14 of a cell off it;
    # (0, 0) -> (40, 39) passes the corner 0.1 of a cell away, through (5, 5), (6, 5), (6, 6).
    assert not segments_clear((0, 0), [(39, 40)], passable)[0]
    assert segments_clear((0, 0), [(40, 39)], passable)[0]
    assert not segments_clear((0, 0), [(5, 6)], passable)[0]  # the end cell itself


@pytest.mark.parametrize("seed", range(6))
def test_the_smoother_never_cuts_through_an_obstacle_on_random_maps(seed):
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(15):
        passable = random_map(rng)
        free = np.argwhere(passable)
        start, goal = (tuple(free[i]) for i in rng.choice(len(free), 2, replace=False))
        plan = cost_to_go(np.where(passable, 1.0, np.inf), start, 0.05)
        if not plan.reachable(goal):
            continue
        path = plan.path_to(goal)
        smoothed = smooth_path(path, passable)
        checked += 1
        assert tuple(smoothed[0]) == start and tuple(smoothed[-1]) == goal
        # Waypoints are path cells, in order.
        index = [int(np.flatnonzero((path == w).all(axis=1))[0]) for w in smoothed]
        assert index == sorted(index) and len(set(index)) == len(index)
        for (a, b), (i, j) in zip(zip(smoothed[:-1], smoothed[1:]), zip(index[:-1], index[1:])):
            # Each shortcut is clear by the smoother's supercover and by dense sampling; a
            # segment that is not is one of the planner's own steps.
            if j > i + 1:
                assert segments_clear(a, [b], passable)[0]
                assert dense_segment_clear(a, b, passable)
        assert len(smoothed) <= len(path)
    assert checked >= 5


def test_waypoints_convert_to_world_points():
    grid = OccupancyGrid(GridSettings(resolution_m=0.05, size_m=2.0))
    np.testing.assert_allclose(waypoints_to_world([(0, 0), (20, 39)], grid), [(-0.975, -0.975), (0.975, 0.025)])
