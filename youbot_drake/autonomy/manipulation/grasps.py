"""Which grasps an object offers and which of them its neighbours leave free: the grasp options
of an upright, lying or tilted box or an upright cylinder, the 2-D test that a neighbour stands
in the fingers' or the palm's way, and the pick order of a packed table (the most accessible
object first).

Everything is world frame, m and rad, from what the robot estimated: each object's box
(`ObstacleBox`: centre, rotation, half sizes; an upright cylinder as its bounding box) and its
shape. A grasp option is what `pick_and_place.plan_pick` needs besides the base pose: the kind
("side" or "top", GRASP_KINDS), the approach's yaw, the point the tip closes on and the width
across the fingers. The fingers always close horizontally, across the approach (a 5-joint arm
holds them so at J4 = 0), so an object offers a grasp across each of its horizontal dimensions
that fits the gripper, approached along the two horizontal directions at right angles to it:
- an upright box: across either side of its base, four approaches;
- a lying box (its long axis horizontal): across its width (the two vertical long faces),
  approached along the long axis; and across its length (the two square end faces, its short
  faces) where the length fits between the open pads (0.06 m: yes; 0.14 m: no), approached
  across the long axis;
- a tilted box (turned about a horizontal axis): across the two faces that stay vertical,
  those whose normal is the tilt axis (0.05 m apart for the course's box), approached at right
  angles to that axis; its other faces slope and would squeeze it out of the fingers;
- an upright cylinder: across its diameter from any direction (every 30 deg here), the tip on
  its centre or stopped 10 mm short of it.
Where the base can stand for an option (`stance`): side-on beside the table at the kind's reach
(base_placement.base_pose_beside), else with its rear to the table, the arm reaching back
(base_placement.base_pose_reaching_back, the side grasp only): house_2022's long lying box,
0.2 m inside its table's rim and taken along its length near its end, is reached only so.
Why these and the test below are plain geometry and not the arm's IK: the order is decided for
a whole table at once, before the base has gone anywhere; the plan of the chosen grasp then
checks the arm itself against the obstacles (plan_pick with obstacles_W).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.math import RotationMatrix

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.base_placement import base_pose_beside, base_pose_reaching_back
from youbot_drake.autonomy.manipulation.kinematics import ObstacleBox
from youbot_drake.autonomy.manipulation.pick_and_place import GRASP_KINDS, tip_height_for

KINDS = ("upright_box", "lying_box", "tilted_box", "cylinder")
# A box axis within this of the vertical is vertical, within this of the horizontal horizontal.
AXIS_TOLERANCE_RAD = math.radians(10.0)
# The gripper's build as the blocking test sees it (models/youbot/youbot.sdf): the pads are
# 0.012 m thick across the fingers, 0.045 m along the approach, 0.025 m across both; the palm
# is 0.10 m across the fingers, 0.05 m thick, 0.041-0.081 m behind the tip.
PAD_THICKNESS_M = 0.012
PAD_HALF_LENGTH_M = 0.0225
PAD_HALF_WIDTH_M = 0.0125
PALM_NEAR_M, PALM_FAR_M = 0.041, 0.081
PALM_HALF_WIDTH_M, PALM_HALF_THICKNESS_M = 0.05, 0.025
# Width left between the open pads and the object's estimate on each side at the least (m): a
# 0.06 m box leaves 5 mm in the 0.07 m opening. The estimate of a box's length from views out of
# register by a few mm runs long: house_diagonal, beacons, seed 0 fitted table 2's 0.06 m lying
# box at 0.0644 m, and at 4 mm its one free grasp, across its length, was refused (the mission
# gave up the table's five objects: the others were blocked by it).
FIT_MARGIN_M = 0.0025
# Cylinders are offered approaches this far apart (rad), each with the tip closing on the
# centre and stopped this far short of it (m): the pads (0.045 m along the approach) still
# close across the widest chord, and stay clear of a neighbour just beyond (house_2022's
# yellow cylinder, pushed against the long lying box by the pads of the tilted box's grasp).
CYLINDER_STEP_RAD = math.radians(30.0)
CYLINDER_STOP_SHORT_M = (0.0, 0.01)


@dc.dataclass(frozen=True)
class GraspOption:
    """One way to take an object: `kind` (a GRASP_KINDS key), the approach's world yaw (rad),
    the point the tip closes on (`target_W`: x, y and the object's centre height; plan_pick
    raises it over the table if need be) and the width across the fingers (m)."""

    kind: str
    approach_yaw_rad: float
    target_W: tuple
    width_m: float


@dc.dataclass(frozen=True)
class Accessibility:
    """An object's grasp options on its table: all of them, the ones neither blocked nor asking
    the base to stand inside the table with its side to it (`free`), and the neighbours
    (indices into the list given) standing in the way of at least one option the base could
    stand for side-on."""

    index: int
    options: tuple
    free: tuple
    blocking: frozenset
    # Options only upright cylinders stand in the way of, which the pads push aside
    # (`pushed_aside`): (option, frozenset of the pushed neighbours' indices) pairs.
    pushing: tuple = ()
    # Options nothing stands in the way of for which the base can only stand reaching back
    # (`stance` "back"): tried after the free and the pushing ones.
    reaching_back: tuple = ()


def object_kind(box: ObstacleBox, shape: str) -> str:
    """"cylinder" (upright), or for a box "upright_box" (its longest axis vertical, or a cube's
    any), "lying_box" (its longest axis horizontal, another vertical) or "tilted_box" (no axis
    vertical). Raises ValueError for another shape."""
    if shape == "cylinder":
        return "cylinder"
    if shape != "box":
        raise ValueError(f"object_kind: shape: expected 'box' or 'cylinder', got {shape!r}")
    R = box.pose().rotation().matrix()
    up = np.abs(R[2])  # each box axis' vertical component
    vertical = np.flatnonzero(up > math.cos(AXIS_TOLERANCE_RAD))
    if vertical.size == 0:
        return "tilted_box"
    sizes = np.array(box.half_sizes_m)
    return "upright_box" if sizes[vertical[0]] >= sizes.max() - 1e-6 else "lying_box"


def box_of(center_W, sizes_m, kind: str, yaw_rad: float = 0.0, tilt_rad: float = 0.0) -> ObstacleBox:
    """An object's box from an estimate that gives its kind and yaw rather than a rotation:
    `sizes_m` along the box's own x, y, z (z its long side; for a cylinder diameter, diameter,
    height), `yaw_rad` the world yaw of its x axis (an upright box or a tilted one) or of its
    long axis (a lying box), `tilt_rad` how far a tilted box is turned about its x axis (which
    stays horizontal). Raises ValueError for an unknown kind."""
    if kind not in KINDS:
        raise ValueError(f"box_of: kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    Rz = RotationMatrix.MakeZRotation(yaw_rad)
    if kind == "lying_box":
        R = Rz @ RotationMatrix.MakeYRotation(math.pi / 2)  # the long side (z) along the yaw
    elif kind == "tilted_box":
        R = Rz @ RotationMatrix.MakeXRotation(tilt_rad)
    else:
        R = Rz
    return ObstacleBox.of(center_W, R, np.asarray(sizes_m, dtype=float) / 2)


def _horizontal_axes(box: ObstacleBox):
    """(unit horizontal direction, full size along it) of each box axis that is horizontal."""
    R = box.pose().rotation().matrix()
    return [(R[:2, k] / np.linalg.norm(R[:2, k]), 2 * box.half_sizes_m[k])
            for k in range(3) if abs(R[2, k]) < math.sin(AXIS_TOLERANCE_RAD)]


def _extent_along(box: ObstacleBox, direction_xy) -> float:
    """The box's half extent along a horizontal unit direction (m)."""
    R = box.pose().rotation().matrix()
    d = np.array([direction_xy[0], direction_xy[1], 0.0])
    return float(np.sum(np.abs(R.T @ d) * np.array(box.half_sizes_m)))


