"""Objects on a table from coloured depth points, touching ones included: segments by colour
and by contact, then each segment's full pose fitted with the known sizes (box_fit.py).

Input: world-frame points (N, 3), m, and their colours (N, 3) in [0, 1] (registration.py gives
each capture's), from one or several views merged; rows with a NaN point are ignored, a NaN
colour is a colour not known. The course's assumptions, and nothing else: each object is one
colour (which colours is not known: they are found in the points), boxes and upright cylinders
of the course's sizes rest on a table top of known height.

The steps:
1. the points above the table top (min_height_m);
2. the colours: each point's chromaticity (r, g, b) / (r + g + b), which the shading of a face
   (its brightness) leaves alone; the palette is the dense clusters of chromaticities (DBSCAN
   over the points' chromaticities, weighted by count), so touching objects of different colours
   fall apart; points too dark for a reliable chromaticity (value below DARK_VALUE) and colours
   in no cluster are unlabelled;
3. contact: neighbouring points (closer than eps_m) of one colour join; objects of one colour
   that do not touch stay apart; an unlabelled point joins the segment of its nearest labelled
   neighbour (alone, unlabelled points make segments of their own);
4. geometry, for touching objects of one colour: a segment whose box fit leaves many points far
   off its surface (more than SPLIT_OUTLIER_FRACTION beyond SPLIT_DISTANCE_M) is split in two
   along the height step between its parts (k-means on the points' position and the height
   of the column of points each stands in), and the split kept when both halves fit better;
5. each segment is fitted as a box and as an upright cylinder (box_fit); the better fit names
   the shape; a box is upright (its length within TILT_TOLERANCE_DEG of the vertical), lying
   (within it of the horizontal) or tilted; upright and lying ones are set flat;
6. a segment lying mostly inside a larger estimate's box is a part of that object (a shaded
   side whose colour fell out of its own) and dropped; of two estimates nearer each other than
   two objects can stand (MIN_APART_M), one object seen twice, the one from fewer points is
   dropped (`one_per_place`).

A table is modelled again after a pick that may have moved the neighbours (mission/packed.py):
`match_objects` pairs the new model's objects with the old one's.
"""

import dataclasses as dc
import math

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from sklearn.cluster import DBSCAN, KMeans

from youbot_drake.autonomy.perception.box_fit import (
    BoxFit,
    box_signed_distance,
    canonical_rotation,
    fit_box,
    fit_upright_cylinder,
)
from youbot_drake.autonomy.perception.objects import ObjectEstimate, auto_eps_m
from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M

# The neighbourhood radius's range (m): a face seen at a slant from a shot 1 m away has its
# points up to about 15 mm apart (the merged shots' median spacing is finer), and objects of
# one colour stand 3 cm or more apart (touching ones are told apart by colour or geometry).
EPS_RANGE_M = (0.016, 0.025)
# Below this value (the largest of r, g, b) a colour's chromaticity is too coarse to trust.
DARK_VALUE = 0.12
# A box whose length is within this of the vertical is upright, of the horizontal lying (deg).
TILT_TOLERANCE_DEG = 15.0
# A box whose length is within this of its base side is a near cube (m): see box_estimate.
NEAR_CUBE_MARGIN_M = 0.015
# A cylinder is chosen when its fit's rms is below this fraction of the box fit's (its fit has three
# unknowns to the box's seven: a tie goes to it; boxes were measured at 2x and more).
CYLINDER_RMS_RATIO = 1.0


@dc.dataclass(frozen=True)
class SegmentationSettings:
    # Points less than this above the table top are the top's own (m).
    min_height_m: float = 0.01
    # Neighbours closer than this touch (m); None: 2.5 x the median spacing, within EPS_RANGE_M.
    eps_m: float | None = None
    # A segment needs this many points; fewer are noise.
    min_points: int = 8
    # Chromaticities within this of each other are one colour (DBSCAN's radius).
    color_eps: float = 0.02
    # A colour needs this share of the points (and at least min_points) to be one.
    min_color_fraction: float = 0.005
    # Step 4 (see the module): a fit's point is "off" beyond this (m) ...
    split_distance_m: float = 0.006
    # ... and a segment with more than this share of its points off is tried split.
    split_outlier_fraction: float = 0.15


