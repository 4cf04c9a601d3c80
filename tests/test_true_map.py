"""The evaluator's true map of a scenario and the map-quality metrics."""

import numpy as np
import pytest
from scipy import ndimage

from youbot_drake.evaluation.true_map import map_quality, true_map
from youbot_drake.station.scenario import load_scenario, parse_scenario


@pytest.fixture(scope="module")
def truth():
    return true_map(load_scenario("house_2022"))


def cell(truth, x, y):
    return (int((y - truth.lower_left_xy[1]) / truth.resolution_m), int((x - truth.lower_left_xy[0]) / truth.resolution_m))


def test_walls_and_tables_are_occupied_objects_and_doorways_are_not(truth):
    assert truth.occupied[cell(truth, 0.0, 7.45)]  # Wall1
    assert truth.occupied[cell(truth, -1.5, 1.0)]  # Wall10
    assert truth.occupied[cell(truth, -4.5, 2.0)] and truth.occupied[cell(truth, -4.5, 2.38)]  # target table
    assert not truth.occupied[cell(truth, -4.5, 2.45)]
    assert not truth.occupied[cell(truth, -2.5, -3.5)]  # the west doorway
    assert truth.reachable_free[cell(truth, -2.5, -3.5)] and truth.reachable_free[cell(truth, 6.0, 6.0)]
    assert not truth.reachable_free[cell(truth, 7.6, 0.0)]  # outside the house


def test_perfect_map_scores_one_and_thick_walls_lose_precision(truth):
    perfect = map_quality(truth, truth.reachable_free, truth.surface)
    assert perfect == {"coverage": 1.0, "coverage_strict": 1.0, "occupied_precision": 1.0, "occupied_recall": 1.0}
    thick = ndimage.binary_dilation(truth.occupied, iterations=3)
    blurred = map_quality(truth, truth.reachable_free & ~thick, thick)
    assert blurred["occupied_precision"] < 0.8 and blurred["occupied_recall"] == 1.0
    assert blurred["coverage"] < 1.0 and blurred["coverage_strict"] < blurred["coverage"]


def test_coverage_forgives_one_cell_beside_a_wall_and_no_more(truth):
    beside = ndimage.binary_dilation(truth.occupied, structure=np.ones((3, 3), bool))
    one_cell = map_quality(truth, truth.reachable_free & ~beside, truth.surface)
    assert one_cell["coverage"] == 1.0 and one_cell["coverage_strict"] < 1.0
    two_cells = ndimage.binary_dilation(truth.occupied, iterations=2)
    assert map_quality(truth, truth.reachable_free & ~two_cells, truth.surface)["coverage"] < 1.0


def test_a_missing_wall_loses_recall_and_half_a_house_loses_coverage(truth):
    occupied = truth.surface.copy()
    r, c = cell(truth, 2.0, 0.5)  # Wall8
    occupied[r - 3 : r + 4, :] = False
    half = truth.reachable_free.copy()
    half[:, : half.shape[1] // 2] = False
    q = map_quality(truth, half, occupied)
    assert q["occupied_recall"] < 0.95 and q["occupied_precision"] == 1.0
    assert 0.4 < q["coverage"] < 0.6


def test_start_outside_the_map_is_refused():
    s = parse_scenario("house: {size_m: 6}\nrobot_start: {xy_m: [2.5, 0]}\n")
    with pytest.raises(ValueError, match="not on free floor"):
        true_map(s, size_m=4)


def test_a_room_behind_a_gap_narrower_than_the_robot_is_not_reachable():
    # A wall across a 6 m house, with a 0.5 m gap at one end: the cells connect, the robot can't pass.
    s = parse_scenario("house: {size_m: 6, walls: [{name: W, center_xy: [0.25, 0], length_m: 5.5}]}\n"
                       "robot_start: {xy_m: [0, -1.5]}\n")
    truth = true_map(s, size_m=7)
    assert truth.reachable_free[cell(truth, 0.0, -1.5)]
    assert not truth.reachable_free[cell(truth, 0.0, 1.5)]
    wide = parse_scenario("house: {size_m: 6, walls: [{name: W, center_xy: [0.75, 0], length_m: 4.5}]}\n"
                          "robot_start: {xy_m: [0, -1.5]}\n")
    assert true_map(wide, size_m=7).reachable_free[cell(truth, 0.0, 1.5)]
