"""The manipulation core (youbot_drake/autonomy/manipulation): the robot's own kinematics against the
station's plant and camera, the pick and place plans on house_2022's tables, the place spots,
the grasp check, and one pick in simulation by the GraspController: picked, carried and driven
with.

Test data: table 1's five objects as the "perceived" input (their poses from the scenario
file), the robot standing where base_pose_beside puts it.
"""

import math

import numpy as np
import pytest

from youbot_drake import scripted, ticks
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.arm_motion import lowest_tip_outside_footprint_m
from youbot_drake.autonomy.manipulation.base_placement import (
    PLACE_RADIUS_M,
    approach_yaw,
    base_pose_beside,
    place_spots,
)
from youbot_drake.autonomy.manipulation.grasp_controller import GraspRequest, GraspSettings
from youbot_drake.autonomy.manipulation.kinematics import IkFailure, world_from_base
from youbot_drake.autonomy.manipulation.pick_and_place import (
    HELD_MIN_OPENING_M,
    carry_configuration,
    grasp_check,
    plan_pick,
    plan_place,
)
from youbot_drake.station.scenario import load_scenario
from youbot_drake.station.station import make_station

TABLE_TOP_Z = 0.185
TABLE1 = np.array([-3.0, -6.0])
TABLE1_OBJECTS = ["redRectangle", "yellowRectangle", "greenRectangle", "redCylinder", "blueCylinder"]
TARGET_TABLE = np.array([-4.5, 2.0])


def by_name(scenario, name):
    return next(o for o in scenario.house.objects if o.name == name)


def perceived(obj):
    """What perception would report of an upright object: centre, shape, yaw."""
    return np.array(obj.xyz_m), obj.shape, math.radians(obj.rpy_deg[2])


def standing_beside(obj):
    center, shape, yaw = perceived(obj)
    a = approach_yaw(center, shape, yaw, TABLE1)
    return base_pose_beside(TABLE1, center, a), a


def set_base_and_arm(plant, context, pose_xyyaw, q_arm=None, camera_yaw=None):
    youbot = plant.GetModelInstanceByName(ym.MODEL_NAME)
    x, y, yaw = pose_xyyaw
    plant.GetJointByName(ym.BASE_X, youbot).set_translation(context, x)
    plant.GetJointByName(ym.BASE_Y, youbot).set_translation(context, y)
    plant.GetJointByName(ym.BASE_YAW, youbot).set_angle(context, yaw)
    if q_arm is not None:
        for name, value in zip(ym.ARM_JOINTS, q_arm):
            plant.GetJointByName(name, youbot).set_angle(context, value)
    if camera_yaw is not None:
        plant.GetJointByName(ym.CAMERA_YAW, youbot).set_angle(context, camera_yaw)


# ---------------------------------------------------------------- kinematics against the station


@pytest.fixture(scope="module")
def station_and_context(house):
    station = make_station(house)
    context = station.CreateDefaultContext()
    plant = station.GetSubsystemByName("plant")
    return station, context, plant, station.GetMutableSubsystemContext(plant, context)


def test_the_base_frame_is_base_link_at_0096_m_above_the_floor(kin, station_and_context):
    _, _, plant, context = station_and_context
    pose = (-2.0, -5.0, 0.7)
    q = [1.2, 0.4, 1.1, -0.3, 0.5]
    set_base_and_arm(plant, context, pose, q)
    X_WB = plant.GetFrameByName(ym.BASE_LINK).CalcPoseInWorld(context)
    assert X_WB.IsNearlyEqualTo(world_from_base(pose), 1e-12)
    X_BG = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME).CalcPose(context, plant.GetFrameByName(ym.BASE_LINK))
    assert kin.tip_in_base(q).IsNearlyEqualTo(X_BG, 1e-12)


