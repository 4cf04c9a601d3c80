"""Picking and placing with the side grasp: where the base stands, the arm's motions, the
place spots on a target table, and the check that a grasp holds.

Everything here works from what the robot knows: perceived values (an object's centre,
shape and yaw, a table's centre and top height) and its estimated base pose; nothing reads
a scenario. Geometry is in the world frame W with the base pose explicit, or in the base
frame B (kinematics.py).

The side grasp (kept from the scripted grasp that works in simulation): the gripper moves in
horizontally, pitched down 20 deg, with the fingers closing horizontally across the
approach; the tip (the pads' centre) closes on the object's centre, raised if need be to
stay 0.035 m above the table top; the arm base stands 0.44 m from the object and the base
turns side-on, so J0 works near +/-90 deg.

A pick is four `ArmMotion`s played one after the other (the mission closes the gripper and
checks between the second and the third): `to_pre_grasp` (joint space, open), `approach`
(a straight line to the grasp point), `lift` (straight up), `to_carry`. A place is four more:
`to_pre_place`, `lower` (the mission then opens the gripper), `retreat`, `to_rest`.

Every joint-space move goes through the "tuck": the carry pose turned to the move's J0, the
tip 0.25 m out from the J0 axis and 0.25 m above the base frame (`CarryPose`). The arm
only ever crosses a table's edge in the vertical plane of the approach, where nothing stands
between the robot and the object; it swings about J0 only near the chassis. J1 + J2 + J3
is the same (110 deg, the approach's pitch) at the tuck, the carry pose and every grasp and
place pose, and a straight line in joint space keeps a sum constant: a held object stays
upright through every move.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from youbot_drake import youbot_model as ym
# IkFailure is raised through plan_pick and plan_place: the mission may take it from here.
from youbot_drake.autonomy.manipulation.kinematics import IkFailure, YoubotKinematics, world_from_base

# ---------------------------------------------------------------------------------------
# Where the base stands

# The youBot's footprint and arm mount in its base frame (docs/robot.md): the J0 axis is 0.166 m
# behind the base centre, on the centre line.
ARM_BASE_X_M = -0.166
CHASSIS_HALF_LENGTH_M = 0.29
CHASSIS_HALF_WIDTH_M = 0.19
# How far the arm base stands from the object it grasps (m); see base_pose_beside.
SIDE_REACH_M = 0.44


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
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([self.x_m + c * ARM_BASE_X_M, self.y_m + s * ARM_BASE_X_M])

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
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    dx, dy = table_xy[0] - pose.x_m, table_xy[1] - pose.y_m
    local = np.array([c * dx + s * dy, -s * dx + c * dy])
    nearest = np.clip(local, [-CHASSIS_HALF_LENGTH_M, -CHASSIS_HALF_WIDTH_M],
                      [CHASSIS_HALF_LENGTH_M, CHASSIS_HALF_WIDTH_M])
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
    u = np.array([math.cos(approach_yaw_rad), math.sin(approach_yaw_rad)])
    arm_base = np.asarray(object_xy[:2], dtype=float) - reach_m * u
    # The object on the base's left (body +y) or right (body -y).
    yaw = approach_yaw_rad - math.pi / 2 if side == "left" else approach_yaw_rad + math.pi / 2
    yaw = math.remainder(yaw, 2 * math.pi)
    centre = arm_base - ARM_BASE_X_M * np.array([math.cos(yaw), math.sin(yaw)])
    pose = BasePose(float(centre[0]), float(centre[1]), yaw)
    gap = chassis_clearance_m(pose, table_xy, table_radius_m)
    if gap < min_clearance_m:
        raise ValueError(f"base pose {pose} leaves {gap * 1e3:.0f} mm between chassis and table "
                         f"(at least {min_clearance_m * 1e3:.0f} mm wanted): reach further")
    return pose


# ---------------------------------------------------------------------------------------
# The grasp's geometry and the motions' timing


@dc.dataclass(frozen=True)
class SideGrasp:
    """The gripper's path: it approaches horizontally, pitched down a little, in a straight
    line of `approach_m` to the grasp point, then lifts straight up `lift_m`; a place lowers
    the object `lower_m` to `place_gap_m` above the top, and retreats back along the approach
    (`approach_m`), then up `retreat_up_m`."""

    # Pitching the approach down lifts the wrist and palm clear of the table top.
    pitch_down_rad: float = math.radians(20.0)
    approach_m: float = 0.08
    lift_m: float = 0.10
    # The tip (the pads' centre) stays this far above the table top at least (m), so the
    # pads and the palm below it clear the table.
    min_height_above_table_m: float = 0.035
    lower_m: float = 0.10
    place_gap_m: float = 0.005
    retreat_up_m: float = 0.05
    # Outside the chassis' footprint, the tip of an empty gripper (or the bottom of a held
    # object) stays this far above the table top along every joint-space move (m).
    clearance_m: float = 0.03
    # The arm moves in along the bearing from its J0 axis; it may differ this much (rad) from
    # the approach asked for (a base standing a little off), more is an error.
    max_yaw_error_rad: float = math.radians(10.0)


@dc.dataclass(frozen=True)
class CarryPose:
    """Where the gripper holds an object while the base drives: the tip `reach_m` ahead of
    the J0 axis (J0 = 0) and `height_m` above the base frame, the approach pitched down as
    in the grasp so the object stays upright.

    With the defaults the tip is at x = 0.084 m in the base frame, over the chassis' front
    half: a held object (up to 0.12 m tall, 0.05 m wide) stays inside the footprint, its
    bottom at least 0.14 m above the chassis top, above the lidar's scan plane and behind the
    camera (x = 0.25 m), so neither sensor sees it. The same pose turned to a move's J0 is the
    tuck every joint-space move goes through: turned to the side (J0 = +/-90 deg) the tip is
    0.06 m beyond the chassis' side and short of the table's edge by 0.09 m or more (the edge
    is 0.44 m less the object's distance inside it from the J0 axis: table 1's objects stand
    0.04-0.09 m inside, the place spots 0.10 m), so the arm turns clear of the objects
    standing on the table. Why not nearer the J0 axis: a tip 0.20 m out needs the upper arm
    leaning back 66 deg (1.6 rad from the grasp poses); at 0.25 m the joints travel 1.2 rad
    at most to or from the pre-grasp and lifted poses."""

    reach_m: float = 0.25
    height_m: float = 0.25


@dc.dataclass(frozen=True)
class MotionTiming:
    """How fast the planned motions go. A joint-space move lasts its largest joint travel over
    `joint_speed_rad_s` (its mean speed; a cubic peaks at 1.5 times that, well under the
    arm's 1.57 rad/s), a straight line its length over `line_speed_m_s`; never shorter than
    `min_duration_s`. Straight lines are solved by IK every `sample_s`."""

    joint_speed_rad_s: float = 0.8
    line_speed_m_s: float = 0.04
    min_duration_s: float = 0.5
    sample_s: float = 0.1


class PlanFailure(IkFailure):
    """The arm cannot do it from where the base stands, though each pose may solve: the
    approach is off its bearing, or a move would dip towards the table top. An IkFailure, so
    catching IkFailure catches every "not from here"."""


# ---------------------------------------------------------------------------------------
# Motions


@dc.dataclass
class ArmMotion:
    """One stage of a pick or a place: the five arm angles (rad) over [0, duration_s] and the
    gripper opening command (m) to hold during it. Play it by elapsed time: `arm_at(t)`
    (held at the end once t passes duration_s)."""

    name: str
    arm: PiecewisePolynomial
    gripper_m: float

    @property
    def duration_s(self) -> float:
        return self.arm.end_time()

    def arm_at(self, t: float) -> np.ndarray:
        return self.arm.value(min(max(t, 0.0), self.arm.end_time())).ravel()

    @property
    def start_q(self) -> np.ndarray:
        return self.arm_at(0.0)

    @property
    def end_q(self) -> np.ndarray:
        return self.arm_at(self.duration_s)


@dc.dataclass
class PickPlan:
    """A pick's motions in playing order (`motions`); the mission closes the gripper (and
    waits, and checks with `grasp_check`) between `approach` and `lift`. If the check says
    "missed", open and play `retreat` instead (the approach backwards, open: the arm ends at
    the pre-grasp pose) and plan again. Kept for the record and for `plan_place`: the grasp
    point and the approach direction (world frame), and how far the tip closed above the
    object's centre (`grasp_offset_z_m`, m)."""

    to_pre_grasp: ArmMotion
    approach: ArmMotion
    lift: ArmMotion
    to_carry: ArmMotion
    retreat: ArmMotion
    grasp_tip_W: np.ndarray
    approach_W: np.ndarray
    grasp_offset_z_m: float

    @property
    def motions(self) -> tuple[ArmMotion, ...]:
        return (self.to_pre_grasp, self.approach, self.lift, self.to_carry)


