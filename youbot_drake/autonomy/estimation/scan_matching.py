"""The lidar against the map: a likelihood field, scan scores for many poses at once, and a
correlative scan matcher (milestones 1.iii and 1.iv, where beacons alone cannot hold the pose).

- `LikelihoodField`: for each cell of an OccupancyGrid, the log-likelihood of a lidar endpoint
  landing there (the "likelihood field" range model, Thrun et al., Probabilistic Robotics 6.4):
      log(hit_weight * N(d; 0, sigma_m) + random_weight / range_max_m)
  d being the distance from the cell's centre to the nearest *occupied* cell's centre
  (`grid.occupied()`; the log-odds themselves are not used: one hit already makes a cell
  occupied, and a wall seen many times is no more a wall). The second term is a uniform floor
  for hits the map does not explain (an object not yet mapped, a person, a table's edge). Cells
  d >= max_distance_m from any occupied cell, points off the grid, and cells never seen (log-odds
  exactly 0) further than unseen_band_m from an occupied cell get the floor exactly: an
  endpoint in the unexplored part says nothing either way. The band matters: a wall's occupied
  cell is 5 cm deep and the cells behind it are never seen, so with no band an endpoint a
  centimetre or two behind the face where the hits fell already scores the floor, while one as
  far in front scores the Gaussian. That one-sided cut pulls every match away from the walls it
  sees (measured, house_2022 1.iii seed 1, a map drawn at the true poses, 104 scans, 32 rays:
  the likelihood's peak lay 1.25 cm from the true pose, median, 1.85 cm p90; with a band of
  0.08 m, one cell and its diagonal, 0.13 cm and 0.38 cm). In a particle filter that pull
  drags the pose, the map drawn from it follows, and the next scan pulls again. Built with one
  distance transform over the bounding box of the seen cells (padded by max_distance_m), so its
  cost follows the explored area.
- `scan_log_likelihood`: the sum of endpoint log-likelihoods over a fixed subsample of a scan's
  hit rays, for N base poses at once, as (N, k) arrays.
- `match_scan`: an exhaustive search over a grid of poses around a guess, refined on finer
  grids, with a covariance from a quadratic fit of the score surface (Laplace approximation).

Tempering. The rays of one scan are not independent measurements: they share the map's
errors (a wall drawn a cell off moves all the rays that hit it), the pose's error and the
cell quantisation, so a plain sum over k rays is about k / (a handful) times too confident, and
a particle filter adding it to the beacon log-likelihood would collapse onto one particle.
`effective_rays` scales the sum to that of so many independent rays: the score is
mean(ray log-likelihoods) * effective_rays, i.e. each ray weighs effective_rays / k. The default
(8: a room's scan sees a few walls and corners, each worth one or two independent looks) is a
modelling choice, not a measurement; None gives the plain sum. The scale does not move
match_scan's best pose (only its balance against the window's prior), but it sets the
covariance, and it sets how hard the particle filter's weights follow the lidar.

Frames and units: poses are the base's (x, y, yaw) in the map, m and rad; the lidar sits at
sensor_offset_xy in the base frame (0.23 m ahead, youbot_model.HOKUYO_OFFSET_XY); ray angles are
in the sensor frame (rad, any order, not necessarily evenly spaced), ranges in m, log-likelihoods
in nats (of a density in 1/m).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from scipy import ndimage

from youbot_drake.autonomy.mapping.occupancy_grid import OccupancyGrid
from youbot_drake.youbot_model import HOKUYO_OFFSET_XY

# The score is tempered to that of this many independent rays (see the module).
DEFAULT_EFFECTIVE_RAYS = 8.0
# match_scan: at most this many re-centrings of a refinement grid.
MAX_REFINE_MOVES = 4
# A "surface" lookup's stand-in for no wall near (m): far beyond any max_distance_m.
FAR_M = 1.0e4


@dc.dataclass
class LikelihoodFieldSettings:
    """The endpoint model: a Gaussian in the distance to the nearest occupied cell, plus a floor."""

    sigma_m: float = 0.05  # the Gaussian's standard deviation: cell size, wall position, pose error
    # Beyond this distance from any occupied cell an endpoint gets the floor exactly (and the
    # distance transform need not reach further than this past the seen cells).
    max_distance_m: float = 0.5
    hit_weight: float = 0.9  # the share of endpoints the map explains ...
    random_weight: float = 0.1  # ... and of the others, spread uniformly over [0, range_max_m]
    range_max_m: float = 5.0  # the lidar's (docs/robot.md)
    # Never-seen cells get the Gaussian only this close (m, centre to centre) to an occupied
    # cell, the floor beyond (see the module): 0 floors them all, inf none.
    unseen_band_m: float = 0.08

    def problems(self) -> list[tuple[str, str, object]]:
        """(field, what was expected, what it got) for every unusable value; [] when all is well."""
        out = []
        for key in ("sigma_m", "max_distance_m", "hit_weight", "random_weight", "range_max_m"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                out.append((key, "a positive finite number", value))
        if not self.unseen_band_m >= 0:
            out.append(("unseen_band_m", "a distance >= 0 (m)", self.unseen_band_m))
        return out

    def log_likelihood_at(self, distance_m):
        """The model's log-likelihood of an endpoint distance_m from the nearest occupied cell."""
        d = np.asarray(distance_m, dtype=float)
        gaussian = np.exp(-0.5 * (d / self.sigma_m) ** 2) / (math.sqrt(2 * math.pi) * self.sigma_m)
        gaussian = np.where(d < self.max_distance_m, gaussian, 0.0)
        return np.log(self.hit_weight * gaussian + self.floor_density)

    @property
    def floor_density(self) -> float:
        return self.random_weight / self.range_max_m


