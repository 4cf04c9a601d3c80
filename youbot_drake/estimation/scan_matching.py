"""The lidar against the map: a likelihood field, scan scores for many poses at once, and a
correlative scan matcher (milestones 1.iii and 1.iv, where beacons alone cannot hold the pose).

- `LikelihoodField`: for each cell of an OccupancyGrid, the log-likelihood of a lidar endpoint
  landing there (the "likelihood field" range model, Thrun et al., Probabilistic Robotics 6.4):
      log(hit_weight * N(d; 0, sigma_m) + random_weight / range_max_m)
  d being the distance from the cell's centre to the nearest *occupied* cell's centre
  (`grid.occupied()`; the log-odds themselves are not used: one hit already makes a cell
  occupied, and a wall seen many times is no more a wall). The second term is a uniform floor
  for hits the map does not explain (an object not yet mapped, a person, a table's edge). Cells
  never seen (log-odds exactly 0), cells d >= max_distance_m from any occupied cell and points
  off the grid get the floor exactly: an endpoint in the unexplored part says nothing either
  way. So an endpoint just *behind* a mapped wall (in the unseen cells there) scores the floor,
  one just in front of it scores the Gaussian: the field is steeper behind walls, as a lidar
  cannot see through them. Built with one distance transform over the bounding box of the seen
  cells (padded by max_distance_m), so its cost follows the explored area.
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

from youbot_drake.mapping.occupancy_grid import OccupancyGrid
from youbot_drake.youbot_model import HOKUYO_OFFSET_XY

# The score is tempered to that of this many independent rays (see the module).
DEFAULT_EFFECTIVE_RAYS = 8.0
# match_scan: at most this many re-centrings of a refinement grid.
MAX_REFINE_MOVES = 4


@dc.dataclass
class LikelihoodFieldSettings:
    """The endpoint model: a Gaussian in the distance to the nearest occupied cell, plus a floor."""

    sigma_m: float = 0.05  # the Gaussian's standard deviation: cell size, wall position, pose error
    # Beyond this distance from any occupied cell an endpoint gets the floor exactly (and the
    # distance transform need not reach further than this past the seen cells).
    max_distance_m: float = 0.5
    hit_weight: float = 0.9  # the share of endpoints the map explains ...
    random_weight: float = 0.1  # ... and of the others, spread uniformly over [0, range_max_m]
    range_max_m: float = 5.0  # the lidar's (YOUBOT.md)

    def problems(self) -> list[tuple[str, str, object]]:
        """(field, what was expected, what it got) for every unusable value; [] when all is well."""
        out = []
        for key in ("sigma_m", "max_distance_m", "hit_weight", "random_weight", "range_max_m"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                out.append((key, "a positive finite number", value))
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
            window = (slice(max(rows[0] - pad, 0), rows[-1] + pad + 1),
                      slice(max(cols[0] - pad, 0), cols[-1] + pad + 1))
            distance, nearest = ndimage.distance_transform_edt(~occupied[window], sampling=self.resolution_m,
                                                               return_indices=True)
            local = settings.log_likelihood_at(distance).astype(np.float32)
            local[~seen[window]] = self.floor
            self.log_likelihood[window] = local
            # For "surface" lookups: each cell's nearest occupied cell's mean hit point.
            self._surface = np.full((n_rows, n_cols, 2), np.nan)
            hits = grid.hit_points()[window]
            near_points = hits[nearest[0], nearest[1]]
            near_points[~seen[window] | (distance >= settings.max_distance_m)] = np.nan
            self._surface[window] = near_points
        else:
            self._surface = np.full((n_rows, n_cols, 2), np.nan)
        self._padded = padded
        self._flat = padded.reshape(-1)

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_likelihood.shape

    def lookup(self, xy, interpolation: str = "bilinear") -> np.ndarray:
        """The log-likelihood of endpoints at points xy (..., 2) m; shape (...), float32.

        "bilinear" interpolates between cell centres (continuous in the point, which the
        matcher's refinement needs); "nearest" takes the value of the cell holding the point
        (half the time). Points off the grid get the floor (within half a cell of its edge,
        bilinear blends the edge cell with the floor). Points must be finite.
        """
        xy = np.asarray(xy)
        n_rows, n_cols = self.shape
        res = self.resolution_m
        if interpolation == "surface":
            # The exact distance to the nearest occupied cell's mean hit point (where its wall
            # was seen), not to its centre: no half-cell pull towards the cells' centres.
            col = np.floor((xy[..., 0] - self.lower_left_xy[0]) / res).astype(np.intp)
            row = np.floor((xy[..., 1] - self.lower_left_xy[1]) / res).astype(np.intp)
            inside = (row >= 0) & (row < n_rows) & (col >= 0) & (col < n_cols)
            near = self._surface[np.clip(row, 0, n_rows - 1), np.clip(col, 0, n_cols - 1)]
            d = np.linalg.norm(xy - near, axis=-1)
            d = np.where(inside & np.isfinite(d), d, np.inf)
            return self.settings.log_likelihood_at(d).astype(np.float32)
        width = n_cols + 2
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


def scan_rays(angles, ranges, hit, max_rays: int = 64) -> np.ndarray:
    """Indices of at most max_rays hit rays spread evenly in angle over the scan's hit rays.

    The course's strips put their rays four times closer at their edges than on their axes, so
    every k-th ray would crowd straight ahead and the sides; instead each hit ray stands for the
    angle half-way to its neighbours, and the rays are picked at even steps of that measure.
    A ray counts as a hit where `hit` is set and its range is finite and positive.
    """
    angles = np.asarray(angles, dtype=float)
    ranges = np.asarray(ranges, dtype=float)
    with np.errstate(invalid="ignore"):
        usable = np.asarray(hit).astype(bool) & np.isfinite(ranges) & (ranges > 0) & np.isfinite(angles)
    idx = np.flatnonzero(usable)
    if idx.size <= max_rays:
        return idx
    order = np.argsort(angles, kind="stable")
    sorted_angles = angles[order]
    edges = np.concatenate([sorted_angles[:1], (sorted_angles[1:] + sorted_angles[:-1]) / 2, sorted_angles[-1:]])
    span = np.diff(edges)[np.argsort(order, kind="stable")]  # each ray's share of the angle, in ray order
    cumulative = np.cumsum(span[idx])
    targets = (np.arange(max_rays) + 0.5) * (cumulative[-1] / max_rays)
    picks = np.unique(np.minimum(np.searchsorted(cumulative, targets), idx.size - 1))
    return idx[picks]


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
                        interpolation: str = "bilinear") -> np.ndarray:
    """The log-likelihood (N,) of one lidar scan at each of N candidate base poses (N, 3).

    The sum of the endpoint log-likelihoods (field.lookup) of at most max_rays hit rays, chosen
    once for all poses by `scan_rays` (evenly in angle), tempered: times effective_rays / k (k the
    rays used), i.e. the score of effective_rays independent rays; None: the plain sum (see the
    module). A scan without hits scores 0 everywhere. Rays with `hit` unset are left out: a
    no-hit ray would only say that the free space in front of it is free.
    """
    rays = scan_rays(angles, ranges, hit, max_rays)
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
