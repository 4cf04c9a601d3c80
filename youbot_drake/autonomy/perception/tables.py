"""Round tables in the robot's occupancy grid: rings and arcs of occupied cells that fit a circle
of the tables' known diameter.

The lidar scans in a plane below the table top, so it sees a table's round side: a ring of
occupied cells around an interior it never sees into, or an arc where the robot saw one side
only. Walls are long and straight; their corners, stubs and door frames are straight pieces too.

The steps (`find_tables`):
1. group the occupied cells: 8-connected components (skimage.measure.label) of the occupied
   cells dilated by half of `join_gap_m`, so a rim broken by a gap up to that size (an unseen or
   noisy stretch) stays one group;
2. keep the groups whose bounding box fits the table's disc (plus the join and a cell): walls and
   wall corners longer than a table go here. A group too large for a table is grouped again
   with a join one cell smaller, down to none (plain 8-connected cells), and its table-sized
   parts are kept: a table standing nearer a wall than the join (the course puts the target
   table anywhere, 0.16 m from a wall in a random house) is joined to the wall at the full
   join but stands apart at a smaller one;
3. fit a circle to each group's cells: the algebraic (Kasa) circle, refined by geometric least
   squares with a robust loss (scipy.optimize.least_squares, soft-L1 at one cell), once with the
   radius free and once with it fixed at the table's radius. The cells within `inlier_band_m` of
   the circle are the table's; the others (a stray cell joined to the rim) are left out;
4. a group is a table if its cells make most of the group (`min_inlier_fraction`), cover enough
   of the circle (`min_arc_deg`), and the disc's interior is not known free floor
   (`max_free_inside_fraction`: the lidar never sees into a table, but it sees past a wall stub
   or into a room's corner); and, for a long arc (`long_arc_deg`), if the free radius is close to
   the table's (`radius_tolerance_m`) and the cells follow that circle (`max_fit_rms_m`), for a
   shorter one, whose free radius is poorly determined, if the free radius is near the table's
   (`short_arc_radius_tolerance_m`) and the cells follow the fixed-radius circle more closely
   (`max_short_arc_fit_rms_m`: that is what tells a short arc from a wall corner);
5. sightings whose centres are closer than a table's diameter (two arcs of one table, apart by
   more than the join) are merged and fitted again: tables cannot overlap.
The centre and radius reported are the free fit's for a long arc, the fixed-radius fit's
(radius = diameter / 2) for a shorter one.

The cells' positions are their centres, or the mean of the hits in them when the grid keeps them
(GridSettings.track_hits). The core reads nothing of the house but the grid.
"""

import dataclasses as dc
import math
from collections import Counter

import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares
from skimage.measure import label, regionprops

from youbot_drake.autonomy.values import Shared, read_only

# The course's tables: round, this wide and this high (top face at this z, m).
TABLE_DIAMETER_M = 0.8
TABLE_HEIGHT_M = 0.185

# The arc seen is measured in bins of this many degrees round the fitted centre.
_ARC_BIN_DEG = 15.0


class TableDetectionError(RuntimeError):
    """Fewer table-like shapes in the map than the mission expects."""


@dc.dataclass(frozen=True, eq=False)  # holds an array: compared by identity
class TableSighting(Shared):
    """One table found in the map.

    center_xy: (2,) world x, y of the fitted circle's centre, m; radius_m: its radius, m (the
    free fit's, or diameter / 2 for an arc shorter than TableSearch.long_arc_deg); fit_rms_m:
    rms distance of the table's cells from that circle, m; num_cells: the occupied cells counted
    as its rim;
    arc_deg: how much of the rim those cells cover, deg (360 for a full ring; counted in 15-degree
    bins round the centre, so a broken ring counts what was seen).
    """

    center_xy: np.ndarray
    radius_m: float
    fit_rms_m: float
    num_cells: int
    arc_deg: float

    def __post_init__(self):  # a value: the copies of the mission's state share it
        object.__setattr__(self, "center_xy", read_only(self.center_xy))