class LikelihoodField:
    """Per-cell endpoint log-likelihoods of one OccupancyGrid, as it was when built (a snapshot:
    rebuild it when the map has grown). See the module for the model.

    `log_likelihood` is float32, the grid's shape, [row = y, col = x] as in the grid; `floor` is
    the value of unexplained endpoints.
    """

    def __init__(self, grid: OccupancyGrid, settings: LikelihoodFieldSettings | None = None):
        self.settings = settings = settings or LikelihoodFieldSettings()
        problems = settings.problems()
        if problems:
            raise ValueError("; ".join(f"likelihood field settings.{f}: expected {e}, got {g!r}"
                                       for f, e, g in problems))
        self.resolution_m = grid.resolution_m
        self.lower_left_xy = grid.lower_left_xy
        self.floor = float(settings.log_likelihood_at(np.inf))
        n_rows, n_cols = grid.shape
        # One cell of floor around the grid: a lookup off the grid is clipped onto this border.
        padded = np.full((n_rows + 2, n_cols + 2), self.floor, dtype=np.float32)
        self.log_likelihood = padded[1:-1, 1:-1]  # a view

        seen = grid.logodds != 0
        occupied = grid.occupied()
        rows, cols = np.flatnonzero(occupied.any(axis=1)), np.flatnonzero(occupied.any(axis=0))
        if rows.size:
            # Cells further than max_distance_m from every occupied cell get the floor, so the
            # transform runs on the occupied cells' bounding box padded by that (plus one cell
            # for the edge of the pad): the same values as over the whole grid.
            pad = int(math.ceil(settings.max_distance_m / self.resolution_m)) + 1
            window = (slice(max(rows[0] - pad, 0), min(rows[-1] + pad + 1, n_rows)),
                      slice(max(cols[0] - pad, 0), min(cols[-1] + pad + 1, n_cols)))
            distance, nearest = ndimage.distance_transform_edt(~occupied[window], sampling=self.resolution_m,
                                                               return_indices=True)
            local = settings.log_likelihood_at(distance).astype(np.float32)
            local[~seen[window] & (distance >= settings.unseen_band_m)] = self.floor
            self.log_likelihood[window] = local
        # For "surface" lookups, per cell (float32, padded like the field by one cell): the
        # nearest occupied cell's mean hit point (FAR_M where an endpoint gets the floor) and
        # the direction of the wall face through it (0, 0 where there is no straight face).
        surface = np.zeros((4, n_rows + 2, n_cols + 2), dtype=np.float32)
        surface[:2] = FAR_M
        if rows.size:
            hits = grid.hit_points()[window]
            tangents = _face_tangents(hits, occupied[window])
            near = (nearest[0], nearest[1])
            unexplained = (distance >= settings.max_distance_m) | (~seen[window] & (distance >= settings.unseen_band_m))
            inner = (slice(window[0].start + 1, window[0].stop + 1), slice(window[1].start + 1, window[1].stop + 1))
            for axis in range(2):
                surface[axis][inner] = np.where(unexplained, FAR_M, hits[..., axis][near])
                surface[2 + axis][inner] = tangents[..., axis][near]
        self._surface_x, self._surface_y, self._tangent_x, self._tangent_y = surface.reshape(4, -1)
        self._padded = padded
        self._flat = padded.reshape(-1)

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_likelihood.shape

    def _log_likelihood_of_squared_distance(self, d2):
        """settings.log_likelihood_at(sqrt(d2)) in float32, for arrays of squared distances (m^2)."""
        s = self.settings
        peak = np.float32(s.hit_weight / (math.sqrt(2 * math.pi) * s.sigma_m))
        density = np.exp(d2 * np.float32(-0.5 / s.sigma_m**2)) * peak
        density[d2 >= np.float32(s.max_distance_m**2)] = 0.0
        density += np.float32(s.floor_density)
        return np.log(density, out=density)

    def surface(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """For points xy (..., 2) m: the nearest occupied cell's mean hit point (..., 2) (FAR_M
        where an endpoint there is unexplained: see the module) and the direction of the wall
        face through it (..., 2), a unit vector, or (0, 0) where no straight face passes (a
        corner, a lone cell). Points off the grid are unexplained. For point-to-line refinement."""
        xy = np.asarray(xy, dtype=float)
        px, py, tx, ty = self.surface_components(xy[..., 0], xy[..., 1])
        return np.stack([px, py], axis=-1), np.stack([tx, ty], axis=-1)

    def surface_components(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`surface` of the points (x, y) given as two arrays (m): the hit point's x and y and the
        face's direction's x and y, four float arrays of x's shape (the refinement's form)."""
        n_rows, n_cols = self.shape
        col = np.floor((np.asarray(x, dtype=float) - self.lower_left_xy[0]) / self.resolution_m)
        row = np.floor((np.asarray(y, dtype=float) - self.lower_left_xy[1]) / self.resolution_m)
        np.clip(col, -1, n_cols, out=col)
        np.clip(row, -1, n_rows, out=row)
        index = (row.astype(np.intp) + 1) * (n_cols + 2) + (col.astype(np.intp) + 1)
        return (self._surface_x[index].astype(float), self._surface_y[index].astype(float),
                self._tangent_x[index].astype(float), self._tangent_y[index].astype(float))

    def lookup(self, xy, interpolation: str = "bilinear") -> np.ndarray:
        """The log-likelihood of endpoints at points xy (..., 2) m; shape (...), float32.

        "bilinear" interpolates between cell centres (continuous in the point, which the
        matcher's refinement needs); "nearest" takes the value of the cell holding the point
        (half the time); "surface" measures the distance to the wall face through the nearest
        occupied cell's mean hit point (the grid must track hits: GridSettings.track_hits;
        otherwise the hit points are the cells' centres). Points off the grid get the floor
        (within half a cell of its edge, bilinear blends the edge cell with the floor). Points
        must be finite.
        """
        xy = np.asarray(xy)
        n_rows, n_cols = self.shape
        res = self.resolution_m
        width = n_cols + 2
        if interpolation == "surface":
            # The distance to the wall face through the nearest occupied cell's mean hit point
            # (where its wall was seen), not to the cell's centre: no half-cell pull towards
            # the cells' centres; and across the face, not to the point: along a straight wall
            # the distance to its cells' hit points, 5 cm apart, would rise and fall by up to
            # 2.5 cm, a ripple that tells the pose along the wall what the wall does not.
            # The part along the face is discounted by at most a cell (past a wall's end the
            # distance grows again). float32 throughout: this is the particle filter's inner loop.
            x = xy[..., 0].astype(np.float32)
            y = xy[..., 1].astype(np.float32)
            col = np.floor((x - np.float32(self.lower_left_xy[0])) * np.float32(1 / res))
            row = np.floor((y - np.float32(self.lower_left_xy[1])) * np.float32(1 / res))
            np.clip(col, -1, n_cols, out=col)  # off the grid: onto the padding, FAR_M away
            np.clip(row, -1, n_rows, out=row)
            index = (row.astype(np.intp) + 1) * width + (col.astype(np.intp) + 1)
            dx = x - self._surface_x[index]
            dy = y - self._surface_y[index]
            along = dx * self._tangent_x[index] + dy * self._tangent_y[index]
            np.clip(along, -res, res, out=along)
            return self._log_likelihood_of_squared_distance(dx * dx + dy * dy - along * along)
        # Coordinates in padded cells: padded cell j's centre is at j.
        u = (xy[..., 0] - self.lower_left_xy[0]) / res + 0.5
        v = (xy[..., 1] - self.lower_left_xy[1]) / res + 0.5
        if interpolation == "nearest":
            col = np.clip(np.floor(u + 0.5), 0, n_cols + 1).astype(np.intp)
            row = np.clip(np.floor(v + 0.5), 0, n_rows + 1).astype(np.intp)
            return self._flat[row * width + col]
        if interpolation != "bilinear":
            raise ValueError(f"interpolation: expected 'bilinear', 'nearest' or 'surface', got {interpolation!r}")
        np.clip(u, 0, n_cols + 1, out=u)
        np.clip(v, 0, n_rows + 1, out=v)
        c0 = np.minimum(u.astype(np.intp), n_cols)  # floor, as u >= 0
        r0 = np.minimum(v.astype(np.intp), n_rows)
        fu = (u - c0).astype(np.float32)
        fv = (v - r0).astype(np.float32)
        i00 = r0 * width + c0
        f = self._flat
        low = f[i00] + fu * (f[i00 + 1] - f[i00])
        high = f[i00 + width] + fu * (f[i00 + width + 1] - f[i00 + width])
        return low + fv * (high - low)


def _face_tangents(hits, occupied, min_straightness: float = 10.0) -> np.ndarray:
    """(rows, cols, 2) unit direction of the wall face at each occupied cell: the principal
    axis of the mean hit points of the occupied cells in its 3 x 3 neighbourhood, where they lie
    along a line (variance along it min_straightness times that across it, at least three
    cells); (0, 0) elsewhere (a corner, a lone cell, a free cell)."""
    out = np.zeros(occupied.shape + (2,), dtype=np.float32)
    rows, cols = np.nonzero(occupied)
    if rows.size == 0:
        return out
    # Each occupied cell's 3 x 3 neighbourhood, gathered from a copy padded by one free cell;
    # the points are taken relative to the cell's own hit point (small numbers: exact moments).
    padded_occupied = np.pad(occupied, 1)
    padded_hits = np.pad(hits, ((1, 1), (1, 1), (0, 0)))
    dr, dc = np.meshgrid([0, 1, 2], [0, 1, 2], indexing="ij")
    r, c = rows[:, None] + dr.ravel(), cols[:, None] + dc.ravel()
    weight = padded_occupied[r, c].astype(np.float64)  # (n, 9)
    points = (padded_hits[r, c] - hits[rows, cols][:, None, :]) * weight[..., None]
    n = weight.sum(axis=1)
    mean = points.sum(axis=1) / n[:, None]
    sxx = (points[..., 0] ** 2).sum(axis=1) / n - mean[:, 0] ** 2
    sxy = (points[..., 0] * points[..., 1]).sum(axis=1) / n - mean[:, 0] * mean[:, 1]
    syy = (points[..., 1] ** 2).sum(axis=1) / n - mean[:, 1] ** 2
    # The 2 x 2 covariance's eigenvalues and its major axis, in closed form.
    half_trace, root = (sxx + syy) / 2, np.sqrt(((sxx - syy) / 2) ** 2 + sxy**2)
    major, minor = half_trace + root, half_trace - root
    angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    straight = (n >= 3) & (major > min_straightness * np.maximum(minor, 0.0)) & (major > 0)
    out[rows[straight], cols[straight], 0] = np.cos(angle[straight])
    out[rows[straight], cols[straight], 1] = np.sin(angle[straight])
    return out


def scan_rays(angles, ranges, hit, max_rays: int = 64, min_incidence_rad: float = 0.0) -> np.ndarray:
    """Indices of at most max_rays hit rays spread evenly in angle over the scan's hit rays.

    The course's strips put their rays four times closer at their edges than on their axes, so
    every k-th ray would crowd straight ahead and the sides; instead each hit ray stands for the
    angle half-way to its neighbours, and the rays are picked at even steps of that measure.
    A ray counts as a hit where `hit` is set and its range is finite and positive.

    With min_incidence_rad > 0, rays that meet their surface at a shallower angle are left out
    (and so are rays at the edge of a surface): the surface's direction at a ray is that of the
    line through the endpoints of its second neighbours on each side. A wall seen that edge-on
    is mapped badly: the rays running along it free its face's cells, and its mapped face
    recedes into the wall (house_2022 1.iii seed 1, a wall seen end-on from the north corridor,
    a few centimetres, which pulled the pose 5 cm along the corridor in a second).
    """
    angles = np.asarray(angles, dtype=float)
    ranges = np.asarray(ranges, dtype=float)
    with np.errstate(invalid="ignore"):
        usable = np.asarray(hit).astype(bool) & np.isfinite(ranges) & (ranges > 0) & np.isfinite(angles)
    order = np.argsort(angles, kind="stable")
    if min_incidence_rad > 0:
        usable &= _incidence_ok(angles, ranges, usable, order, min_incidence_rad)
    idx = np.flatnonzero(usable)
    if idx.size <= max_rays:
        return idx
    sorted_angles = angles[order]
    edges = np.concatenate([sorted_angles[:1], (sorted_angles[1:] + sorted_angles[:-1]) / 2, sorted_angles[-1:]])
    span = np.diff(edges)[np.argsort(order, kind="stable")]  # each ray's share of the angle, in ray order
    cumulative = np.cumsum(span[idx])
    targets = (np.arange(max_rays) + 0.5) * (cumulative[-1] / max_rays)
    picks = np.unique(np.minimum(np.searchsorted(cumulative, targets), idx.size - 1))
    return idx[picks]


def _incidence_ok(angles, ranges, usable, order, min_incidence_rad: float, reach: int = 2) -> np.ndarray:
    """Per ray: its neighbours `reach` rays away on both sides (in angle) are hits, and the line
    through their endpoints meets the ray at min_incidence_rad or steeper."""
    a, r, ok = angles[order], np.where(usable, ranges, 0.0)[order], usable[order]
    points = np.column_stack([r * np.cos(a), r * np.sin(a)])
    out = np.zeros(len(a), dtype=bool)
    if len(a) > 2 * reach:
        tangent = points[2 * reach:] - points[:-2 * reach]
        ray = np.column_stack([np.cos(a[reach:-reach]), np.sin(a[reach:-reach])])
        sine = np.abs(ray[:, 0] * tangent[:, 1] - ray[:, 1] * tangent[:, 0]) / np.maximum(
            np.hypot(tangent[:, 0], tangent[:, 1]), 1e-12)
        out[reach:-reach] = ok[2 * reach:] & ok[:-2 * reach] & (sine >= math.sin(min_incidence_rad))
    result = np.zeros(len(a), dtype=bool)
    result[order] = out
    return result


def scan_endpoints_base(angles, ranges, rays, sensor_offset_xy=HOKUYO_OFFSET_XY) -> np.ndarray:
    """The chosen rays' endpoints in the base frame, (k, 2) m."""
    a = np.asarray(angles, dtype=float)[rays]
    r = np.asarray(ranges, dtype=float)[rays]
    return np.stack([sensor_offset_xy[0] + r * np.cos(a), sensor_offset_xy[1] + r * np.sin(a)], axis=-1)


def endpoints_log_likelihood(field: LikelihoodField, base_poses, endpoints_base, effective_rays=DEFAULT_EFFECTIVE_RAYS,
                             interpolation: str = "bilinear") -> np.ndarray:
    """The tempered score (N,) of base-frame endpoints (k, 2) seen from each base pose (N, 3)."""
    poses = np.asarray(base_poses, dtype=float).reshape(-1, 3)
    k = len(endpoints_base)
    if k == 0:
        return np.zeros(len(poses))
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    px, py = endpoints_base[:, 0], endpoints_base[:, 1]
    world = np.empty((len(poses), k, 2))
    world[..., 0] = poses[:, 0:1] + c * px - s * py
    world[..., 1] = poses[:, 1:2] + s * px + c * py
    total = field.lookup(world, interpolation).sum(axis=1, dtype=np.float64)
    return total if effective_rays is None else total * (effective_rays / k)


def scan_log_likelihood(field: LikelihoodField, base_poses, angles, ranges, hit, sensor_offset_xy=HOKUYO_OFFSET_XY,
                        max_rays: int = 64, effective_rays: float | None = DEFAULT_EFFECTIVE_RAYS,
                        interpolation: str = "bilinear", min_incidence_rad: float = 0.0) -> np.ndarray:
    """The log-likelihood (N,) of one lidar scan at each of N candidate base poses (N, 3).

    The sum of the endpoint log-likelihoods (field.lookup) of at most max_rays hit rays, chosen
    once for all poses by `scan_rays` (evenly in angle), tempered: times effective_rays / k (k the
    rays used), i.e. the score of effective_rays independent rays; None: the plain sum (see the
    module). A scan without hits scores 0 everywhere. Rays with `hit` unset are left out: a
    no-hit ray would only say that the free space in front of it is free. min_incidence_rad:
    see scan_rays.
    """
    rays = scan_rays(angles, ranges, hit, max_rays, min_incidence_rad)
    endpoints = scan_endpoints_base(angles, ranges, rays, sensor_offset_xy)
    return endpoints_log_likelihood(field, base_poses, endpoints, effective_rays, interpolation)


@dc.dataclass
class ScanMatch:
    """What match_scan found. Units: m and rad; covariance and information in (x, y, yaw)."""

    pose: np.ndarray  # (3,) the base's best (x, y, yaw)
    score: float  # the tempered scan log-likelihood there (without the window's prior)
    covariance: np.ndarray  # (3, 3) Laplace: inverse of (information + the window's prior)
    information: np.ndarray  # (3, 3) the scan's alone: minus the score's Hessian, made positive semi-definite
    rays: int  # rays used (k)
    inlier_fraction: float  # of those rays, the share whose endpoint lies within 2 sigma of an occupied cell
    # How well the match is constrained: the standard deviations of the xy covariance along its
    # principal axes (major >= minor), the major axis's direction, and yaw's standard deviation.
    # A corridor gives major >> minor with the major axis along it; no information at all gives
    # the window's prior (window_xy_m, window_yaw_rad).
    xy_std_m: tuple[float, float]
    xy_major_axis_rad: float
    yaw_std_rad: float

    @property
    def xy_std_ratio(self) -> float:
        """major / minor: 1 for a match held equally in every direction, large for a corridor."""
        return self.xy_std_m[0] / self.xy_std_m[1]


def match_scan(field: LikelihoodField, guess_pose, angles, ranges, hit, window_xy_m: float = 0.3,
               window_yaw_rad: float = 0.1, step_xy_m: float | None = None, step_yaw_rad: float | None = None,
               refine_levels: int = 3, sensor_offset_xy=HOKUYO_OFFSET_XY, max_rays: int = 64,
               effective_rays: float | None = DEFAULT_EFFECTIVE_RAYS) -> ScanMatch:
    """The base pose (x, y, yaw) where the scan fits the map best, near guess_pose.

    1. Correlative search: every pose of a grid over guess +- window_xy_m in x and y and
       +- window_yaw_rad in yaw, at step_xy_m (default: the map's cell) and step_yaw_rad
       (default: the angle that moves an endpoint at half the lidar's range by one step_xy_m),
       scored at once through scan_log_likelihood.
    2. Refinement: refine_levels times, a 5 x 5 x 5 grid around the best pose at half the
       previous steps (3 levels: an eighth of the coarse step).
    3. Covariance: a quadratic fitted (least squares) to the scores of a 3 x 3 x 3 stencil around
       the best pose (steps sigma_m, and sigma_m over the rays' median range in yaw) gives the
       Hessian; minus it, made positive semi-definite, is the scan's information. The window acts
       as a Gaussian prior around the guess with standard deviations window_xy_m and
       window_yaw_rad: it is added to the score in steps 1-2 (so that along a featureless
       direction the match stays near the guess instead of drifting to the window's edge on
       noise) and to the information before inverting it.
    The score surface of a correlative search can hold several peaks (a repeated room, a
    doorway); the Laplace covariance describes only the chosen one. A map without occupied
    cells, or a scan without hits, gives the guess itself with the prior's covariance.
    """
    guess = np.asarray(guess_pose, dtype=float).reshape(3)
    rays = scan_rays(angles, ranges, hit, max_rays)
    endpoints = scan_endpoints_base(angles, ranges, rays, sensor_offset_xy)
    sigma = field.settings.sigma_m
    if step_xy_m is None:
        step_xy_m = field.resolution_m
    if step_yaw_rad is None:
        step_yaw_rad = step_xy_m / (field.settings.range_max_m / 2)
    prior_information = np.diag([1 / window_xy_m**2, 1 / window_xy_m**2, 1 / window_yaw_rad**2])

    def objective(poses):
        scan = endpoints_log_likelihood(field, poses, endpoints, effective_rays)
        d = poses - guess
        prior = -0.5 * np.einsum("ni,ij,nj->n", d, prior_information, d)
        return scan + prior, scan

    def grid_around(centre, half_counts, steps):
        axes = [np.arange(-n, n + 1) * h for n, h in zip(half_counts, steps)]
        offsets = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return centre + offsets

    steps = np.array([step_xy_m, step_xy_m, step_yaw_rad])
    half = [int(round(window_xy_m / step_xy_m))] * 2 + [int(round(window_yaw_rad / step_yaw_rad))]
    best = guess
    for level in range(refine_levels + 1):
        if level:
            steps = steps / 2
            half = [2, 2, 2]
        # At a refinement level, the grid follows its best pose while that lies on its edge
        # (the coarse optimum can sit more than a step off the peak along a valley where
        # translation and rotation trade off).
        for _ in range(1 if level == 0 else MAX_REFINE_MOVES):
            candidates = grid_around(best, half, steps)
            total, _ = objective(candidates)
            # Ties (a flat score: no information) go to the candidate nearest the previous best.
            top = np.flatnonzero(total >= total.max() - 1e-9 * max(1.0, abs(total.max())))
            offsets = np.round((candidates[top] - best) / steps)
            pick = np.argmin(np.sum(offsets**2, axis=1))
            best = candidates[top[pick]]
            if np.all(np.abs(offsets[pick]) < half):
                break

    # The score surface around the best pose: a quadratic in stencil units z = offset / h.
    reach_m = float(np.median(np.hypot(endpoints[:, 0], endpoints[:, 1]))) if len(endpoints) else 1.0
    h = np.array([sigma, sigma, sigma / max(reach_m, 0.1)])
    z = np.stack(np.meshgrid(*[np.array([-1.0, 0.0, 1.0])] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    _, scan_scores = objective(best + z * h)
    i, j = np.triu_indices(3)
    design = np.hstack([np.ones((len(z), 1)), z, z[:, i] * z[:, j]])
    coef = np.linalg.lstsq(design, scan_scores, rcond=None)[0]
    hessian_z = np.zeros((3, 3))
    hessian_z[i, j] = coef[4:]
    hessian_z = hessian_z + hessian_z.T  # the diagonal doubles: d2/dz2 of c z^2 is 2c
    eigenvalues, vectors = np.linalg.eigh(-hessian_z)
    information_z = (vectors * np.maximum(eigenvalues, 0.0)) @ vectors.T
    information = information_z / np.outer(h, h)
    covariance = np.linalg.inv(information + prior_information)
    covariance = (covariance + covariance.T) / 2

    xy_variances, xy_axes = np.linalg.eigh(covariance[:2, :2])
    major = xy_axes[:, 1]
    score = float(endpoints_log_likelihood(field, best[None], endpoints, effective_rays)[0])
    if len(endpoints):
        c, s = math.cos(best[2]), math.sin(best[2])
        world = best[:2] + endpoints @ np.array([[c, s], [-s, c]])
        threshold = field.settings.log_likelihood_at(2 * sigma)
        inliers = float(np.mean(field.lookup(world, "nearest") >= threshold))
    else:
        inliers = 0.0
    pose = best.copy()
    pose[2] = math.remainder(pose[2], 2 * math.pi)
    return ScanMatch(
        pose=pose, score=score, covariance=covariance, information=information, rays=len(endpoints),
        inlier_fraction=inliers,
        xy_std_m=(float(math.sqrt(max(xy_variances[1], 0.0))), float(math.sqrt(max(xy_variances[0], 0.0)))),
        xy_major_axis_rad=float(math.remainder(math.atan2(major[1], major[0]), math.pi)),
        yaw_std_rad=float(math.sqrt(covariance[2, 2])),
    )
