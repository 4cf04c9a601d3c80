"""The pick and place plans of the side and top grasps: where the gripper closes on an object and
puts it down, the carry and tuck poses, the arm motions of each, their clearance from the
obstacles the robot was told of, and the check that a grasp holds (from the fingers' measured
opening).

Inputs are what the robot knows: perceived values (an object's centre, a table top's height)
and its estimated base pose; geometry is in the world frame W with the base pose explicit, or
in the base frame B (kinematics.py).

The side grasp (kept from the scripted grasp that works in simulation): the gripper moves in
horizontally, pitched down 20 deg, with the fingers closing horizontally across the
approach; the tip (the pads' centre) closes on the object's centre, raised if need be to
stay 0.035 m above the table top; the arm base stands 0.44 m from the object and the base
turns side-on, so J0 works near +/-90 deg (base_placement.py).

The top grasp (`TopGrasp`) is the same path pitched 55 deg down: the tip comes down onto the
object over a neighbour's top or into a gap the side grasp's wrist would not pass, and it takes
a lying box at its centre across its width (the palm's lowest edge stays 4 mm above the box's
top; at 50 deg it would touch). Why not straight down: with the tip at a lying box's grasp
height (0.215 m) the tool pointing down reaches only 0.12-0.21 m from the J0 axis (measured
with `YoubotKinematics.solve`), inside the chassis' side edge (0.19 m). At 55 deg whole picks
plan with the object 0.24-0.36 m from the J0 axis (table 2's purpleRectangle, measured), so
the base stands closer (`base_reach_m`). Its carry pose (`TOP_CARRY`) is lower, the pitch being
kept from the grasp to the place as the side grasp's is: a held object keeps its attitude, so
a lying box is put down lying.

A pick is four `ArmMotion`s played one after the other (the grasp controller closes the
gripper and checks between the second and the third): `to_pre_grasp` (joint space, open),
`approach` (a straight line to the grasp point), `lift` (straight up), `to_carry`. A place is
four more: `to_pre_place`, `lower` (the gripper then opens), `retreat`, `to_rest`.

Every joint-space move goes through the "tuck": the carry pose turned to the move's J0, the
tip 0.25 m out from the J0 axis and 0.25 m above the base frame (`CarryPose`). The arm
only ever crosses a table's edge in the vertical plane of the approach, where nothing stands
between the robot and the object; it swings about J0 only near the chassis. J1 + J2 + J3
is the same (110 deg, the approach's pitch) at the tuck, the carry pose and every grasp and
place pose, and a straight line in joint space keeps a sum constant: a held object stays
upright through every move.

Obstacles (the other objects' estimated boxes, `ObstacleBox`, world frame): the IK of every
straight-line sample keeps the arm and the open fingers `obstacle_clearance_m` from them (the
lift only out of them: the closed pads are where the object's sides are), and
every motion is sampled (`check_obstacles`) with the fingers as the motion has them and the
held object, if its box is given, in the gripper; a plan that would come closer is refused
(PlanFailure), so the caller tries another grasp or another object.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from youbot_drake import planar
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.arm_motion import (
    ArmMotion,
    MotionTiming,
    PlanFailure,
    check_clear,
    check_obstacles,
    join,
    joint_path,
    tip_line,
)
from youbot_drake.autonomy.manipulation.base_placement import SIDE_REACH_M, BasePose
from youbot_drake.autonomy.manipulation.kinematics import IkFailure, ObstacleBox, YoubotKinematics, world_from_base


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
    # The arm, the fingers and a held object keep this far from every obstacle (m): a few mm
    # of estimate error; the packed table's neighbours stand 2-25 mm from the fingers' path.
    obstacle_clearance_m: float = 0.003
    # How far from the object (horizontally) the base puts the J0 axis for this grasp (m).
    base_reach_m: float = SIDE_REACH_M
    # The same with the arm reaching back over the chassis' rear
    # (base_placement.base_pose_reaching_back; None: this grasp does not): an object too far
    # inside its table for the base standing side-on. Whole picks of house_2022's long lying
    # box plan with the J0 axis 0.46-0.48 m from the grasp point (at 0.49 m the arm does not
    # reach it; measured with plan_pick): the middle, 0.01 m either way for the base's error.
    back_reach_m: float | None = 0.47


@dc.dataclass(frozen=True)
class TopGrasp(SideGrasp):
    """The side grasp's path pitched 55 deg down (module docstring): the same straight approach
    and place, from above; the lift and the place's lowering are 0.06 m: the wrist stands 0.17 m
    above the tip, and 0.10 m up the tip reached nowhere (measured: the arm from J1 to J3 is
    0.29 m). Picks plan
    at 0.24-0.36 m from the J0 axis: the base stands at 0.32 m, room for its error either way
    and 0.05 m between the chassis and the table for an object 0.08 m inside the edge."""

    pitch_down_rad: float = math.radians(55.0)
    lift_m: float = 0.06
    lower_m: float = 0.06
    # Backing out along a 55 deg approach already rises 0.066 m: no more (it would be out of reach).
    retreat_up_m: float = 0.0
    base_reach_m: float = 0.32
    # Its reach is 0.40 m at most (0.51 m the side grasp's): backing the base up gains nothing.
    back_reach_m: float | None = None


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


# The top grasp's carry and tuck: the tip as far out, 0.19 m above the base frame: with the
# approach pitched 55 deg the wrist stands 0.17 m above the tip, and at 0.25 m the arm would
# be stretched past its 0.29 m (J1 to J3). A lying box held there is 0.11 m over the chassis.
TOP_CARRY = CarryPose(reach_m=0.25, height_m=0.19)

# The grasps by the name a request gives (GraspRequest.grasp_kind), with their carry poses.
GRASP_KINDS = {"side": (SideGrasp(), CarryPose()), "top": (TopGrasp(), TOP_CARRY)}


@dc.dataclass
class PickPlan:
    """A pick's motions in playing order (`motions`); the grasp controller closes the gripper (and
    waits, and checks with `grasp_check`) between `approach` and `lift`. If the check says
    "missed", open and play `retreat` instead (the approach backwards, open: the arm ends at
    the pre-grasp pose) and plan again. Kept for the record and for `plan_place`: the grasp
    point and the approach direction (world frame), how far the tip closed above the
    object's centre (`grasp_offset_z_m`, m), and the object's box in the gripper_tip frame
    (`held_box_G`, if its box was given: for the place's clearance checks)."""

    to_pre_grasp: ArmMotion
    approach: ArmMotion
    lift: ArmMotion
    to_carry: ArmMotion
    retreat: ArmMotion
    grasp_tip_W: np.ndarray
    approach_W: np.ndarray
    grasp_offset_z_m: float
    held_box_G: ObstacleBox | None = None

    @property
    def motions(self) -> tuple[ArmMotion, ...]:
        return (self.to_pre_grasp, self.approach, self.lift, self.to_carry)


@dc.dataclass
class PlacePlan:
    """A place's motions in playing order; the grasp controller opens the gripper (and waits) between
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


def approach_direction(yaw_rad: float, pitch_down_rad: float) -> np.ndarray:
    """The unit vector of a horizontal bearing `yaw_rad` pitched down by `pitch_down_rad`."""
    return np.array([*planar.rotate([math.cos(pitch_down_rad), 0.0], yaw_rad), -math.sin(pitch_down_rad)])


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
        self.approach_W = approach_direction(a, grasp.pitch_down_rad)
        # Horizontal, across the approach, on its left: the tip's y with the arm leaning out.
        self.fingers_W = np.array([*planar.rotate([0.0, 1.0], a), 0.0])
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
    x0 = kin.arm_base_in_base[0]
    # Seeded elbow up, J3 turned with the approach's pitch from the side grasp's seed.
    j3 = 0.8 + grasp.pitch_down_rad - SideGrasp.pitch_down_rad
    q = kin.solve([x0 + carry.reach_m, 0.0, carry.height_m], approach_direction(0.0, grasp.pitch_down_rad),
                  [0.0, 1.0, 0.0], seed_q=[0.0, -0.5, 1.8, j3, 0.0])
    q[0] = j0_rad  # J0 turns the whole arm about the vertical: the rest of the pose holds
    return q


# The platform's pockets begin this far from the J0 axis (m): the side slots' 0.34 m less half
# a pocket's length (ym.PLATFORM_SLOTS_POLAR, ym.PLATFORM_POCKET_INSIDE_XY_M): 0.297 m.
POCKETS_FROM_J0_M = min(r for r, _ in ym.PLATFORM_SLOTS_POLAR) - ym.PLATFORM_POCKET_INSIDE_XY_M[0] / 2
# Over the pockets a held object's bottom clears the tallest object a pocket holds by this (m).
OVER_POCKETS_M = 0.02


def carry_for(kin: YoubotKinematics, carry: CarryPose, grasp: SideGrasp, held_box_G: ObstacleBox | None) -> CarryPose:
    """The carry pose (and tuck) for an object held as `held_box_G` (its box in the gripper_tip
    frame; None: not known): `carry` itself, unless at the tuck the object reaches out over
    the platform's pockets (POCKETS_FROM_J0_M from the J0 axis), where it would sweep through
    the objects staged there as the arm turns about J0: then as far out, raised until its
    bottom clears the tallest object a pocket holds by OVER_POCKETS_M. Why: a 0.14 m box held
    near its end (grasps.grasp_options stops the tip short of a lying box's centre) reaches
    0.345 m out at the tuck, its bottom 0.215 m above the base frame against the 0.265 m top of
    a staged 0.10 m cylinder (house_2022: it knocked one off the platform). If the arm does
    not reach that high (the top grasp's pitch), `carry` itself. The pick's and the place's
    plans both ask, so the place starts from the carry pose the pick ended at."""
    if held_box_G is None:
        return carry
    X_BG = kin.tip_in_base(tuck_configuration(kin, 0.0, carry, grasp))
    # Points through the box (every 1 cm or so along each side), those out over the pockets.
    grid = np.stack(np.meshgrid(*(np.linspace(-h, h, max(2, int(round(2 * h / 0.01)) + 1))
                                  for h in held_box_G.half_sizes_m), indexing="ij")).reshape(3, -1)
    points_B = X_BG @ (held_box_G.pose() @ grid)
    out = np.hypot(points_B[0] - kin.arm_base_in_base[0], points_B[1]) > POCKETS_FROM_J0_M
    if not out.any():
        return carry
    over = ym.PLATFORM_FLOOR_Z_M + ym.PLATFORM_MAX_OBJECT_HEIGHT_M + OVER_POCKETS_M
    raised = dc.replace(carry, height_m=carry.height_m + max(0.0, over - float(np.min(points_B[2, out]))))
    try:
        tuck_configuration(kin, 0.0, raised, grasp)
    except IkFailure:
        return carry  # out of reach (the top grasp's): the plans' obstacle checks say if it sweeps one
    return raised


def carry_configuration(kin: YoubotKinematics, carry: CarryPose = CarryPose(),
                        grasp: SideGrasp = SideGrasp()) -> np.ndarray:
    """The arm angles (rad) of the carry pose (J0 = 0)."""
    return tuck_configuration(kin, 0.0, carry, grasp)


def _through_the_tuck(kin: YoubotKinematics, start_q, end_q, carry: CarryPose, grasp: SideGrasp,
                      timing: MotionTiming):
    """The joint path from start_q to end_q through the tuck over the chassis, turning J0 there."""
    return joint_path([start_q, tuck_configuration(kin, start_q[0], carry, grasp),
                       tuck_configuration(kin, end_q[0], carry, grasp), end_q], timing)


class _Obstacles:
    """The obstacles of one plan set on the kinematics (base frame) for as long as the plan is
    made, and taken off after, whatever happens: its context is scratch space."""

    def __init__(self, kin: YoubotKinematics, frames: _Frames, obstacles_W, grasp: SideGrasp):
        self.kin, self.clearance_m = kin, grasp.obstacle_clearance_m
        self.any = bool(obstacles_W)
        kin.set_obstacles([o.moved(frames.X_BW) for o in obstacles_W])
        kin.set_held(None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.kin.set_obstacles(())
        self.kin.set_held(None)
        self.kin.set_fingers(ym.GRIPPER_CLOSED_M)

    @property
    def ik_clearance_m(self) -> float | None:
        """For the straight lines' IK: None (no constraint, the faster solve) without obstacles."""
        return self.clearance_m if self.any else None

    def check(self, motion: ArmMotion, opening_m: float, held_box_G: ObstacleBox | None = None) -> None:
        self.kin.set_fingers(opening_m)
        self.kin.set_held(held_box_G)
        check_obstacles(self.kin, motion, self.clearance_m)


def _to_and_along(kin: YoubotKinematics, f, start_q, first_B, second_B, carry: CarryPose, grasp: SideGrasp,
                  timing: MotionTiming, clear, name: str, gripper_m: float):
    """The move from `start_q` through the tuck to the pose at `first_B` (an ArmMotion named
    `name`, the gripper at `gripper_m`), then the straight tip line on to `second_B`: (that
    motion, the line's trajectory, the angles at its end). A pick's way in and a place's way down."""
    q_first = kin.solve(first_B, f.approach_B, f.fingers_B, min_clearance_m=clear)
    start_q = np.asarray(start_q, dtype=float)
    to_first = ArmMotion.joined(name, _through_the_tuck(kin, start_q, q_first, carry, grasp, timing), start_q,
                                gripper_m, timing)
    line, q_second = tip_line(kin, first_B, second_B, f.approach_B, f.fingers_B, q_first, timing, clear)
    return to_first, line, q_second


def plan_pick(kin: YoubotKinematics, base_pose_xyyaw, object_center_W, approach_yaw_W: float,
              table_top_z: float, start_q, grasp: SideGrasp = SideGrasp(), carry: CarryPose = CarryPose(),
              timing: MotionTiming = MotionTiming(), obstacles_W=(), object_box_W: ObstacleBox | None = None,
              object_width_m: float | None = None) -> PickPlan:
    """The pick of an object with the side grasp (or, given a TopGrasp and TOP_CARRY, the top
    grasp), from the arm's current angles `start_q`.

    Inputs are the robot's estimates: its base pose (x, y, yaw; a BasePose will do), the point
    the tip closes on (`object_center_W`, world, m: the object's centre, or a point off it on
    the approach's line; its height is raised if need be to keep the fingers over the table
    top), the approach's yaw (`approach_yaw`), the table top's height; and, if known, the
    other objects' boxes (`obstacles_W`, world) to keep clear of, the object's own box
    (`object_box_W`: kept clear of them once lifted) and its width across the fingers.
    The arm moves in along the bearing from its J0 axis to the object, which must be within
    `grasp.max_yaw_error_rad` of `approach_yaw_W` (PlanFailure otherwise); the side grasp
    reaches objects 0.40-0.48 m from that axis (`base_pose_beside` puts them at 0.44 m).
    - to_pre_grasp: joint space through the tuck (up over the chassis first, turn there, then
      out in the approach's plane) to `approach_m` back along the approach; open.
    - approach: the tip in a straight line to the grasp point; open.
    - lift: straight up `lift_m`; closed (the gripper closes before it).
    - to_carry: back in to the tuck at the same J0, then turn to the carry pose; closed.
    - retreat (after a missed grasp, instead of lift): the approach backwards; open.
    Raises IkFailure if a pose is out of reach (the base stands wrong), PlanFailure if a
    joint-space move would come too low outside the chassis or a motion too near an obstacle.
    """
    f = _Frames(base_pose_xyyaw, object_center_W, approach_yaw_W, grasp, "pick")
    cx, cy, cz = (float(v) for v in object_center_W)
    grasp_W = np.array([cx, cy, tip_height_for(cz, table_top_z, grasp)])
    pre_W = grasp_W - grasp.approach_m * f.approach_W
    lifted_W = grasp_W + [0.0, 0.0, grasp.lift_m]
    grasp_B, pre_B, lifted_B = f.point_B(grasp_W), f.point_B(pre_W), f.point_B(lifted_W)
    held_opening = ym.GRIPPER_CLOSED_M if object_width_m is None else float(object_width_m)

    with _Obstacles(kin, f, obstacles_W, grasp) as obstacles:
        kin.set_fingers(ym.GRIPPER_OPEN_M)
        clear = obstacles.ik_clearance_m
        to_pre_grasp, in_arm, q_grasp = _to_and_along(kin, f, start_q, pre_B, grasp_B, carry, grasp, timing, clear,
                                                      "to_pre_grasp", ym.GRIPPER_OPEN_M)
        approach = ArmMotion("approach", in_arm, ym.GRIPPER_OPEN_M)
        out_arm = in_arm.Clone()
        out_arm.ReverseTime()
        out_arm.shiftRight(in_arm.end_time())
        retreat = ArmMotion("retreat", out_arm, ym.GRIPPER_OPEN_M)
        # The lift: the object itself starts touching its neighbours (a packed table) and slides
        # up along them, so it is checked from the lift's top on; and the pads closed on it are
        # where its ends are, whatever the margin (table 2's white box stands 5 mm off a pad
        # closed on the purple box): the arm only must not overlap an obstacle.
        kin.set_fingers(held_opening)
        up_arm, q_lifted = tip_line(kin, grasp_B, lifted_B, f.approach_B, f.fingers_B, q_grasp, timing,
                                    None if clear is None else 0.0)
        lift = ArmMotion("lift", up_arm, ym.GRIPPER_CLOSED_M)
        held_box_G = None
        if object_box_W is not None:
            X_WG = f.X_WB @ kin.tip_in_base(q_grasp)
            held_box_G = object_box_W.moved(X_WG.inverse())
        carry = carry_for(kin, carry, grasp, held_box_G)
        to_carry_path = joint_path([q_lifted, tuck_configuration(kin, q_lifted[0], carry, grasp),
                                    carry_configuration(kin, carry, grasp)], timing)
        to_carry = ArmMotion.joined("to_carry", to_carry_path, q_lifted, ym.GRIPPER_CLOSED_M, timing)

        top_B = f.height_B(table_top_z)
        check_clear(kin, to_pre_grasp, top_B + grasp.clearance_m, "the tip")
        hang = grasp_W[2] - table_top_z  # from the tip down to the object's bottom
        check_clear(kin, to_carry, top_B + hang + grasp.clearance_m, "the object's bottom")
        if obstacles.any:
            obstacles.check(to_pre_grasp, ym.GRIPPER_OPEN_M)
            obstacles.check(to_carry, held_opening, held_box_G)
    return PickPlan(to_pre_grasp, approach, lift, to_carry, retreat, grasp_W, f.approach_W, float(grasp_W[2] - cz),
                    held_box_G)


def plan_place(kin: YoubotKinematics, base_pose_xyyaw, place_center_W, approach_yaw_W: float,
               table_top_z: float, start_q, grasp_offset_z_m: float | None = None,
               grasp: SideGrasp = SideGrasp(), carry: CarryPose = CarryPose(),
               timing: MotionTiming = MotionTiming(), obstacles_W=(), held_box_G: ObstacleBox | None = None,
               held_opening_m: float = ym.GRIPPER_CLOSED_M) -> PlacePlan:
    """Putting a held object down with its centre at `place_center_W` (world, m: the spot's x,
    y and the table top plus half the object's height as it is held: upright after a side
    grasp of an upright object, lying after a grasp of a lying one), from the arm's current
    angles `start_q` (the carry pose, usually), with the grasp it was picked with. The object
    is held `grasp_offset_z_m` below the tip (PickPlan.grasp_offset_z_m; None: as plan_pick
    grasps, the tip at its centre or raised to `min_height_above_table_m` over its bottom).
    With `obstacles_W` (world: objects already on the table), the motions keep clear of them,
    the held object too if its box is given (`held_box_G`, PickPlan.held_box_G) and the
    fingers at `held_opening_m` while they hold it.
    - to_pre_place: joint space through the tuck to `lower_m` above the place pose; closed.
    - lower: straight down until the object's bottom is `place_gap_m` above the top; closed.
    - retreat: back out along the approach `approach_m`, then up `retreat_up_m` (if any); open
      (the gripper opens before it).
    - to_rest: joint space through the tuck to ym.REST_POSE_RAD; open.
    Raises IkFailure or PlanFailure as `plan_pick` does.
    """
    f = _Frames(base_pose_xyyaw, place_center_W, approach_yaw_W, grasp, "place")
    carry = carry_for(kin, carry, grasp, held_box_G)
    px, py, pz = (float(v) for v in place_center_W)
    tip_z = tip_height_for(pz, table_top_z, grasp) if grasp_offset_z_m is None else pz + grasp_offset_z_m
    placed_W = np.array([px, py, tip_z + grasp.place_gap_m])
    above_W = placed_W + [0.0, 0.0, grasp.lower_m]
    back_W = placed_W - grasp.approach_m * f.approach_W
    out_W = back_W + [0.0, 0.0, grasp.retreat_up_m]
    above_B, placed_B, back_B, out_B = (f.point_B(p) for p in (above_W, placed_W, back_W, out_W))

    with _Obstacles(kin, f, obstacles_W, grasp) as obstacles:
        clear = obstacles.ik_clearance_m
        kin.set_fingers(held_opening_m)
        kin.set_held(held_box_G)
        to_pre_place, down_arm, q_placed = _to_and_along(kin, f, start_q, above_B, placed_B, carry, grasp, timing,
                                                         clear, "to_pre_place", ym.GRIPPER_CLOSED_M)
        lower = ArmMotion("lower", down_arm, ym.GRIPPER_CLOSED_M)
        kin.set_fingers(ym.GRIPPER_OPEN_M)
        kin.set_held(None)
        back_arm, q_out = tip_line(kin, placed_B, back_B, f.approach_B, f.fingers_B, q_placed, timing, clear)
        up_arm = None
        if grasp.retreat_up_m > 0:
            up_arm, q_out = tip_line(kin, back_B, out_B, f.approach_B, f.fingers_B, q_out, timing, clear)
        retreat = ArmMotion("retreat", join([back_arm, up_arm]), ym.GRIPPER_OPEN_M)
        rest = np.array(ym.REST_POSE_RAD)
        to_rest_path = joint_path([q_out, tuck_configuration(kin, q_out[0], carry, grasp),
                                   tuck_configuration(kin, 0.0, carry, grasp), rest], timing)
        to_rest = ArmMotion.joined("to_rest", to_rest_path, q_out, ym.GRIPPER_OPEN_M, timing)

        top_B = f.height_B(table_top_z)
        hang = placed_W[2] - grasp.place_gap_m - table_top_z  # from the tip down to the object's bottom
        check_clear(kin, to_pre_place, top_B + hang + grasp.clearance_m, "the object's bottom")
        check_clear(kin, to_rest, top_B + grasp.clearance_m, "the tip")
        if obstacles.any:
            obstacles.check(to_pre_place, held_opening_m, held_box_G)
            obstacles.check(to_rest, ym.GRIPPER_OPEN_M)
    return PlacePlan(to_pre_place, lower, retreat, to_rest, placed_W, f.approach_W)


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
    stopped (wait for them: GraspSettings.close_s) and the object's width across the fingers.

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
