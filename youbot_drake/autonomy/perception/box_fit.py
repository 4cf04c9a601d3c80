"""The full pose of one object from its points, with the course's known sizes: a box of
0.05 x 0.05 m base and a length to find (0.05-0.15 m), in any orientation (upright, lying,
tilted); or an upright cylinder 0.05 m across, of a height to find.

Both fits minimise the points' signed distances to the model's surface (the camera sees
surfaces: the faces turned to it), with a robust loss, so a few points of a neighbour do not pull
the fit, and:
- the support: the object rests on the table top, so its lowest point is there (a soft term;
  the tilted box of the course leans on its neighbours a few mm above it);
- the top: the object reaches up to its highest points (the median of those within
  TOP_BAND_M of the highest), which views a few mm out of register leave where they are: without
  it, an upright 0.06 m box (a near cube) was as often fitted lying;
- for a box's length, which unseen ends leave free: a weak pull towards the points' extent
  along the long axis (the shortest box that holds what was seen), the points' feet on the
  table top counted (the band just above the top is left out of the points, but the object
  stands down to it);
- free space, when the camera's position for each point is given: the camera saw the point
  through empty space, so the points FREE_SPACE_STEPS_M in front of it (towards the camera) are
  outside the object. Without it a face seen alone is as well explained by a box on either of
  its sides.
A box is fitted from several starts at once (upright and lying along the footprint's long side,
and each principal axis of the points as the long one; `robust_least_squares` steps them in
one batch) and the best kept.

Frames: a box's rotation R_WO has its columns the box's axes in the world, the third (z) along
its length, as the scenario's boxes (size [0.05, 0.05, h]); of the eight rotations that give the
same box, the one nearest the identity is returned. A cylinder's axis is the world's z.
"""

import dataclasses as dc
import math

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from youbot_drake.autonomy.perception.objects import OBJECT_SIDE_M, TOP_BAND_M, min_area_rectangle

# The course's box lengths (m): 0.06-0.14; the fit may range a little wider.
BOX_LENGTH_RANGE_M = (0.045, 0.16)
# The robust loss's scale (m): residuals past it count less (a few rendering and noise errors).
LOSS_SCALE_M = 0.003
# The support term counts as this fraction of the points; the length pull as this one; the
# top term as this one.
TOP_WEIGHT = 1.0
SUPPORT_WEIGHT = 0.25
LENGTH_WEIGHT = 0.05
# Free space: points this far in front of each seen point (m) are outside the object.
FREE_SPACE_STEPS_M = (0.01,)
# The fit uses at most this many points (a voxel subsample; the fits cost grows with them).
MAX_FIT_POINTS = 120

# The eight proper rotations that map a square-based box onto itself (about its own axes):
# quarter turns about z, with or without a half turn about x.
_SYMMETRIES = [Rotation.from_euler("xz", (a, b)).as_matrix()
               for a in (0.0, math.pi) for b in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)]


@dc.dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class BoxFit:
    """center (3,) m, rotation R_WO (3, 3) (z along the length), size (0.05, 0.05, length) m,
    rms_m: the points' root-mean-square distance to the fitted surface."""

    center: np.ndarray
    rotation: np.ndarray
    size_m: tuple[float, float, float]
    rms_m: float

    def corners(self) -> np.ndarray:
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return self.center + (signs * np.asarray(self.size_m) / 2) @ self.rotation.T


@dc.dataclass(frozen=True, eq=False)
class CylinderFit:
    """An upright cylinder: center (3,) m (halfway up), diameter_m, height_m, rms_m as BoxFit's."""

    center: np.ndarray
    diameter_m: float
    height_m: float
    rms_m: float


def voxel_subsample(points: np.ndarray, max_points: int = MAX_FIT_POINTS) -> np.ndarray:
    """The indices of at most max_points of the points, one per cell of a grid coarse enough
    (the first point of each cell); all of them if they are few."""
    if len(points) <= max_points:
        return np.arange(len(points))
    extent = np.ptp(points, axis=0).max()
    cell = extent / 40
    for _ in range(8):
        keys = np.floor(points / cell).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        if len(first) <= max_points:
            return np.sort(first)
        cell *= 1.4
    return np.sort(first)[:max_points]