@dc.dataclass
class PlacePlan:
    """A place's motions in playing order; the mission opens the gripper (and waits) between
    `lower` and `retreat`."""

    to_pre_place: ArmMotion
    lower: ArmMotion
    retreat: ArmMotion
    to_rest: ArmMotion
    place_tip_W: np.ndarray
    approach_W: np.ndarray

    @property
    def motions(self) -> tuple[ArmMotion, ...]:
        return (self.to_pre_place, self.lower, self.retreat, self.to_rest)


def _smoothstep(s):
    return s * s * (3.0 - 2.0 * s)


def _joint_move(q0, q1, timing: MotionTiming) -> PiecewisePolynomial | None:
    """A cubic from rest to rest (None if there is nowhere to go)."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    travel = float(np.max(np.abs(q1 - q0)))
    if travel < 1e-6:
        return None
    duration = max(timing.min_duration_s, travel / timing.joint_speed_rad_s)
    return PiecewisePolynomial.CubicHermite([0.0, duration], np.column_stack([q0, q1]), np.zeros((5, 2)))


def _line(kin: YoubotKinematics, p0_B, p1_B, approach_B, fingers_B, q0, timing: MotionTiming):
    """The tip along a straight line (base frame), from rest to rest: IK at every sample,
    each seeded from the one before, joined by a cubic spline. Returns (trajectory, end q)."""
    p0_B, p1_B = np.asarray(p0_B, dtype=float), np.asarray(p1_B, dtype=float)
    length = float(np.linalg.norm(p1_B - p0_B))
    duration = max(timing.min_duration_s, length / timing.line_speed_m_s)
    n = max(2, int(round(duration / timing.sample_s)))
    q = np.asarray(q0, dtype=float)
    samples = [q]
    for k in range(1, n + 1):
        q = kin.solve(p0_B + _smoothstep(k / n) * (p1_B - p0_B), approach_B, fingers_B, seed_q=q)
        samples.append(q)
    times = [duration * k / n for k in range(n + 1)]
    arm = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times, np.column_stack(samples), np.zeros((5, 1)), np.zeros((5, 1)))
    return arm, q


def _join(pieces) -> PiecewisePolynomial | None:
    pieces = [p for p in pieces if p is not None]
    if not pieces:
        return None
    whole = pieces[0].Clone()
    for piece in pieces[1:]:
        piece = piece.Clone()
        piece.shiftRight(whole.end_time())
        whole.ConcatenateInTime(piece)
    return whole


def _motion(name: str, pieces, hold_q, gripper_m: float, timing: MotionTiming) -> ArmMotion:
    arm = _join(pieces)
    if arm is None:  # already there: hold still for the shortest move
        hold = np.column_stack([hold_q, hold_q])
        arm = PiecewisePolynomial.FirstOrderHold([0.0, timing.min_duration_s], hold)
    return ArmMotion(name, arm, gripper_m)


def _joint_path(waypoints, timing: MotionTiming, merge_rad: float = 0.02):
    """Joint moves from the first waypoint to the last through the others, stopping at each;
    a waypoint within `merge_rad` of the one before is left out (the start is already at the
    tuck, say), the last one replacing it."""
    kept = [np.asarray(waypoints[0], dtype=float)]
    for q in waypoints[1:]:
        q = np.asarray(q, dtype=float)
        if np.max(np.abs(q - kept[-1])) >= merge_rad:
            kept.append(q)
        elif len(kept) > 1:
            kept[-1] = q
    final = np.asarray(waypoints[-1], dtype=float)
    if not np.array_equal(kept[-1], final):
        kept.append(final)
    return [_joint_move(a, b, timing) for a, b in zip(kept[:-1], kept[1:])]


def _outside_footprint(p_B) -> bool:
    return abs(p_B[0]) > CHASSIS_HALF_LENGTH_M or abs(p_B[1]) > CHASSIS_HALF_WIDTH_M


def lowest_tip_outside_footprint_m(kin: YoubotKinematics, motion: ArmMotion, step_s: float = 0.05) -> float:
    """The lowest height (base frame) of the tip along a motion where it is outside the
    chassis' footprint (+inf if it never leaves it)."""
    lowest = math.inf
    for t in np.arange(0.0, motion.duration_s + step_s / 2, step_s):
        p = kin.tip_in_base(motion.arm_at(t)).translation()
        if _outside_footprint(p):
            lowest = min(lowest, float(p[2]))
    return lowest