def chromaticity(colors: np.ndarray) -> np.ndarray:
    """(N, 2): r and g over r + g + b (b follows); NaN where the colour is NaN or black."""
    total = colors.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = colors[:, :2] / total
    c[~(total[:, 0] > 0)] = np.nan
    return c


def color_labels(colors: np.ndarray, settings: SegmentationSettings = SegmentationSettings()) -> np.ndarray:
    """A colour label per point (N,), -1 for unlabelled; see the module (step 2)."""
    labels = np.full(len(colors), -1)
    chroma = chromaticity(colors)
    value = np.nanmax(np.where(np.isfinite(colors), colors, np.nan), axis=1, initial=-1.0)
    usable = np.isfinite(chroma).all(axis=1) & (value >= DARK_VALUE)
    if not usable.any():
        return labels
    # Rendered faces repeat colours: cluster the distinct ones, weighted by their counts.
    keys = np.round(chroma[usable] / (settings.color_eps / 4)).astype(np.int64)
    unique, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    centres = unique * (settings.color_eps / 4)
    min_samples = max(settings.min_points, int(settings.min_color_fraction * usable.sum()))
    unique_labels = DBSCAN(eps=settings.color_eps, min_samples=min_samples).fit_predict(
        centres, sample_weight=counts)
    labels[usable] = unique_labels[inverse.ravel()]
    return labels


def segment_points(points: np.ndarray, colors: np.ndarray,
                   settings: SegmentationSettings = SegmentationSettings()) -> tuple[np.ndarray, np.ndarray]:
    """(segment label per point (N,), -1 for noise; colour label per point, -1 unlabelled) of
    points above a table: steps 2 and 3 of the module (the geometric steps are `segment_objects`')."""
    n = len(points)
    colour = color_labels(colors, settings)
    if n == 0:
        return np.zeros(0, int), colour
    eps = settings.eps_m
    if eps is None:
        eps = float(np.clip(auto_eps_m(points, 2.5), *EPS_RANGE_M))
    tree = cKDTree(points)
    pairs = tree.query_pairs(eps, output_type="ndarray")
    labelled = colour >= 0
    same = (colour[pairs[:, 0]] == colour[pairs[:, 1]]) & labelled[pairs[:, 0]]
    both_unlabelled = ~labelled[pairs[:, 0]] & ~labelled[pairs[:, 1]]
    keep = pairs[same | both_unlabelled]
    graph = coo_matrix((np.ones(len(keep)), (keep[:, 0], keep[:, 1])), shape=(n, n))
    _, segment = connected_components(graph, directed=False)
    # An unlabelled point with a labelled neighbour joins the nearest one's segment.
    if labelled.any() and (~labelled).any():
        distance, nearest = cKDTree(points[labelled]).query(points[~labelled], distance_upper_bound=eps)
        found = np.isfinite(distance)
        moved = np.flatnonzero(~labelled)[found]
        segment[moved] = segment[np.flatnonzero(labelled)[nearest[found]]]
    # Small segments are noise; the rest numbered 0, 1, ...
    ids, inverse, counts = np.unique(segment, return_inverse=True, return_counts=True)
    big = counts >= settings.min_points
    renumber = np.full(len(ids), -1)
    renumber[big] = np.arange(big.sum())
    return renumber[inverse.ravel()], colour


class _Segment:
    """One segment's points (indices into the table's points), its colour label and its fits."""

    def __init__(self, index, points, views, colour, table_top_z_m, settings):
        self.index = index
        p = points[index]
        v = None if views is None else views[index]
        labels = colour[index]
        labels = labels[labels >= 0]
        self.colour = int(np.bincount(labels).argmax()) if len(labels) else -1
        self.box = fit_box(p, table_top_z_m, v)
        self.cylinder = fit_upright_cylinder(p, table_top_z_m, v)
        self.is_cylinder = self.cylinder.rms_m < CYLINDER_RMS_RATIO * self.box.rms_m
        self.rms_m = self.cylinder.rms_m if self.is_cylinder else self.box.rms_m
        if self.is_cylinder:
            c = self.cylinder
            off = np.abs(np.hypot(*(p[:, :2] - c.center[:2]).T) - c.diameter_m / 2) > settings.split_distance_m
            off &= p[:, 2] < table_top_z_m + c.height_m - settings.split_distance_m
        else:
            local = (p - self.box.center) @ self.box.rotation
            off = np.abs(box_signed_distance(local, np.asarray(self.box.size_m) / 2)) > settings.split_distance_m
        self.off_fraction = float(off.mean())
        self.centroid = p.mean(axis=0)