@pytest.mark.parametrize("camera_yaw", [0.0, 0.8, -1.3])
def test_camera_in_base_agrees_with_the_station(kin, station_and_context, camera_yaw):
    _, _, plant, context = station_and_context
    set_base_and_arm(plant, context, (1.0, 2.0, -0.4), camera_yaw=camera_yaw)
    X_BC = plant.GetFrameByName(ym.CAMERA_FRAME).CalcPose(context, plant.GetFrameByName(ym.BASE_LINK))
    X_BS = kin.camera_in_base(camera_yaw)
    np.testing.assert_allclose(X_BS.translation(), X_BC.translation(), atol=1e-12)
    # The sensor frame (x forward, y left, z up) is the optical frame (z fwd, x right, y down) turned.
    R_BC, R_BS = X_BC.rotation().matrix(), X_BS.rotation().matrix()
    np.testing.assert_allclose(R_BS[:, 0], R_BC[:, 2], atol=1e-12)
    np.testing.assert_allclose(R_BS[:, 1], -R_BC[:, 0], atol=1e-12)
    np.testing.assert_allclose(R_BS[:, 2], -R_BC[:, 1], atol=1e-12)
    # Its optical axis is horizontal, turned with the casing.
    assert R_BS[:, 0] == pytest.approx([math.cos(camera_yaw), math.sin(camera_yaw), 0.0], abs=1e-12)


def test_camera_points_turned_into_the_world_land_on_the_box(house, kin, station_and_context):
    station, station_context, plant, context = station_and_context
    box = by_name(house, "yellowRectangle")  # 0.05 x 0.05 x 0.12 m, yaw 0, on table 1
    pose = np.array([-3.3, -4.9, math.radians(-60.0)])
    camera_W = world_from_base(pose) @ kin.camera_in_base(0.0).translation()
    bearing = math.atan2(box.xyz_m[1] - camera_W[1], box.xyz_m[0] - camera_W[0])
    camera_yaw = math.remainder(bearing - pose[2], 2 * math.pi)  # about -12 deg: base and casing both turned
    set_base_and_arm(plant, context, pose, ym.REST_POSE_RAD, camera_yaw)
    station.GetInputPort("camera.view_angle").FixValue(station_context, [math.pi / 8])
    station.GetInputPort("camera.capture").FixValue(station_context, [1.0])
    camera = station.GetSubsystemByName("camera")
    camera.ExecuteForcedEvents(station.GetMutableSubsystemContext(camera, station_context))
    p_W = kin.camera_points_in_world(station.GetOutputPort("camera.points").Eval(station_context), camera_yaw, pose)
    p_W = p_W[:, ~np.isnan(p_W[0])]

    half = np.array(box.size_m) / 2
    local = p_W - np.array(box.xyz_m)[:, None]  # yaw 0: box axes are world axes
    near_box = np.all(np.abs(local) < half[:, None] + 0.01, axis=0) & (p_W[2] > TABLE_TOP_Z + 0.01)
    # Distance to the box's surface: outside, the distance to the box; inside, to the nearest face.
    outside = np.linalg.norm(np.maximum(np.abs(local) - half[:, None], 0.0), axis=0)
    inside = np.min(half[:, None] - np.abs(local), axis=0)
    to_surface = np.where(outside > 0, outside, inside)
    assert near_box.sum() >= 50, near_box.sum()
    assert to_surface[near_box].max() < 0.003, f"worst {to_surface[near_box].max() * 1e3:.1f} mm off the box"
    # And the table top around the objects reads 0.185 m: the base frame's height is right.
    on_table = (np.hypot(p_W[0] - TABLE1[0], p_W[1] - TABLE1[1]) < 0.38) & (p_W[2] < TABLE_TOP_Z + 0.01)
    for obj in house.house.objects:
        on_table &= np.hypot(p_W[0] - obj.xyz_m[0], p_W[1] - obj.xyz_m[1]) > 0.06
    assert on_table.sum() >= 20, on_table.sum()
    np.testing.assert_allclose(p_W[2, on_table], TABLE_TOP_Z, atol=0.002)


# ---------------------------------------------------------------- inverse kinematics


def test_the_arm_base_placement_assumes_is_the_models(kin):
    assert kin.arm_base_in_base[:2] == pytest.approx([ym.ARM_BASE_X_M, 0.0], abs=1e-9)