def _check_clear(kin, motion: ArmMotion, floor_B: float, what: str) -> None:
    lowest = lowest_tip_outside_footprint_m(kin, motion)
    if lowest < floor_B:
        raise PlanFailure(f"{motion.name}: {what} dips to {(lowest - floor_B) * 1e3:+.0f} mm from the "
                          f"lowest it may go outside the chassis")


class _Frames:
    """A base pose's world <-> base conversions and the grasp's directions in both frames.

    A 5-joint arm moves in on a point only along the horizontal bearing from its J0 axis to
    it, so that bearing is the approach; it must agree with the approach wanted within
    `grasp.max_yaw_error_rad` (the base stood where it meant to, near enough).
    """

    def __init__(self, base_pose_xyyaw, target_W, approach_yaw_W: float, grasp: SideGrasp, what: str):
        pose = base_pose_xyyaw.as_array() if isinstance(base_pose_xyyaw, BasePose) else base_pose_xyyaw
        self.X_WB = world_from_base(pose)
        self.X_BW = self.X_WB.inverse()
        arm_base = BasePose(*(float(v) for v in pose)).arm_base_xy()
        to_target = np.asarray(target_W, dtype=float)[:2] - arm_base
        a = math.atan2(to_target[1], to_target[0])
        error = math.remainder(a - approach_yaw_W, 2 * math.pi)
        if abs(error) > grasp.max_yaw_error_rad:
            raise PlanFailure(f"{what}: from the arm base at {np.round(arm_base, 3).tolist()} the arm can only "
                              f"move in at yaw {math.degrees(a):.1f} deg, {math.degrees(error):+.1f} deg off the "
                              f"approach wanted ({math.degrees(approach_yaw_W):.1f} deg): stand elsewhere")
        self.approach_yaw_W = a
        c, s = math.cos(grasp.pitch_down_rad), math.sin(grasp.pitch_down_rad)
        self.approach_W = np.array([c * math.cos(a), c * math.sin(a), -s])
        # Horizontal, across the approach, on its left: the tip's y with the arm leaning out.
        self.fingers_W = np.array([-math.sin(a), math.cos(a), 0.0])
        self.approach_B = self.X_BW.rotation() @ self.approach_W
        self.fingers_B = self.X_BW.rotation() @ self.fingers_W

    def point_B(self, p_W) -> np.ndarray:
        return self.X_BW @ np.asarray(p_W, dtype=float)

    def height_B(self, z_W: float) -> float:
        return float(z_W - self.X_WB.translation()[2])


