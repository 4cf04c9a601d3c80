"""The robot's occupancy grid: log-odds cells from lidar scans. Its costmap is costmap.py's,
its files ros_map.py's (the grid's methods `costmap`, `to_ros_map` and `from_ros_map` call them).

Conventions (the same as evaluation/true_map.py): the grid is a square of size_m centred at
center_xy; `logodds` is a float32 array indexed [row = y, col = x]; cell (r, c) covers
x in [x0 + c res, x0 + (c + 1) res), y in [y0 + r res, y0 + (r + 1) res), where (x0, y0) is the
lower-left corner. Cells travel as integer (row, col) pairs in arrays of shape (..., 2), points
as (x, y) in metres.

A scan update is numpy array work: each ray is sampled every half cell, the samples' cells are
gathered in one index array and each touched cell is updated once (a boolean scratch array
removes duplicates faster than np.unique). About 0.6 ms for the course's 512 rays at 5 m on a
16 m grid (scans of a GPS exploration of house_2022; benchmarks/planning_speed.py).
"""

# No `from __future__ import annotations`: yaml_load_typed reads GridSettings' real field types.

import dataclasses as dc
import math

import numpy as np

from youbot_drake.autonomy.mapping import costmap as _costmap
from youbot_drake.autonomy.mapping.costmap import SOFT_COST_DECAY_M, SOFT_COST_WEIGHT  # noqa: F401 (API)
from youbot_drake.autonomy.values import shallow_copy, unpacked

# Rays are sampled at this step, in cells (the brief: at most half a cell).
RAY_STEP_CELLS = 0.5
# A scan's rays are sampled in this many groups of similar length (see update_scan).
RAY_GROUPS = 4


@dc.dataclass
class GridSettings:
    """The grid's geometry and its log-odds sensor model (log-odds are unitless: ln(p / (1 - p)))."""

    resolution_m: float = 0.05
    # 16 m holds the 15 m house when the grid is centred on the house (with GPS). A grid centred
    # on the start pose (no position) must be twice the house's size to hold it wherever the
    # robot starts; the costmap and the planner work on the explored part only.
    size_m: float = 16.0
    # Added once per scan to the cell a ray ends in (p = 0.70) ...
    hit_logodds: float = 0.85
    # ... and to every other cell a ray crosses (p = 0.40).
    free_logodds: float = -0.4
    # Clamps: a cell seen many times can still change its mind within a few scans.
    min_logodds: float = -2.0
    max_logodds: float = 3.5
    # A cell is occupied above this, free below that, unknown in between (and at 0, never seen).
    # One hit makes a cell occupied, one ray through it free.
    occupied_above_logodds: float = 0.5
    free_below_logodds: float = -0.3
    # Keep where in each cell the hits fell (for scan matching against the map); it costs the
    # mapper a few per cent, so only when asked.
    track_hits: bool = False
    # A hit ray frees no cell where it runs within this distance (cells) of the surface it hit
    # (surface_margin: the line to a neighbouring ray's end point): a ray grazing a wall or a
    # table's rim at a shallow angle runs along the surface's own cells for a long way before
    # it ends, and clears them where the pose is a few millimetres off across the face (SLAM's
    # map in 1.iv: estimation/slam.py sets it). Whichever the angle, at most
    # max_surface_margin_m of the ray is spared. 0: every ray frees up to its end.
    surface_margin_cells: float = 0.0
    max_surface_margin_m: float = 1.0

    @property
    def cells_per_side(self) -> int:
        return int(round(self.size_m / self.resolution_m))

    def problems(self) -> list[tuple[str, str, object]]:
        """(field, what was expected, what it got) for every unusable value; [] when all is well."""
        out = []
        if not (self.resolution_m > 0 and math.isfinite(self.resolution_m)):
            out.append(("resolution_m", "a positive cell size in m", self.resolution_m))
        elif not (self.size_m > 0 and abs(self.size_m / self.resolution_m - self.cells_per_side) < 1e-6):
            out.append(("size_m", f"a positive whole number of cells of {self.resolution_m} m", self.size_m))
        if not self.hit_logodds > 0:
            out.append(("hit_logodds", "a positive increment", self.hit_logodds))
        if not self.free_logodds < 0:
            out.append(("free_logodds", "a negative increment", self.free_logodds))
        if not self.surface_margin_cells >= 0:
            out.append(("surface_margin_cells", "a margin >= 0 (cells)", self.surface_margin_cells))
        if not self.max_surface_margin_m >= 0:
            out.append(("max_surface_margin_m", "a length >= 0 (m)", self.max_surface_margin_m))
        if not (self.min_logodds <= self.free_below_logodds < self.occupied_above_logodds <= self.max_logodds):
            out.append(("free_below_logodds", "min <= free_below < occupied_above <= max (log-odds)",
                        (self.min_logodds, self.free_below_logodds, self.occupied_above_logodds,
                         self.max_logodds)))
        return out


