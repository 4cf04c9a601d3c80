"""Objects on a table from the depth camera's points: which points stand on the table, the
objects they make (DBSCAN clusters) with their shape, size and pose, and the table's layout.

Input points are world-frame (N, 3) arrays, m, from one or several views merged; rows with a
NaN (pixels that saw nothing in range) are ignored. The course's assumptions, and nothing else
about the house, are used: tables are 0.185 m high; objects are boxes with a 0.05 x 0.05 m base
(0.06-0.14 m high) and upright cylinders 0.05 m across, standing or lying on a table top.

What the camera gives: the faces that faced a view (the top, seen from above, and the sides
turned to the camera), never the bottom. Each cluster's estimates therefore use:
- the top: the highest points (those within TOP_BAND_M of the highest, their median, which
  averages the sensor's noise);
- the footprint: the convex hull of the points' x, y and its minimum-area enclosing rectangle
  (rotating calipers over the hull's edges). A box's top face or its seen sides span its whole
  base; a cylinder's hull is round, so its hull fills about pi / 4 of the rectangle, a box's all
  of it (`BOX_MIN_FILL`);
- the known sizes where what is seen falls short: the bottom is the table top (the object rests
  on it), so the centre's z is halfway up; and a footprint side seen shorter than the known
  0.05 m (a sparse view that missed the far edge) is lengthened to it, away from the camera when
  its position is given (`camera_xy`), about its middle otherwise.
"""

import dataclasses as dc
import math

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree
from sklearn.cluster import DBSCAN

from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M
from youbot_drake.autonomy.values import Shared, read_only
from youbot_drake.planar import rotate

# The course's objects: a box's base side and a cylinder's diameter, m.
OBJECT_SIDE_M = 0.05
# The top of an object: its points within this of the highest one, m (a few sensor noises).
TOP_BAND_M = 0.005
# A box's points fill its footprint's enclosing rectangle; a cylinder's fill pi / 4 of it.
BOX_MIN_FILL = 0.9
# A box lies (its longest side horizontal) when its footprint's long side exceeds its height by
# this much, m (a lying box of the course is 0.05 m high and 0.06-0.14 m long; the tilted one of
# the hard table, 0.09 m either way, is not called lying).
LYING_MARGIN_M = 0.008


@dc.dataclass(frozen=True, eq=False)  # holds an array: compared by identity
class ObjectEstimate(Shared):
    """One object on a table, world frame, m and rad.

    center_xyz: the centre of its bounding volume (footprint rectangle x height); height_m: its
    top above the table top; footprint_m: (side along yaw, side across it) for a box, (diameter,
    diameter) for a cylinder; shape: "box" or "cylinder"; yaw_rad: for a box the yaw of one face
    normal, in [-pi/4, pi/4) (a square base is the same turned by 90 deg), 0 for a cylinder;
    num_points: the points it was estimated from; lying: a box whose longest side is horizontal.

    The full pose: kind, one of KINDS ("upright_box", "lying_box", "tilted_box", "cylinder");
    rotation R_WO (3, 3), the object's axes in the world as columns, the third along a box's
    length (its size is (0.05, 0.05, length)) or a cylinder's axis. Estimates from coloured
    points (segmentation.py) also give color_rgb, the segment's median colour in [0, 1], and
    fit_rms_m, the points' rms distance to the fitted surface, and size_m, the fitted box's
    sizes along its own axes (0.05, 0.05, length) or a cylinder's (diameter, diameter,
    height); None when not known.
    """

    center_xyz: np.ndarray
    height_m: float
    footprint_m: tuple[float, float]
    shape: str
    yaw_rad: float
    num_points: int
    lying: bool = False
    kind: str | None = None
    rotation: np.ndarray | None = None
    color_rgb: tuple[float, float, float] | None = None
    fit_rms_m: float | None = None

    def __post_init__(self):  # a value: the copies of the mission's state share it
        object.__setattr__(self, "center_xyz", read_only(self.center_xyz))
        object.__setattr__(self, "rotation", read_only(self.rotation))
    size_m: tuple[float, float, float] | None = None


KINDS = ("upright_box", "lying_box", "tilted_box", "cylinder")


def finite_points(points_W) -> np.ndarray:
    """The rows of an (N, 3) array without a NaN (or inf)."""
    points = np.asarray(points_W, dtype=float).reshape(-1, 3)
    return points[np.all(np.isfinite(points), axis=1)]


