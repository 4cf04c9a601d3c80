"""Scripted motions for demonstrations, tests and benchmarks.

They may read ground truth (they stand in for a person at the controls); the robot's own
program never uses this module.

Besides the short demonstration `scripted_motion`, a scripted pick: the robot set down
beside a table (`stand_beside`, with the base placement the robot's own program uses), and
the GraspController (the robot's one arm planner) asked to pick an object whose pose comes
from ground truth (`pick_request`); `run_grasp` plays it in the station, holds the object in
the carry pose and records what happened.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np

from youbot_drake import ticks
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation import base_placement, grasps
from youbot_drake.autonomy.manipulation.base_placement import BasePose, base_pose_beside
from youbot_drake.autonomy.manipulation.grasp_controller import GraspController, GraspRequest
from youbot_drake.autonomy.manipulation.kinematics import ObstacleBox, YoubotKinematics
from youbot_drake.autonomy.manipulation.pick_and_place import GRASP_KINDS, PickPlan, plan_pick


def scripted_motion(t: float):
    """A short demonstration that fits any house: turn on the spot, raise and lower the arm,
    close and open the gripper. Returns (drive twist, arm angles rad, gripper opening m)."""
    rest = np.array(ym.REST_POSE_RAD)
    candle = np.zeros(5)
    drive = (0.0, 0.0, 0.5 if t < 8.0 else 0.0)
    blend = np.clip((t - 1.0) / 3.0, 0.0, 1.0) * np.clip((9.0 - t) / 3.0, 0.0, 1.0)
    arm = rest + blend * (candle - rest)
    gripper = ym.GRIPPER_CLOSED_M if 3.0 < t < 6.0 else ym.GRIPPER_OPEN_M
    return drive, arm, gripper


# ---------------------------------------------------------------------------------------
# Where the base stands: the robot's own base placement, fed with ground truth


def approach_yaw(obj, table_xy) -> float:
    """`base_placement.approach_yaw` for a scenario object, from its ground truth: a box that does
    not stand upright has no yaw to approach along (the table's centre it is)."""
    upright = abs(obj.rpy_deg[0]) <= 1 and abs(obj.rpy_deg[1]) <= 1
    return base_placement.approach_yaw(obj.xyz_m, obj.shape, math.radians(obj.rpy_deg[2]) if upright else None, table_xy)


def _object_and_table(scenario, object_name: str):
    objects = {o.name: o for o in scenario.house.objects}
    if object_name not in objects:
        raise ValueError(f"no object {object_name!r} in scenario {scenario.name!r} "
                         f"(objects: {', '.join(objects)})")
    obj = objects[object_name]
    tables = [t for t in scenario.house.tables if t.name == obj.table]
    if not tables:
        raise ValueError(f"object {object_name!r} is on no table of scenario {scenario.name!r}")
    return obj, tables[0]


def base_pose_for(scenario, object_name: str, **kwargs) -> BasePose:
    """`base_pose_beside` the table of a scenario's object, for a side grasp of it."""
    obj, table = _object_and_table(scenario, object_name)
    return base_pose_beside(table.center_xy, obj.xyz_m, approach_yaw(obj, table.center_xy),
                            table_radius_m=table.diameter_m / 2, **kwargs)


def stand_beside(scenario, object_name: str, **kwargs) -> BasePose:
    """Sets the scenario's robot start (before make_station) to the base pose for grasping
    an object, arm at rest; returns that pose."""
    base = base_pose_for(scenario, object_name, **kwargs)
    scenario.robot_start.xy_m = [base.x_m, base.y_m]
    scenario.robot_start.yaw_deg = base.yaw_deg
    return base


# ---------------------------------------------------------------------------------------
# The scripted pick: the GraspController asked from ground truth, and what happened


def pick_request(scenario, object_name: str, base_pose, request_id: int = 1) -> GraspRequest:
    """A GraspController pick of a scenario's object from ground truth (its pose and size, its
    table), the base standing at `base_pose` (x, y, yaw)."""
    obj, table = _object_and_table(scenario, object_name)
    return GraspRequest(request_id, "pick", tuple(base_pose), tuple(obj.xyz_m), approach_yaw(obj, table.center_xy),
                        object_width_m=min(obj.size_m[:2]), table_top_z_m=table.height_m)


@dc.dataclass
class GraspRecord:
    """What a scripted pick did, sampled at every control step (ground truth).

    Per step: time, the object's position in the gripper_tip frame, the measured opening
    between the pads, the object's height, and whether the object touches the house (floor,
    tables). The controller's ticks at which its stages began (`stage_start_s`: reach, close,
    lift; and "held", the object in the carry pose), the hold's end (`end_s`) and the pick's
    plan (`plan`: made as the controller makes it, for the motions' durations). Over the run:
    every (robot body, other body) pair of names seen in contact, how far each other object
    moved and tilted, the base's largest drift, and the wall time of the simulation (the
    controller's planning, in its first tick, included).
    """

    object_name: str
    base: BasePose
    request: GraspRequest
    stage_start_s: dict
    end_s: float
    plan: PickPlan
    times_s: np.ndarray
    object_in_tip_m: np.ndarray
    opening_m: np.ndarray
    object_z_m: np.ndarray
    object_touches_house: np.ndarray
    robot_contacts: set
    others_moved_m: dict
    others_tilted_rad: dict
    base_drift_m: float
    wall_time_s: float

    @property
    def close_s(self) -> float:
        """When the gripper was told to close."""
        return self.stage_start_s["close"]

    @property
    def lift_start_s(self) -> float:
        return self.stage_start_s["lift"]

    @property
    def lift_top_s(self) -> float:
        """When the straight lift ended (the move to the carry pose follows at once)."""
        return self.lift_start_s + self.plan.lift.duration_s

    @property
    def lift_end_s(self) -> float:
        """When the object was in the carry pose and the grasp checked again."""
        return self.stage_start_s["held"]

    def closed_index(self, still_m: float = 2e-5) -> int:
        """The first step after the close command at which the fingers have stopped moving."""
        after = np.flatnonzero(self.times_s > self.close_s)
        for i in after[1:]:
            if (abs(self.opening_m[i] - self.opening_m[i - 1]) < still_m
                    and self.opening_m[i] < ym.GRIPPER_OPEN_M - 1e-3):
                return int(i)
        raise RuntimeError("the fingers never came to rest after the close command")

    def slip_m(self, at_s: float | None = None) -> float:
        """How far the object moved in the gripper_tip frame from grasp closed to the first step
        at or after `at_s` (default: the end)."""
        i = -1 if at_s is None else int(np.flatnonzero(self.times_s >= at_s - 1e-9)[0])
        return float(np.linalg.norm(self.object_in_tip_m[i] - self.object_in_tip_m[self.closed_index()]))

    def hold_steps(self) -> np.ndarray:
        return self.times_s >= self.lift_end_s

    @property
    def realtime_factor(self) -> float:
        return (self.times_s[-1] - self.times_s[0]) / self.wall_time_s


def _bodies_in_contact(plant, contact_results, inspector):
    pairs = []
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        pairs.append((info.bodyA_index(), info.bodyB_index()))
    for i in range(contact_results.num_hydroelastic_contacts()):
        surface = contact_results.hydroelastic_contact_info(i).contact_surface()
        pairs.append(tuple(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index()
                           for g in (surface.id_M(), surface.id_N())))
    return pairs


def arm_scene(scenario, meshcat=None, sleep_objects: bool = True, kinematics: YoubotKinematics | None = None):
    """The station with a GraspController (on `kinematics`, or its own) on its arm and gripper,
    its request input left free for the caller to fix: (StationSimulation, station, controller)."""
    from pydrake.systems.framework import DiagramBuilder

    from youbot_drake.station.simulation import StationSimulation
    from youbot_drake.station.station import make_station

    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, meshcat=meshcat))
    controller = builder.AddNamedSystem("grasp_controller",
                                        GraspController(scenario.control_period_s, kinematics or YoubotKinematics()))
    for name in ("youbot.arm_position_measured", "youbot.gripper_opening_measured"):
        builder.Connect(station.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("youbot.arm_command", "youbot.gripper_command"):
        builder.Connect(controller.GetOutputPort(name), station.GetInputPort(name))
    return StationSimulation(builder.Build(), station, scenario, sleep_objects=sleep_objects), station, controller


def run_grasp(object_name: str, scenario=None, time_step_s: float | None = None,
              sleep_objects: bool = True, meshcat=None, hold_s: float = 5.0, max_pick_s: float = 30.0) -> GraspRecord:
    """Builds a station with the robot standing beside the object's table (house_2022 by
    default) and a GraspController on its arm and gripper, asks the controller to pick
    `object_name`, holds it `hold_s` in the carry pose once held, and records it all.
    Raises RuntimeError if the pick ends otherwise than "held" or takes over `max_pick_s`."""
    from youbot_drake.station.scenario import load_scenario

    scenario = scenario or load_scenario("house_2022")
    if time_step_s:
        scenario.plant_config.time_step = time_step_s
    base = stand_beside(scenario, object_name)
    kinematics = YoubotKinematics()
    sim, station, controller = arm_scene(scenario, meshcat=meshcat, sleep_objects=sleep_objects, kinematics=kinematics)
    controller_context = controller.GetMyMutableContextFromRoot(sim.context)
    status = controller.GetOutputPort("status")

    plant, plant_context = sim.plant, sim.plant_context
    youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
    robot = set(plant.GetBodyIndices(youbot))
    house = plant.GetBodyByName("house").index()
    target = plant.GetBodyByName(object_name)
    tip = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, youbot)
    others = [plant.GetBodyByName(o.name) for o in scenario.house.objects if o.name != object_name]
    others_start = {b.name(): b.EvalPoseInWorld(plant_context) for b in others}
    opening = station.GetOutputPort("youbot.gripper_opening_measured")
    contacts = station.GetOutputPort("ground_truth.contact_results")
    query = station.GetOutputPort("ground_truth.query_object")
    base_pose = station.GetOutputPort("ground_truth.youbot_pose")
    start_pose = base_pose.Eval(sim.station_context).copy()
    base_start = start_pose[:2]
    request = pick_request(scenario, object_name, start_pose)
    start_arm = station.GetOutputPort("youbot.arm_position_measured").Eval(sim.station_context).copy()
    plan = plan_pick(kinematics, np.array(request.base_pose), np.array(request.target_xyz),
                     request.approach_yaw_rad, request.table_top_z_m, start_arm)
    controller.GetInputPort("request").FixValue(controller_context, request)
    log = {k: [] for k in ("t", "in_tip", "opening", "z", "on_house")}
    robot_contacts = set()
    drift = [0.0]
    stages = {}

    def last_tick_s(sim):
        return sim.time - scenario.control_period_s + ticks.ACTION_S

    def sample(sim):
        X_WO = target.EvalPoseInWorld(plant_context)
        log["t"].append(sim.time)
        log["in_tip"].append((tip.CalcPoseInWorld(plant_context).inverse() @ X_WO).translation())
        log["opening"].append(opening.Eval(sim.station_context)[0])
        log["z"].append(X_WO.translation()[2])
        inspector = query.Eval(sim.station_context).inspector()
        pairs = _bodies_in_contact(plant, contacts.Eval(sim.station_context), inspector)
        log["on_house"].append(any({a, b} == {target.index(), house} for a, b in pairs))
        for a, b in pairs:
            if a in robot or b in robot:
                mine, other = (a, b) if a in robot else (b, a)
                robot_contacts.add((plant.get_body(mine).name(), plant.get_body(other).name()))
        drift[0] = max(drift[0], float(np.linalg.norm(base_pose.Eval(sim.station_context)[:2] - base_start)))
        # A status seen now was set at the controller's tick in the period before.
        now = status.Eval(controller_context)
        if now.state != "idle":
            stages.setdefault(now.message if now.state == "busy" else now.state, last_tick_s(sim))

    start = time.perf_counter()
    period = scenario.control_period_s
    while sim.time < period or status.Eval(controller_context).state == "busy":
        if sim.time > max_pick_s:
            raise RuntimeError(f"the scripted pick of {object_name} is not done after {max_pick_s} s: "
                               f"{status.Eval(controller_context)}")
        sim.advance_to(sim.time + period, sample)
    outcome = status.Eval(controller_context)
    if outcome.state != "held":
        raise RuntimeError(f"the scripted pick of {object_name} ended {outcome.state}: {outcome.message}")
    end_s = last_tick_s(sim) + hold_s
    sim.advance_to(end_s, sample)
    wall = time.perf_counter() - start
    sample(sim)
    moved, tilted = {}, {}
    for b in others:
        X0, X1 = others_start[b.name()], b.EvalPoseInWorld(plant_context)
        moved[b.name()] = float(np.linalg.norm(X1.translation() - X0.translation()))
        tilted[b.name()] = float(np.arccos(np.clip(X0.rotation().col(2) @ X1.rotation().col(2), -1, 1)))
    return GraspRecord(object_name, base, request, stages, end_s, plan, np.array(log["t"]), np.array(log["in_tip"]),
                       np.array(log["opening"]), np.array(log["z"]), np.array(log["on_house"]), robot_contacts,
                       moved, tilted, drift[0], wall)