def _palm_reach_m(pitch_rad: float) -> tuple[float, float]:
    """How far behind the tip (horizontally) the palm's front edge is, and how high above the tip
    its lowest edge is (m), with the approach pitched down `pitch_rad`."""
    return (PALM_NEAR_M * math.cos(pitch_rad) - PALM_HALF_THICKNESS_M * math.sin(pitch_rad),
            PALM_NEAR_M * math.sin(pitch_rad) - PALM_HALF_THICKNESS_M * math.cos(pitch_rad))


def _top_z(box: ObstacleBox) -> float:
    """The box's highest point (world z, m)."""
    return box.center[2] + float(np.abs(box.pose().rotation().matrix()[2]) @ np.array(box.half_sizes_m))


def _tip_height(box: ObstacleBox, table_top_z: float, kind: str) -> float:
    return tip_height_for(box.center[2], table_top_z, GRASP_KINDS[kind][0])


def grasp_options(box: ObstacleBox, shape: str, table_top_z: float, kinds=("side", "top")) -> list[GraspOption]:
    """The object's grasp options (module docstring), each with every kind in `kinds` (the
    preferred first). Where the palm would come down on the object (it reaches higher than
    the palm's lowest edge at the grasp), the tip stops short of the centre with the palm 5 mm
    outside the object's near side; if the pads would then hold less than half their length
    of it, that option is left out."""
    center = np.array(box.center)
    top_z = _top_z(box)
    if shape == "cylinder":
        yaws = np.arange(0.0, 2 * math.pi, CYLINDER_STEP_RAD)
        return [GraspOption(k, float(a), (*(center[:2] - short * np.array([math.cos(a), math.sin(a)])), center[2]),
                            2 * box.half_sizes_m[0]) for short in CYLINDER_STOP_SHORT_M for a in yaws for k in kinds]
    options = []
    for axis, size in _horizontal_axes(box):
        if size > ym.GRIPPER_OPEN_M - 2 * FIT_MARGIN_M:
            continue
        across = math.atan2(axis[1], axis[0]) + math.pi / 2
        for a in (across, across + math.pi):
            bearing = np.array([math.cos(a), math.sin(a)])
            for kind in kinds:
                pitch = GRASP_KINDS[kind][0].pitch_down_rad
                palm_back, palm_up = _palm_reach_m(pitch)
                shift, extent = 0.0, _extent_along(box, bearing)
                if _tip_height(box, table_top_z, kind) + palm_up < top_z + 0.003:
                    shift = max(0.0, extent + 0.005 - palm_back)
                if extent - shift < PAD_HALF_LENGTH_M * math.cos(pitch):
                    continue
                target = (*(center[:2] - shift * bearing), center[2])
                options.append(GraspOption(kind, float(math.remainder(a, 2 * math.pi)), target, float(size)))
    return options


