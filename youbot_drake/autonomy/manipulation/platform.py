"""Staging objects on the platform: the arm motions that put the object in hand into one of the
platform's slots (`plan_stage`) and take it out again (`plan_unstage`).

A slot is part of the robot's own body (YoubotKinematics.slots_in_base, ym.PLATFORM_SLOTS_B),
so nothing here depends on where the base stands. The plans are the side grasp's own: a stage
is `plan_place` into the slot's pocket, an unstage `plan_pick` out of it, each made with the
base at the origin of the plans' world (so that world = base frame raised by
ym.BASE_HEIGHT_M) and the approach along the slot's J0 bearing, with the straight moves
shortened (`PlatformMoves`: the pocket's rim is only 0.01 m high). Their joint-space moves go
through the tuck, 0.25 m out from the J0 axis: the pockets are 0.34-0.40 m out, so the arm turns
about J0 clear of the objects staged in the other slots; `check_slots_clear` checks that
every motion keeps the gripper and the object in hand out of the other pockets.

A stage ends with the gripper empty in the carry pose (J0 = 0), ready to drive or to pick
the next object; an unstage ends as a pick does, the object held in the carry pose.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.arm_motion import ArmMotion, MotionTiming, PlanFailure, joint_path
from youbot_drake.autonomy.manipulation.kinematics import YoubotKinematics, world_from_base
from youbot_drake.autonomy.manipulation.pick_and_place import (
    CarryPose,
    PickPlan,
    SideGrasp,
    carry_configuration,
    plan_pick,
    plan_place,
    tuck_configuration,
)

# The plans' world: the base at its origin, so a point of B is X_WB @ p_B.
BASE_AT_ORIGIN = (0.0, 0.0, 0.0)


@dc.dataclass(frozen=True)
class PlatformMoves:
    """The straight moves at a slot (m), shorter than at a table: the rim is 0.01 m high.
    `lower_m`: down into the pocket; `retreat_up_m`: up after backing out `approach_m`
    (which is also how far back an unstage starts its approach); `lift_m`: up out of the
    pocket.

    Each slot's keep-out (`check_slots_clear`), in its frame: the pocket's outline (its inside
    and the rim's 5 mm walls) and `margin_m` around it, from under its floor plate (0.01 m
    thick) to over the tallest object a slot holds, each by `margin_m` too."""

    approach_m: float = 0.05
    lower_m: float = 0.05
    retreat_up_m: float = 0.03
    lift_m: float = 0.05
    margin_m: float = 0.005

    def grasp(self, grasp: SideGrasp) -> SideGrasp:
        """The side grasp with these moves."""
        return dc.replace(grasp, approach_m=self.approach_m, lower_m=self.lower_m,
                          retreat_up_m=self.retreat_up_m, lift_m=self.lift_m)


@dc.dataclass
class StagePlan:
    """A stage's motions in playing order; the grasp controller opens the gripper (and waits)
    between `lower` and `retreat`: `to_pre_stage` (joint space through the tuck to above the
    pocket; closed), `lower` (straight down until the object's bottom is the place gap above
    the floor; closed), `retreat` (back out along the approach and up; open), `to_carry` (through
    the tuck to the carry pose; open)."""

    slot: int
    to_pre_stage: ArmMotion
    lower: ArmMotion
    retreat: ArmMotion
    to_carry: ArmMotion

    @property
    def motions(self) -> tuple[ArmMotion, ...]:
        return (self.to_pre_stage, self.lower, self.retreat, self.to_carry)


def _slot_target(kin: YoubotKinematics, slot: int, object_height_m: float):
    """The slot's object centre in the plans' world, its floor's height there and its bearing."""
    if not 0 <= slot < len(kin.slots_in_base):
        raise ValueError(f"platform slot: expected 0..{len(kin.slots_in_base) - 1}, got {slot}")
    if not 0.0 < object_height_m <= ym.PLATFORM_MAX_OBJECT_HEIGHT_M:
        raise ValueError(f"platform: object_height_m: expected a height up to "
                         f"{ym.PLATFORM_MAX_OBJECT_HEIGHT_M} m, got {object_height_m!r}")
    X_WS = world_from_base(BASE_AT_ORIGIN) @ kin.slots_in_base[slot]
    floor = X_WS.translation()
    center = floor + [0.0, 0.0, object_height_m / 2]
    yaw = float(np.arctan2(X_WS.rotation().matrix()[1, 0], X_WS.rotation().matrix()[0, 0]))
    return center, float(floor[2]), yaw


# The gripper as points in its tip frame G (z the approach, y the fingers' travel): a grid on
# the box around the open pads (0.025 x 0.094 x 0.045 m about the tip) and one on the palm
# (0.05 x 0.10 x 0.04 m, centred 0.061 m behind the tip).
GRIPPER_POINTS_G = np.array(
    [[x, y, z] for x in (-0.0125, 0.0, 0.0125) for y in (-0.047, 0.0, 0.047) for z in (-0.0225, 0.0, 0.0225)]
    + [[x, y, z] for x in (-0.025, 0.0, 0.025) for y in (-0.05, 0.0, 0.05) for z in (-0.081, -0.041)]).T
# The held object's bottom corners, from its bottom centre (m): 0.05 m wide, turned with the grasp.
HELD_HALF_WIDTH_M = 0.025


def _keep_out(moves: PlatformMoves):
    """A slot's keep-out box in its frame: (low, high) corners."""
    half_x, half_y = (v / 2 + 0.005 + moves.margin_m for v in ym.PLATFORM_POCKET_INSIDE_XY_M)  # the rim's 5 mm walls
    low = np.array([-half_x, -half_y, -0.01 - moves.margin_m])
    return low, np.array([half_x, half_y, ym.PLATFORM_MAX_OBJECT_HEIGHT_M + moves.margin_m])