def tip_height_for(center_z_W: float, table_top_z: float, grasp: SideGrasp = SideGrasp()) -> float:
    """Where the tip closes on an upright object (world z): its centre, raised if need be to
    keep the gripper clear of the table top."""
    return max(float(center_z_W), table_top_z + grasp.min_height_above_table_m)


def tuck_configuration(kin: YoubotKinematics, j0_rad: float, carry: CarryPose = CarryPose(),
                       grasp: SideGrasp = SideGrasp()) -> np.ndarray:
    """The carry pose turned to J0 = `j0_rad`: the tip `carry.reach_m` out from the J0 axis,
    `carry.height_m` above the base frame, approach pitched down as in the grasp (elbow up)."""
    c, s = math.cos(grasp.pitch_down_rad), math.sin(grasp.pitch_down_rad)
    x0 = kin.arm_base_in_base[0]
    q = kin.solve([x0 + carry.reach_m, 0.0, carry.height_m], [c, 0.0, -s], [0.0, 1.0, 0.0],
                  seed_q=[0.0, -0.5, 1.8, 0.8, 0.0])
    q[0] = j0_rad  # J0 turns the whole arm about the vertical: the rest of the pose holds
    return q


def carry_configuration(kin: YoubotKinematics, carry: CarryPose = CarryPose(),
                        grasp: SideGrasp = SideGrasp()) -> np.ndarray:
    """The arm angles (rad) of the carry pose (J0 = 0)."""
    return tuck_configuration(kin, 0.0, carry, grasp)