def segment_objects(points_W, colors, table_top_z_m: float = TABLE_HEIGHT_M, views_W=None,
                    settings: SegmentationSettings = SegmentationSettings()) -> list[ObjectEstimate]:
    """The objects in coloured points (see the module), sorted by their centres' x then y.
    points_W (N, 3) m, world; colors (N, 3) in [0, 1], NaN where not known; views_W: where the
    camera stood when it saw each point, (N, 3) or one (3,) for all, m, world (None: not known;
    the fits are surer with it, box_fit.py)."""
    points = np.asarray(points_W, float).reshape(-1, 3)
    colors = np.asarray(colors, float).reshape(-1, 3)
    if len(points) != len(colors):
        raise ValueError(f"segment_objects: {len(points)} points but {len(colors)} colours (expected one per point)")
    views = None
    if views_W is not None:
        views = np.array(np.broadcast_to(np.asarray(views_W, float), points.shape))
    keep = np.isfinite(points).all(axis=1) & (points[:, 2] >= table_top_z_m + settings.min_height_m)
    points, colors = points[keep], colors[keep]
    views = None if views is None else views[keep]
    labels, colour = segment_points(points, colors, settings)

    def make(index):
        return _Segment(index, points, views, colour, table_top_z_m, settings)

    segments = [make(np.flatnonzero(labels == k)) for k in range(labels.max(initial=-1) + 1)]
    segments = _merge_parts(segments, make, settings)
    parts = [part for segment in segments for part in _split_if_two(segment, points, make, settings)]
    objects = [_estimate(part, colors, table_top_z_m) for part in parts]
    objects = one_per_place(_without_parts_of_others(objects, [points[part.index] for part in parts]))
    return sorted(objects, key=lambda o: (round(o.center_xyz[0], 3), round(o.center_xyz[1], 3)))


# A segment most of whose points (this share) lie inside another, larger, estimate's box grown
# by PART_MARGIN_M is a part of that object whose colour fell out of its own (corner_table: 8
# points of the yellow cylinder's shaded side, chromaticity (0.13, 0.13, 0.06) against its lit
# side's, made a "tilted box" inside the cylinder's box, which blocked every object left).
PART_SHARE = 0.8
PART_MARGIN_M = 0.005


def _without_parts_of_others(estimates, points_of) -> list:
    """The estimates but those from fewer points than another whose points lie mostly inside
    that other's box (PART_SHARE, PART_MARGIN_M); `points_of[k]`: estimate k's points (M, 3)."""
    keep = list(range(len(estimates)))
    for k in sorted(keep, key=lambda k: estimates[k].num_points):
        for j in keep:
            o = estimates[j]
            if j == k or o.num_points <= estimates[k].num_points or o.rotation is None or o.size_m is None:
                continue
            p_O = (points_of[k] - o.center_xyz) @ np.asarray(o.rotation)
            inside = box_signed_distance(p_O, np.asarray(o.size_m) / 2) <= PART_MARGIN_M
            if inside.mean() >= PART_SHARE:
                keep.remove(k)
                break
    return [estimates[k] for k in keep]


# No two of the course's objects stand with their centres closer than this (m, horizontally):
# their narrowest side is 0.05 m, so touching ones are 0.05 m apart or more; 2 cm is left for
# the fits' error. Closer estimates are one object seen twice: house_2022's tilted box as two
# tilted boxes 20 mm apart (beacons, seed 0: views a few mm out of register), house_diagonal's
# yellow cylinder as a cylinder and a tilted box 17 mm apart (gps, after a pick that pushed it).
MIN_APART_M = 0.03