class OccupancyGrid:
    """A log-odds occupancy grid; see the module for its conventions."""

    def __init__(self, settings: GridSettings | None = None, center_xy=(0.0, 0.0)):
        self.settings = settings = settings or GridSettings()
        problems = settings.problems()
        if problems:
            raise ValueError("; ".join(f"grid settings.{f}: expected {e}, got {g!r}" for f, e, g in problems))
        n = settings.cells_per_side
        self.center_xy = (float(center_xy[0]), float(center_xy[1]))
        half = settings.size_m / 2
        self.lower_left_xy = (self.center_xy[0] - half, self.center_xy[1] - half)
        self._logodds = np.zeros((n, n), dtype=np.float32)
        # Where in each cell the hits fell (their sum, m, and count): a wall's face lies
        # anywhere in its cell, and a cell's centre would misplace it by up to half a cell.
        cells = n * n if settings.track_hits else 0
        self._hit_sum_xy = np.zeros((cells, 2), dtype=np.float32)
        self._hit_count = np.zeros(cells, dtype=np.float32)
        # Whether the arrays above are shared with a copy (see __deepcopy__).
        self._shared = False
        # Scratch for update_scan: duplicate removal (all False between calls; one dummy cell
        # past the end), and the ray samples' work arrays.
        self._touched = np.zeros(n * n + 1, dtype=bool)
        self._scratch = None

    # Drake deep-copies abstract state twice at every unrestricted update, and the mapper's
    # update writes one of the copies: so a copy shares the cells with its original until one
    # of them writes (copy on write), and shares the scratch, which holds nothing between
    # calls, and the settings, which nothing changes once the grid is made (a copy of them
    # took two thirds of the copy's time). Measured: two whole copies, 93 us a tick, against
    # one array copy.
    def __deepcopy__(self, memo):
        twin = shallow_copy(self)
        self._shared = twin._shared = True
        return twin

    # A pickle (a file, another process) holds the cells, not the scratch.
    def __getstate__(self):
        state = self.__dict__.copy()
        del state["_touched"], state["_scratch"]
        state["_shared"] = False
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._touched = np.zeros(self._logodds.size + 1, dtype=bool)
        self._scratch = None

    def _own(self) -> None:
        """Before a write: a private copy of the cells if a copy shares them."""
        if self._shared:
            self._logodds = self._logodds.copy()
            self._hit_sum_xy = self._hit_sum_xy.copy()
            self._hit_count = self._hit_count.copy()
            self._shared = False

    @property
    def logodds(self) -> np.ndarray:
        """The cells' log-odds, (rows, cols) float32, this grid's own (writable: a write changes
        the grid, and no copy of it)."""
        self._own()
        return self._logodds

    @property
    def shape(self) -> tuple[int, int]:
        return self._logodds.shape

    @property
    def resolution_m(self) -> float:
        return self.settings.resolution_m

    # --- cells and points ---

    def world_to_cell(self, xy) -> np.ndarray:
        """(row, col) of the cell holding each point (x, y); may lie outside the grid (see contains)."""
        xy = np.asarray(xy, dtype=float)
        res = self.settings.resolution_m
        col = np.floor((xy[..., 0] - self.lower_left_xy[0]) / res)
        row = np.floor((xy[..., 1] - self.lower_left_xy[1]) / res)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def cell_to_world(self, cells) -> np.ndarray:
        """(x, y) of each cell's centre."""
        cells = np.asarray(cells, dtype=float)
        res = self.settings.resolution_m
        x = self.lower_left_xy[0] + (cells[..., 1] + 0.5) * res
        y = self.lower_left_xy[1] + (cells[..., 0] + 0.5) * res
        return np.stack([x, y], axis=-1)

    def contains(self, cells) -> np.ndarray:
        """True for each (row, col) inside the grid."""
        cells = np.asarray(cells)
        n_rows, n_cols = self.shape
        return (cells[..., 0] >= 0) & (cells[..., 0] < n_rows) & (cells[..., 1] >= 0) & (cells[..., 1] < n_cols)

    # --- updates ---

    def update_scan(self, sensor_pose_xyyaw, angles, ranges, hit, max_range_m: float) -> None:
        """Adds one lidar scan taken from the sensor's world pose (x, y, yaw).

        angles [N] rad in the sensor frame, ranges [N] m, hit [N] (bool or 0/1): a hit ray marks
        its end cell occupied and the cells before it free; a ray without a hit (or with a range
        beyond max_range_m) clears free space up to max_range_m. A hit ray frees nothing where it
        runs within settings.surface_margin_cells of the surface it hit (surface_margin). Rays
        are cut where they leave the grid. Each cell changes once per scan, however many rays
        cross it; a cell that one ray ends in and another crosses counts as a hit.
        """
        x, y, yaw = (float(v) for v in sensor_pose_xyyaw)
        angles = np.asarray(angles, dtype=float)
        ranges = np.asarray(ranges, dtype=float)
        if angles.size == 0:
            return
        self._own()
        res = self.settings.resolution_m
        n_rows, n_cols = self.shape
        with np.errstate(invalid="ignore"):
            hit = np.asarray(hit).astype(bool) & np.isfinite(ranges) & (ranges <= max_range_m)
        reach = np.where(hit, ranges, max_range_m) / res  # in cells
        heading = yaw + angles
        du, dv = np.cos(heading), np.sin(heading)
        u0 = (x - self.lower_left_xy[0]) / res  # the sensor in cells from the lower-left corner
        v0 = (y - self.lower_left_xy[1]) / res
        t_in, t_out = _slab(u0, du, n_cols, v0, dv, n_rows)
        t_end = np.minimum(reach, t_out)
        # Where each ray's free trace stops (cells along it): a hit ray short of its end point.
        t_free = t_end
        margin = self.settings.surface_margin_cells
        if margin > 0 and hit.any():
            spared = surface_margin(u0 + du * reach, v0 + dv * reach, du, dv, hit, margin,
                                    self.settings.max_surface_margin_m / res)
            t_free = np.where(hit, np.minimum(t_end, reach - spared), t_end)

        # The rays in groups of similar length (RAY_GROUPS, by their order of length), each
        # group's rays sampled at the same steps t up to its longest ray's end: most samples
        # then lie on a ray, and the arithmetic stays whole arrays. Samples past a ray's end (or
        # outside the grid) point at a dummy cell past the grid's last one. Buffers are reused:
        # allocating these arrays afresh costs more than the arithmetic.
        touched = self._touched
        outside = bool(np.any(t_in > 0))  # the sensor is outside the grid
        # The samples' cells need clipping only where a ray may end at the grid's edge, where
        # rounding can put a sample on the far side of it; half a cell of margin is far more
        # than float32's rounding. (The clip is a tenth of the samples' arithmetic.)
        u_end, v_end = u0 + du * t_end, v0 + dv * t_end
        edge = not (-0.5 < min(u0, u_end.min()) and max(u0, u_end.max()) < n_cols - 0.5
                    and -0.5 < min(v0, v_end.min()) and max(v0, v_end.max()) < n_rows - 0.5)
        du32, dv32 = du.astype(np.float32), dv.astype(np.float32)
        t_free32, t_in32 = t_free.astype(np.float32), t_in.astype(np.float32)
        for rays in np.array_split(np.argsort(t_end, kind="stable"), min(RAY_GROUPS, angles.size)):
            m = max(int(math.ceil(max(float(t_end[rays[-1]]), 0.0) / RAY_STEP_CELLS)), 1)
            t = np.arange(m, dtype=np.float32) * np.float32(RAY_STEP_CELLS)
            u, v, beyond, cu, cv = self._buffers(rays.size, m)
            np.multiply(du32[rays, None], t, out=u)
            np.add(u, np.float32(u0), out=u)
            np.multiply(dv32[rays, None], t, out=v)
            np.add(v, np.float32(v0), out=v)
            np.copyto(cu, u, casting="unsafe")
            np.copyto(cv, v, casting="unsafe")
            if edge:
                np.clip(cu, 0, n_cols - 1, out=cu)  # rounding at the grid's edge
                np.clip(cv, 0, n_rows - 1, out=cv)
            np.multiply(cv, n_cols, out=cv)
            np.add(cv, cu, out=cv)
            np.greater_equal(t, t_free32[rays, None], out=beyond)
            if outside:
                beyond |= t < t_in32[rays, None]
            np.putmask(cv, beyond, n_rows * n_cols)
            touched[cv.reshape(-1)] = True

        hu = u0 + du[hit] * reach[hit]
        hv = v0 + dv[hit] * reach[hit]
        inside = (hu >= 0) & (hu < n_cols) & (hv >= 0) & (hv < n_rows)
        ends = hv[inside].astype(np.intp) * n_cols + hu[inside].astype(np.intp)
        ended = _unique(ends)
        if self.settings.track_hits:
            points = np.column_stack([hu[inside], hv[inside]]) * res + self.lower_left_xy
            np.add.at(self._hit_sum_xy, ends, points)
            np.add.at(self._hit_count, ends, 1.0)

        touched[-1] = False  # the dummy cell
        touched[ended] = False
        # The touched cells lie in the rows the rays span: search those alone.
        first = max(int(math.floor(min(v0, v_end.min()))) - 1, 0) * n_cols
        last = min(int(math.floor(max(v0, v_end.max()))) + 2, n_rows) * n_cols
        freed = np.flatnonzero(touched[first:last])
        freed += first
        touched[freed] = False
        s = self.settings
        cells = self._logodds.reshape(-1)
        cells[freed] = _clamp(cells[freed] + np.float32(s.free_logodds), s.min_logodds, s.max_logodds)
        cells[ended] = _clamp(cells[ended] + np.float32(s.hit_logodds), s.min_logodds, s.max_logodds)

    def _buffers(self, n_rays: int, n_steps: int):
        size = n_rays * n_steps
        if self._scratch is None or self._scratch[0].size < size:
            self._scratch = (np.empty(size, np.float32), np.empty(size, np.float32), np.empty(size, bool),
                             np.empty(size, np.int32), np.empty(size, np.int32))
        return tuple(b[:size].reshape(n_rays, n_steps) for b in self._scratch)

    def hit_points(self) -> np.ndarray:
        """(rows, cols, 2) mean position (m) of the hits in each cell; the cell's centre where
        none fell, or where hits are not tracked (settings.track_hits; a map read from a file)."""
        centres = self.cell_to_world(np.stack(np.indices(self.shape), axis=-1)).reshape(-1, 2)
        if not self.settings.track_hits:
            return centres.reshape(*self.shape, 2)
        count = self._hit_count[:, None]
        mean = np.where(count > 0, self._hit_sum_xy / np.maximum(count, 1.0), centres)
        return mean.reshape(*self.shape, 2)

    def clear_disc(self, center_xy, radius_m: float) -> None:
        """One free observation of every cell whose centre lies within radius_m of center_xy.

        For the robot's own footprint: it stands there, so that floor is free, though the lidar
        (0.23 m ahead of the base centre, blind behind) never sees it.
        """
        # world_to_cell and cell_to_world's arithmetic on the block's rows and columns (it runs
        # every tick: whole (rows, cols, 2) arrays of centres cost more than the update).
        res = self.settings.resolution_m
        (x0, y0), (n_rows, n_cols) = self.lower_left_xy, self.shape
        cx, cy = float(center_xy[0]), float(center_xy[1])
        row_lo = max(math.floor((cy - radius_m - y0) / res), 0)
        col_lo = max(math.floor((cx - radius_m - x0) / res), 0)
        row_hi = min(math.floor((cy + radius_m - y0) / res) + 1, n_rows)
        col_hi = min(math.floor((cx + radius_m - x0) / res) + 1, n_cols)
        if row_hi <= row_lo or col_hi <= col_lo:
            return
        xs = x0 + (np.arange(col_lo, col_hi, dtype=float) + 0.5) * res
        ys = y0 + (np.arange(row_lo, row_hi, dtype=float) + 0.5) * res
        inside = np.hypot(xs[None, :] - cx, ys[:, None] - cy) <= radius_m
        s = self.settings
        block = self.logodds[row_lo:row_hi, col_lo:col_hi]
        block[inside] = _clamp(block[inside] + np.float32(s.free_logodds), s.min_logodds, s.max_logodds)

    def window(self, center_xy, size_m: float) -> "OccupancyGrid":
        """A copy of the square of about size_m around center_xy, on this grid's cells (its
        corner snapped to one of them), log-odds and hits; cells past this grid's edge unknown.
        For work that needs only the part near the robot (SLAM's likelihood field)."""
        res = self.settings.resolution_m
        n = max(int(round(size_m / res)), 1)
        r0, c0 = (int(v) for v in self.world_to_cell(np.asarray(center_xy, dtype=float) - n * res / 2))
        lower_left = (self.lower_left_xy[0] + c0 * res, self.lower_left_xy[1] + r0 * res)
        out = OccupancyGrid(dc.replace(self.settings, size_m=n * res),
                            (lower_left[0] + n * res / 2, lower_left[1] + n * res / 2))
        out.lower_left_xy = lower_left  # exactly on this grid's cell corners
        n_rows, n_cols = self.shape
        rows = slice(max(r0, 0), min(r0 + n, n_rows))
        cols = slice(max(c0, 0), min(c0 + n, n_cols))
        if rows.start >= rows.stop or cols.start >= cols.stop:
            return out
        inner = (slice(rows.start - r0, rows.stop - r0), slice(cols.start - c0, cols.stop - c0))
        out._logodds[inner] = self._logodds[rows, cols]
        if self.settings.track_hits:
            for name in ("_hit_sum_xy", "_hit_count"):
                mine = getattr(self, name).reshape(n_rows, n_cols, -1)
                getattr(out, name).reshape(n, n, -1)[inner] = mine[rows, cols]
        return out

    # --- reading the map ---

    def occupied(self) -> np.ndarray:
        return self._logodds > self.settings.occupied_above_logodds

    def free(self) -> np.ndarray:
        return self._logodds < self.settings.free_below_logodds

    def unknown(self) -> np.ndarray:
        s = self.settings
        return (self._logodds >= s.free_below_logodds) & (self._logodds <= s.occupied_above_logodds)

    def classes(self) -> "GridClasses":
        """The cells' classes, bit-packed (GridClasses)."""
        return GridClasses(self.settings, self.center_xy, self.lower_left_xy, np.packbits(self.occupied()),
                           np.packbits(self.free()))

    def costmap(self, robot_radius_m: float, soft_cost_weight: float = SOFT_COST_WEIGHT,
                soft_cost_decay_m: float = SOFT_COST_DECAY_M) -> np.ndarray:
        """The planner's cost of each cell for a round robot: costmap.costmap(self, ...)."""
        return _costmap.costmap(self, robot_radius_m, soft_cost_weight, soft_cost_decay_m)

    def to_ros_map(self, path_stem):
        """Writes path_stem.pgm and path_stem.yaml; returns both paths (ros_map.to_ros_map)."""
        from youbot_drake.autonomy.mapping import ros_map

        return ros_map.to_ros_map(self, path_stem)

    @classmethod
    def from_ros_map(cls, path_stem, settings: GridSettings | None = None) -> "OccupancyGrid":
        """Reads path_stem.yaml and its image (ros_map.from_ros_map); ValueError names a bad file."""
        from youbot_drake.autonomy.mapping import ros_map

        return ros_map.from_ros_map(path_stem, settings)


