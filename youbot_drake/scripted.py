"""Scripted motions for demonstrations, tests and benchmarks.

They may read ground truth (they stand in for a person at the controls); the robot's own
program never uses this module.

Besides the short demonstration `scripted_motion`, a scripted grasp in joint space: a base
pose beside a table (`base_pose_beside`, from manipulation/grasping.py, which the robot's
own program uses too), arm configurations from Drake's InverseKinematics on the station's
plant (`arm_configuration`), and the timed pick-lift-hold (`grasp_script`).
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.trajectories import PiecewisePolynomial

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation import grasping
from youbot_drake.autonomy.manipulation.grasping import (  # noqa: F401 (chassis_clearance_m: scripted's name, as before)
    BasePose,
    SideGrasp,
    base_pose_beside,
    chassis_clearance_m,
)
from youbot_drake.autonomy.manipulation.kinematics import IkFailure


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
# Where the base stands


# BasePose, chassis_clearance_m and base_pose_beside live in manipulation/grasping.py (the
# robot's own program uses them); this is the ground-truth glue.


def approach_yaw(obj, table_xy) -> float:
    """`grasping.approach_yaw` for a scenario object, from its ground truth: a box that does
    not stand upright has no yaw to approach along (the table's centre it is)."""
    upright = abs(obj.rpy_deg[0]) <= 1 and abs(obj.rpy_deg[1]) <= 1
    return grasping.approach_yaw(obj.xyz_m, obj.shape, math.radians(obj.rpy_deg[2]) if upright else None, table_xy)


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
# Arm configurations (inverse kinematics on the station's plant)


def ik_context(station, base: BasePose):
    """The station's plant and a plant context of it with the base at `base` and every joint
    but the arm's locked, so InverseKinematics solves for the five arm joints alone."""
    plant = station.GetSubsystemByName("plant")
    root = station.CreateDefaultContext()
    plant_context = station.GetMutableSubsystemContext(plant, root)
    youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
    plant.GetJointByName(ym.BASE_X, youbot).set_translation(plant_context, base.x_m)
    plant.GetJointByName(ym.BASE_Y, youbot).set_translation(plant_context, base.y_m)
    plant.GetJointByName(ym.BASE_YAW, youbot).set_angle(plant_context, base.yaw_rad)
    arm = set(ym.ARM_JOINTS)
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if joint.num_positions() > 0 and not (joint.model_instance() == youbot and joint.name() in arm):
            joint.Lock(plant_context)
    return plant, plant_context


def arm_configuration(plant, plant_context, gripper_tip_target, approach_direction, finger_axis=None,
                      seed=None, position_tolerance_m: float = 5e-4,
                      angle_tolerance_rad: float = math.radians(2.0)) -> tuple[np.ndarray, float]:
    """Arm angles (rad, J0..J4) that put the gripper_tip at a world point, approaching along a
    world direction (the tip frame's z) and, if given, with the tip frame's y (the fingers'
    travel) along a world axis, each within `angle_tolerance_rad`. Returns (angles, solve
    time s); of the solutions it prefers the one nearest the seed.

    `plant_context` comes from `ik_context` (all but the arm locked). `seed` (default: the
    context's arm angles) should be a bent arm with the gripper pointing down or out: from
    the straight-up pose SNOPT mostly fails (docs/architecture.md). A 5-joint arm reaches a given approach direction only in the vertical plane through
    its J0 axis, and closes its fingers across that plane at J4 = 0; `base_pose_beside` puts
    the object in that plane. Raises IkFailure naming the target if no solution is found.
    """
    target = np.asarray(gripper_tip_target, dtype=float)
    tip = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME)
    world = plant.world_frame()
    ik = InverseKinematics(plant, plant_context)
    ik.AddPositionConstraint(tip, np.zeros(3), world, target - position_tolerance_m, target + position_tolerance_m)
    ik.AddAngleBetweenVectorsConstraint(world, np.asarray(approach_direction, float), tip, [0.0, 0.0, 1.0],
                                        0.0, angle_tolerance_rad)
    if finger_axis is not None:
        ik.AddAngleBetweenVectorsConstraint(world, np.asarray(finger_axis, float), tip, [0.0, 1.0, 0.0],
                                            0.0, angle_tolerance_rad)
    youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
    arm_index = [plant.GetJointByName(n, youbot).position_start() for n in ym.ARM_JOINTS]
    guess = plant.GetPositions(plant_context).copy()
    if seed is not None:
        guess[arm_index] = seed
    prog = ik.get_mutable_prog()
    # Of the many solutions, the one nearest the seed: successive targets move smoothly.
    prog.AddQuadraticErrorCost(np.eye(5) * 1e-3, guess[arm_index], ik.q()[arm_index])
    prog.SetInitialGuess(ik.q(), guess)
    start = time.perf_counter()
    result = Solve(prog)
    elapsed = time.perf_counter() - start
    if not result.is_success():
        raise IkFailure(f"no arm configuration puts the gripper tip at {np.round(target, 3).tolist()} "
                        f"approaching along {np.round(approach_direction, 2).tolist()} "
                        f"({result.get_solver_id().name()}: {result.get_solution_result()})")
    return result.GetSolution(ik.q())[arm_index], elapsed