def test_solve_reaches_a_target_with_the_asked_approach_and_fingers(kin):
    approach = np.array([0.0, math.cos(0.35), -math.sin(0.35)])  # out to the left, pitched down
    fingers = np.array([-1.0, 0.0, 0.0])
    target = np.array([-0.166, 0.40, 0.13])
    q = kin.solve(target, approach, fingers)
    X = kin.tip_in_base(q)
    np.testing.assert_allclose(X.translation(), target, atol=1e-3)
    assert X.rotation().col(2) @ approach > math.cos(math.radians(0.5))
    assert X.rotation().col(1) @ fingers > math.cos(math.radians(0.5))
    assert q[0] == pytest.approx(math.pi / 2, abs=0.01)


def test_an_unreachable_target_raises_naming_it(kin):
    with pytest.raises(IkFailure, match=r"gripper tip at \[0.9, 0.0, 0.1\]"):
        kin.solve([0.9, 0.0, 0.1], [1.0, 0.0, 0.0])


# ---------------------------------------------------------------- the pick plans


def test_a_box_is_approached_along_its_face_normal_nearest_the_tables_centre():
    # redRectangle: yaw 20 deg; the table's centre lies at 218.7 deg from it.
    a = approach_yaw([-2.75, -5.8], "box", math.radians(20.0), TABLE1)
    assert math.degrees(a) % 360 == pytest.approx(200.0)
    inward = math.atan2(TABLE1[1] + 5.8, TABLE1[0] + 2.75)
    assert approach_yaw([-2.75, -5.8], "cylinder", 0.3, TABLE1) == pytest.approx(inward)
    assert approach_yaw([-2.75, -5.8], "box", None, TABLE1) == pytest.approx(inward)


@pytest.fixture(scope="module")
def picks(house, kin):
    out = {}
    for name in TABLE1_OBJECTS:
        obj = by_name(house, name)
        base, a = standing_beside(obj)
        out[name] = (obj, base, plan_pick(kin, base, perceived(obj)[0], a, TABLE_TOP_Z, ym.REST_POSE_RAD))
    return out


def check_motions(motions, start_q):
    """Continuous from start_q on, inside the joint limits, under the arm's top speed."""
    lo, hi = np.array(ym.ARM_LIMITS_RAD).T
    q_prev = np.asarray(start_q)
    for m in motions:
        np.testing.assert_allclose(m.start_q, q_prev, atol=1e-9, err_msg=m.name)
        ts = np.linspace(0.0, m.duration_s, int(m.duration_s / 0.01) + 2)
        qs = np.array([m.arm_at(t) for t in ts])
        assert np.all(qs >= lo - 1e-9) and np.all(qs <= hi + 1e-9), m.name
        speed = np.abs(np.diff(qs, axis=0)) / np.diff(ts)[:, None]
        assert speed.max() < 1.5, f"{m.name}: {speed.max():.2f} rad/s"
        assert m.duration_s >= 0.5
        q_prev = m.end_q


@pytest.mark.parametrize("name", TABLE1_OBJECTS)
def test_the_pre_grasp_and_grasp_poses_are_reached_within_1_mm(picks, kin, name):
    obj, base, plan = picks[name]
    X_WB = world_from_base(base.as_array())
    grasp = plan.grasp_tip_W
    assert grasp[:2] == pytest.approx(obj.xyz_m[:2])
    assert grasp[2] == pytest.approx(max(obj.xyz_m[2], TABLE_TOP_Z + 0.035))
    pre = grasp - 0.08 * plan.approach_W
    for q, target in ((plan.to_pre_grasp.end_q, pre), (plan.approach.end_q, grasp),
                      (plan.lift.end_q, grasp + [0, 0, 0.10])):
        X_WG = X_WB @ kin.tip_in_base(q)
        assert np.linalg.norm(X_WG.translation() - target) < 1e-3
        assert X_WG.rotation().col(2) @ plan.approach_W > math.cos(math.radians(0.5))
        assert abs(X_WG.rotation().col(1)[2]) < math.sin(math.radians(0.5))  # fingers close horizontally
    assert plan.approach.end_q[0] == pytest.approx(math.pi / 2, abs=0.02)  # side-on: J0 at +90 deg