# ---------------------------------------------------------------- the 2-D blocking test


def _rectangle(center_xy, axis_xy, half_along: float, half_across: float) -> np.ndarray:
    """The corners (4 x 2) of a rectangle with one side along the unit `axis_xy`."""
    u = np.asarray(axis_xy, dtype=float)
    v = np.array([-u[1], u[0]])
    c = np.asarray(center_xy, dtype=float)
    return np.array([c + sa * half_along * u + sb * half_across * v for sa, sb in ((1, 1), (-1, 1), (-1, -1), (1, -1))])


def footprint(box: ObstacleBox, margin_m: float = 0.0) -> np.ndarray:
    """The box seen from above: its eight corners' x, y (8 x 2; their convex hull is its
    shadow), the box grown by `margin_m` along each of its axes."""
    X = box.pose()
    h = np.array(box.half_sizes_m) + margin_m
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    return (X.rotation().matrix() @ corners.T).T[:, :2] + np.array(box.center[:2])


def _convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex point sets (N x 2) overlap, by the separating-axis test over the
    directions of every pair of points of each (enough for their hulls' edges)."""
    for points in (a, b):
        d = points[None, :, :] - points[:, None, :]
        normals = np.stack([-d[..., 1], d[..., 0]], axis=-1).reshape(-1, 2)
        normals = normals[np.linalg.norm(normals, axis=1) > 1e-9]
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(axis=0) < pb.min(axis=0)) | (pb.max(axis=0) < pa.min(axis=0))):
            return False
    return True