def one_per_place(estimates, min_apart_m: float = MIN_APART_M) -> list[ObjectEstimate]:
    """The estimates without those seen twice: of two whose centres are closer than
    `min_apart_m` horizontally, the one made from more points is kept (the order given kept)."""
    keep = list(estimates)
    for o in sorted(estimates, key=lambda e: e.num_points):
        if any(other is not o and float(np.hypot(*(np.asarray(o.center_xyz[:2]) - other.center_xyz[:2])))
               < min_apart_m for other in keep):
            keep = [e for e in keep if e is not o]
    return keep


# Two segments of one colour are tried as one object when their centroids are closer than this
# (m): the longest box, 0.14 m, seen at both ends with its middle hidden.
MERGE_REACH_M = 0.16
# ... and made one when one object's fit leaves its points this much further off than the worse
# of theirs, or less (m; views a few mm out of register fit less well together).
MERGE_RMS_M = 0.002


def _merge_parts(segments, make, settings):
    """Segments of one colour that one object explains as well as each explains itself (an
    object whose middle a neighbour hides from every view) made one."""
    merged = True
    while merged:
        merged = False
        for i, a in enumerate(segments):
            for j in range(i + 1, len(segments)):
                b = segments[j]
                if a.colour < 0 or a.colour != b.colour or np.linalg.norm(a.centroid - b.centroid) > MERGE_REACH_M:
                    continue
                union = make(np.concatenate([a.index, b.index]))
                if union.off_fraction <= settings.split_outlier_fraction and \
                        union.rms_m <= max(a.rms_m, b.rms_m) + MERGE_RMS_M:
                    segments = [s for k, s in enumerate(segments) if k not in (i, j)] + [union]
                    merged = True
                    break
            if merged:
                break
    return segments


# The radius of a point's column (m), about a pixel's spacing or two on the objects.
SPLIT_COLUMN_M = 0.012


def _split_if_two(segment, points, make, settings):
    """[segment], or its two halves when its fit leaves too many points off and two fit
    better (step 4 of the module)."""
    if len(segment.index) < 2 * settings.min_points or segment.off_fraction <= settings.split_outlier_fraction:
        return [segment]
    p = points[segment.index]
    # Height steps weigh most: touching objects of one colour differ in the height of the
    # column each point stands in (the highest point within SPLIT_COLUMN_M of it in x, y).
    neighbours = cKDTree(p[:, :2]).query_ball_point(p[:, :2], SPLIT_COLUMN_M)
    column_top = np.array([p[n, 2].max() for n in neighbours])
    features = np.column_stack([p[:, :2], 3.0 * column_top])
    halves = KMeans(n_clusters=2, n_init=4, random_state=0).fit_predict(features)
    if min(np.bincount(halves, minlength=2)) < settings.min_points:
        return [segment]
    parts = [make(segment.index[halves == h]) for h in (0, 1)]
    if all(part.rms_m < 0.7 * segment.rms_m for part in parts):
        return parts
    return [segment]


def _estimate(segment: _Segment, colors, table_top_z_m) -> ObjectEstimate:
    """One segment's ObjectEstimate from the better of its box and upright cylinder fits."""
    c = colors[segment.index]
    color = tuple(float(v) for v in np.nanmedian(c, axis=0)) if np.isfinite(c).any() else None
    n = len(segment.index)
    if segment.is_cylinder:
        fit = segment.cylinder
        return ObjectEstimate(fit.center.copy(), fit.height_m, (fit.diameter_m, fit.diameter_m), "cylinder", 0.0,
                              n, lying=False, kind="cylinder", rotation=np.eye(3), color_rgb=color,
                              fit_rms_m=fit.rms_m, size_m=(fit.diameter_m, fit.diameter_m, fit.height_m))
    return box_estimate(segment.box, table_top_z_m, n, color)