@pytest.mark.parametrize("name", TABLE1_OBJECTS)
def test_the_pick_motions_are_continuous_within_limits_and_clear_of_the_table(picks, kin, name):
    _, base, plan = picks[name]
    check_motions(plan.motions, ym.REST_POSE_RAD)
    assert [m.gripper_m for m in plan.motions] == [ym.GRIPPER_OPEN_M] * 2 + [ym.GRIPPER_CLOSED_M] * 2
    # Outside the chassis, the open gripper's tip keeps above the table top by the margin.
    top_B = TABLE_TOP_Z - ym.BASE_HEIGHT_M
    assert lowest_tip_outside_footprint_m(kin, plan.to_pre_grasp, step_s=0.01) >= top_B + 0.03
    # The approach is a straight line; the lift goes straight up (IK holds each sample within
    # a 1 mm box, the spline between them adds a little).
    X_WB = world_from_base(base.as_array())
    for m, d in ((plan.approach, plan.approach_W), (plan.lift, np.array([0.0, 0.0, 1.0]))):
        p = np.array([(X_WB @ kin.tip_in_base(m.arm_at(t))).translation()
                      for t in np.linspace(0, m.duration_s, 40)])
        off_line = np.linalg.norm(np.cross(p - plan.grasp_tip_W, d), axis=1)
        assert off_line.max() < 1.5e-3, m.name
    # Carried: J1 + J2 + J3 (the gripper's pitch) never changes once the object is held, so it
    # stays upright; the fingers stay horizontal (J4 = 0).
    held = np.array([m.arm_at(t) for m in (plan.lift, plan.to_carry) for t in np.linspace(0, m.duration_s, 50)])
    pitch = held[:, 1:4].sum(axis=1)
    assert pitch.max() - pitch.min() < math.radians(0.5)
    assert np.abs(held[:, 4]).max() < math.radians(0.5)
    np.testing.assert_allclose(plan.to_carry.end_q, carry_configuration(kin), atol=1e-9)


def test_after_a_miss_the_retreat_backs_out_along_the_approach(picks):
    _, _, plan = picks["redCylinder"]
    np.testing.assert_allclose(plan.retreat.start_q, plan.approach.end_q, atol=1e-12)
    np.testing.assert_allclose(plan.retreat.end_q, plan.approach.start_q, atol=1e-12)
    mid = plan.approach.duration_s * 0.3
    np.testing.assert_allclose(plan.retreat.arm_at(mid), plan.approach.arm_at(plan.approach.duration_s - mid))
    assert plan.retreat.gripper_m == ym.GRIPPER_OPEN_M
    assert plan.grasp_offset_z_m == pytest.approx(0.0)  # 0.10 m tall: the tip closes at its centre
    assert picks["redRectangle"][2].grasp_offset_z_m == pytest.approx(0.005)  # 0.06 m: 0.035 over its bottom


def test_the_base_may_stand_with_its_right_side_to_the_table(house, kin):
    obj = by_name(house, "blueCylinder")
    center = perceived(obj)[0]
    a = approach_yaw(center, "cylinder", None, TABLE1)
    base = base_pose_beside(TABLE1, center, a, side="right")
    plan = plan_pick(kin, base, center, a, TABLE_TOP_Z, ym.REST_POSE_RAD)
    check_motions(plan.motions, ym.REST_POSE_RAD)
    assert plan.approach.end_q[0] == pytest.approx(-math.pi / 2, abs=0.02)
    X = world_from_base(base.as_array()) @ kin.tip_in_base(plan.approach.end_q)
    assert np.linalg.norm(X.translation() - plan.grasp_tip_W) < 1e-3


def test_the_carry_pose_holds_the_object_over_the_chassis(kin):
    X = kin.tip_in_base(carry_configuration(kin))
    x, y, z = X.translation()
    assert abs(x) < ym.CHASSIS_HALF_LENGTH_M - 0.1 and abs(y) < 1e-6
    assert z - 0.06 > 0.05 + 0.1  # a 0.12 m object's bottom, 0.1 m above the chassis top
    assert x + 0.035 < 0.23  # behind the camera casing and the lidar


def test_a_pick_from_the_carry_pose_also_works(house, kin):
    obj = by_name(house, "redCylinder")
    base, a = standing_beside(obj)
    plan = plan_pick(kin, base, perceived(obj)[0], a, TABLE_TOP_Z, carry_configuration(kin))
    check_motions(plan.motions, carry_configuration(kin))