def points_on_table(points_W, table_xy, table_radius_m: float = 0.4, top_z_m: float = TABLE_HEIGHT_M,
                    min_height_m: float = 0.01, margin_m: float = 0.03,
                    max_height_m: float = 0.3) -> np.ndarray:
    """The points (M, 3) above the table top by min_height_m to max_height_m (the top itself,
    noise included, and whatever is higher than an object, like the robot's own arm, are left
    out) and within table_radius_m + margin_m of its centre in x, y."""
    points = finite_points(points_W)
    height = points[:, 2] - top_z_m
    near = np.hypot(points[:, 0] - table_xy[0], points[:, 1] - table_xy[1]) <= table_radius_m + margin_m
    return points[near & (height >= min_height_m) & (height <= max_height_m)]


def cluster_objects(points_W, table_top_z_m: float = TABLE_HEIGHT_M, eps_m: float | None = None,
                    min_points: int = 3, min_height_m: float = 0.01,
                    camera_xy=None, merge_m: float = 0.045) -> list[ObjectEstimate]:
    """The objects in the points, one per DBSCAN cluster, sorted by their centres' x then y.

    Points less than min_height_m above table_top_z_m (the table top) are dropped first.
    eps_m: DBSCAN's neighbourhood radius; None picks 3 x the median spacing of the points to
    their nearest neighbour, within [0.01, 0.06] m (objects on the easy table stand 0.15 m or
    more apart). min_points: DBSCAN's core size (the point itself included); smaller clusters are
    noise. camera_xy: where the camera stood, world x, y, for one view (see the module).
    merge_m: clusters whose estimated centres (x, y) are closer than this are one object
    (two upright objects 0.05 m wide cannot stand closer): views from several poses, each a
    few mm off, can split one object's faces into two clusters (seen in 1.ii missions: a
    ghost 24-28 mm from the box it belonged to). Set 0 to keep every cluster (the packed
    table).
    """
    points = finite_points(points_W)
    points = points[points[:, 2] >= table_top_z_m + min_height_m]
    if len(points) < min_points:
        return []
    if eps_m is None:
        eps_m = auto_eps_m(points)
    labels = DBSCAN(eps=eps_m, min_samples=min_points).fit_predict(points)
    while True:  # merge until no two estimates stand closer than merge_m
        ids = np.unique(labels[labels >= 0])
        objects = [estimate_object(points[labels == k], table_top_z_m, camera_xy) for k in ids]
        merged = _merge_close(np.array([o.center_xyz[:2] for o in objects]).reshape(-1, 2), merge_m)
        if merged.max(initial=-1) + 1 == len(ids):
            break
        labels = np.where(labels >= 0, merged[np.searchsorted(ids, labels)], -1)
    return sorted(objects, key=lambda o: (round(o.center_xyz[0], 3), round(o.center_xyz[1], 3)))


def _merge_close(centres_xy: np.ndarray, merge_m: float) -> np.ndarray:
    """A group number per centre: centres closer than merge_m (transitively) share one."""
    if merge_m <= 0 or len(centres_xy) < 2:
        return np.arange(len(centres_xy))
    close = np.linalg.norm(centres_xy[:, None] - centres_xy[None], axis=2) < merge_m
    return connected_components(close, directed=False)[1]


def auto_eps_m(points: np.ndarray, factor: float = 3.0, low_m: float = 0.01,
               high_m: float = 0.06) -> float:
    """factor x the median distance from each point to its nearest neighbour, within [low, high]."""
    if len(points) < 2:
        return low_m
    distance, _ = cKDTree(points).query(points, k=2)
    return float(np.clip(factor * np.median(distance[:, 1]), low_m, high_m))


def estimate_object(points: np.ndarray, table_top_z_m: float = TABLE_HEIGHT_M, camera_xy=None,
                    side_m: float = OBJECT_SIDE_M) -> ObjectEstimate:
    """Shape, size and pose of one object from its points (k, 3); see the module."""
    z = points[:, 2]
    top_z = float(np.median(z[z >= z.max() - TOP_BAND_M]))
    height = max(top_z - table_top_z_m, 0.0)
    xy = points[:, :2]
    center_xy, (along, across), angle, fill = min_area_rectangle(xy)
    # Sides seen short of the known base side: lengthened to it (see the module).
    axes = rotate(np.eye(2), angle)  # the rectangle's sides' directions, as rows
    sides = [along, across]
    for i in range(2):
        if sides[i] < side_m:
            shift = (side_m - sides[i]) / 2
            if camera_xy is not None:
                toward = float(np.dot(np.asarray(camera_xy, float) - center_xy, axes[i]))
                center_xy = center_xy - math.copysign(shift, toward) * axes[i]
            sides[i] = side_m
    along, across = sides
    shape = "box" if fill >= BOX_MIN_FILL else "cylinder"
    center = np.array([center_xy[0], center_xy[1], table_top_z_m + height / 2])
    if shape == "cylinder":
        diameter = (along + across) / 2
        return ObjectEstimate(center, height, (diameter, diameter), shape, 0.0, len(points),
                              kind="cylinder", rotation=np.eye(3))
    # angle is in [0, pi/2): past pi/4 the face normal in [-pi/4, pi/4) is the other side's.
    yaw = angle if angle < math.pi / 4 else angle - math.pi / 2
    footprint = (along, across) if angle < math.pi / 4 else (across, along)
    lying = max(footprint) > height + LYING_MARGIN_M
    # The box's axes: upright, z up and x along yaw; lying, its length (z) along the
    # footprint's long side and its x down.
    rotation = _yaw_matrix(yaw)
    if lying:
        long_yaw = yaw if footprint[0] >= footprint[1] else yaw + math.pi / 2
        rotation = _yaw_matrix(long_yaw) @ _QUARTER_TURN_Y
    return ObjectEstimate(center, height, footprint, shape, yaw, len(points), lying,
                          kind="lying_box" if lying else "upright_box", rotation=rotation)


