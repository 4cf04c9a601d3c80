"""The platform: its slots in the model and in the robot's own kinematics, the stage and unstage
plans for each slot (IK), the grasp controller's stage and unstage requests through its ports,
and what the sensors make of objects staged on it."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.arm_motion import ArmMotion, MotionTiming, PlanFailure, joint_move
from youbot_drake.autonomy.manipulation.grasp_controller import GraspRequest
from youbot_drake.autonomy.manipulation.base_placement import approach_yaw, base_pose_beside, place_spots
from youbot_drake.autonomy.manipulation.pick_and_place import SideGrasp, carry_configuration, plan_pick, plan_place
from youbot_drake.autonomy.manipulation.platform import PlatformMoves, check_slots_clear, plan_stage, plan_unstage
from youbot_drake.station.scenario import parse_scenario
from youbot_drake.station.station import make_station

from test_grasp_controller import TABLE1, TABLE_TOP_Z, TARGET_TABLE, Bench, held

SLOTS = range(len(ym.PLATFORM_SLOTS_B))
HEIGHTS_M = (0.06, 0.10, 0.14)  # the course's shortest, a cylinder's and the tallest box


def staged_scenario(objects, arm_deg=None):
    """An open floor (nothing to see, room to drive), the robot at the origin facing +x and
    `objects` [(name, "box" | "cylinder", height m)] standing in slots 0, 1, ... (0.05 m wide,
    0.15 kg, 0.5 mm above the pocket's floor, turned with it); the arm at `arm_deg` (default:
    the carry pose, as while driving)."""
    from youbot_drake.autonomy.manipulation.kinematics import YoubotKinematics, world_from_base

    arm_deg = np.degrees(carry_configuration(YoubotKinematics())) if arm_deg is None else arm_deg
    X_WB = world_from_base((0.0, 0.0, 0.0))
    lines = []
    for (name, shape, h), (x, y, z, yaw) in zip(objects, ym.PLATFORM_SLOTS_B):
        p = X_WB @ np.array([x, y, z + h / 2 + 0.0005])
        lines.append(f"  - {{name: {name}, shape: {shape}, size_m: [0.05, 0.05, {h}], mass_kg: 0.15, "
                     f"xyz_m: {[float(v) for v in p]}, rpy_deg: [0, 0, {math.degrees(yaw)}]}}")
    return parse_scenario("name: staged\nhouse:\n  size_m: 30\n  objects:\n" + "\n".join(lines)
                          + f"\nrobot_start: {{xy_m: [0, 0], yaw_deg: 0, arm_deg: {[float(v) for v in arm_deg]}}}\n")


# ---------------------------------------------------------------- the slots in the model


def test_the_models_slot_frames_are_the_slots_fact(kin):
    assert len(kin.slots_in_base) == len(ym.PLATFORM_SLOTS_B) == 3
    for X_BS, (x, y, z, yaw) in zip(kin.slots_in_base, ym.PLATFORM_SLOTS_B):
        np.testing.assert_allclose(X_BS.translation(), [x, y, z], atol=1e-5)
        assert math.atan2(X_BS.rotation().matrix()[1, 0], X_BS.rotation().matrix()[0, 0]) == pytest.approx(yaw, abs=1e-5)
        # Each pocket faces the J0 axis: the slot's yaw is its bearing from the axis.
        assert math.atan2(y, x - ym.ARM_BASE_X_M) == pytest.approx(yaw, abs=1e-9)


def test_each_pocket_is_a_floor_at_the_slot_and_a_low_rim_around_it(house):
    station = make_station(house)
    plant = station.GetSubsystemByName("plant")
    inspector = station.GetSubsystemByName("scene_graph").model_inspector()
    base = plant.GetBodyByName(ym.BASE_LINK)
    pieces = {inspector.GetName(g).split("::")[-1]: g for g in plant.GetCollisionGeometriesForBody(base)}
    for frame, (x, y, z, yaw) in zip(ym.PLATFORM_SLOT_FRAMES, ym.PLATFORM_SLOTS_B):
        X_BS = plant.GetFrameByName(frame).GetFixedPoseInBodyFrame()
        inner = []
        for side in ("floor", "front", "back", "left", "right"):
            g = pieces[f"{frame}_{side}"]
            X_SG = X_BS.inverse() @ inspector.GetPoseInFrame(g)
            half = np.array(inspector.GetShape(g).size()) / 2
            low, high = X_SG.translation() - half, X_SG.translation() + half  # axis-aligned in the slot frame
            if side == "floor":
                assert high[2] == pytest.approx(0.0, abs=1e-9)  # the floor's top is the slot
                continue
            assert low[2] == pytest.approx(0.0, abs=1e-9) and high[2] == pytest.approx(ym.PLATFORM_RIM_HEIGHT_M)
            axis = 0 if side in ("front", "back") else 1
            inner.append(min(abs(low[axis]), abs(high[axis])) * 2)
        np.testing.assert_allclose(inner, np.repeat(ym.PLATFORM_POCKET_INSIDE_XY_M, 2), atol=1e-9)
        # Inside the chassis' outline, seen from above.
        corners = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * (np.array(ym.PLATFORM_POCKET_INSIDE_XY_M) / 2 + 0.005)
        c, s = math.cos(yaw), math.sin(yaw)
        xy = corners @ np.array([[c, s], [-s, c]]) + [x, y]
        assert np.all(np.abs(xy[:, 0]) <= ym.CHASSIS_HALF_LENGTH_M) and np.all(np.abs(xy[:, 1]) <= ym.CHASSIS_HALF_WIDTH_M)


# ---------------------------------------------------------------- the plans (IK), slot by slot


@pytest.fixture(scope="module")
def plans(kin):
    carry = carry_configuration(kin)
    out = {}
    for slot in SLOTS:
        for h in HEIGHTS_M:
            stage = plan_stage(kin, slot, h, carry)
            out[slot, h] = stage, plan_unstage(kin, slot, h, stage.to_carry.end_q)
    return out


def _hang(h):
    """How far below the tip the side grasp holds an object h tall on its bottom (m)."""
    return max(h / 2, SideGrasp().min_height_above_table_m)


@pytest.mark.parametrize("slot", SLOTS)
@pytest.mark.parametrize("height_m", HEIGHTS_M)
def test_a_stage_lowers_the_object_upright_to_5_mm_above_its_slot(plans, kin, slot, height_m):
    stage, _ = plans[slot, height_m]
    x, y, z, yaw = ym.PLATFORM_SLOTS_B[slot]
    X_BG = kin.tip_in_base(stage.lower.end_q)
    gap = SideGrasp().place_gap_m
    np.testing.assert_allclose(X_BG.translation(), [x, y, z + _hang(height_m) + gap], atol=1e-3)
    # The approach is the side grasp's, along the slot's bearing: the object is held upright.
    approach = X_BG.rotation().col(2)
    pitch = SideGrasp().pitch_down_rad
    np.testing.assert_allclose(approach, [math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw),
                                          -math.sin(pitch)], atol=0.01)
    # It ends empty in the carry pose, ready to drive or pick the next one.
    np.testing.assert_allclose(stage.to_carry.end_q, carry_configuration(kin), atol=1e-9)
    assert stage.retreat.gripper_m == stage.to_carry.gripper_m == ym.GRIPPER_OPEN_M


@pytest.mark.parametrize("slot", SLOTS)
@pytest.mark.parametrize("height_m", HEIGHTS_M)
def test_an_unstage_closes_where_the_stage_let_go_and_lifts_it_out(plans, kin, slot, height_m):
    stage, unstage = plans[slot, height_m]
    x, y, z, _ = ym.PLATFORM_SLOTS_B[slot]
    grasp = kin.tip_in_base(unstage.approach.end_q).translation()
    np.testing.assert_allclose(grasp, [x, y, z + _hang(height_m)], atol=1e-3)
    let_go = kin.tip_in_base(stage.lower.end_q).translation()
    # The object dropped the gap (each pose within the IK tolerance, 0.5 mm an axis, and the
    # solver's own slack on it).
    assert grasp[2] == pytest.approx(let_go[2] - SideGrasp().place_gap_m, abs=3 * kin.position_tolerance_m)
    lifted = kin.tip_in_base(unstage.lift.end_q).translation()
    np.testing.assert_allclose(lifted - grasp, [0.0, 0.0, PlatformMoves().lift_m], atol=1e-3)
    np.testing.assert_allclose(unstage.to_carry.end_q, carry_configuration(kin), atol=1e-9)
    # The place that follows holds it as a pick from a table does: the tip above its centre by this.
    assert unstage.grasp_offset_z_m == pytest.approx(_hang(height_m) - height_m / 2, abs=1e-9)


@pytest.mark.parametrize("slot", SLOTS)
def test_the_motions_stay_inside_the_joint_limits_and_above_the_rim(plans, kin, slot):
    for h in HEIGHTS_M:
        stage, unstage = plans[slot, h]
        for motion in (*stage.motions, *unstage.motions):
            for t in np.linspace(0.0, motion.duration_s, 40):
                q = motion.arm_at(t)
                for value, (low, high) in zip(q, ym.ARM_LIMITS_RAD):
                    assert low - 1e-6 <= value <= high + 1e-6, (motion.name, t, q)
        # In the pocket the pads (0.0194 m below the tip at most) pass over the rim.
        for motion in (stage.lower, unstage.approach):
            lowest = min(kin.tip_in_base(motion.arm_at(t)).translation()[2] for t in np.linspace(0, motion.duration_s, 20))
            assert lowest - 0.0194 > ym.PLATFORM_FLOOR_Z_M + ym.PLATFORM_RIM_HEIGHT_M + 0.003


def test_a_motion_through_another_slot_is_refused(kin, plans):
    stage0, _ = plans[0, 0.06]
    stage1, _ = plans[1, 0.06]
    # Straight from slot 0's pocket to slot 1's, low: through nothing but the pockets.
    across = ArmMotion("across", joint_move(stage0.lower.end_q, stage1.lower.end_q, MotionTiming()), 0.0)
    with pytest.raises(PlanFailure, match="platform slot"):
        check_slots_clear(kin, across, 0, 0.035)


def test_table_picks_places_and_rest_keep_out_of_every_slot(kin, house):
    """What the arm does at the tables cannot knock a staged object: table 1's picks (from the
    rest pose and from the carry pose) and the target table's places, and the moves between
    the carry and the rest poses."""
    carry = carry_configuration(kin)
    rest = np.array(ym.REST_POSE_RAD)
    for obj in house.house.objects[:5]:  # table 1's
        center = np.array(obj.xyz_m)
        a = approach_yaw(center, obj.shape, math.radians(obj.rpy_deg[2]), TABLE1)
        base = base_pose_beside(TABLE1, center, a).as_array()
        for start in (rest, carry):
            pick = plan_pick(kin, base, center, a, TABLE_TOP_Z, start)
            hang = pick.grasp_tip_W[2] - TABLE_TOP_Z
            for motion, below in ((pick.to_pre_grasp, None), (pick.approach, None), (pick.retreat, None),
                                  (pick.lift, hang), (pick.to_carry, hang)):
                check_slots_clear(kin, motion, -1, below)
    for spot in place_spots(TARGET_TABLE, 5):
        a = approach_yaw(spot, "cylinder", None, TARGET_TABLE)
        base = base_pose_beside(TARGET_TABLE, spot, a).as_array()
        place = plan_place(kin, base, [*spot, TABLE_TOP_Z + 0.05], a, TABLE_TOP_Z, carry)
        for motion, below in ((place.to_pre_place, 0.05), (place.lower, 0.05), (place.retreat, None),
                              (place.to_rest, None)):
            check_slots_clear(kin, motion, -1, below)
    for q0, q1 in ((carry, rest), (rest, carry)):
        check_slots_clear(kin, ArmMotion("between", joint_move(q0, q1, MotionTiming()), 0.0), -1, None)


@pytest.mark.parametrize("slot, height_m, match", [(3, 0.06, "slot"), (-1, 0.06, "slot"), (0, 0.2, "object_height_m")])
def test_a_slot_or_height_out_of_range_is_refused(kin, slot, height_m, match):
    with pytest.raises(ValueError, match=match):
        plan_stage(kin, slot, height_m, carry_configuration(kin))


# ---------------------------------------------------------------- the grasp controller's requests


def test_stage_lowers_opens_retreats_to_the_carry_pose_and_unstage_takes_it_back(kin, house):
    bench = Bench(kin)
    held(bench, house)  # table 1's redRectangle, 0.06 m, held 0.005 m above its centre
    carry = carry_configuration(kin)
    stage = plan_stage(kin, 1, 0.06, carry, grasp_offset_z_m=0.005)
    bench.request(GraspRequest(2, "stage", slot=1, object_height_m=0.06))
    bench.until_stage("open")
    np.testing.assert_allclose(bench.arm, stage.lower.end_q, atol=1e-9)
    assert bench.gripper == ym.GRIPPER_OPEN_M
    bench.until_state("staged")
    assert bench.messages()[-4:] == ["lower", "open", "retreat", "staged"]
    np.testing.assert_allclose(bench.arm, carry, atol=1e-9)
    bench.opening_m = ym.GRIPPER_OPEN_M
    bench.request(GraspRequest(3, "unstage", slot=1, object_height_m=0.06, object_width_m=0.05))
    bench.until_stage("close")
    unstage = plan_unstage(kin, 1, 0.06, carry)
    np.testing.assert_allclose(bench.arm, unstage.approach.end_q, atol=1e-9)
    bench.opening_m = 0.0491
    bench.until_state("held")
    assert bench.messages()[-4:] == ["reach", "close", "lift", "held"]
    np.testing.assert_allclose(bench.arm, carry, atol=1e-9)


def test_an_empty_slot_unstaged_is_a_miss_that_ends_in_the_carry_pose_so_the_next_slot_can_be_unstaged(kin):
    bench = Bench(kin)
    carry = carry_configuration(kin)
    bench.request(GraspRequest(1, "stage", slot=0, object_height_m=0.12))  # the arm from rest to slot 0 and back
    bench.until_state("staged")
    bench.request(GraspRequest(2, "unstage", slot=0, object_height_m=0.12, object_width_m=0.05))
    bench.until_stage("close")
    bench.opening_m = 0.0
    bench.until_state("missed")
    assert bench.gripper == ym.GRIPPER_OPEN_M
    # Backed out of the pocket and on to the carry pose: an arm left at slot 0's pocket would
    # start the next slot's unstage inside slot 0's keep-out, and no motion could be planned.
    np.testing.assert_allclose(bench.arm, carry, atol=1e-9)
    bench.opening_m = ym.GRIPPER_OPEN_M
    bench.request(GraspRequest(3, "unstage", slot=1, object_height_m=0.06, object_width_m=0.05))
    bench.until_stage("close")
    assert bench.status.state == "busy"


@pytest.mark.parametrize("slot", SLOTS)
def test_an_unstage_backs_out_through_the_tuck_clear_of_the_other_slots(plans, kin, slot):
    _, unstage = plans[slot, 0.14]
    np.testing.assert_allclose(unstage.retreat.start_q, unstage.approach.end_q, atol=1e-9)
    np.testing.assert_allclose(unstage.retreat.end_q, carry_configuration(kin), atol=1e-9)
    check_slots_clear(kin, unstage.retreat, slot, None)


@pytest.mark.parametrize("changes, match", [
    (dict(kind="stage", slot=-1), "slot"),
    (dict(kind="unstage", slot=3), "slot"),
    (dict(kind="stage", object_height_m=math.nan), "object_height_m"),
    (dict(kind="unstage", object_width_m=0.08), "object_width_m"),
])
def test_a_malformed_platform_request_is_refused_naming_the_field(changes, match):
    fields = dict(id=1, kind="stage", slot=0, object_height_m=0.06, object_width_m=0.05)
    fields.update(changes)
    with pytest.raises(ValueError, match=match):
        GraspRequest(**fields)


# ---------------------------------------------------------------- the sensors and staged objects


def test_the_lidar_and_the_camera_looking_to_the_side_do_not_see_staged_objects(kin):
    """Three objects in the slots, on an open floor with nothing else to see: every lidar ray
    misses, and no camera point lies over the chassis (turned up to 90 deg, 45 deg view)."""
    scenario = staged_scenario([("tall", "box", 0.14), ("short", "box", 0.06), ("cyl", "cylinder", 0.10)])
    scenario.sensors.camera.mode = "continuous"
    scenario.sensors.camera.color = False
    station = make_station(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(0.2)
    assert not np.any(station.GetOutputPort("hokuyo.hit").Eval(context))
    for yaw in np.radians([-90, -45, 0, 45, 90]):
        station.GetInputPort("youbot.camera_yaw_command").FixValue(context, [yaw])
        simulator.AdvanceTo(context.get_time() + 0.5)
        measured = station.GetOutputPort("youbot.camera_yaw_measured").Eval(context)[0]
        p_S = station.GetOutputPort("camera.points").Eval(context).reshape(3, -1)
        seen = p_S[:, np.all(np.isfinite(p_S), axis=0)]
        X_BS = kin.camera_in_base(measured)
        p_B = X_BS.rotation().matrix() @ seen + X_BS.translation()[:, None]
        over_chassis = ((np.abs(p_B[0]) <= ym.CHASSIS_HALF_LENGTH_M) & (np.abs(p_B[1]) <= ym.CHASSIS_HALF_WIDTH_M)
                        & (p_B[2] > 0.0))
        assert seen.shape[1] > 100  # the floor
        assert not over_chassis.any(), math.degrees(yaw)


# ---------------------------------------------------------------- in simulation


class Drive:
    """A station with objects standing in the slots (`staged_scenario`), driven by a list of
    (twist, seconds) at the driver's caps; records each object's pose in its slot's frame and
    its tilt at every control step after `settle_s`, and the base's speed and yaw rate."""

    def __init__(self, objects, legs, settle_s=0.5):
        from pydrake.systems.framework import DiagramBuilder

        from youbot_drake.station.simulation import StationSimulation

        scenario = staged_scenario(objects)
        builder = DiagramBuilder()
        station = builder.AddSystem(make_station(scenario))
        self.sim = StationSimulation(builder.Build(), station, scenario)
        plant, c = self.sim.plant, self.sim.plant_context
        bodies = [plant.GetBodyByName(name) for name, _, _ in objects]
        slots = [plant.GetFrameByName(f) for f in ym.PLATFORM_SLOT_FRAMES]
        drive = station.GetInputPort("youbot.drive_command")
        ends = np.cumsum([settle_s] + [d for _, d in legs])
        twists = [(0.0, 0.0, 0.0)] + [t for t, _ in legs]
        self.in_slot, self.tilt, self.speed = [], [], []
        base_joints = [plant.GetJointByName(j) for j in ym.BASE_JOINTS]

        def step(sim):
            i = min(int(np.searchsorted(ends, sim.time + 1e-9, side="right")), len(twists) - 1)
            drive.FixValue(sim.station_context, np.array(twists[i], dtype=float))
            vx, vy, wz = (j.GetOneVelocity(c) for j in base_joints)
            self.speed.append((math.hypot(vx, vy), abs(wz)))
            if sim.time >= settle_s - 1e-9:
                X = [s.CalcPoseInWorld(c).inverse() @ b.EvalPoseInWorld(c) for s, b in zip(slots, bodies)]
                self.in_slot.append([x.translation() for x in X])
                self.tilt.append([math.acos(min(1.0, x.rotation().matrix()[2, 2])) for x in X])

        self.sim.advance_to(ends[-1], step)
        self.in_slot, self.tilt, self.speed = np.array(self.in_slot), np.array(self.tilt), np.array(self.speed)

    def slip_m(self):
        """Each object's largest distance from where it stood in its slot after settling."""
        return np.linalg.norm(self.in_slot - self.in_slot[0], axis=2).max(axis=0)