def test_a_base_standing_off_by_a_few_cm_still_picks(house, kin):
    obj = by_name(house, "redRectangle")
    base, a = standing_beside(obj)
    # 2 cm off both ways and turned 3 deg: the arm moves in along its own bearing to the object.
    pose = base.as_array() + [0.02, -0.02, math.radians(3.0)]
    plan = plan_pick(kin, pose, perceived(obj)[0], a, TABLE_TOP_Z, ym.REST_POSE_RAD)
    X = world_from_base(pose) @ kin.tip_in_base(plan.approach.end_q)
    assert np.linalg.norm(X.translation() - plan.grasp_tip_W) < 1e-3


def test_objects_out_of_reach_raise(house, kin):
    obj = by_name(house, "redRectangle")
    center = perceived(obj)[0]
    base, a = standing_beside(obj)
    too_far = base_pose_beside(TABLE1, center, a, reach_m=0.60, min_clearance_m=-1.0)
    with pytest.raises(IkFailure, match="no arm configuration"):
        plan_pick(kin, too_far, center, a, TABLE_TOP_Z, ym.REST_POSE_RAD)
    beside_wrong = base.as_array() + [0.15 * math.cos(base.yaw_rad), 0.15 * math.sin(base.yaw_rad), 0.0]
    # Each pose would solve, but the arm can only move in along its own bearing, off the one
    # asked for: the same IkFailure the grasp controller catches.
    with pytest.raises(IkFailure, match="stand elsewhere"):
        plan_pick(kin, beside_wrong, center, a, TABLE_TOP_Z, ym.REST_POSE_RAD)


# ---------------------------------------------------------------- the place plans and spots


def test_place_spots_are_on_the_table_apart_and_reachable():
    spots = place_spots(TARGET_TABLE, 5)
    assert spots.shape == (5, 2)
    np.testing.assert_allclose(np.hypot(*(spots - TARGET_TABLE).T), PLACE_RADIUS_M)
    apart = np.linalg.norm(spots[:, None] - spots[None], axis=2)[np.triu_indices(5, 1)]
    assert apart.min() > 0.071 + 0.02  # two 0.05 m boxes' footprints, turned any way, and 2 cm
    for spot in spots:
        a = approach_yaw(spot, "cylinder", None, TARGET_TABLE)
        base_pose_beside(TARGET_TABLE, spot, a)  # raises if the chassis would be too close
    assert place_spots(TARGET_TABLE, 1, first_bearing_rad=1.0)[0] == pytest.approx(
        TARGET_TABLE + 0.3 * np.array([math.cos(1.0), math.sin(1.0)]))


@pytest.mark.parametrize("kwargs, match", [
    (dict(count=0), "count"),
    (dict(count=3, radius_m=0.37), "edge"),
    (dict(count=3, radius_m=0.15), "chassis"),
    (dict(count=30), "touch"),
])
def test_place_spots_that_cannot_work_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        place_spots(TARGET_TABLE, **kwargs)


@pytest.mark.parametrize("height_m", [0.06, 0.12])
def test_the_place_plans_lower_the_object_to_5_mm_above_the_top(kin, height_m):
    carry = carry_configuration(kin)
    for spot in place_spots(TARGET_TABLE, 5):
        a = approach_yaw(spot, "cylinder", None, TARGET_TABLE)
        base = base_pose_beside(TARGET_TABLE, spot, a)
        center = np.array([*spot, TABLE_TOP_Z + height_m / 2])
        plan = plan_place(kin, base, center, a, TABLE_TOP_Z, carry)
        check_motions(plan.motions, carry)
        assert [m.gripper_m for m in plan.motions] == [ym.GRIPPER_CLOSED_M] * 2 + [ym.GRIPPER_OPEN_M] * 2
        X_WB = world_from_base(base.as_array())
        tip = (X_WB @ kin.tip_in_base(plan.lower.end_q)).translation()
        # Held as plan_pick grasps it: the tip at the centre, or 0.035 m over the bottom if higher.
        hang = max(height_m / 2, 0.035)
        assert tip[2] - hang - TABLE_TOP_Z == pytest.approx(0.005, abs=1e-3)
        assert tip[:2] == pytest.approx(spot, abs=1e-3)
        start = (X_WB @ kin.tip_in_base(plan.lower.start_q)).translation()
        assert start - tip == pytest.approx([0.0, 0.0, 0.10], abs=1.5e-3)
        out = (X_WB @ kin.tip_in_base(plan.retreat.end_q)).translation()
        assert out - tip == pytest.approx(-0.08 * plan.approach_W + [0, 0, 0.05], abs=1.5e-3)
        np.testing.assert_allclose(plan.to_rest.end_q, ym.REST_POSE_RAD, atol=1e-12)
        # Told how the object is held, the plan puts it down the same.
        told = plan_place(kin, base, center, a, TABLE_TOP_Z, carry, grasp_offset_z_m=hang - height_m / 2)
        np.testing.assert_allclose(told.lower.end_q, plan.lower.end_q, atol=1e-6)
        held = np.array([m.arm_at(t) for m in plan.motions[:2] for t in np.linspace(0, m.duration_s, 50)])
        pitch = held[:, 1:4].sum(axis=1)
        assert pitch.max() - pitch.min() < math.radians(0.5)  # upright all the way down


