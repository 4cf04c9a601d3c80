"""Where the base stands to pick or place: a base pose beside a round table from which the
arm reaches an object sideways (or back over the chassis' rear, for an object further in), the direction the gripper moves in along, the chassis' gap to
the table, and the spots on a target table where objects are put down.

Everything here works from what the robot knows (a perceived object's centre, shape and yaw,
a table's centre) and its own build (youbot_model); the world frame W throughout.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from youbot_drake import planar
from youbot_drake import youbot_model as ym

# How far the arm base stands from the object it grasps (m); see base_pose_beside.
SIDE_REACH_M = 0.44
# The place spots' default distance from the target table's centre (m); see place_spots.
PLACE_RADIUS_M = 0.30


@dc.dataclass(frozen=True)
class BasePose:
    """The base centre in the world (m) and its yaw (rad, body x forward)."""

    x_m: float
    y_m: float
    yaw_rad: float

    @property
    def yaw_deg(self) -> float:
        return math.degrees(self.yaw_rad)

    def arm_base_xy(self) -> np.ndarray:
        """The J0 axis in the world (m)."""
        return planar.to_world(self.as_array(), [ym.ARM_BASE_X_M, 0.0])

    def as_array(self) -> np.ndarray:
        """[x m, y m, yaw rad]: what an estimator gives."""
        return np.array([self.x_m, self.y_m, self.yaw_rad])


def approach_yaw(center_xy, shape: str, yaw_rad, table_xy) -> float:
    """World yaw (rad) of the horizontal direction in which the gripper moves in on an object,
    from its perceived centre, shape ("box" or "cylinder") and, for a box, its yaw (rad; None
    when unknown or the box is not upright).

    Towards the table's centre, so the robot stands outside the table. For a box of known yaw,
    the nearest of its four face normals instead: the fingers then close on two opposite faces
    (a side grasp closes them horizontally, across the approach).
    """
    inward = math.atan2(table_xy[1] - center_xy[1], table_xy[0] - center_xy[0])
    if shape != "box" or yaw_rad is None:
        return inward
    normals = [yaw_rad + k * math.pi / 2 for k in range(4)]
    return min(normals, key=lambda a: abs(math.remainder(a - inward, 2 * math.pi)))



def chassis_clearance_m(pose: BasePose, table_xy, table_radius_m: float) -> float:
    """Horizontal gap between the chassis (a rectangle) and a round table (negative: overlap)."""
    local = planar.to_local(pose.as_array(), np.asarray(table_xy, dtype=float)[:2])
    half = np.array([ym.CHASSIS_HALF_LENGTH_M, ym.CHASSIS_HALF_WIDTH_M])
    nearest = np.clip(local, -half, half)
    return float(np.linalg.norm(local - nearest) - table_radius_m)


def base_pose_beside(table_xy, object_xy, approach_yaw_rad: float, reach_m: float = SIDE_REACH_M,
                     table_radius_m: float = 0.4, side: str = "left",
                     min_clearance_m: float = 0.05) -> BasePose:
    """A base pose beside a table from which the arm reaches the object sideways.

    The arm base stands `reach_m` from the object (horizontally), back along the approach
    direction, and the base turns its `side` to the table, so the arm works at J0 = +/-90 deg,
    far from J0's +/-169 deg limits.

    Why a side grasp, and so this pose: table 1's objects stand 0.04-0.09 m inside the
    table's edge, with their centres only 0.03-0.05 m above its top. Gripper down (a top
    grasp) the wrist is 0.207 m above the tip, so lifting 10 cm puts it 0.28 m above J1:
    the arm (0.29 m from J1 to J3) would have to stand nearly straight up, which only
    reaches within about 0.1 m of J0, inside the chassis. Approaching from the side, pitched
    down a little (`SideGrasp`), `plan_pick` solves every phase for objects 0.40-0.48 m from
    the J0 axis (0.375-0.46 m for the 0.12 m tall box; measured on table 1's five objects,
    and the place plans alike; the course grasped at 0.2-0.5 m from the arm base). The rear
    is no good: the arm base is only 0.124 m inside the chassis' rear edge, so the object
    would be too close, and J0 stops short of 180 deg. The side edge is 0.19 m off the J0
    axis, which leaves 0.15-0.21 m between chassis and table at the default reach.
    Raises ValueError if the chassis would come closer to the table than `min_clearance_m`.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side: expected 'left' or 'right', got {side!r}")
    arm_base = np.asarray(object_xy[:2], dtype=float) - planar.rotate([reach_m, 0.0], approach_yaw_rad)
    # The object on the base's left (body +y) or right (body -y).
    yaw = approach_yaw_rad - math.pi / 2 if side == "left" else approach_yaw_rad + math.pi / 2
    yaw = math.remainder(yaw, 2 * math.pi)
    centre = arm_base - planar.rotate([ym.ARM_BASE_X_M, 0.0], yaw)
    pose = BasePose(float(centre[0]), float(centre[1]), yaw)
    gap = chassis_clearance_m(pose, table_xy, table_radius_m)
    if gap < min_clearance_m:
        raise ValueError(f"base pose {pose} leaves {gap * 1e3:.0f} mm between chassis and table "
                         f"(at least {min_clearance_m * 1e3:.0f} mm wanted): reach further")
    return pose