def box_estimate(fit: BoxFit, table_top_z_m: float, num_points: int, color=None) -> ObjectEstimate:
    """An ObjectEstimate of a fitted box: yaw of its most horizontal face normal, its footprint
    along and across that yaw, its top above the table top, and its kind. A near cube (length
    within NEAR_CUBE_MARGIN_M of the side) standing higher than halfway between the side and
    the length has its vertical axis taken as the length. An upright or lying box is set flat
    (its rotation a yaw, or a yaw and a quarter turn about the horizontal)."""
    R = fit.rotation
    height = float(fit.corners()[:, 2].max() - table_top_z_m)
    side, length = fit.size_m[0], fit.size_m[2]
    vertical = int(np.argmax(np.abs(R[2])))
    if length - side < NEAR_CUBE_MARGIN_M and vertical != 2 and height > side + (length - side) / 2:
        # A near cube's faces do not tell which side is the long one; its height does: the
        # vertical axis is the length (the columns turned so, still a right-handed frame).
        order = [(vertical + 1) % 3, (vertical + 2) % 3, vertical]
        R = R[:, order]
        fit = BoxFit(fit.center, R, fit.size_m, fit.rms_m)
    length_axis_z = abs(R[2, 2])
    tilt_deg = math.degrees(math.acos(min(1.0, length_axis_z)))
    if tilt_deg <= TILT_TOLERANCE_DEG:
        kind = "upright_box"
    elif tilt_deg >= 90.0 - TILT_TOLERANCE_DEG:
        kind = "lying_box"
    else:
        kind = "tilted_box"
    # The most horizontal of the box's axes is a horizontal face normal (nearly, when tilted).
    horizontal = R[:, int(np.argmin(np.abs(R[2])))]
    yaw = (math.atan2(horizontal[1], horizontal[0]) + math.pi / 4) % (math.pi / 2) - math.pi / 4
    # Upright and lying boxes rest on a face: their few degrees of tilt are the fit's error
    # (views out of register tilted near cubes by up to 9 deg), so they are set flat.
    if kind == "upright_box":
        R = Rotation.from_euler("z", math.atan2(horizontal[1], horizontal[0])).as_matrix()
    elif kind == "lying_box":
        R = Rotation.from_euler("ZY", (math.atan2(R[1, 2], R[0, 2]), math.pi / 2)).as_matrix()
    if kind != "tilted_box":
        R = canonical_rotation(R)
        fit = BoxFit(fit.center, R, fit.size_m, fit.rms_m)
        height = float(fit.corners()[:, 2].max() - table_top_z_m)
    corners = fit.corners()[:, :2] - fit.center[:2]
    along = corners @ np.array([math.cos(yaw), math.sin(yaw)])
    across = corners @ np.array([-math.sin(yaw), math.cos(yaw)])
    footprint = (float(np.ptp(along)), float(np.ptp(across)))
    return ObjectEstimate(fit.center.copy(), height, footprint, "box", float(yaw), num_points,
                          lying=kind == "lying_box", kind=kind, rotation=R.copy(), color_rgb=color,
                          fit_rms_m=fit.rms_m, size_m=tuple(float(v) for v in fit.size_m))


# match_objects: an object is the same when its centre moved less than this (m) ...
MATCH_DISTANCE_M = 0.06
# ... and its colour's chromaticity (when both are known) by less than this.
MATCH_CHROMA = 0.05


def match_objects(previous, current, max_distance_m: float = MATCH_DISTANCE_M) -> list[tuple[int, int]]:
    """Which of `current` (ObjectEstimates of a new model of a table, after a pick: neighbours
    may have been nudged) is which of `previous`: (i, j) pairs, previous[i] is current[j], one
    to one, the pairing with the least total centre distance among those within max_distance_m
    whose colours agree (an estimate without a colour agrees with any). None entries of
    previous (objects already taken) are skipped. Unpaired ones are gone, or new."""
    rows = [i for i, o in enumerate(previous) if o is not None]
    if not rows or not current:
        return []
    big = 1e6
    cost = np.full((len(rows), len(current)), big)
    for a, i in enumerate(rows):
        for j, new in enumerate(current):
            old = previous[i]
            distance = float(np.linalg.norm(np.asarray(old.center_xyz) - np.asarray(new.center_xyz)))
            if distance > max_distance_m or old.shape != new.shape:
                continue
            if old.color_rgb is not None and new.color_rgb is not None:
                chroma = chromaticity(np.array([old.color_rgb, new.color_rgb]))
                if np.abs(chroma[0] - chroma[1]).max() > MATCH_CHROMA:
                    continue
            cost[a, j] = distance
    pairs = linear_sum_assignment(cost)
    return [(rows[a], int(j)) for a, j in zip(*pairs) if cost[a, j] < big]