def plan_pick(kin: YoubotKinematics, base_pose_xyyaw, object_center_W, approach_yaw_W: float,
              table_top_z: float, start_q, grasp: SideGrasp = SideGrasp(), carry: CarryPose = CarryPose(),
              timing: MotionTiming = MotionTiming()) -> PickPlan:
    """The side grasp of an upright object, from the arm's current angles `start_q`.

    Inputs are the robot's estimates: its base pose (x, y, yaw; a BasePose will do), the
    object's centre (world, m), the approach's yaw (`approach_yaw`), the table top's height.
    The arm moves in along the bearing from its J0 axis to the object, which must be within
    `grasp.max_yaw_error_rad` of `approach_yaw_W` (PlanFailure otherwise), and reaches
    objects 0.40-0.48 m from that axis (`base_pose_beside` puts them at 0.44 m).
    - to_pre_grasp: joint space through the tuck (up over the chassis first, turn there, then
      out in the approach's plane) to `approach_m` back along the approach; open.
    - approach: the tip in a straight line to the grasp point; open.
    - lift: straight up `lift_m`; closed (the mission closes the gripper before it).
    - to_carry: back in to the tuck at the same J0, then turn to the carry pose; closed.
    - retreat (after a missed grasp, instead of lift): the approach backwards; open.
    Raises IkFailure if a pose is out of reach (the base stands wrong), PlanFailure if a
    joint-space move would come too low outside the chassis.
    """
    f = _Frames(base_pose_xyyaw, object_center_W, approach_yaw_W, grasp, "pick")
    cx, cy, cz = (float(v) for v in object_center_W)
    grasp_W = np.array([cx, cy, tip_height_for(cz, table_top_z, grasp)])
    pre_W = grasp_W - grasp.approach_m * f.approach_W
    lifted_W = grasp_W + [0.0, 0.0, grasp.lift_m]
    grasp_B, pre_B, lifted_B = f.point_B(grasp_W), f.point_B(pre_W), f.point_B(lifted_W)

    q_pre = kin.solve(pre_B, f.approach_B, f.fingers_B)
    start_q = np.asarray(start_q, dtype=float)
    to_pre = _joint_path([start_q, tuck_configuration(kin, start_q[0], carry, grasp),
                          tuck_configuration(kin, q_pre[0], carry, grasp), q_pre], timing)
    to_pre_grasp = _motion("to_pre_grasp", to_pre, start_q, ym.GRIPPER_OPEN_M, timing)
    in_arm, q_grasp = _line(kin, pre_B, grasp_B, f.approach_B, f.fingers_B, q_pre, timing)
    approach = ArmMotion("approach", in_arm, ym.GRIPPER_OPEN_M)
    out_arm = in_arm.Clone()
    out_arm.ReverseTime()
    out_arm.shiftRight(in_arm.end_time())
    retreat = ArmMotion("retreat", out_arm, ym.GRIPPER_OPEN_M)
    up_arm, q_lifted = _line(kin, grasp_B, lifted_B, f.approach_B, f.fingers_B, q_grasp, timing)
    lift = ArmMotion("lift", up_arm, ym.GRIPPER_CLOSED_M)
    to_carry = _motion("to_carry", _joint_path([q_lifted, tuck_configuration(kin, q_lifted[0], carry, grasp),
                                                carry_configuration(kin, carry, grasp)], timing),
                       q_lifted, ym.GRIPPER_CLOSED_M, timing)

    top_B = f.height_B(table_top_z)
    _check_clear(kin, to_pre_grasp, top_B + grasp.clearance_m, "the tip")
    hang = grasp_W[2] - table_top_z  # from the tip down to the object's bottom
    _check_clear(kin, to_carry, top_B + hang + grasp.clearance_m, "the object's bottom")
    return PickPlan(to_pre_grasp, approach, lift, to_carry, retreat, grasp_W, f.approach_W, float(grasp_W[2] - cz))