# A quarter turn about y: z to x, x to -z.
_QUARTER_TURN_Y = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def _yaw_matrix(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def min_area_rectangle(xy: np.ndarray):
    """The smallest rectangle enclosing points (k, 2): (centre (2,), (side along angle, side
    across), angle rad of its first side, fill = hull area / rectangle area).

    Rotating calipers: one side of the smallest rectangle lies along an edge of the convex hull,
    so each hull edge's direction is tried. Points on a line (or fewer than 3) give a zero side
    and fill 0.
    """
    xy = np.asarray(xy, float)
    try:
        hull = ConvexHull(xy)
        vertices, area = xy[hull.vertices], hull.volume  # a 2-D hull's volume is its area
    except (QhullError, ValueError):
        vertices, area = xy, 0.0
    if len(vertices) < 2:
        return vertices.mean(axis=0), (0.0, 0.0), 0.0, 0.0
    edges = np.roll(vertices, -1, axis=0) - vertices
    angles = np.unique(np.arctan2(edges[:, 1], edges[:, 0]) % (math.pi / 2))
    # The hull in the frame of each candidate direction: u along it, v across.
    local = rotate(vertices[None], -angles[:, None])
    u, v = local[..., 0], local[..., 1]
    extent_u = u.max(axis=1) - u.min(axis=1)
    extent_v = v.max(axis=1) - v.min(axis=1)
    best = int(np.argmin(extent_u * extent_v))
    angle = float(angles[best])
    mid_u = (u[best].max() + u[best].min()) / 2
    mid_v = (v[best].max() + v[best].min()) / 2
    center = rotate(np.array([mid_u, mid_v]), angle)
    rect_area = extent_u[best] * extent_v[best]
    fill = float(area / rect_area) if rect_area > 0 else 0.0
    return center, (float(extent_u[best]), float(extent_v[best])), angle, fill


# classify_table's rule: fewer points than this above the top is an empty table ...
EMPTY_MAX_POINTS = 10
# ... else the table is "packed" if 90 % of its points lie within this of their median x, y
# (the hard table's five objects stand within 0.14 m of one point, so their points within about
# 0.12 m of the median; the easy table's stand 0.2-0.5 m apart near the rim, spreading theirs
# over 0.2 m and more), "spread" otherwise.
PACKED_MAX_SPREAD_M = 0.15


def classify_table(points_on_table_W, table_xy, top_z_m: float = TABLE_HEIGHT_M,
                   min_height_m: float = 0.01) -> str:
    """"empty", "spread" (objects apart, near the rim: the easy table) or "packed" (the hard
    table), from the points on one table (see EMPTY_MAX_POINTS and PACKED_MAX_SPREAD_M).

    Points less than min_height_m above the top (the top's own, with noise) are not counted.
    table_xy is where the table stands; the rule needs only the points' spread, so it serves
    to check that the points are on that table (their median within its 0.4 m radius + 0.1 m).
    """
    points = finite_points(points_on_table_W)
    points = points[points[:, 2] >= top_z_m + min_height_m]
    if len(points) < EMPTY_MAX_POINTS:
        return "empty"
    median = np.median(points[:, :2], axis=0)
    if np.hypot(*(median - np.asarray(table_xy, float))) > 0.5:
        raise ValueError(f"classify_table: the points' median {median.round(2).tolist()} is not on the "
                         f"table at {list(table_xy)} (expected within 0.5 m of its centre)")
    spread = float(np.percentile(np.hypot(*(points[:, :2] - median).T), 90))
    return "packed" if spread <= PACKED_MAX_SPREAD_M else "spread"
