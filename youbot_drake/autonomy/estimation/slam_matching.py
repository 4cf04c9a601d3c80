"""Milestone 1.iv's scan-to-map matcher: a correlative search with two resolutions (branch and
bound, as in Olson's real-time correlative scan matching), then a point-to-line refinement.

1. `correlative_search`: every yaw of a window at step_yaw_rad, every translation of the window
   in whole cells of the likelihood field (scan_matching.LikelihoodField, whose value per cell
   is the log-likelihood of an endpoint landing there). A shift by whole cells moves every
   endpoint's cell by the same whole number of cells, so a candidate's score is a sum of table
   lookups. The low resolution: a table whose cell holds the maximum of the field over the
   pool_cells x pool_cells cells from it, so its score bounds the score of every translation in
   that block from above. The blocks are scored first and searched in order of their bound; a
   block whose bound is below the best score found is never searched. The result is the best
   pose of the whole window, as an exhaustive search would find it, at a fraction of the cost.
2. `refine`: Gauss-Newton on the endpoints' distances to the wall faces of the map (the
   field's `surface`: the nearest occupied cell's mean hit point and the face's direction
   through it; endpoints where no straight face passes are left out), with Huber weights, from the
   search's pose. The search is exact to a cell and a yaw step; this brings it below a
   millimetre on exact scans of a well-drawn map (tests/test_slam_matching.py).
`match` does both and returns a SlamMatch with the information of the refined pose.

Frames and units: base poses (x, y, yaw) in the map, m and rad; endpoints in the base frame (the
lidar's offset already applied: scan_matching.scan_endpoints_base).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from youbot_drake.autonomy.estimation.scan_matching import FAR_M, LikelihoodField
from youbot_drake.planar import rotate


@dc.dataclass
class MatchSettings:
    """The search's window and steps, and the refinement's model."""

    window_xy_m: float = 0.3  # the translations searched: guess +- this in x and y
    window_yaw_rad: float = math.radians(8.0)  # the yaws searched: guess +- this
    step_yaw_rad: float = math.radians(0.5)  # at 5 m an endpoint moves 4 cm a step (under a cell)
    pool_cells: int = 4  # the low resolution's block of translations, in cells per side
    refine_iterations: int = 6
    huber_m: float = 0.02  # endpoints further than this from their face weigh less (Huber)
    max_residual_m: float = 0.15  # ... and further than this not at all (a wall not yet mapped)
    # The refined pose's information assumes each endpoint's distance to its face is off by
    # this much, and the rays' errors to be as shared as if there were only effective_rays.
    residual_std_m: float = 0.02
    effective_rays: float = 16.0
    # An inlier lies within 2 residual_std_m of its face; where the map shows no straight face
    # (a corner, a lone cell, a thin diagonal wall seen from both sides, whose staircase puts
    # both faces' cells in each 3 x 3 block), within this distance (m) of the nearest mapped hit
    # point (0: never an inlier there). Tracking's: see SlamSettings.track.
    point_inlier_m: float = 0.0
    # A Gaussian prior around the guess (the odometry's prediction), in the search and the
    # refinement: along a direction the scan does not see (a corridor's length) the match stays
    # near the guess instead of wandering on the map's noise. inf: none (a loop closure's search).
    prior_xy_std_m: float = math.inf
    prior_yaw_std_rad: float = math.inf


@dc.dataclass
class SlamMatch:
    pose: np.ndarray  # (3,) the base's refined (x, y, yaw)
    search_pose: np.ndarray  # (3,) the correlative search's best
    score: float  # the search's score (tempered: the field's values summed, times effective_rays / k; with the prior)
    information: np.ndarray  # (3, 3) of the refined pose, in (x, y, yaw)
    inlier_fraction: float  # endpoints within 2 residual_std_m of their face (or point_inlier_m of a hit point), after refinement
    blocks_searched: int  # low-resolution blocks the search opened (of blocks_total)
    blocks_total: int
    # False when the refinement slid off the search's pose (see match): the pose is then the
    # search's, exact only to a cell and a yaw step.
    refined: bool = True

    @property
    def min_std_ratio(self) -> float:
        """sqrt(smallest / largest eigenvalue) of the xy information: 1 in a room, ~0 in a corridor."""
        values = np.linalg.eigvalsh(self.information[:2, :2])
        return float(math.sqrt(max(values[0], 0.0) / values[1])) if values[1] > 0 else 0.0


class PooledField:
    """The field's per-cell values padded by a border of its floor, and its low-resolution
    table (see the module), for correlative_search. Build once per field."""

    def __init__(self, field: LikelihoodField, pool_cells: int, border_cells: int):
        self.field, self.pool = field, int(pool_cells)
        self.border = int(border_cells) + self.pool + 1
        b = self.border
        self.values = np.pad(field.log_likelihood, b, constant_values=field.floor).astype(np.float32)
        pooled = self.values.copy()
        # pooled[r, c] = max(values[r:r + pool, c:c + pool]); past the far edge, the floor.
        shifted = np.pad(self.values, ((0, self.pool), (0, self.pool)), constant_values=field.floor)
        n_rows, n_cols = self.values.shape
        for i in range(self.pool):
            for j in range(self.pool):
                np.maximum(pooled, shifted[i:i + n_rows, j:j + n_cols], out=pooled)
        self.pooled = pooled

    def cells(self, xy) -> np.ndarray:
        """(row, col) in the padded tables of points xy (..., 2), clipped onto the border."""
        f = self.field
        col = np.floor((xy[..., 0] - f.lower_left_xy[0]) / f.resolution_m).astype(np.intp) + self.border
        row = np.floor((xy[..., 1] - f.lower_left_xy[1]) / f.resolution_m).astype(np.intp) + self.border
        n_rows, n_cols = self.values.shape
        return np.clip(row, 0, n_rows - 1), np.clip(col, 0, n_cols - 1)


def correlative_search(pooled: PooledField, guess, endpoints, window_xy_m: float, window_yaw_rad: float,
                       step_yaw_rad: float, scale: float = 1.0, prior_xy_std_m: float = math.inf,
                       prior_yaw_std_rad: float = math.inf) -> tuple[np.ndarray, float, int, int]:
    """The best base pose (x, y, yaw) within the window around guess, as an exhaustive search
    over whole-cell translations and yaw steps would find it; also its score and the
    low-resolution blocks searched and in all. See the module. The score is scale times the
    sum of the endpoints' field values, plus the log of a Gaussian prior around the guess
    (prior_*_std: inf, none); a block's bound adds the prior's largest value over the block."""
    guess = np.asarray(guess, dtype=float)
    res = pooled.field.resolution_m
    half = max(int(round(window_xy_m / res)), 0)
    if half + pooled.pool + 1 > pooled.border:
        raise ValueError(f"window_xy_m {window_xy_m} m is wider than the pooled field's border")
    steps = int(round(window_yaw_rad / step_yaw_rad))
    yaws = guess[2] + np.arange(-steps, steps + 1) * step_yaw_rad
    # Each yaw's endpoint cells at the guess's translation: (yaws, k).
    world = guess[:2] + np.stack([rotate(endpoints, yaw) for yaw in yaws])
    rows, cols = pooled.cells(world)
    P = pooled.pool
    starts = np.arange(-half, half + 1, P)  # the blocks' first shifts, in cells
    n_rows, n_cols = pooled.values.shape
    # The bound of every (yaw, block): the pooled table at the block's first shift.
    dr, dc_ = np.meshgrid(starts, starts, indexing="ij")
    block_rows = np.clip(rows[:, None, :] + dr.reshape(1, -1, 1), 0, n_rows - 1)
    block_cols = np.clip(cols[:, None, :] + dc_.reshape(1, -1, 1), 0, n_cols - 1)
    bounds = pooled.pooled[block_rows, block_cols].sum(axis=2, dtype=np.float64) * scale  # (yaws, blocks)
    yaw_prior = -0.5 * ((yaws - guess[2]) / prior_yaw_std_rad) ** 2
    xy_weight = -0.5 * (res / prior_xy_std_m) ** 2  # per squared cell of shift

    def nearest_square(start):  # the smallest squared shift (cells) in [start, start + P)
        return np.where(start > 0, start, np.where(start + P - 1 < 0, start + P - 1, 0)) ** 2

    bounds += yaw_prior[:, None] + xy_weight * (nearest_square(dr) + nearest_square(dc_)).reshape(1, -1)
    order = np.argsort(-bounds, axis=None, kind="stable")
    best_score, best = -math.inf, guess.copy()
    offsets = np.arange(P)
    searched = 0
    for flat in order:
        y_index, b_index = divmod(int(flat), bounds.shape[1])
        if bounds[y_index, b_index] <= best_score:
            break
        searched += 1
        r0, c0 = dr.ravel()[b_index], dc_.ravel()[b_index]
        sr = r0 + offsets[r0 + offsets <= half]
        sc = c0 + offsets[c0 + offsets <= half]
        grid_r, grid_c = np.meshgrid(sr, sc, indexing="ij")
        rr = np.clip(rows[y_index][None, :] + grid_r.reshape(-1, 1), 0, n_rows - 1)
        cc = np.clip(cols[y_index][None, :] + grid_c.reshape(-1, 1), 0, n_cols - 1)
        distance = grid_r.ravel() ** 2 + grid_c.ravel() ** 2
        scores = pooled.values[rr, cc].sum(axis=1, dtype=np.float64) * scale + yaw_prior[y_index] + xy_weight * distance
        # Ties go to the shift nearest the guess (a featureless direction stays put).
        top = np.flatnonzero(scores >= scores.max())
        pick = top[np.argmin(distance[top])]
        if scores[pick] > best_score:
            best_score = float(scores[pick])
            best = np.array([guess[0] + grid_c.ravel()[pick] * res, guess[1] + grid_r.ravel()[pick] * res,
                             yaws[y_index]])
    return best, best_score, searched, bounds.size


def refine(field: LikelihoodField, pose, endpoints, settings: MatchSettings,
           guess=None) -> tuple[np.ndarray, np.ndarray, float]:
    """Gauss-Newton on the endpoints' distances to the map's wall faces (see the module), from
    pose, with the settings' prior around guess (default: pose); returns (pose, the scan's
    information (3, 3), without the prior, and the inlier fraction)."""
    pose = np.asarray(pose, dtype=float).copy()
    guess = pose.copy() if guess is None else np.asarray(guess, dtype=float)
    prior = np.diag([settings.prior_xy_std_m**-2, settings.prior_xy_std_m**-2, settings.prior_yaw_std_rad**-2])
    k = len(endpoints)
    information = np.zeros((3, 3))
    inliers = 0.0
    if k == 0:
        return pose, information, inliers
    scale = (settings.effective_rays / k) / settings.residual_std_m**2
    damping = 1e-9 * np.eye(3)
    # Per-endpoint arithmetic on x and y apart (1-D arrays): a tracking period runs this on
    # about a hundred endpoints, where each numpy call's overhead outweighs its work.
    ex, ey = np.ascontiguousarray(endpoints[:, 0], dtype=float), np.ascontiguousarray(endpoints[:, 1], dtype=float)
    jac = np.empty((3, k))
    for iteration in range(settings.refine_iterations + 1):
        c, s_ = math.cos(pose[2]), math.sin(pose[2])
        rx, ry = c * ex - s_ * ey, s_ * ex + c * ey  # the endpoints rotated into the map
        wx, wy = rx + pose[0], ry + pose[1]
        px, py, tx, ty = field.surface_components(wx, wy)
        explained = px < FAR_M / 2
        # Each endpoint's distance to its face, along the face's normal (-ty, tx). Endpoints where no
        # straight face passes (a corner, a lone cell, a wall's last mapped cell) are left out: a
        # point-to-point pull towards the last mapped cell of a wall the robot drives along,
        # whose continuation is not mapped yet, held the pose back a centimetre a period
        # (house_2022 replay, seed 0: 60 cm behind in 3 s along a corridor).
        straight = (tx != 0) | (ty != 0)
        residual = tx * (wy - py) - ty * (wx - px)
        abs_r = np.abs(residual)
        ok = explained & straight
        usable = ok & (abs_r < settings.max_residual_m)
        n_usable = np.count_nonzero(usable)
        near_point = explained & ~straight & (np.hypot(wx - px, wy - py) < settings.point_inlier_m)
        inliers = (np.count_nonzero(ok & (abs_r < 2 * settings.residual_std_m)) + np.count_nonzero(near_point)) / k
        # The Jacobian's rows: the normal, and d residual / d yaw (d world / d yaw = (-ry, rx)).
        np.negative(ty, out=jac[0])
        jac[1] = tx
        np.multiply(tx, rx, out=jac[2])
        jac[2] += ty * ry
        weight = np.minimum(1.0, settings.huber_m / np.maximum(abs_r, 1e-12))
        weight[~usable] = 0.0
        weighted = jac * weight
        information = (weighted @ jac.T) * scale
        if iteration == settings.refine_iterations or n_usable < 3:
            break
        # The scan's normal equations with the prior's beside them.
        g = (weighted @ residual) * scale
        offset = pose - guess
        offset[2] = math.remainder(offset[2], 2 * math.pi)
        # A small damping keeps a direction neither sees (a corridor's length) in place.
        a = information + prior + 1e-6 * np.trace(information) * np.eye(3) + damping
        step = -np.linalg.solve(a, g + prior @ offset)
        pose += step
        if abs(step[0]) < 1e-5 and abs(step[1]) < 1e-5 and abs(step[2]) < 1e-6:
            break
    return pose, information, inliers


def match(pooled: PooledField, guess, endpoints, settings: MatchSettings = MatchSettings()) -> SlamMatch:
    """The correlative search around guess, refined (see the module)."""
    scale = settings.effective_rays / max(len(endpoints), 1)
    found, score, searched, total = correlative_search(pooled, guess, endpoints, settings.window_xy_m,
                                                       settings.window_yaw_rad, settings.step_yaw_rad, scale,
                                                       settings.prior_xy_std_m, settings.prior_yaw_std_rad)
    pose, information, inliers = refine(pooled.field, found, endpoints, settings, guess)
    # The refinement stays within a cell or two of the search's pose (which is exact to a cell and
    # a yaw step): a larger move means it slid off along a featureless direction, where the
    # search's pose is as good and nearer the guess.
    refined = not (np.any(np.abs(pose[:2] - found[:2]) > 2 * pooled.field.resolution_m)
                   or abs(pose[2] - found[2]) > 2 * settings.step_yaw_rad)
    if not refined:
        pose, information, inliers = refine(pooled.field, found, endpoints, dc.replace(settings, refine_iterations=0),
                                            guess)
    pose[2] = math.remainder(pose[2], 2 * math.pi)
    return SlamMatch(pose=pose, search_pose=found, score=score, information=information, inlier_fraction=inliers,
                     blocks_searched=searched, blocks_total=total, refined=refined)