# ---------------------------------------------------------------------------------------
# The packed table: a pick chosen by the robot's own grasp options and pick order, with the
# other objects as obstacles, then a place; object poses from ground truth


def object_box(obj, X_WO=None) -> ObstacleBox:
    """A scenario object's box (world; a cylinder as its bounding box), at its scenario pose or
    at `X_WO` (a RigidTransform: where the simulation has it now)."""
    from pydrake.math import RigidTransform, RollPitchYaw

    X = X_WO if X_WO is not None else RigidTransform(RollPitchYaw(np.radians(obj.rpy_deg)), obj.xyz_m)
    return ObstacleBox.of(X.translation(), X.rotation(), np.array(obj.size_m) / 2)


def table_boxes(scenario, table_name: str, poses=None):
    """(names, [(ObstacleBox, shape)]) of a table's objects, at their scenario poses or at the
    poses given by name (`poses`: name -> RigidTransform)."""
    objects = [o for o in scenario.house.objects if o.table == table_name]
    return ([o.name for o in objects],
            [(object_box(o, None if poses is None else poses[o.name]), o.shape) for o in objects])


def choose_pick(scenario, table_name: str, object_name: str | None = None, kinds=("side", "top")):
    """The robot's choice on a table from ground truth: the object (the first of
    grasps.pick_order, or `object_name`) and its first free grasp option, with the table.
    Raises ValueError if that object has no free option."""
    table = next(t for t in scenario.house.tables if t.name == table_name)
    names, objects = table_boxes(scenario, table_name)
    order = grasps.pick_order(objects, table.center_xy, table.height_m, table.diameter_m / 2, kinds)
    entry = order[0] if object_name is None else next(e for e in order if names[e.index] == object_name)
    if not entry.free:
        raise ValueError(f"{names[entry.index]} on {table_name} has no free grasp option "
                         f"(blocked by {', '.join(sorted(names[j] for j in entry.blocking))})")
    return names[entry.index], entry.free[0], table