def blockers(option: GraspOption, neighbours, table_top_z: float, approach_m: float | None = None,
             margin_m: float = 0.003) -> list[int]:
    """The indices of the neighbours (ObstacleBox) standing in the way of a grasp option: in
    the strip each open pad sweeps from the pre-grasp to the grasp (higher than the pads'
    bottom) or under the palm at the grasp (higher than its lowest edge), footprints grown by
    `margin_m`. Conservative: the pads are taken at the grasp's height all along."""
    return [i for i, (in_pads, under_palm) in enumerate(_hits(_sweep(option, table_top_z, approach_m), neighbours,
                                                              margin_m))
            if in_pads or under_palm]


def _sweep(option: GraspOption, table_top_z: float, approach_m: float | None):
    """The open pads' swept strips (two rectangles, 4 x 2 each), their bottom (world z), the
    palm's rectangle at the grasp, its lowest edge (world z)."""
    grasp = GRASP_KINDS[option.kind][0]
    approach_m = grasp.approach_m if approach_m is None else approach_m
    p = grasp.pitch_down_rad
    b = np.array([math.cos(option.approach_yaw_rad), math.sin(option.approach_yaw_rad)])
    n = np.array([-b[1], b[0]])
    tip = np.array(option.target_W[:2])
    tip_z = tip_height_for(option.target_W[2], table_top_z, grasp)
    pad_half_len = PAD_HALF_LENGTH_M * math.cos(p) + PAD_HALF_WIDTH_M * math.sin(p)
    pad_bottom = tip_z - PAD_HALF_LENGTH_M * math.sin(p) - PAD_HALF_WIDTH_M * math.cos(p)
    back = approach_m * math.cos(p)
    offset = ym.GRIPPER_OPEN_M / 2 + PAD_THICKNESS_M / 2
    pads = [_rectangle(tip + s * offset * n - b * back / 2, b, back / 2 + pad_half_len, PAD_THICKNESS_M / 2)
            for s in (1, -1)]
    palm_back, palm_up = _palm_reach_m(p)
    palm_depth = (PALM_FAR_M - PALM_NEAR_M) * math.cos(p) + 2 * PALM_HALF_THICKNESS_M * math.sin(p)
    palm = _rectangle(tip - b * (palm_back + palm_depth / 2), b, palm_depth / 2, PALM_HALF_WIDTH_M)
    return pads, pad_bottom, palm, tip_z + palm_up


def _hits(sweep, neighbours, margin_m: float):
    """(in the pads' strips, under the palm) for each neighbour (see blockers), given the
    option's `_sweep`."""
    pads, pad_bottom, palm, palm_bottom = sweep
    out = []
    for other in neighbours:
        shape, top = footprint(other, margin_m), _top_z(other) + margin_m
        in_pads = top > pad_bottom and any(_convex_overlap(pad, shape) for pad in pads)
        under_palm = top > palm_bottom and _convex_overlap(palm, shape)
        out.append((in_pads, under_palm))
    return out


# Pushing aside: an upright cylinder that only an open pad's strip enters (not the palm) is
# pushed aside by the pad on its way in, not a blocker, if the pad enters it by no more than
# PUSH_MAX_DEPTH_M and below PUSH_MAX_HEIGHT_FRACTION of its height (low on it, it slides; high,
# it would tip). Measured in the station (house_2022, table 2, its short lying box taken away):
# the side grasp of the tilted box from the north, its pads entering the cylinders either side
# by up to 20 mm and 14 mm at 15-40 mm above the table top, held it; the cylinders slid 17-18
# mm, neither tipped, the lying box behind them moved 8 mm.
PUSH_MAX_DEPTH_M = 0.022
PUSH_MAX_HEIGHT_FRACTION = 0.5


def _depth_into(rectangle: np.ndarray, center_xy, radius_m: float) -> float:
    """How far a rectangle (4 x 2 corners, in order) reaches into a circle (m; negative: apart)."""
    c = rectangle.mean(axis=0)
    u = rectangle[0] - rectangle[1]
    v = rectangle[1] - rectangle[2]
    half = np.array([np.linalg.norm(u), np.linalg.norm(v)]) / 2
    d = np.asarray(center_xy) - c
    local = np.array([d @ u / (2 * half[0]), d @ v / (2 * half[1])])
    outside = np.maximum(np.abs(local) - half, 0.0)
    if not outside.any():
        return radius_m + float(np.min(half - np.abs(local)))
    return radius_m - float(np.linalg.norm(outside))


