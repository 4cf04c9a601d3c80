"""Frontier cells and regions on small hand-made grids."""

import numpy as np

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.planning.frontiers import frontier_mask, frontier_regions


def grid_from_picture(picture: str) -> OccupancyGrid:
    """'.' free, '#' occupied, '?' unknown; the picture's top line is the grid's highest row."""
    lines = [line.strip() for line in picture.strip().splitlines()]
    grid = OccupancyGrid(GridSettings(resolution_m=0.1, size_m=0.1 * len(lines)))
    values = {".": grid.settings.min_logodds, "#": grid.settings.max_logodds, "?": 0.0}
    grid.logodds[:] = np.array([[values[ch] for ch in line] for line in reversed(lines)], np.float32)
    return grid


def picture_of(mask: np.ndarray) -> list[str]:
    return ["".join("F" if v else "-" for v in row) for row in mask[::-1]]


def test_frontier_cells_are_free_cells_next_to_unknown_ones():
    grid = grid_from_picture("""
        ..........
        .....#????
        .....#????
        .........?
        ..........
        ..####....
        ..#??#....
        ..####....
        ..........
        ..........
    """)
    # Occupied cells next to unknown ones are not frontier cells; the box of unknown cells
    # behind its walls has none either; the grid's edge does not count as unknown.
    assert picture_of(frontier_mask(grid)) == [
        "-----FFFFF",
        "----------",
        "----------",
        "-----FFFF-",
        "--------FF",
        "----------",
        "----------",
        "----------",
        "----------",
        "----------",
    ]


def test_regions_are_8_connected_components_largest_first_with_a_representative_on_each():
    mask = np.zeros((12, 12), dtype=bool)
    mask[1, 1:8] = True          # a straight piece, 7 cells
    mask[4:10, 9] = True         # an L: 6 cells down ...
    mask[9, 4:9] = True          # ... and 5 along: its centroid lies off the region
    mask[3, 4] = mask[4, 5] = True  # two diagonal neighbours: one region of 2
    regions = frontier_regions(mask, min_cells=1)
    assert [r.size for r in regions] == [11, 7, 2]
    covered = np.zeros_like(mask)
    for region in regions:
        assert region.cells.shape == (region.size, 2) and region.cells.dtype.kind == "i"
        covered[region.cells[:, 0], region.cells[:, 1]] = True
        rep = np.array(region.representative)
        assert any((region.cells == rep).all(axis=1))  # the representative belongs to the region
        distances = np.linalg.norm(region.cells - np.array(region.centroid), axis=1)
        assert np.linalg.norm(rep - region.centroid) == distances.min()
    np.testing.assert_array_equal(covered, mask)
    l_shape = regions[0]
    assert not mask[tuple(np.round(l_shape.centroid).astype(int))]  # the centroid is off the L
    # min_cells drops the small ones.
    assert [r.size for r in frontier_regions(mask, min_cells=3)] == [11, 7]
    assert frontier_regions(np.zeros((5, 5), bool), min_cells=1) == []