@dc.dataclass(frozen=True)
class TableSearch:
    """The thresholds of find_tables (see the module for what each does); lengths in m."""

    # Rim pieces closer than this are one group (a table 0.5 m from a wall stays apart from it).
    join_gap_m: float = 0.2
    # A cell belongs to the fitted circle within this distance of it (1.5 cells: a rim's cell
    # centres lie within 0.7 of a cell of it, more where the map is blurred by pose errors).
    inlier_band_m: float = 0.075
    min_cells: int = 6
    min_inlier_fraction: float = 0.8
    # A table seen from one side shows 2 acos(r / d) of its rim from d away: 130 deg from 1 m.
    min_arc_deg: float = 90.0
    # A long arc (this much or more) has a well-determined free radius: it must be within
    # radius_tolerance_m of the table's, and its rms within max_fit_rms_m (a full ring mapped
    # from scans whose poses were off by 4 cm and 2 deg rms: 0.04 m). A shorter arc is fitted
    # with the table's radius: its free radius only within short_arc_radius_tolerance_m (the fit of
    # a 90-degree arc of 5 cm cells was off by up to 0.1 m), and its rms within
    # max_short_arc_fit_rms_m (a clean arc measured 0.02 m, an L-shaped wall corner 0.03-0.045).
    long_arc_deg: float = 180.0
    radius_tolerance_m: float = 0.08
    max_fit_rms_m: float = 0.045
    short_arc_radius_tolerance_m: float = 0.12
    max_short_arc_fit_rms_m: float = 0.03
    # Cells farther inside the rim than inside_margin_m that are known free floor, as a fraction.
    inside_margin_m: float = 0.1
    max_free_inside_fraction: float = 0.2


@dc.dataclass(frozen=True, eq=False)
class _Fit:
    center: np.ndarray
    radius: float
    free_radius: float
    inliers: np.ndarray  # bool, per point
    rms: float
    arc_deg: float
    free_inside: float  # fraction of the inner disc's cells that are known free


def find_tables(grid, count: int = 3, diameter_m: float = TABLE_DIAMETER_M,
                search: TableSearch | None = None) -> list[TableSighting]:
    """The `count` best table sightings in an OccupancyGrid, best first.

    Best = the most rim seen (arc_deg, largest first), then the closest fit (fit_rms_m). Raises
    TableDetectionError when fewer than `count` shapes pass the tests of the module's step 4.
    """
    if count < 1:
        raise ValueError(f"find_tables: count: expected at least 1 table, got {count}")
    sightings, rejected = _search(grid, diameter_m, search or TableSearch())
    if len(sightings) < count:
        found = ", ".join(f"({s.center_xy[0]:.2f}, {s.center_xy[1]:.2f})" for s in sightings)
        why = ", ".join(f"{n} {reason}" for reason, n in sorted(rejected.items()))
        raise TableDetectionError(
            f"found {len(sightings)} table-like shape(s) in the occupancy grid, expected {count} "
            f"(round tables {diameter_m} m across)" + (f" at {found}" if found else "")
            + (f"; table-sized shapes rejected: {why}" if why else ""))
    return sightings[:count]


def table_sightings(grid, diameter_m: float = TABLE_DIAMETER_M,
                    search: TableSearch | None = None) -> list[TableSighting]:
    """Every table-like shape in the grid, best first (find_tables' order); maybe none."""
    return _search(grid, diameter_m, search or TableSearch())[0]


def _search(grid, diameter_m: float, search: TableSearch):
    """(the sightings, best first; how many table-sized groups were rejected, by reason)."""
    if not diameter_m > 0:
        raise ValueError(f"find_tables: diameter_m: expected a positive diameter in m, got {diameter_m}")
    res = grid.resolution_m
    radius = diameter_m / 2
    free = grid.free()
    points_xy = grid.hit_points()
    join = max(int(math.floor(search.join_gap_m / 2 / res)), 0)
    max_side = diameter_m + search.join_gap_m + 2 * res
    fits, rejected = [], Counter()
    for cells in _table_sized_groups(grid.occupied(), join, max_side, res, search.min_cells):
        fit, why = _fit_table(points_xy[cells[:, 0], cells[:, 1]], radius, free, grid, search)
        if fit is None:
            rejected[why] += 1
        else:
            fits.append((cells, fit))
    fits = _merge_overlapping(fits, points_xy, radius, free, grid, search)
    sightings = [TableSighting(np.array(f.center), float(f.radius), float(f.rms), int(f.inliers.sum()),
                               float(f.arc_deg)) for _, f in fits]
    return sorted(sightings, key=lambda s: (-s.arc_deg, s.fit_rms_m)), rejected