def plan_place(kin: YoubotKinematics, base_pose_xyyaw, place_center_W, approach_yaw_W: float,
               table_top_z: float, start_q, grasp_offset_z_m: float | None = None,
               grasp: SideGrasp = SideGrasp(), timing: MotionTiming = MotionTiming()) -> PlacePlan:
    """Putting a held object down upright with its centre at `place_center_W` (world, m: the
    spot's x, y and the table top plus half the object's height), from the arm's current
    angles `start_q` (the carry pose, usually). The object is held `grasp_offset_z_m` below
    the tip (PickPlan.grasp_offset_z_m; None: as plan_pick grasps, the tip at its centre or
    raised to `min_height_above_table_m` over its bottom).
    - to_pre_place: joint space through the tuck to `lower_m` above the place pose; closed.
    - lower: straight down until the object's bottom is `place_gap_m` above the top; closed.
    - retreat: back out along the approach `approach_m`, then up `retreat_up_m`; open (the
      mission opens the gripper before it).
    - to_rest: joint space through the tuck to ym.REST_POSE_RAD; open.
    Raises IkFailure or PlanFailure as `plan_pick` does.
    """
    f = _Frames(base_pose_xyyaw, place_center_W, approach_yaw_W, grasp, "place")
    px, py, pz = (float(v) for v in place_center_W)
    tip_z = tip_height_for(pz, table_top_z, grasp) if grasp_offset_z_m is None else pz + grasp_offset_z_m
    placed_W = np.array([px, py, tip_z + grasp.place_gap_m])
    above_W = placed_W + [0.0, 0.0, grasp.lower_m]
    back_W = placed_W - grasp.approach_m * f.approach_W
    out_W = back_W + [0.0, 0.0, grasp.retreat_up_m]
    above_B, placed_B, back_B, out_B = (f.point_B(p) for p in (above_W, placed_W, back_W, out_W))

    q_above = kin.solve(above_B, f.approach_B, f.fingers_B)
    start_q = np.asarray(start_q, dtype=float)
    to_pre = _joint_path([start_q, tuck_configuration(kin, start_q[0], grasp=grasp),
                          tuck_configuration(kin, q_above[0], grasp=grasp), q_above], timing)
    to_pre_place = _motion("to_pre_place", to_pre, start_q, ym.GRIPPER_CLOSED_M, timing)
    down_arm, q_placed = _line(kin, above_B, placed_B, f.approach_B, f.fingers_B, q_above, timing)
    lower = ArmMotion("lower", down_arm, ym.GRIPPER_CLOSED_M)
    back_arm, q_back = _line(kin, placed_B, back_B, f.approach_B, f.fingers_B, q_placed, timing)
    up_arm, q_out = _line(kin, back_B, out_B, f.approach_B, f.fingers_B, q_back, timing)
    retreat = ArmMotion("retreat", _join([back_arm, up_arm]), ym.GRIPPER_OPEN_M)
    rest = np.array(ym.REST_POSE_RAD)
    to_rest = _motion("to_rest", _joint_path([q_out, tuck_configuration(kin, q_out[0], grasp=grasp),
                                              tuck_configuration(kin, 0.0, grasp=grasp), rest], timing),
                      q_out, ym.GRIPPER_OPEN_M, timing)

    top_B = f.height_B(table_top_z)
    hang = placed_W[2] - grasp.place_gap_m - table_top_z  # from the tip down to the object's bottom
    _check_clear(kin, to_pre_place, top_B + hang + grasp.clearance_m, "the object's bottom")
    _check_clear(kin, to_rest, top_B + grasp.clearance_m, "the tip")
    return PlacePlan(to_pre_place, lower, retreat, to_rest, placed_W, f.approach_W)


