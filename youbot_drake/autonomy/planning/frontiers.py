"""Frontiers: the edge between the known free floor and the unknown, where exploring goes next.

A frontier cell is a free cell 8-adjacent to an unknown cell (cells beyond the grid's edge do not
count as unknown: nothing there can be explored). Frontier cells are grouped into regions,
8-connected components (scipy.ndimage.label); regions below a minimum size are dropped (single
cells at wall corners and specks between rays, which a robot cannot usefully drive to).
"""

import dataclasses as dc

import numpy as np
from scipy import ndimage

_EIGHT = np.ones((3, 3), dtype=bool)


@dc.dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Frontier:
    """One connected region of frontier cells.

    cells: int array (k, 2) of (row, col), in row-major order; size: k;
    centroid: float (row, col), the mean of the cells (may lie off the region, e.g. on an arc);
    representative: (row, col) of the region's cell nearest the centroid.
    """

    cells: np.ndarray
    size: int
    centroid: tuple[float, float]
    representative: tuple[int, int]


def frontier_mask(grid) -> np.ndarray:
    """Bool mask of the grid's frontier cells: free cells with an unknown 8-neighbour."""
    near_unknown = ndimage.maximum_filter(grid.unknown(), size=3, mode="constant", cval=False)
    return grid.free() & near_unknown


def frontier_regions(mask: np.ndarray, min_cells: int = 1) -> list[Frontier]:
    """The 8-connected regions of a frontier mask with at least min_cells cells, largest first."""
    labels, count = ndimage.label(mask, structure=_EIGHT)
    if count == 0:
        return []
    # The frontier's cells grouped by label (work on the few frontier cells, not the whole grid).
    cells = np.argwhere(labels)
    ids = labels[cells[:, 0], cells[:, 1]]
    order = np.argsort(ids, kind="stable")
    cells, ids = cells[order], ids[order]
    regions = []
    for region_cells in np.split(cells, np.flatnonzero(np.diff(ids)) + 1):
        if len(region_cells) < min_cells:
            continue
        centroid = region_cells.mean(axis=0)
        nearest = region_cells[np.argmin(np.sum((region_cells - centroid) ** 2, axis=1))]
        regions.append(Frontier(region_cells, len(region_cells), (float(centroid[0]), float(centroid[1])),
                                (int(nearest[0]), int(nearest[1]))))
    regions.sort(key=lambda f: -f.size)
    return regions