def _table_sized_groups(occupied: np.ndarray, join_cells: int, max_side_m: float, resolution_m: float,
                        min_cells: int):
    """The (row, col) cells (k, 2) of each group of occupied cells whose bounding box is at most
    max_side_m a side, with at least min_cells cells: groups joined across gaps of up to
    2 join_cells cells (the cells dilated by a disc of join_cells); the cells of a larger group are
    grouped again with a join one cell smaller, down to 0 (8-connected cells)."""
    groups = []
    left = occupied
    for join in range(join_cells, -1, -1):
        joined = ndimage.binary_dilation(left, structure=_disc(join)) if join else left
        labels = label(joined, connectivity=2)
        labels[~left] = 0
        too_large = np.zeros_like(left)
        for region in regionprops(labels):
            r0, c0, r1, c1 = region.bbox
            if max(r1 - r0, c1 - c0) * resolution_m > max_side_m:
                too_large[region.coords[:, 0], region.coords[:, 1]] = True
            elif region.area >= min_cells:
                groups.append(region.coords)
        left = too_large
        if not left.any():
            break
    return groups


def _merge_overlapping(fits, points_xy, radius, free, grid, search):
    """Fits whose centres are closer than a diameter are one table: fit their cells together
    (kept apart if the union does not fit: the larger one stands)."""
    fits = sorted(fits, key=lambda cf: -cf[1].inliers.sum())
    merged = []
    for cells, fit in fits:
        for i, (kept_cells, kept) in enumerate(merged):
            if np.hypot(*(fit.center - kept.center)) < 2 * radius:
                union = np.concatenate([kept_cells, cells])
                refit, _ = _fit_table(points_xy[union[:, 0], union[:, 1]], radius, free, grid, search)
                if refit is not None:
                    merged[i] = (union, refit)
                break
        else:
            merged.append((cells, fit))
    return merged


def _fit_table(xy: np.ndarray, radius: float, free: np.ndarray, grid, search: TableSearch):
    """(the table fitted to one group's points (k, 2), None) or (None, why it is not one)."""
    res = grid.resolution_m
    center, free_radius = fit_circle(xy, scale_m=res)
    if not math.isfinite(free_radius):
        return None, "straight"
    # The fixed-radius fit starts on the line from the points' mean to the free fit's centre, at
    # 0.8 radius from the mean (where an arc's centre is from its centroid, for 90-180 deg seen):
    # a straight piece's free centre lies far off, on its concave side if any.
    mean = xy.mean(axis=0)
    away = center - mean
    norm = np.hypot(*away)
    start = mean + away / norm * radius * 0.8 if norm > 1e-9 else mean
    fixed_center, _ = fit_circle(xy, radius_m=radius, start=start, scale_m=res)
    long_arc = _arc_deg(xy, fixed_center, radius, search.inlier_band_m) >= search.long_arc_deg
    if long_arc:
        best_center, best_radius = center, free_radius
        tolerance, max_rms = search.radius_tolerance_m, search.max_fit_rms_m
    else:
        best_center, best_radius = fixed_center, radius
        tolerance, max_rms = search.short_arc_radius_tolerance_m, search.max_short_arc_fit_rms_m
    if abs(free_radius - radius) > tolerance:
        return None, "radius"
    distance = np.hypot(*(xy - best_center).T) - best_radius
    inliers = np.abs(distance) <= search.inlier_band_m
    if inliers.sum() < search.min_cells or inliers.mean() < search.min_inlier_fraction:
        return None, "off the circle"
    rms = float(np.sqrt(np.mean(distance[inliers] ** 2)))
    if rms > max_rms:
        return None, "rms"
    arc = _arc_deg(xy[inliers], best_center, best_radius, search.inlier_band_m)
    if arc < search.min_arc_deg:
        return None, "short arc"
    free_inside = _free_inside(grid, free, best_center, best_radius - search.inside_margin_m)
    if free_inside > search.max_free_inside_fraction:
        return None, "free inside"
    return _Fit(best_center, best_radius, free_radius, inliers, rms, arc, free_inside), None