# ---------------------------------------------------------------------------------------
# The scripted grasp


@dc.dataclass(frozen=True)
class GraspTiming:
    """Durations (s) of the grasp's phases, in order."""

    settle_s: float = 0.5
    to_pre_grasp_s: float = 3.0
    approach_s: float = 2.0
    close_s: float = 1.0
    lift_s: float = 2.0
    hold_s: float = 5.0
    # Arm targets are sampled this often along each move (then linearly interpolated).
    sample_s: float = 0.1


@dc.dataclass
class GraspScript:
    """A timed pick-lift-hold: `command(t)` gives the arm targets (rad) and the gripper
    opening (m) at time t. The phase times mark when the gripper is told to close and when
    the lift starts and ends; the hold runs from `lift_end_s` to `end_s`."""

    object_name: str
    base: BasePose
    arm: PiecewisePolynomial
    close_s: float
    lift_start_s: float
    lift_end_s: float
    end_s: float
    grasp_point: np.ndarray
    ik_solve_times_s: list[float]

    def command(self, t: float) -> tuple[np.ndarray, float]:
        t = min(max(t, self.arm.start_time()), self.arm.end_time())
        gripper = ym.GRIPPER_CLOSED_M if t >= self.close_s else ym.GRIPPER_OPEN_M
        return self.arm.value(t).ravel(), gripper


def _smoothstep(s):
    return s * s * (3.0 - 2.0 * s)


def side_grasp_point(obj, table, grasp: SideGrasp = SideGrasp()) -> np.ndarray:
    """Where the gripper tip closes on an upright object: its centre, raised if need be to
    keep the gripper clear of the table top."""
    x, y, z = obj.xyz_m
    return np.array([x, y, grasping.tip_height_for(z, table.height_m, grasp)])


def grasp_script(station, scenario, object_name: str, base: BasePose | None = None,
                 grasp: SideGrasp = SideGrasp(), timing: GraspTiming = GraspTiming(),
                 start_arm_rad=None) -> GraspScript:
    """The pick-lift-hold of one object from ground truth, as arm targets in joint space.

    Phases: settle; joint-space move from the start pose to the pre-grasp (`approach_m` back
    along the approach direction, gripper open); a straight-line approach to the grasp point;
    close (the fingers squeeze with their constant force); a straight lift; hold. The straight
    lines are IK solutions at each sample, each seeded from the last, so the joint path follows
    the Cartesian line; each move starts and ends at rest (a smoothstep in time).
    `base` defaults to `base_pose_beside` the object's table; the station must be built with
    the robot standing there (scenario.robot_start).
    """
    obj, table = _object_and_table(scenario, object_name)
    a = approach_yaw(obj, table.center_xy)
    base = base or base_pose_for(scenario, object_name)
    c, s = math.cos(grasp.pitch_down_rad), math.sin(grasp.pitch_down_rad)
    approach = np.array([c * math.cos(a), c * math.sin(a), -s])
    fingers = np.array([-math.sin(a), math.cos(a), 0.0])  # horizontal, across the approach
    grasp_at = side_grasp_point(obj, table, grasp)
    pre_grasp = grasp_at - grasp.approach_m * approach
    lifted = grasp_at + np.array([0.0, 0.0, grasp.lift_m])

    plant, plant_context = ik_context(station, base)
    start = np.radians(scenario.robot_start.arm_deg) if start_arm_rad is None else np.asarray(start_arm_rad)
    solve_times = []

    def solve(point, seed):
        q, dt = arm_configuration(plant, plant_context, point, approach, fingers, seed)
        solve_times.append(dt)
        return q

    # Seed: J0 turned to the object, elbow bent, gripper pointing out and a little down.
    J0 = math.remainder(a - base.yaw_rad, 2 * math.pi)
    q_pre = solve(pre_grasp, np.array([J0, 0.3, 1.2, 0.3, 0.0]))

    def line(p0, p1, q0, duration):
        n = max(2, int(round(duration / timing.sample_s)))
        qs, q = [], q0
        for k in range(1, n + 1):
            q = solve(p0 + _smoothstep(k / n) * (p1 - p0), q)
            qs.append(q)
        return [duration * k / n for k in range(1, n + 1)], qs

    def blend(q0, q1, duration):
        n = max(2, int(round(duration / timing.sample_s)))
        return ([duration * k / n for k in range(1, n + 1)],
                [q0 + _smoothstep(k / n) * (q1 - q0) for k in range(1, n + 1)])

    times, samples = [0.0, timing.settle_s], [start, start]

    def append(segment):
        t0 = times[-1]
        dts, qs = segment
        times.extend(t0 + dt for dt in dts)
        samples.extend(qs)

    append(blend(start, q_pre, timing.to_pre_grasp_s))
    append(line(pre_grasp, grasp_at, q_pre, timing.approach_s))
    close_s = times[-1]
    append(blend(samples[-1], samples[-1], timing.close_s))
    lift_start_s = times[-1]
    append(line(grasp_at, lifted, samples[-1], timing.lift_s))
    lift_end_s = times[-1]
    append(blend(samples[-1], samples[-1], timing.hold_s))
    arm = PiecewisePolynomial.FirstOrderHold(times, np.array(samples).T)
    return GraspScript(object_name, base, arm, close_s, lift_start_s, lift_end_s, times[-1], grasp_at,
                       solve_times)