def free_space_points(points: np.ndarray, views) -> np.ndarray:
    """The points FREE_SPACE_STEPS_M in front of each point towards its camera position
    (views: (k, 3) or one (3,)); empty if views is None."""
    if views is None:
        return np.zeros((0, 3))
    toward = np.broadcast_to(np.asarray(views, float), points.shape) - points
    toward = toward / np.linalg.norm(toward, axis=1, keepdims=True)
    return np.vstack([points + step * toward for step in FREE_SPACE_STEPS_M])


def box_signed_distance(points_O: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance (m, negative inside) of points in a box's own frame to its surface."""
    q = np.abs(points_O) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def canonical_rotation(R: np.ndarray) -> np.ndarray:
    """Of the eight rotations R S (S a box symmetry) that describe one box, the one nearest the identity."""
    candidates = [R @ S for S in _SYMMETRIES]
    return max(candidates, key=lambda C: np.trace(C))


def box_rotation_error_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """The smallest angle (rad) between two box rotations, over the box's symmetries."""
    cosines = [(np.trace(R_a.T @ R_b @ S) - 1.0) / 2.0 for S in _SYMMETRIES]
    return math.acos(float(np.clip(max(cosines), -1.0, 1.0)))


def fit_box(points, table_top_z_m: float, views=None, side_m: float = OBJECT_SIDE_M) -> BoxFit:
    """The box (side_m x side_m x a length in BOX_LENGTH_RANGE_M) that best explains the points
    (k, 3); views: the camera's position (3,) for all of them or (k, 3) for each, or None."""
    points = np.asarray(points, float)
    chosen = voxel_subsample(points)
    views = None if views is None else np.broadcast_to(np.asarray(views, float), points.shape)[chosen]
    points = points[chosen]
    free = free_space_points(points, views)
    # The points dropped to the table top: the band just above it is left out of the points
    # (it is the top's own), but the object stands down to it.
    feet = np.column_stack([points[:, :2], np.full(len(points), table_top_z_m)])
    n = len(points)
    low_length, high_length = BOX_LENGTH_RANGE_M
    z = points[:, 2]
    points_top = float(np.median(z[z >= z.max() - TOP_BAND_M]))

    def residuals_of(X, R0):
        """The residuals (m, r) for m parameter vectors (m, 7): rotation vector, centre, length."""
        R = R0 @ rotations_from_vectors(X[:, :3])  # R0: (m, 3, 3), each row's start
        half = np.column_stack([np.full(len(X), side_m / 2), np.full(len(X), side_m / 2), X[:, 6] / 2])
        offset = (X[:, None, 3:6] @ R)  # (m, 1, 3)
        local = points @ R - offset  # (m, n, 3): the points in each box's frame
        d = _signed_distances(local, half)
        inside = np.minimum(_signed_distances(free @ R - offset, half), 0.0)
        lowest = X[:, 5] - np.sum(np.abs(R[:, 2, :]) * half, axis=1)  # the lowest corner's z
        support = math.sqrt(SUPPORT_WEIGHT * n) * (lowest - table_top_z_m)
        feet_along = (feet @ R[:, :, 2:])[:, :, 0] - offset[:, :, 2]
        extent = np.maximum(local[:, :, 2].max(axis=1), feet_along.max(axis=1)) - \
            np.minimum(local[:, :, 2].min(axis=1), feet_along.min(axis=1))
        pull = math.sqrt(LENGTH_WEIGHT * n) * np.maximum(X[:, 6] - np.maximum(extent, side_m), 0.0)
        # The length's range, as a steep wall (bounds would slow the solver down).
        wall = math.sqrt(n) * (np.maximum(low_length - X[:, 6], 0.0) + np.maximum(X[:, 6] - high_length, 0.0))
        highest = X[:, 5] + np.sum(np.abs(R[:, 2, :]) * half, axis=1)  # the highest corner's z
        top = math.sqrt(TOP_WEIGHT * n) * np.maximum(points_top - highest, 0.0)
        return np.column_stack([d, inside, support, pull, wall, top])

    starts = _box_starts(points, table_top_z_m, side_m)
    R0 = np.array([R for R, _, _ in starts])
    X0 = np.array([[0.0, 0.0, 0.0, *c, float(np.clip(length, low_length, high_length))] for _, c, length in starts])
    X, cost = robust_least_squares(lambda X, rows: residuals_of(X, R0[rows]), X0, _STEPS, plain=4)
    best = int(np.argmin(cost))
    x = X[best]
    R = R0[best] @ rotation_from_vector(x[:3])
    size = (side_m, side_m, float(np.clip(x[6], low_length, high_length)))
    d = box_signed_distance((points - x[3:6]) @ R, np.asarray(size) / 2)
    return BoxFit(x[3:6].copy(), canonical_rotation(R), size, float(np.sqrt(np.mean(d ** 2))))


def robust_least_squares(residuals_of, X0: np.ndarray, steps: np.ndarray, scale: float = LOSS_SCALE_M,
                         iterations: int = 25, tolerance: float = 1e-5, plain: int = 0):
    """Levenberg-Marquardt on the soft-L1 loss (scipy's "soft_l1": each residual r costs
    scale^2 (sqrt(1 + (r / scale)^2) - 1)), by reweighted Gauss-Newton steps, for several
    starts at once: X0 (m, p) -> (X (m, p), cost (m,)). residuals_of(X, rows) gives the residuals
    (k, r) of k parameter vectors, rows naming the start each belongs to; the Jacobian is by
    forward differences of `steps` (p,), all of a step's evaluations in one call. A start stops
    when a step lowers its cost by less than `tolerance` of it. The last `plain` residuals are
    plain squares (terms that hold for the whole object, not points that may be a neighbour's).

    Why not scipy's least_squares: it steps one start at a time, each Jacobian a call of its
    own; stepping the five starts of a box fit in one batch of numpy evaluations took five table-2
    segments' fits from 187-217 ms to 108-128 ms of CPU (the same residuals, A/B twice, medians
    of 5), with the same estimates."""
    m, p = X0.shape
    everyone = np.arange(m)

    robust = slice(0, -plain if plain else None)
    exact = slice(-plain, None) if plain else slice(0, 0)

    def cost_of(r):
        return (scale ** 2 * np.sum(np.sqrt(1.0 + (r[:, robust] / scale) ** 2) - 1.0, axis=1)
                + 0.5 * np.sum(r[:, exact] ** 2, axis=1))

    X = X0.copy()
    r = residuals_of(X, everyone)
    cost = cost_of(r)
    damping = np.full(m, 1e-3)
    active = np.ones(m, bool)
    for _ in range(iterations):
        rows = np.flatnonzero(active)
        if len(rows) == 0:
            break
        k = len(rows)
        perturbed = (X[rows, None, :] + np.diag(steps)[None]).reshape(-1, p)
        J = (residuals_of(perturbed, np.repeat(rows, p)).reshape(k, p, -1) - r[rows, None, :]) / steps[None, :, None]
        weight = 1.0 / np.sqrt(1.0 + (r[rows] / scale) ** 2)  # the loss's reweighting of each residual
        weight[:, exact] = 1.0
        JW = J * weight[:, None, :]
        H = JW @ J.transpose(0, 2, 1)
        g = np.einsum("kpr,kr->kp", JW, r[rows])
        diagonal = np.einsum("kii->ki", H) + 1e-18
        lhs = H + damping[rows, None, None] * (diagonal[:, :, None] * np.eye(p))
        step = -np.linalg.solve(lhs, g[..., None])[..., 0]
        trial = X[rows] + step
        r_trial = residuals_of(trial, rows)
        cost_trial = cost_of(r_trial)
        better = cost_trial < cost[rows]
        gain = (cost[rows] - cost_trial) / np.maximum(cost[rows], 1e-30)
        improved = rows[better]
        X[improved], r[improved], cost[improved] = trial[better], r_trial[better], cost_trial[better]
        damping[rows] = np.where(better, damping[rows] * 0.3, damping[rows] * 10.0)
        active[rows] = ~(better & (gain < tolerance)) & (damping[rows] < 1e8)
    return X, cost


# The finite-difference steps of the unknowns (rad and m).
_STEPS = np.array([1e-6, 1e-6, 1e-6, 1e-7, 1e-7, 1e-7, 1e-7])


def rotations_from_vectors(W: np.ndarray) -> np.ndarray:
    """(m, 3, 3) rotation matrices of rotation vectors (m, 3): Rodrigues' formula."""
    angle = np.linalg.norm(W, axis=1)
    k = W / np.where(angle > 0, angle, 1.0)[:, None]
    K = np.zeros((len(W), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    return np.eye(3) + np.sin(angle)[:, None, None] * K + (1.0 - np.cos(angle))[:, None, None] * (K @ K)


def _signed_distances(local: np.ndarray, half: np.ndarray) -> np.ndarray:
    """box_signed_distance for m boxes at once: local (m, k, 3), half (m, 3) -> (m, k)."""
    q = np.abs(local) - half[:, None, :]
    return np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=2)) + np.minimum(q.max(axis=2), 0.0)


def rotation_from_vector(w: np.ndarray) -> np.ndarray:
    """The rotation matrix of a rotation vector (axis x angle, rad): Rodrigues' formula."""
    angle = math.sqrt(float(w @ w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _box_starts(points, table_top_z_m, side_m):
    """(R0, centre, length) to start the box fit from: upright and lying along the footprint
    rectangle, and each principal axis of the points taken as the length."""
    top = float(points[:, 2].max())
    height = max(top - table_top_z_m, side_m)
    center_xy, (along, across), angle, _ = min_area_rectangle(points[:, :2])
    yaw = angle if along >= across else angle + math.pi / 2
    long_side = max(along, across, side_m)
    Rz = Rotation.from_euler("z", yaw).as_matrix()
    upright = (Rz, np.array([*center_xy, table_top_z_m + height / 2]), height)
    # Lying: the length along the footprint's long side (Rz's x), the box's x up.
    lying_R = Rz @ Rotation.from_euler("y", math.pi / 2).as_matrix()
    lying = (lying_R, np.array([*center_xy, table_top_z_m + side_m / 2]), long_side)
    starts = [upright, lying]
    mean = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov((points - mean).T))
    for k in range(3):  # each principal axis as the length (z), the others completing a frame
        z = vectors[:, k]
        x = vectors[:, (k + 1) % 3]
        R = np.column_stack([x, np.cross(z, x), z])
        extent = np.ptp((points - mean) @ z)
        starts.append((R, mean.copy(), max(extent, side_m)))
    return starts


def fit_upright_cylinder(points, table_top_z_m: float, views=None, diameter_m: float = OBJECT_SIDE_M) -> CylinderFit:
    """The upright cylinder of the known diameter, standing on the table top, that best
    explains the points (k, 3): its axis x, y and its height; views as fit_box's."""
    points = np.asarray(points, float)
    chosen = voxel_subsample(points)
    views = None if views is None else np.broadcast_to(np.asarray(views, float), points.shape)[chosen]
    points = points[chosen]
    free = free_space_points(points, views)
    n = len(points)
    r = diameter_m / 2
    center_xy, _, _, _ = min_area_rectangle(points[:, :2])
    height0 = max(float(points[:, 2].max()) - table_top_z_m, 0.01)

    def distances(x, points=points):
        radial = np.hypot(points[:, 0] - x[0], points[:, 1] - x[1]) - r
        z = points[:, 2] - (table_top_z_m + x[2] / 2)
        axial = np.abs(z) - x[2] / 2
        q = np.column_stack([radial, axial])
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    def residuals(x):
        top = float(points[:, 2].max()) - table_top_z_m
        pull = math.sqrt(LENGTH_WEIGHT * n) * max(x[2] - top, 0.0)
        inside = np.minimum(distances(x, free), 0.0)
        return np.concatenate([distances(x), inside, [pull]])

    result = least_squares(residuals, np.array([*center_xy, height0]), loss="soft_l1", f_scale=LOSS_SCALE_M,
                           x_scale=np.array([0.01, 0.01, 0.01]), max_nfev=200)
    x = result.x
    rms = float(np.sqrt(np.mean(distances(x) ** 2)))
    return CylinderFit(np.array([x[0], x[1], table_top_z_m + x[2] / 2]), diameter_m, float(x[2]), rms)