# ---------------------------------------------------------------- the grasp check


@pytest.mark.parametrize("opening_mm, width_mm, expected", [
    (49.1, 50, "held"),   # a box squeezed by 20 N (measured)
    (47.5, 50, "held"),   # a cylinder (measured)
    (45.0, 50, "held"),
    (41.0, 50, "held"),
    (39.0, 50, "missed"),
    (0.0, 50, "missed"),  # closed on nothing
    (69.5, 50, "missed"),  # never closed
    (29.5, 30, "held"),
    (15.0, 30, "missed"),
])
def test_grasp_check(opening_mm, width_mm, expected):
    assert grasp_check(opening_mm / 1e3, width_mm / 1e3) == expected


def test_an_empty_closed_gripper_reads_under_the_held_minimum():
    assert 0.0 < HELD_MIN_OPENING_M < 0.03 - 0.005


def test_grasp_check_refuses_an_object_wider_than_the_gripper():
    with pytest.raises(ValueError, match="object_width_m"):
        grasp_check(0.05, 0.08)


# ---------------------------------------------------------------- a pick played in simulation


class PickRun:
    """house_2022, the robot beside table 1's redRectangle: a GraspController on the station's
    arm and gripper picks it (the object's centre, shape and yaw "perceived" from ground truth
    here) into the carry pose; then the base drives 0.6 m forward and turns with it."""

    def __init__(self, name="redRectangle"):
        scenario = load_scenario("house_2022")
        scripted.stand_beside(scenario, name)
        sim, station, controller = scripted.arm_scene(scenario)
        self.sim, self.station, self.period_s = sim, station, scenario.control_period_s
        self.body = sim.plant.GetBodyByName(name)
        self.tip = sim.plant.GetFrameByName(ym.GRIPPER_TIP_FRAME)
        self.drive_port = station.GetInputPort("youbot.drive_command")
        self.opening_port = station.GetOutputPort("youbot.gripper_opening_measured")
        pose_port = station.GetOutputPort("ground_truth.youbot_pose")
        controller_context = controller.GetMyMutableContextFromRoot(sim.context)
        self.status_port = controller.GetOutputPort("status")
        self.status = lambda: self.status_port.Eval(controller_context)
        obj = by_name(scenario, name)
        center, shape, yaw = perceived(obj)
        pose = pose_port.Eval(sim.station_context).copy()
        a = approach_yaw(center, shape, yaw, TABLE1)
        request = GraspRequest(1, "pick", pose, center, a, min(obj.size_m[:2]), TABLE_TOP_Z)
        controller.GetInputPort("request").FixValue(controller_context, request)
        self.log = []  # (t, opening m, status) at every control step
        self.in_tip_log = []  # the object in the gripper_tip frame at the same steps
        self.drive((0.0, 0.0, 0.0), lambda: sim.time > self.period_s and self.status().state != "busy", 40.0)
        self.outcome = self.status()
        # The close began at the controller's tick (ticks.ACTION_S into its period) before the
        # step that first saw it; the check read the fingers where the lift begins.
        self.close_start_s = next(t for t, _, st in self.log if st.message == "close") - self.period_s + ticks.ACTION_S
        checked = next(k for k, (_, _, st) in enumerate(self.log) if st.message == "lift")
        self.opening_closed = self.log[checked][1]
        self.in_tip_closed = self.in_tip_log[checked]
        self.in_tip_carried = self.object_in_tip()
        self.z_carried = self.object_z()
        self.opening_carried = self.opening()
        base_before = pose_port.Eval(sim.station_context).copy()
        for twist, duration_s in (((0.2, 0.0, 0.0), 3.0), ((0.0, 0.0, 0.3), 2.0), ((0.0, 0.0, 0.0), 1.0)):
            end = sim.time + duration_s
            self.drive(twist, lambda: sim.time >= end - 1e-9, duration_s + 1.0)
        self.base_moved = pose_port.Eval(sim.station_context) - base_before
        self.in_tip_end = self.object_in_tip()
        self.z_end = self.object_z()
        self.opening_end = self.opening()
        self.status_end = self.status()

    def object_in_tip(self):
        c = self.sim.plant_context
        return (self.tip.CalcPoseInWorld(c).inverse() @ self.body.EvalPoseInWorld(c)).translation()

    def object_z(self):
        return self.body.EvalPoseInWorld(self.sim.plant_context).translation()[2]

    def opening(self):
        return float(self.opening_port.Eval(self.sim.station_context)[0])

    def drive(self, twist, done, max_s):
        """Steps with the drive command `twist` until done(); the controller works the arm."""
        end = self.sim.time + max_s
        self.drive_port.FixValue(self.sim.station_context, list(twist))
        while not done():
            assert self.sim.time < end, f"not done after {max_s} s: {self.status()}"
            self.log.append((self.sim.time, self.opening(), self.status()))
            self.in_tip_log.append(self.object_in_tip())
            self.sim.advance_to(self.sim.time + self.period_s)

    def fingers_still_after_s(self, still_m=2e-5):
        """How long after the close command the fingers stopped (opening change per step)."""
        log = np.array([(t, opening) for t, opening, _ in self.log if t >= self.close_start_s])
        moving = np.abs(np.diff(log[:, 1])) >= still_m
        last_moving = np.flatnonzero(moving)[-1] if moving.any() else 0
        return float(log[last_moving + 1, 0] - self.close_start_s)