def fit_circle(xy, radius_m: float | None = None, start=None, scale_m: float = 0.05):
    """A circle through points (k, 2): (centre (2,), radius), m.

    With radius_m None: the algebraic (Kasa) fit, refined by geometric least squares; with
    radius_m given, only the centre is fitted (from `start`, default the Kasa centre). The loss is
    soft-L1 at scale_m, so a few far points weigh little. Radius inf when the points are collinear.
    """
    xy = np.asarray(xy, dtype=float)
    mean = xy.mean(axis=0)
    local = xy - mean  # conditioning: world coordinates are metres from the origin
    a = np.column_stack([local, np.ones(len(local))])
    b = (local ** 2).sum(axis=1)
    (p, q, c), *_ = np.linalg.lstsq(a, b, rcond=None)
    kasa_center = np.array([p / 2, q / 2])
    kasa_r2 = c + kasa_center @ kasa_center
    if radius_m is None:
        if not (kasa_r2 > 0 and np.all(np.isfinite(kasa_center))) or kasa_r2 > 1e6:
            return mean, math.inf

        def residuals(v):
            return np.hypot(local[:, 0] - v[0], local[:, 1] - v[1]) - v[2]

        x0 = [*kasa_center, math.sqrt(kasa_r2)]
        out = least_squares(residuals, x0, loss="soft_l1", f_scale=scale_m)
        return out.x[:2] + mean, float(abs(out.x[2]))

    def fixed(v):
        return np.hypot(local[:, 0] - v[0], local[:, 1] - v[1]) - radius_m

    x0 = np.asarray(start, float) - mean if start is not None else kasa_center
    out = least_squares(fixed, x0, loss="soft_l1", f_scale=scale_m)
    return out.x + mean, float(radius_m)


def _arc_deg(xy, center, radius, band) -> float:
    """How much of the circle the points within band of it cover, deg (15-degree bins)."""
    d = xy - center
    near = np.abs(np.hypot(d[:, 0], d[:, 1]) - radius) <= band
    if not near.any():
        return 0.0
    angles = np.degrees(np.arctan2(d[near, 1], d[near, 0])) % 360.0
    bins = np.unique(np.floor(angles / _ARC_BIN_DEG).astype(int))
    return float(len(bins) * _ARC_BIN_DEG)


def _free_inside(grid, free: np.ndarray, center, inner_radius_m: float) -> float:
    """The fraction of the cells within inner_radius_m of center that are known free."""
    if inner_radius_m <= 0:
        return 0.0
    lo = np.maximum(grid.world_to_cell(np.asarray(center) - inner_radius_m), 0)
    hi = np.minimum(grid.world_to_cell(np.asarray(center) + inner_radius_m) + 1, grid.shape)
    if np.any(hi <= lo):
        return 0.0
    rows, cols = np.mgrid[lo[0]:hi[0], lo[1]:hi[1]]
    xy = grid.cell_to_world(np.stack([rows, cols], axis=-1))
    inside = np.hypot(xy[..., 0] - center[0], xy[..., 1] - center[1]) <= inner_radius_m
    if not inside.any():
        return 0.0
    return float(free[lo[0]:hi[0], lo[1]:hi[1]][inside].mean())


def _disc(radius_cells: int) -> np.ndarray:
    r = np.arange(-radius_cells, radius_cells + 1)
    return (r[:, None] ** 2 + r[None, :] ** 2) <= radius_cells ** 2 + radius_cells

