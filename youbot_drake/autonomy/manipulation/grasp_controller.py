"""The GraspController system: pick, place, stage, unstage and rest requests in; arm and
gripper commands and a status out. It is the one place the robot's arm motions are planned (the
side- and top-grasp plans, on the robot's own `YoubotKinematics`, clear of the obstacles a
request names, and the platform's stage and unstage plans) and played.

A pick, a place and a rest are each a few stages played one after the other (`STAGES`):
- pick: reach (to the pre-grasp, then the straight approach; open), close (the gripper shuts
  and the fingers are given `close_s` to stop), then the grasp check on the measured opening:
  held -> lift (straight up, then to the carry pose; closed) and a second check that the
  object did not slip out; missed -> back_out (the approach backwards; open);
- place: lower (to above the spot, then straight down; closed), open (for `open_s`), retreat
  (back out along the approach and up; open);
- rest: to_rest, the place plan's last motion after a place, else a joint-space move from
  the arm's current command to ym.REST_POSE_RAD; open;
- stage (the object in hand into a platform slot, platform.py): lower, open, retreat (back
  out and up, then to the carry pose); unstage (out of a slot): as a pick.
An arm motion is held at its end for `settle_s` before what follows reads the encoders.

The state is what a run changes: the commands (discrete, so the plant's steps read them
without calling into Python), the status, and the current job (abstract: the request's id,
the stage, when it began and the trajectories still to play, kept few because Drake copies
abstract state at every update).
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from youbot_drake import ticks
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.arm_motion import ArmMotion, MotionTiming, join, joint_move
from youbot_drake.autonomy.manipulation.kinematics import IkFailure, ObstacleBox, YoubotKinematics
from youbot_drake.autonomy.manipulation.platform import plan_stage, plan_unstage
from youbot_drake.autonomy.manipulation.pick_and_place import (
    GRASP_KINDS,
    HELD_MIN_OPENING_M,
    TOP_CARRY,
    CarryPose,
    SideGrasp,
    TopGrasp,
    grasp_check,
    plan_pick,
    plan_place,
)
from youbot_drake.autonomy.values import Shared

KINDS = ("none", "pick", "place", "rest", "stage", "unstage")
STATES = ("idle", "busy", "held", "missed", "placed", "staged", "at_rest", "failed")


def graspable(width_m: float) -> bool:
    """Whether an object this wide across the fingers (m) fits between the open pads."""
    return 0.0 < width_m < ym.GRIPPER_OPEN_M


@dc.dataclass(frozen=True)
class GraspRequest(Shared):  # of numbers, tuples and frozen boxes
    """What the mission asks of the arm.

    kind "pick": take the object whose estimated centre is `target_xyz` (world, m), from the
    estimated base pose `base_pose` (x m, y m, yaw rad), the gripper moving in along the
    world yaw `approach_yaw_rad`; `object_width_m` is its width across the fingers for the
    grasp check (the smaller side of its footprint), `table_top_z_m` the table top's height.
    kind "place": put the object in hand down with its centre at `target_xyz`, same
    conventions (the width is not used). kind "rest": the arm to its rest pose, gripper open.
    kind "stage": put the object in hand into platform slot `slot` (0 .. 2,
    ym.PLATFORM_SLOTS_B); kind "unstage": take the object in slot `slot` into the hand (its
    width across the fingers `object_width_m`, for the grasp check, as a pick's). Both need
    the object's height `object_height_m`; the base pose, target and table are not used.
    A request whose `id` differs from the last one started starts at once, whatever is
    playing; the same id again is ignored. The default (id 0, kind "none") asks nothing.

    `grasp_kind` (a pick): "side" or "top" (pick_and_place.GRASP_KINDS; grasps.grasp_options
    says which an object offers). A pick's `target_xyz` may lie off the object's centre on the
    approach's line, at its centre's height (GraspOption.target_W: a lying box taken along its
    length is closed on near its end); the place then puts that point over the spot.
    A place puts the object down with the grasp it was picked with (its `grasp_kind` is not
    used). `obstacles` (a pick or a place): the boxes (ObstacleBox, world) the arm keeps clear
    of, the other objects on the table; `object_box` (a pick): the object's own box, kept clear
    of them once lifted and carried to the place. The defaults ask what they always did.
    """

    id: int = 0
    kind: str = "none"
    base_pose: tuple | None = None
    target_xyz: tuple | None = None
    approach_yaw_rad: float = math.nan
    object_width_m: float = math.nan
    table_top_z_m: float = math.nan
    grasp_kind: str = "side"
    obstacles: tuple = ()
    object_box: ObstacleBox | None = None
    slot: int = -1
    object_height_m: float = math.nan

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"GraspRequest.kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind in ("stage", "unstage"):
            self._check_platform()
            return
        if self.grasp_kind not in GRASP_KINDS:
            raise ValueError(f"GraspRequest.grasp_kind: expected one of {', '.join(GRASP_KINDS)}, "
                             f"got {self.grasp_kind!r}")
        if not all(isinstance(o, ObstacleBox) for o in self.obstacles):
            raise ValueError(f"GraspRequest.obstacles: expected ObstacleBoxes, got {self.obstacles!r}")
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if self.object_box is not None and not isinstance(self.object_box, ObstacleBox):
            raise ValueError(f"GraspRequest.object_box: expected an ObstacleBox or None, got {self.object_box!r}")
        if self.kind not in ("pick", "place"):
            return
        for name, size in (("base_pose", 3), ("target_xyz", 3)):
            value = getattr(self, name)
            if value is None or np.shape(value) != (size,) or not np.all(np.isfinite(value)):
                raise ValueError(f"GraspRequest.{name}: a {self.kind} needs {size} finite numbers, got {value!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        for name in ("approach_yaw_rad", "table_top_z_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"GraspRequest.{name}: a {self.kind} needs a finite value, got {getattr(self, name)!r}")
        if self.kind == "pick" and not graspable(self.object_width_m):
            raise ValueError(f"GraspRequest.object_width_m: expected a width between 0 and the gripper's "
                             f"{ym.GRIPPER_OPEN_M} m opening, got {self.object_width_m!r}")

    def _check_platform(self):
        if not 0 <= self.slot < len(ym.PLATFORM_SLOTS_B):
            raise ValueError(f"GraspRequest.slot: a {self.kind} needs a platform slot 0..{len(ym.PLATFORM_SLOTS_B) - 1}, "
                             f"got {self.slot!r}")
        if not 0.0 < self.object_height_m <= ym.PLATFORM_MAX_OBJECT_HEIGHT_M:
            raise ValueError(f"GraspRequest.object_height_m: a {self.kind} needs a height up to "
                             f"{ym.PLATFORM_MAX_OBJECT_HEIGHT_M} m, got {self.object_height_m!r}")
        if self.kind == "unstage" and not graspable(self.object_width_m):
            raise ValueError(f"GraspRequest.object_width_m: expected a width between 0 and the gripper's "
                             f"{ym.GRIPPER_OPEN_M} m opening, got {self.object_width_m!r}")


@dc.dataclass(frozen=True)
class GraspStatus(Shared):  # of numbers and strings
    """How the last request stands. `state`: "idle" (nothing asked yet), "busy", "held" (pick
    or unstage done: the object in hand, the arm in the carry pose), "missed" (pick failed:
    the fingers closed on nothing, or the object slipped out while lifting; the gripper is open and the
    arm backed out, or in the carry pose after a slip), "placed" (the object let go, the arm
    retreated clear of it), "staged" (the object let go in its slot, the arm in the carry
    pose, empty), "at_rest", "failed" (no arm motion was made: `message` says why).
    While busy, `message` names the stage; at the end, what happened (the grasp check's
    reading, the IK failure)."""

    request_id: int = 0
    state: str = "idle"
    message: str = ""


@dc.dataclass(frozen=True)
class GraspSettings:
    """The grasps' geometry (side and top) with their carry poses, the motions' speeds, and the
    controller's waits."""

    grasp: SideGrasp = dc.field(default_factory=SideGrasp)
    carry: CarryPose = dc.field(default_factory=CarryPose)
    top_grasp: TopGrasp = dc.field(default_factory=TopGrasp)
    top_carry: CarryPose = TOP_CARRY
    timing: MotionTiming = dc.field(default_factory=MotionTiming)
    # The gripper closes for this long before the grasp check (s): on table 1's box the
    # fingers stop 0.55 s after the command (tests/test_manipulation.py); the rest is margin.
    close_s: float = 1.2
    # The gripper opens for this long before the arm retreats from a placed object (s).
    open_s: float = 0.8
    # An arm motion is held at its end this long before the encoders are read (s).
    settle_s: float = 0.3

    def of_kind(self, grasp_kind: str) -> tuple[SideGrasp, CarryPose]:
        """The grasp and the carry pose of a request's `grasp_kind`."""
        return (self.grasp, self.carry) if grasp_kind == "side" else (self.top_grasp, self.top_carry)


@dc.dataclass(frozen=True)
class Stage:
    """One stage of a job: the gripper's command while it runs, and what ends it: its arm
    motion's end plus a settle (`settles`), or a wait of `wait` (a GraspSettings field)."""

    gripper_m: float
    settles: bool = False
    wait: str | None = None


STAGES = {
    "reach": Stage(ym.GRIPPER_OPEN_M, settles=True),
    "close": Stage(ym.GRIPPER_CLOSED_M, wait="close_s"),
    "back_out": Stage(ym.GRIPPER_OPEN_M, settles=True),
    "lift": Stage(ym.GRIPPER_CLOSED_M, settles=True),
    "lower": Stage(ym.GRIPPER_CLOSED_M, settles=True),
    "open": Stage(ym.GRIPPER_OPEN_M, wait="open_s"),
    # Nothing is read after these two: no settle.
    "retreat": Stage(ym.GRIPPER_OPEN_M),
    "to_rest": Stage(ym.GRIPPER_OPEN_M),
}


# A value: each stage makes a new Job with a new dict of motions (step_job), and the
# trajectories are only read, so Drake's copies of the state share it (no trajectory copies).
@dc.dataclass(frozen=True)
class Job(Shared):
    """The request being worked on: its id and kind, the stage (a STAGES key, or "done") and
    when it began (s), the arm trajectories of the stages still to play, the width checked at
    a pick, what the grasp check said, and of the object in hand (from the last pick, for the
    place): how far below the tip it is held (m), the grasp kind it was taken with and its box
    in the gripper_tip frame."""

    request_id: int = 0
    kind: str = "none"
    stage: str = "done"
    start_s: float = 0.0
    motions: dict = dc.field(default_factory=dict)
    object_width_m: float = math.nan
    note: str = ""
    grasp_offset_z_m: float | None = None
    grasp_kind: str = "side"
    held_box_G: ObstacleBox | None = None


def start_job(request: GraspRequest, t: float, job: Job, arm_measured, arm_command,
              kin: YoubotKinematics, s: GraspSettings) -> tuple[Job, GraspStatus]:
    """The job for a new request: its plan, made from the arm's measured angles (a pick or a
    place) or its current command (a rest). A plan that cannot be made gives a "failed" job
    and status and no motion."""
    common = dict(request_id=request.id, kind=request.kind, start_s=t, object_width_m=request.object_width_m)
    # What is in hand carries over from the last pick to whatever follows it.
    held = dict(grasp_offset_z_m=job.grasp_offset_z_m, grasp_kind=job.grasp_kind, held_box_G=job.held_box_G)
    try:
        if request.kind in ("pick", "unstage"):
            if request.kind == "pick":
                grasp, carry = s.of_kind(request.grasp_kind)
                plan = plan_pick(kin, np.array(request.base_pose), np.array(request.target_xyz),
                                 request.approach_yaw_rad, request.table_top_z_m, arm_measured, grasp, carry,
                                 s.timing, request.obstacles, request.object_box, request.object_width_m)
            else:  # out of a platform slot, with the side grasp it went in with
                plan = plan_unstage(kin, request.slot, request.object_height_m, arm_measured, s.grasp, s.carry,
                                    s.timing)
            motions = {"reach": join([plan.to_pre_grasp.arm, plan.approach.arm]), "back_out": plan.retreat.arm,
                       "lift": join([plan.lift.arm, plan.to_carry.arm])}
            new = Job(stage="reach", motions=motions, grasp_offset_z_m=plan.grasp_offset_z_m,
                      grasp_kind=request.grasp_kind, held_box_G=plan.held_box_G, **common)
        elif request.kind == "place":
            grasp, carry = s.of_kind(job.grasp_kind)
            plan = plan_place(kin, np.array(request.base_pose), np.array(request.target_xyz), request.approach_yaw_rad,
                              request.table_top_z_m, arm_measured, job.grasp_offset_z_m, grasp, carry, s.timing,
                              request.obstacles, job.held_box_G,
                              job.object_width_m if math.isfinite(job.object_width_m) else ym.GRIPPER_CLOSED_M)
            motions = {"lower": join([plan.to_pre_place.arm, plan.lower.arm]), "retreat": plan.retreat.arm,
                       "to_rest": plan.to_rest.arm}
            new = Job(stage="lower", motions=motions, **held, **common)
        elif request.kind == "stage":
            plan = plan_stage(kin, request.slot, request.object_height_m, arm_measured, job.grasp_offset_z_m,
                              s.grasp, s.carry, s.timing)
            motions = {"lower": join([plan.to_pre_stage.arm, plan.lower.arm]),
                       "retreat": join([plan.retreat.arm, plan.to_carry.arm])}
            new = Job(stage="lower", motions=motions, **held, **common)
        else:
            if job.kind == "place" and job.stage == "done" and "to_rest" in job.motions:
                to_rest = job.motions["to_rest"]  # from where the place's retreat left the arm
            else:
                q = np.asarray(arm_command, dtype=float)
                to_rest = ArmMotion.joined("to_rest", [joint_move(q, ym.REST_POSE_RAD, s.timing)], q,
                                           ym.GRIPPER_OPEN_M, s.timing).arm
            new = Job(stage="to_rest", motions={"to_rest": to_rest}, **held, **common)
    except IkFailure as e:
        return (Job(stage="done", **held, **common),
                GraspStatus(request.id, "failed", f"no arm motion for the {request.kind}: {e}"))
    return new, GraspStatus(request.id, "busy", new.stage)


def step_job(job: Job, t: float, opening_m: float, arm_command, gripper_m: float,
             s: GraspSettings) -> tuple[Job, GraspStatus | None, np.ndarray, float]:
    """One control tick of a job at time t with the gripper's measured opening: the job, its
    status if it changed (None otherwise), the arm command and the gripper command."""
    stage = STAGES[job.stage]
    arm, gripper = np.asarray(arm_command, dtype=float), stage.gripper_m
    elapsed = t - job.start_s
    if stage.wait is None:
        trajectory = job.motions[job.stage]
        end = trajectory.end_time()
        arm = trajectory.value(min(max(elapsed, 0.0), end)).ravel()
        if elapsed <= end + (s.settle_s if stage.settles else 0.0):
            return job, None, arm, gripper
    elif t < job.start_s + getattr(s, stage.wait):
        return job, None, arm, gripper
    return _next(job, t, opening_m, arm, gripper)


def _next(job: Job, t: float, opening_m: float, arm, gripper):
    """What follows a stage that is over."""

    def then(stage: str, drop=(), **changes):
        motions = {k: v for k, v in job.motions.items() if k != job.stage and k not in drop}
        new = dc.replace(job, stage=stage, start_s=t, motions=motions, **changes)
        return new, GraspStatus(job.request_id, "busy", stage), arm, STAGES[stage].gripper_m

    def end(state: str, message: str, gripper_m: float, keep=()):
        motions = {k: v for k, v in job.motions.items() if k in keep}
        new = dc.replace(job, stage="done", start_s=t, motions=motions)
        return new, GraspStatus(job.request_id, state, message), arm, gripper_m

    if job.stage == "reach":
        return then("close")
    if job.stage == "close":
        verdict = grasp_check(opening_m, job.object_width_m)
        note = f"fingers at {opening_m * 1e3:.1f} mm: {verdict}"
        if verdict == "held":
            return then("lift", drop=("back_out",), note=note)
        return then("back_out", drop=("lift",), note=note)
    if job.stage == "back_out":
        return end("missed", job.note, ym.GRIPPER_OPEN_M)
    if job.stage == "lift":
        if opening_m < HELD_MIN_OPENING_M:
            return end("missed", f"slipped out while lifting (fingers at {opening_m * 1e3:.1f} mm)", ym.GRIPPER_OPEN_M)
        return end("held", job.note, gripper)
    if job.stage == "lower":
        return then("open")
    if job.stage == "open":
        return then("retreat")
    if job.stage == "retreat":
        if job.kind == "stage":
            return end("staged", "staged", gripper)
        return end("placed", "placed", gripper, keep=("to_rest",))
    assert job.stage == "to_rest", job.stage
    return end("at_rest", "at rest", gripper)


class GraspController(LeafSystem):
    """Input `request` (a GraspRequest; unconnected: none), the encoders
    `youbot.arm_position_measured` [5] and `youbot.gripper_opening_measured` [1]. Outputs
    `youbot.arm_command` [5 rad], `youbot.gripper_command` [1 m], `status` (a GraspStatus)
    and `tick_seconds` [1]: all copies of its state.

    It ticks every `period_s` at ticks.ACTION_S, after the mission decides, so a request is
    acted on in the control period it is made in. Until a request comes it commands the
    rest pose, gripper open. The kinematics' own plant is scratch space for the IK solves.
    """

    def __init__(self, period_s: float, kinematics: YoubotKinematics, settings: GraspSettings = GraspSettings()):
        super().__init__()
        self._kinematics = kinematics
        self._settings = settings
        self._request = self.DeclareAbstractInputPort("request", AbstractValue.Make(GraspRequest()))
        self._arm_measured = self.DeclareVectorInputPort("youbot.arm_position_measured", 5)
        self._opening = self.DeclareVectorInputPort("youbot.gripper_opening_measured", 1)
        self._arm = self.DeclareDiscreteState(np.array(ym.REST_POSE_RAD))
        self._gripper = self.DeclareDiscreteState([ym.GRIPPER_OPEN_M])
        self._status = self.DeclareAbstractState(AbstractValue.Make(GraspStatus()))
        self._job = self.DeclareAbstractState(AbstractValue.Make(Job()))
        self._timer = ticks.TickTimer(self)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, ticks.ACTION_S, self._update)
        self.DeclareStateOutputPort("youbot.arm_command", self._arm)
        self.DeclareStateOutputPort("youbot.gripper_command", self._gripper)
        self.DeclareStateOutputPort("status", self._status)

    def _update(self, context, state):
        start = time.perf_counter()
        t = context.get_time()
        job = context.get_abstract_state(self._job).get_value()
        status = None
        arm = context.get_discrete_state(self._arm).get_value().copy()
        gripper = float(context.get_discrete_state(self._gripper).get_value()[0])
        request = self._request.Eval(context) if self._request.HasValue(context) else GraspRequest()
        if request.kind != "none" and request.id != job.request_id:
            job, status = start_job(request, t, job, self._arm_measured.Eval(context), arm,
                                    self._kinematics, self._settings)
        if job.stage != "done":
            job, changed, arm, gripper = step_job(job, t, float(self._opening.Eval(context)[0]), arm,
                                                  gripper, self._settings)
            status = changed or status
        if status is not None:
            state.get_mutable_abstract_state(self._status).set_value(status)
        state.get_mutable_abstract_state(self._job).set_value(job)
        state.get_mutable_discrete_state(self._arm).SetFromVector(arm)
        state.get_mutable_discrete_state(self._gripper).SetFromVector([gripper])
        self._timer.record(state, start)