@dc.dataclass
class PickPlaceRecord:
    """What a scripted pick and place did (ground truth), sampled at every control step: time,
    the object's position in the gripper_tip frame, the measured opening, the controller's
    status; the statuses' first ticks (`stage_start_s`, keyed by the busy stage or the end
    state), the pick's and the place's requests, the robot-body contacts seen, how far the
    other objects moved, and the object's final pose."""

    object_name: str
    option: grasps.GraspOption
    pick: GraspRequest
    place: GraspRequest
    stage_start_s: dict
    times_s: np.ndarray
    object_in_tip_m: np.ndarray
    opening_m: np.ndarray
    states: list
    robot_contacts: set
    others_moved_m: dict
    final_pose: object
    wall_time_s: float

    def slip_m(self, from_stage: str, to_stage: str) -> float:
        """How far the object moved in the gripper_tip frame between the first steps of two
        stages (e.g. "lift" and "lower": from the grasp closed to the place's start)."""
        i = int(np.flatnonzero(self.times_s >= self.stage_start_s[from_stage])[0])
        j = int(np.flatnonzero(self.times_s >= self.stage_start_s[to_stage])[0])
        return float(np.linalg.norm(self.object_in_tip_m[j] - self.object_in_tip_m[i]))


def run_packed_pick_and_place(table_name: str = "Table2", object_name=None,
                              kinds=("side", "top"), scenario=None, settle_s: float = 0.5,
                              max_s: float = 60.0) -> PickPlaceRecord:
    """house_2022's packed table: the robot stands where base_pose_beside puts it for the
    chosen grasp (choose_pick), the objects settle (`settle_s`), the GraspController picks the
    object with the others' boxes as obstacles (poses from the simulation, ground truth), then
    places it on the target table, lying as it lay, and goes to rest. The target table is
    moved to the base's other side, where a spot base_placement.PLACE_RADIUS_M from its centre
    is as far from the J0 axis as the object was (driving there is the planner's part, not
    this test's). Raises RuntimeError if a stage ends otherwise or takes over `max_s`."""
    from youbot_drake.station.scenario import load_scenario

    scenario = scenario or load_scenario("house_2022")
    name, option, table = choose_pick(scenario, table_name, object_name, kinds)
    grasp, _ = GRASP_KINDS[option.kind]
    base = base_pose_beside(table.center_xy, option.target_W, option.approach_yaw_rad, reach_m=grasp.base_reach_m,
                            table_radius_m=table.diameter_m / 2)
    target = next(t for t in scenario.house.tables if t.role == "target")
    outward = -np.array([math.cos(option.approach_yaw_rad), math.sin(option.approach_yaw_rad)])
    target.center_xy = list(base.arm_base_xy() + (grasp.base_reach_m + base_placement.PLACE_RADIUS_M) * outward)
    scenario.robot_start.xy_m = [base.x_m, base.y_m]
    scenario.robot_start.yaw_deg = base.yaw_deg
    sim, station, controller = arm_scene(scenario)
    controller_context = controller.GetMyMutableContextFromRoot(sim.context)
    status = controller.GetOutputPort("status")
    request_port = controller.GetInputPort("request")
    plant, plant_context = sim.plant, sim.plant_context
    youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
    robot = set(plant.GetBodyIndices(youbot))
    body = plant.GetBodyByName(name)
    tip = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, youbot)
    names = [o.name for o in scenario.house.objects if o.table == table_name]
    opening = station.GetOutputPort("youbot.gripper_opening_measured")
    contacts = station.GetOutputPort("ground_truth.contact_results")
    query = station.GetOutputPort("ground_truth.query_object")
    pose_port = station.GetOutputPort("ground_truth.youbot_pose")
    period = scenario.control_period_s
    log = {k: [] for k in ("t", "in_tip", "opening", "state")}
    robot_contacts, stages = set(), {}

    def sample(sim):
        X_WO = body.EvalPoseInWorld(plant_context)
        log["t"].append(sim.time)
        log["in_tip"].append((tip.CalcPoseInWorld(plant_context).inverse() @ X_WO).translation())
        log["opening"].append(opening.Eval(sim.station_context)[0])
        now = status.Eval(controller_context)
        log["state"].append(now)
        inspector = query.Eval(sim.station_context).inspector()
        for a, b in _bodies_in_contact(plant, contacts.Eval(sim.station_context), inspector):
            if a in robot or b in robot:
                mine, other = (a, b) if a in robot else (b, a)
                robot_contacts.add((plant.get_body(mine).name(), plant.get_body(other).name()))
        if now.state != "idle":
            stages.setdefault(now.message if now.state == "busy" else now.state,
                              sim.time - period + ticks.ACTION_S)

    def play(request, until: str):
        request_port.FixValue(controller_context, request)
        end = sim.time + max_s
        sim.advance_to(sim.time + period, sample)
        while status.Eval(controller_context).state == "busy":
            if sim.time > end:
                raise RuntimeError(f"the scripted {request.kind} of {name} is not done after {max_s} s")
            sim.advance_to(sim.time + period, sample)
        outcome = status.Eval(controller_context)
        if outcome.state != until:
            raise RuntimeError(f"the scripted {request.kind} of {name} ended {outcome.state}: {outcome.message}")

    start = time.perf_counter()
    sim.advance_to(settle_s, sample)
    settled = {n: plant.GetBodyByName(n).EvalPoseInWorld(plant_context) for n in names}
    _, boxes = table_boxes(scenario, table_name, settled)
    mine = names.index(name)
    box = boxes[mine][0]
    # The option again on the settled pose: the same kind and approach, its target moved.
    now_option = min((o for o in grasps.grasp_options(box, boxes[mine][1], table.height_m, (option.kind,))),
                     key=lambda o: abs(math.remainder(o.approach_yaw_rad - option.approach_yaw_rad, 2 * math.pi)))
    obstacles = tuple(b for j, (b, _) in enumerate(boxes) if j != mine)
    base_now = pose_port.Eval(sim.station_context).copy()
    pick = GraspRequest(1, "pick", tuple(base_now), tuple(now_option.target_W), now_option.approach_yaw_rad,
                        now_option.width_m, table.height_m, grasp_kind=option.kind, obstacles=obstacles,
                        object_box=box)
    play(pick, "held")
    # The place: on the target table, the arm reaching it at the same distance, lying as it lay.
    arm_base = BasePose(*base_now).arm_base_xy()
    to_table = np.asarray(target.center_xy) - arm_base
    place_yaw = math.atan2(to_table[1], to_table[0])
    spot = arm_base + grasp.base_reach_m * np.array([math.cos(place_yaw), math.sin(place_yaw)])
    lying_half_height = float(np.abs(box.pose().rotation().matrix()[2]) @ np.array(box.half_sizes_m))
    place = GraspRequest(2, "place", tuple(pose_port.Eval(sim.station_context)), (*spot, target.height_m +
                         lying_half_height), place_yaw, table_top_z_m=target.height_m)
    play(place, "placed")
    play(GraspRequest(3, "rest"), "at_rest")
    sim.advance_to(sim.time + 1.0, sample)
    wall = time.perf_counter() - start
    moved = {n: float(np.linalg.norm(plant.GetBodyByName(n).EvalPoseInWorld(plant_context).translation()
                                     - settled[n].translation())) for n in names if n != name}
    return PickPlaceRecord(name, now_option, pick, place, stages, np.array(log["t"]), np.array(log["in_tip"]),
                           np.array(log["opening"]), log["state"], robot_contacts, moved,
                           body.EvalPoseInWorld(plant_context), wall)
