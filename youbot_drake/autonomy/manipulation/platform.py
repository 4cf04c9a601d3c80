"""Staging objects on the platform: the arm motions that put the object in hand into one of the
platform's slots (`plan_stage`) and take it out again (`plan_unstage`).

A slot is part of the robot's own body (YoubotKinematics.slots_in_base, ym.PLATFORM_SLOTS_B),
so nothing here depends on where the base stands. The plans are the side grasp's own: a stage
is `plan_place` into the slot's pocket, an unstage `plan_pick` out of it, each made with the
base at the origin of the plans' world (so that world = base frame raised by
ym.BASE_HEIGHT_M) and the approach along the slot's J0 bearing, with the straight moves
shortened (`PlatformMoves`: the pocket's rim is only 0.01 m high). Their joint-space moves go
through the tuck, 0.25 m out from the J0 axis: the pockets are 0.38 m out, so the arm turns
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
    pocket. `keep_out_m`: how far (horizontally) the gripper's centre line and the object in
    hand stay from another slot's centre below the tallest object it may hold (its pocket's
    half diagonal 0.051 m and the palm's half width 0.05 m)."""

    approach_m: float = 0.05
    lower_m: float = 0.05
    retreat_up_m: float = 0.03
    lift_m: float = 0.05
    keep_out_m: float = 0.10
    # Above the tallest object a slot holds, by this much (m), the gripper may pass over it.
    clear_above_m: float = 0.02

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


def check_slots_clear(kin: YoubotKinematics, motion: ArmMotion, slot: int, hang_m: float,
                      moves: PlatformMoves = PlatformMoves(), step_s: float = 0.05) -> None:
    """Raises PlanFailure if, anywhere along the motion, the gripper tip or the bottom of the
    object in hand (`hang_m` below the tip; 0 for an empty gripper) comes within
    `moves.keep_out_m` of another slot's centre (horizontally) lower than the tallest object it
    may hold plus `moves.clear_above_m`."""
    others = [(j, X.translation()) for j, X in enumerate(kin.slots_in_base) if j != slot]
    for t in np.arange(0.0, motion.duration_s + step_s / 2, step_s):
        tip = kin.tip_in_base(motion.arm_at(t)).translation()
        for p in (tip, tip - [0.0, 0.0, hang_m]):
            for j, s in others:
                near = np.hypot(*(p[:2] - s[:2])) < moves.keep_out_m
                if near and p[2] < s[2] + ym.PLATFORM_MAX_OBJECT_HEIGHT_M + moves.clear_above_m:
                    raise PlanFailure(f"{motion.name}: at {t:.2f} s the gripper comes into platform slot {j} "
                                      f"(at {np.round(p, 3).tolist()}, base frame)")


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
    for motion, below in ((plan.to_pre_stage, hang), (plan.lower, hang), (plan.retreat, 0.0), (plan.to_carry, 0.0)):
        check_slots_clear(kin, motion, slot, below, moves)
    return plan


def plan_unstage(kin: YoubotKinematics, slot: int, object_height_m: float, start_q,
                 grasp: SideGrasp = SideGrasp(), carry: CarryPose = CarryPose(),
                 timing: MotionTiming = MotionTiming(), moves: PlatformMoves = PlatformMoves()) -> PickPlan:
    """Taking the object staged in platform slot `slot` (`object_height_m` tall) out of its
    pocket, from the arm's current angles `start_q`: a PickPlan (to_pre_grasp, approach, lift,
    to_carry; retreat after a missed grasp), the tip closing where plan_pick closes on an
    object standing on a table at the pocket's floor. Raises as plan_stage does."""
    center_W, floor_z, yaw = _slot_target(kin, slot, object_height_m)
    plan = plan_pick(kin, BASE_AT_ORIGIN, center_W, yaw, floor_z, start_q, moves.grasp(grasp), carry, timing)
    hang = float(plan.grasp_tip_W[2] - floor_z)
    for motion, below in ((plan.to_pre_grasp, 0.0), (plan.approach, 0.0), (plan.retreat, 0.0),
                          (plan.lift, hang), (plan.to_carry, hang)):
        check_slots_clear(kin, motion, slot, below, moves)
    return plan