@dc.dataclass(frozen=True, eq=False)  # holds arrays
class GridClasses:
    """An OccupancyGrid's cells as its three classes, bit-packed: what the planner reads of a
    map (occupied, free, unknown: OccupancyGrid.occupied, free, unknown), in 1/16 of the bytes
    of its log-odds, for sending to the plan worker (planning/plan_worker.py)."""

    settings: GridSettings
    center_xy: tuple
    lower_left_xy: tuple
    occupied_bits: np.ndarray
    free_bits: np.ndarray

    def grid(self) -> OccupancyGrid:
        """A grid of these classes: log-odds of one value per class, so that occupied(), free()
        and unknown() are the original's."""
        s = self.settings
        out = OccupancyGrid(s, self.center_xy)
        out.lower_left_xy = self.lower_left_xy
        occupied, free = unpacked(self.occupied_bits, out.shape), unpacked(self.free_bits, out.shape)
        out._logodds[:] = (s.free_below_logodds + s.occupied_above_logodds) / 2
        out._logodds[occupied] = s.occupied_above_logodds + 1.0
        out._logodds[free] = s.free_below_logodds - 1.0
        return out


def surface_margin(end_u, end_v, du, dv, hit, margin_cells: float, max_cells: float) -> np.ndarray:
    """Per ray of a scan (in scan order), how far before its end point (cells along the ray) it
    comes within margin_cells of the surface it hit: margin_cells / sin(incidence), at most
    max_cells. The surface at a hit runs to a neighbouring ray's end point (end_u, end_v: cells),
    of whichever neighbour that is a hit makes the shallower angle with the ray: at a silhouette
    (a table's rim seen edge on, a wall's end) the neighbour beyond the edge lies far behind,
    and the ray is taken as grazing, which it is. A ray with no hit beside it is taken as square
    to its surface (margin_cells). du, dv: the rays' unit directions."""
    if max_cells <= 0:
        return np.zeros(du.shape)
    sin = np.ones(du.shape)
    for mine, theirs in ((slice(1, None), slice(None, -1)), (slice(None, -1), slice(1, None))):
        t_u, t_v = end_u[theirs] - end_u[mine], end_v[theirs] - end_v[mine]
        length = np.hypot(t_u, t_v)
        with np.errstate(invalid="ignore", divide="ignore"):
            side = np.abs(du[mine] * t_v - dv[mine] * t_u) / length
        usable = hit[mine] & hit[theirs] & (length > 1e-9)
        sin[mine] = np.where(usable, np.minimum(sin[mine], side), sin[mine])
    return margin_cells / np.maximum(sin, margin_cells / max_cells)