@pytest.fixture(scope="module")
def pick_run():
    return PickRun()


def test_the_grasp_holds_after_the_close_wait(pick_run):
    run = pick_run
    still = run.fingers_still_after_s()
    print(f"\nclosed: opening {run.opening_closed * 1e3:.1f} mm, fingers still {still:.2f} s after the "
          f"close command")
    assert still < GraspSettings().close_s  # the grasp controller checks only once they stopped
    assert grasp_check(run.opening_closed, 0.05) == "held"
    assert run.outcome.state == "held", run.outcome


def test_the_object_is_carried_above_the_chassis_upright(pick_run):
    run = pick_run
    assert np.linalg.norm(run.in_tip_carried) < 0.01  # in the gripper
    assert run.z_carried > TABLE_TOP_Z + 0.1
    X_WO = run.body.EvalPoseInWorld(run.sim.plant_context)
    assert X_WO.rotation().col(2)[2] > math.cos(math.radians(2.0))  # upright
    assert grasp_check(run.opening_carried, 0.05) == "held"


def test_the_object_stays_in_the_gripper_while_the_base_drives(pick_run):
    run = pick_run
    slip_carry = np.linalg.norm(run.in_tip_carried - run.in_tip_closed)
    slip_end = np.linalg.norm(run.in_tip_end - run.in_tip_closed)
    print(f"\nslip from grasp closed: {slip_carry * 1e3:.2f} mm at the carry pose, {slip_end * 1e3:.2f} mm "
          f"after driving {np.hypot(*run.base_moved[:2]):.2f} m and turning {math.degrees(run.base_moved[2]):.0f} deg")
    assert np.hypot(*run.base_moved[:2]) > 0.4 and abs(run.base_moved[2]) > 0.4
    assert slip_end < 3e-3
    assert abs(run.z_end - run.z_carried) < 3e-3
    assert grasp_check(run.opening_end, 0.05) == "held"
    assert run.status_end.state == "held"