# The bearings (rad) of the object from the base's forward axis that `base_pose_reaching_back`
# tries, in its turn to either side: J0 stops at +/-169 deg (ym.ARM_LIMITS_RAD), 4 deg kept for
# the base's yaw error; the side grasp's picks of house_2022's long lying box from its table's
# west rim planned at bearings of 145-169 deg (J0 0.46-0.48 m from the grasp point).
BACK_BEARINGS_RAD = tuple(math.radians(d) for d in (165.0, 161.0, 157.0, 153.0, 149.0))


def base_pose_reaching_back(table_xy, object_xy, approach_yaw_rad: float, reach_m: float,
                            table_radius_m: float = 0.4, min_clearance_m: float = 0.03) -> BasePose:
    """A base pose beside a table from which the arm reaches back over the chassis' rear to an
    object: the J0 axis `reach_m` from it (horizontally), back along the approach direction,
    the base facing away from it, turned so the object lies at one of BACK_BEARINGS_RAD (to
    either side) from its forward axis: of those whose chassis clears the table by
    `min_clearance_m`, the one clearing it most.

    Why: the J0 axis is only 0.124 m inside the chassis' rear edge against 0.19 m inside its
    sides, so with its rear to the table the arm reaches an object about 0.07 m further inside
    the rim than `base_pose_beside` (its side to the table) does at the same reach, and the
    turn keeps the rear's corner, not its middle, off the round table. Raises ValueError if
    no bearing clears it.
    """
    j0 = np.asarray(object_xy[:2], dtype=float) - planar.rotate([reach_m, 0.0], approach_yaw_rad)
    best, best_gap = None, -math.inf
    for bearing in BACK_BEARINGS_RAD:
        for sign in (1.0, -1.0):
            yaw = math.remainder(approach_yaw_rad - sign * bearing, 2 * math.pi)
            centre = j0 - planar.rotate([ym.ARM_BASE_X_M, 0.0], yaw)
            pose = BasePose(float(centre[0]), float(centre[1]), yaw)
            gap = chassis_clearance_m(pose, table_xy, table_radius_m)
            if gap > best_gap:
                best, best_gap = pose, gap
    if best_gap < min_clearance_m:
        raise ValueError(f"no base pose reaching back {reach_m} m to {np.round(object_xy[:2], 3).tolist()} "
                         f"clears the table by {min_clearance_m * 1e3:.0f} mm (at best {best_gap * 1e3:.0f} mm)")
    return best


def place_spots(table_xy, count: int, radius_m: float = PLACE_RADIUS_M, first_bearing_rad: float = 0.0,
                table_radius_m: float = 0.4, object_footprint_m: float = 0.071) -> np.ndarray:
    """`count` spots (world xy, m; count x 2) spread evenly on a circle of `radius_m` around
    a round target table's centre, the first at `first_bearing_rad` from the centre (turn the
    pattern to keep spots away from walls), for objects put down upright.

    Why 0.30 m on a 0.8 m table: base_pose_beside stands the chassis' side 0.25 m from the
    object (0.44 m reach less 0.19 m from the J0 axis to the side), so it clears the table's
    edge by radius_m - 0.15 m: 0.15 m here, room for the base's pose error. An object's
    outer edge (its footprint's half-diagonal, 0.036 m for a 0.05 m box) stays 0.065 m inside
    the rim, room for a few cm of placement error. Five spots are 0.35 m apart (a chord of
    2 r sin(pi / count)), far from touching; the circle holds 13 before the gaps fall under
    0.07 m. Raises ValueError if the spots would leave the table, make the chassis clear the
    table by less than 0.05 m, or touch each other (closer than object_footprint_m + 0.02 m).
    """
    if count < 1:
        raise ValueError(f"place_spots: count: expected at least 1, got {count}")
    edge_gap = table_radius_m - radius_m - object_footprint_m / 2
    if edge_gap < 0.02:
        raise ValueError(f"place_spots: radius_m {radius_m} puts objects {edge_gap * 1e3:.0f} mm from "
                         f"the table's edge (at least 20 mm wanted)")
    chassis_gap = radius_m - table_radius_m + SIDE_REACH_M - ym.CHASSIS_HALF_WIDTH_M
    if chassis_gap < 0.05:
        raise ValueError(f"place_spots: radius_m {radius_m} leaves the chassis {chassis_gap * 1e3:.0f} mm from "
                         f"the table when the arm reaches a spot (at least 50 mm wanted)")
    bearings = first_bearing_rad + 2 * math.pi * np.arange(count) / count
    spots = np.asarray(table_xy, dtype=float)[:2] + planar.rotate([radius_m, 0.0], bearings)
    if count > 1:
        apart = 2 * radius_m * math.sin(math.pi / count)
        if apart < object_footprint_m + 0.02:
            raise ValueError(f"place_spots: {count} spots on a {radius_m} m circle are {apart * 1e3:.0f} mm "
                             f"apart: objects of {object_footprint_m * 1e3:.0f} mm would touch")
    return spots
