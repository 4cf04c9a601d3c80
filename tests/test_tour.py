"""The tour of the frontiers (planning/tour.py): coarse blocks, legs around walls, the tour's time."""

import numpy as np
import pytest

from youbot_drake.autonomy.planning.tour import coarse_passable, leg_lengths, tour_seconds


def test_a_block_holding_an_occupied_cell_is_not_passable():
    occupied = np.zeros((9, 10), dtype=bool)
    occupied[5, 2] = True
    passable = coarse_passable(occupied, 4)
    assert passable.shape == (3, 3)  # the edge padded to whole blocks
    np.testing.assert_array_equal(passable, [[True, True, True], [False, True, True], [True, True, True]])


def test_legs_go_around_a_wall_and_fall_back_to_twice_the_straight_line():
    passable = np.ones((20, 20), dtype=bool)
    passable[0:15, 10] = False  # a wall with a gap at its north end (rows 15-19)
    cells = [(5, 5), (5, 15), (5, 8)]
    legs = leg_lengths(passable, cells, 0.2)
    assert legs[0, 2] == pytest.approx(3 * 0.2)
    assert legs[0, 1] > 2 * 10 * 0.2  # up to the gap and back down
    np.testing.assert_allclose(legs, legs.T)
    closed = passable.copy()
    closed[:, 10] = False
    assert leg_lengths(closed, cells, 0.2)[0, 1] == pytest.approx(2 * 10 * 0.2)


def test_the_tour_from_each_first_stop_goes_on_to_the_nearest_left():
    # Three stops on a line at 0, 1 and 3 (s between them); getting to each first: 2, 1, 4.
    x = np.array([0.0, 1.0, 3.0])
    legs = np.abs(x[:, None] - x[None, :])
    np.testing.assert_allclose(tour_seconds(np.array([2.0, 1.0, 4.0]), legs), [2 + 1 + 2, 1 + 1 + 3, 4 + 2 + 1])