def check_slots_clear(kin: YoubotKinematics, motion: ArmMotion, slot: int, hang_m: float | None,
                      moves: PlatformMoves = PlatformMoves(), step_s: float = 0.05) -> None:
    """Raises PlanFailure if, anywhere along the motion (sampled every `step_s`), the gripper
    (pads and palm: GRIPPER_POINTS_G) or the bottom of the object in hand (`hang_m` below the
    tip; None for an empty gripper) comes into another slot's keep-out (PlatformMoves)."""
    others = [(j, X.inverse()) for j, X in enumerate(kin.slots_in_base) if j != slot]
    low, high = _keep_out(moves)
    for t in np.arange(0.0, motion.duration_s + step_s / 2, step_s):
        X_BG = kin.tip_in_base(motion.arm_at(t))
        R = X_BG.rotation().matrix()
        points = R @ GRIPPER_POINTS_G + X_BG.translation()[:, None]
        if hang_m is not None:
            along = np.array([R[0, 2], R[1, 2], 0.0]) / max(np.hypot(R[0, 2], R[1, 2]), 1e-9)
            bottom = X_BG.translation() - [0.0, 0.0, hang_m]
            corners = [bottom + HELD_HALF_WIDTH_M * (a * along + f * R[:, 1]) for a in (-1, 1) for f in (-1, 1)]
            points = np.column_stack([points, bottom, *corners])
        for j, X_SB in others:
            p_S = X_SB.rotation().matrix() @ points + X_SB.translation()[:, None]
            inside = np.all((p_S >= low[:, None]) & (p_S <= high[:, None]), axis=0)
            if inside.any():
                where = points[:, int(np.flatnonzero(inside)[0])]
                raise PlanFailure(f"{motion.name}: at {t:.2f} s the gripper comes into platform slot {j} "
                                  f"(at {np.round(where, 3).tolist()}, base frame)")


def plan_stage(kin: YoubotKinematics, slot: int, object_height_m: float, start_q,
               grasp_offset_z_m: float | None = None, grasp: SideGrasp = SideGrasp(),
               carry: CarryPose = CarryPose(), timing: MotionTiming = MotionTiming(),
               moves: PlatformMoves = PlatformMoves()) -> StagePlan:
    """Putting the object in hand (`object_height_m` tall, held `grasp_offset_z_m` below the
    tip as PickPlan.grasp_offset_z_m says; None: as plan_pick grasps) into platform slot
    `slot`, upright, from the arm's current angles `start_q` (the carry pose, usually).
    Raises ValueError for a slot or height out of range, IkFailure / PlanFailure if the arm
    cannot do it."""
    center_W, floor_z, yaw = _slot_target(kin, slot, object_height_m)
    place = plan_place(kin, BASE_AT_ORIGIN, center_W, yaw, floor_z, start_q, grasp_offset_z_m,
                       moves.grasp(grasp), carry, timing)
    q_out = place.retreat.end_q
    to_carry_path = joint_path([q_out, tuck_configuration(kin, q_out[0], carry, grasp),
                                carry_configuration(kin, carry, grasp)], timing)
    to_carry = ArmMotion.joined("to_carry", to_carry_path, q_out, ym.GRIPPER_OPEN_M, timing)
    plan = StagePlan(slot, dc.replace(place.to_pre_place, name="to_pre_stage"), place.lower, place.retreat, to_carry)
    hang = float(place.place_tip_W[2] - moves.grasp(grasp).place_gap_m - floor_z)  # tip to the object's bottom
    for motion, below in ((plan.to_pre_stage, hang), (plan.lower, hang), (plan.retreat, None), (plan.to_carry, None)):
        check_slots_clear(kin, motion, slot, below, moves)
    return plan


def plan_unstage(kin: YoubotKinematics, slot: int, object_height_m: float, start_q,
                 grasp: SideGrasp = SideGrasp(), carry: CarryPose = CarryPose(),
                 timing: MotionTiming = MotionTiming(), moves: PlatformMoves = PlatformMoves()) -> PickPlan:
    """Taking the object staged in platform slot `slot` (`object_height_m` tall) out of its
    pocket, from the arm's current angles `start_q`: a PickPlan (to_pre_grasp, approach, lift,
    to_carry; after a missed grasp, retreat: the approach backwards, then through the tuck to
    the carry pose), the tip closing where plan_pick closes on an object standing on a table
    at the pocket's floor. Raises as plan_stage does."""
    center_W, floor_z, yaw = _slot_target(kin, slot, object_height_m)
    plan = plan_pick(kin, BASE_AT_ORIGIN, center_W, yaw, floor_z, start_q, moves.grasp(grasp), carry, timing)
    # After a miss the arm goes on from the pre-grasp through the tuck to the carry pose: an
    # arm left at the pocket would start the next motion inside its keep-out.
    q_pre = plan.retreat.end_q
    back_path = joint_path([q_pre, tuck_configuration(kin, q_pre[0], carry, grasp),
                            carry_configuration(kin, carry, grasp)], timing)
    back = ArmMotion.joined("retreat", [plan.retreat.arm, *back_path], plan.retreat.start_q,
                            ym.GRIPPER_OPEN_M, timing)
    plan = dc.replace(plan, retreat=back)
    hang = float(plan.grasp_tip_W[2] - floor_z)
    for motion, below in ((plan.to_pre_grasp, None), (plan.approach, None), (plan.retreat, None),
                          (plan.lift, hang), (plan.to_carry, hang)):
        check_slots_clear(kin, motion, slot, below, moves)
    return plan