# ---------------------------------------------------------------------------------------
# Running the scripted grasp and recording what happened (ground truth)


@dc.dataclass
class GraspRecord:
    """What a scripted grasp did, sampled at every control step (ground truth).

    Per step: time, the object's position in the gripper_tip frame, the measured opening
    between the pads, the object's height, and whether the object touches the house (floor,
    tables). Over the run: every (robot body, other body) pair of names seen in contact, how
    far each other object moved and tilted, the base's largest drift, and the wall time of
    the simulation alone.
    """

    script: GraspScript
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

    def closed_index(self, still_m: float = 2e-5) -> int:
        """The first step after the close command at which the fingers have stopped moving."""
        after = np.flatnonzero(self.times_s > self.script.close_s)
        for i in after[1:]:
            if (abs(self.opening_m[i] - self.opening_m[i - 1]) < still_m
                    and self.opening_m[i] < ym.GRIPPER_OPEN_M - 1e-3):
                return int(i)
        raise RuntimeError("the fingers never came to rest after the close command")

    def slip_m(self) -> float:
        """How far the object moved in the gripper_tip frame from grasp closed to the end."""
        return float(np.linalg.norm(self.object_in_tip_m[-1] - self.object_in_tip_m[self.closed_index()]))

    def hold_steps(self) -> np.ndarray:
        return self.times_s >= self.script.lift_end_s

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


def run_grasp(object_name: str, scenario=None, time_step_s: float | None = None,
              sleep_objects: bool = True, meshcat=None) -> GraspRecord:
    """Builds a station with the robot standing beside the object's table (house_2022 by
    default), runs the scripted pick-lift-hold of `object_name` and records it."""
    from pydrake.systems.framework import DiagramBuilder

    from youbot_drake.station.scenario import load_scenario
    from youbot_drake.station.simulation import StationSimulation
    from youbot_drake.station.station import make_station

    scenario = scenario or load_scenario("house_2022")
    if time_step_s:
        scenario.plant_config.time_step = time_step_s
    base = stand_beside(scenario, object_name)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, meshcat=meshcat))
    sim = StationSimulation(builder.Build(), station, scenario, sleep_objects=sleep_objects)
    script = grasp_script(station, scenario, object_name, base)

    plant, plant_context = sim.plant, sim.plant_context
    youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
    robot = set(plant.GetBodyIndices(youbot))
    house = plant.GetBodyByName("house").index()
    target = plant.GetBodyByName(object_name)
    tip = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, youbot)
    others = [plant.GetBodyByName(o.name) for o in scenario.house.objects if o.name != object_name]
    others_start = {b.name(): b.EvalPoseInWorld(plant_context) for b in others}
    ports = {name: station.GetInputPort(f"youbot.{name}") for name in ("arm_command", "gripper_command")}
    opening = station.GetOutputPort("youbot.gripper_opening_measured")
    contacts = station.GetOutputPort("ground_truth.contact_results")
    query = station.GetOutputPort("ground_truth.query_object")
    base_pose = station.GetOutputPort("ground_truth.youbot_pose")
    base_start = base_pose.Eval(sim.station_context)[:2].copy()
    log = {k: [] for k in ("t", "in_tip", "opening", "z", "on_house")}
    robot_contacts = set()
    drift = [0.0]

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

    def on_step(sim):
        sample(sim)
        arm, gripper = script.command(sim.time)
        ports["arm_command"].FixValue(sim.station_context, arm)
        ports["gripper_command"].FixValue(sim.station_context, [gripper])

    start = time.perf_counter()
    sim.advance_to(script.end_s, on_step)
    wall = time.perf_counter() - start
    sample(sim)
    moved, tilted = {}, {}
    for b in others:
        X0, X1 = others_start[b.name()], b.EvalPoseInWorld(plant_context)
        moved[b.name()] = float(np.linalg.norm(X1.translation() - X0.translation()))
        tilted[b.name()] = float(np.arccos(np.clip(X0.rotation().col(2) @ X1.rotation().col(2), -1, 1)))
    return GraspRecord(script, np.array(log["t"]), np.array(log["in_tip"]), np.array(log["opening"]),
                       np.array(log["z"]), np.array(log["on_house"]), robot_contacts, moved, tilted,
                       drift[0], wall)