@pytest.mark.slow
def test_staged_objects_stay_within_5_mm_of_their_slots_through_a_drive_at_the_caps():
    v, w = 0.6, 0.5  # the driver's caps (BaseLimits): every leg starts and stops at the accel cap
    square = [((v, 0, 0), 3.0), ((0, 0, 0), 1.5), ((0, v, 0), 3.0), ((0, 0, 0), 1.5),
              ((-v, 0, 0), 3.0), ((0, 0, 0), 1.5), ((0, -v, 0), 3.0), ((0, 0, 0), 1.5)]
    turns = [((0, 0, w), 4.0), ((0, 0, 0), 1.5), ((0, 0, -w), 4.0), ((0, 0, 0), 1.5), ((v, 0, w), 4.0), ((0, 0, 0), 1.5)]
    run = Drive([("tall", "box", 0.14), ("short", "box", 0.06), ("cyl", "cylinder", 0.10)], square + turns)
    slip = run.slip_m()
    print(f"\nslip in the slots (mm): {np.round(slip * 1e3, 2).tolist()}, largest tilt "
          f"{math.degrees(run.tilt.max()):.2f} deg, top speeds {run.speed.max(axis=0).round(2).tolist()}")
    assert run.speed[:, 0].max() > 0.58 and run.speed[:, 1].max() > 0.48  # it drove at the caps
    assert np.all(slip < 5e-3)
    assert run.tilt.max() < math.radians(1.0)
    # Standing on the floor of their pockets, near the middle.
    heights = np.array([0.14, 0.06, 0.10])
    assert np.all(np.abs(run.in_slot[-1][:, 2] - heights / 2) < 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("short_m", [0.0, 0.012])
def test_in_the_station_a_picked_object_is_staged_and_taken_back(short_m):
    """house_2022, the robot beside table 1: the grasp controller picks redRectangle, stages it
    in slot 0 and unstages it; the object stands upright in its pocket between the two. With
    `short_m`, the pick aims that far short of the object's centre along the approach (an
    estimate's error): the object is held that far ahead of the tip, and so let go that far
    out from the slot's centre, still on the pocket's floor, not on its rim."""
    import dataclasses as dc

    from youbot_drake import scripted
    from youbot_drake.station.scenario import load_scenario

    scenario = load_scenario("house_2022")
    base = scripted.stand_beside(scenario, "redRectangle")
    sim, station, controller = scripted.arm_scene(scenario)
    c = controller.GetMyMutableContextFromRoot(sim.context)
    status = controller.GetOutputPort("status")
    plant = sim.plant
    body, slot, tip = (plant.GetBodyByName("redRectangle"), plant.GetFrameByName(ym.PLATFORM_SLOT_FRAMES[0]),
                       plant.GetFrameByName(ym.GRIPPER_TIP_FRAME))

    def run(request, max_s=30.0):
        controller.GetInputPort("request").FixValue(c, request)
        start = sim.time
        while sim.time < start + 0.1 or status.Eval(c).state == "busy":
            assert sim.time < start + max_s, status.Eval(c)
            sim.advance_to(sim.time + scenario.control_period_s)
        return status.Eval(c)

    pick = scripted.pick_request(scenario, "redRectangle", base.as_array())
    along = np.array([math.cos(pick.approach_yaw_rad), math.sin(pick.approach_yaw_rad), 0.0])
    pick = dc.replace(pick, target_xyz=tuple(np.array(pick.target_xyz) - short_m * along))
    assert run(pick).state == "held"
    staged = run(GraspRequest(2, "stage", slot=0, object_height_m=0.06))
    sim.advance_to(sim.time + 0.5)
    X_SO = slot.CalcPoseInWorld(sim.plant_context).inverse() @ body.EvalPoseInWorld(sim.plant_context)
    print(f"\nstaged {np.round((X_SO.translation() - [0, 0, 0.03]) * 1e3, 1).tolist()} mm from slot 0's centre")
    assert staged.state == "staged", staged
    # Out along the slot's x by the pick's error (the tip's own error: a few mm), centred across.
    assert abs(X_SO.translation()[0] - short_m) < 4e-3 and abs(X_SO.translation()[1]) < 4e-3
    assert abs(X_SO.translation()[2] - 0.03) < 1e-3
    assert X_SO.rotation().matrix()[2, 2] > math.cos(math.radians(1.0))
    unstaged = run(GraspRequest(3, "unstage", slot=0, object_height_m=0.06, object_width_m=0.05))
    assert unstaged.state == "held", unstaged
    # Closed on at the slot's centre: held as far ahead of the tip as it stood out from it.
    in_tip = (tip.CalcPoseInWorld(sim.plant_context).inverse() @ body.EvalPoseInWorld(sim.plant_context)).translation()
    assert np.linalg.norm(in_tip[:2]) < 0.01 and abs(in_tip[2] - X_SO.translation()[0]) < 0.01