def _unique(values: np.ndarray) -> np.ndarray:
    """np.unique of a small integer array, without its overhead (a third of the cost for a scan's
    few hundred ends)."""
    values = np.sort(values)
    if values.size > 1:
        values = values[np.concatenate(([True], values[1:] != values[:-1]))]
    return values


def _clamp(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """np.clip(values, low, high), in place, for float32 cells (np.clip's dispatch costs more
    than the work on a scan's few thousand cells)."""
    np.maximum(values, np.float32(low), out=values)
    return np.minimum(values, np.float32(high), out=values)


def _slab(u0: float, du: np.ndarray, n_cols: int, v0: float, dv: np.ndarray, n_rows: int):
    """Each ray's parameter interval [t_in, t_out) inside the grid [0, n_cols) x [0, n_rows),
    for rays from (u0, v0) along (du, dv) (cells); t_in = 0 when the sensor is inside."""
    t_in = np.zeros_like(du)
    t_out = np.full_like(du, np.inf)
    for o, d, n in ((u0, du, n_cols), (v0, dv, n_rows)):
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (0.0 - o) / d, (n - o) / d
        lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
        parallel = d == 0  # inside the band for ever, or never
        lo[parallel], hi[parallel] = (-np.inf, np.inf) if 0 <= o < n else (np.inf, -np.inf)
        t_in = np.maximum(t_in, lo)
        t_out = np.minimum(t_out, hi)
    return t_in, np.maximum(t_out, t_in)