# ---------------------------------------------------------------------------------------
# Where to put objects down, and whether a grasp holds

# The place spots' default distance from the target table's centre (m); see place_spots.
PLACE_RADIUS_M = 0.30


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
    chassis_gap = radius_m - table_radius_m + SIDE_REACH_M - CHASSIS_HALF_WIDTH_M
    if chassis_gap < 0.05:
        raise ValueError(f"place_spots: radius_m {radius_m} leaves the chassis {chassis_gap * 1e3:.0f} mm from "
                         f"the table when the arm reaches a spot (at least 50 mm wanted)")
    bearings = first_bearing_rad + 2 * math.pi * np.arange(count) / count
    spots = np.asarray(table_xy, dtype=float)[:2] + radius_m * np.column_stack([np.cos(bearings), np.sin(bearings)])
    if count > 1:
        apart = 2 * radius_m * math.sin(math.pi / count)
        if apart < object_footprint_m + 0.02:
            raise ValueError(f"place_spots: {count} spots on a {radius_m} m circle are {apart * 1e3:.0f} mm "
                             f"apart: objects of {object_footprint_m * 1e3:.0f} mm would touch")
    return spots


# Pads: compliant hydroelastic boxes squeezed with 20 N (the fingers' effort limit); on table 1's
# 0.05 m objects the held opening reads 49.1 mm (boxes) and 47.4-47.5 mm (cylinders: the pads
# sink further into a line contact), measured. With nothing between them the fingers close to
# GRIPPER_CLOSED_M (0). Below width - SQUEEZE_ALLOWANCE_M they closed past the object.
SQUEEZE_ALLOWANCE_M = 0.010
# Within this of GRIPPER_OPEN_M the fingers never closed (blocked, or not told to close).
STILL_OPEN_M = 0.002
# Whatever the object: a closed gripper reading less than this holds nothing (an object slipped
# out while lifted or carried). The narrowest object meant for this gripper is 0.03 m wide.
HELD_MIN_OPENING_M = 0.03 - SQUEEZE_ALLOWANCE_M


def grasp_check(opening_measured_m: float, object_width_m: float,
                squeeze_allowance_m: float = SQUEEZE_ALLOWANCE_M) -> str:
    """"held" or "missed", from the measured opening between the pads once the fingers have
    stopped (wait for them: see the mission notes) and the object's width across the fingers.

    "missed": the fingers closed past the object (the opening is under the width by more
    than the pads' squeeze, `squeeze_allowance_m`), or they are still fully open.
    """
    if not 0.0 < object_width_m < ym.GRIPPER_OPEN_M:
        raise ValueError(f"grasp_check: object_width_m: expected a width between 0 and the gripper's "
                         f"{ym.GRIPPER_OPEN_M} m opening, got {object_width_m}")
    if opening_measured_m < object_width_m - squeeze_allowance_m:
        return "missed"
    if opening_measured_m > ym.GRIPPER_OPEN_M - STILL_OPEN_M:
        return "missed"
    return "held"