def pushed_aside(option: GraspOption, neighbours, shapes, table_top_z: float, approach_m: float | None = None,
                 margin_m: float = 0.003) -> tuple[list[int], list[int]]:
    """(blocking, pushed): the neighbours in the way of a grasp option (as `blockers`), split
    into those the open pads would push aside (upright cylinders, see PUSH_MAX_DEPTH_M) and
    the rest. `shapes`: each neighbour's "box" or "cylinder"."""
    sweep = _sweep(option, table_top_z, approach_m)
    pads, pad_bottom, _, _ = sweep
    blocking, pushed = [], []
    for i, ((in_pads, under_palm), other) in enumerate(zip(_hits(sweep, neighbours, margin_m), neighbours)):
        if not (in_pads or under_palm):
            continue
        height = _top_z(other) - table_top_z
        pushable = (shapes[i] == "cylinder" and not under_palm
                    and pad_bottom - table_top_z < PUSH_MAX_HEIGHT_FRACTION * height
                    and max(_depth_into(pad, other.center[:2], other.half_sizes_m[0]) for pad in pads)
                    <= PUSH_MAX_DEPTH_M)
        (pushed if pushable else blocking).append(i)
    return blocking, pushed


STANCES = ("beside", "back")


def stance(option: GraspOption, table_xy, table_radius_m: float) -> str | None:
    """How the base can stand for the option beside the table: "beside" (base_pose_beside at
    the kind's reach, either side), else "back" (base_pose_reaching_back at its back reach, if
    the kind has one), else None."""
    grasp = GRASP_KINDS[option.kind][0]
    for side in ("left", "right"):
        try:
            base_pose_beside(table_xy, option.target_W, option.approach_yaw_rad, reach_m=grasp.base_reach_m,
                             table_radius_m=table_radius_m, side=side)
            return "beside"
        except ValueError:
            pass
    if grasp.back_reach_m is not None:
        try:
            base_pose_reaching_back(table_xy, option.target_W, option.approach_yaw_rad, grasp.back_reach_m,
                                    table_radius_m=table_radius_m)
            return "back"
        except ValueError:
            pass
    return None


def accessibility(objects, table_xy, table_top_z: float, table_radius_m: float = 0.4,
                  kinds=("side", "top")) -> list[Accessibility]:
    """Each object's options on its table (objects: (ObstacleBox, shape) pairs, world frame),
    the others being its neighbours."""
    out = []
    for i, (box, shape) in enumerate(objects):
        others = [o for j, (o, _) in enumerate(objects) if j != i]
        shapes = [s for j, (_, s) in enumerate(objects) if j != i]
        index_of = [j for j in range(len(objects)) if j != i]
        options = grasp_options(box, shape, table_top_z, kinds)
        free, blocking, pushing, back = [], set(), [], []
        for option in options:
            where = stance(option, table_xy, table_radius_m)
            if where is None:
                continue
            hit, pushed = pushed_aside(option, others, shapes, table_top_z)
            if where == "back":  # a last resort: its blockers do not count in the order
                if not hit and not pushed:
                    back.append(option)
                continue
            blocking.update(index_of[k] for k in hit + pushed)
            if not hit and not pushed:
                free.append(option)
            elif not hit:
                pushing.append((option, frozenset(index_of[k] for k in pushed)))
        out.append(Accessibility(i, tuple(options), tuple(free), frozenset(blocking), tuple(pushing), tuple(back)))
    return out


def pick_order(objects, table_xy, table_top_z: float, table_radius_m: float = 0.4,
               kinds=("side", "top")) -> list[Accessibility]:
    """The objects' accessibility, the most accessible first: those with a free option before
    those with none, those whose pads would push neighbours aside (`pushing`) before those
    with neither, those with an option reaching back (`reaching_back`) before those without,
    then the fewest neighbours in the way of its options, then the larger share
    of its options free. Ties keep the order given. Pick the first, then order again without
    it: its neighbours may come free."""
    entries = accessibility(objects, table_xy, table_top_z, table_radius_m, kinds)

    def key(e: Accessibility):
        return (not e.free, not e.pushing, not e.reaching_back, len(e.blocking), -len(e.free) / max(1, len(e.options)))

    return sorted(entries, key=key)
