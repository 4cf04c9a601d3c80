"""The youBot model (models/youbot/youbot.sdf): names, limits, kinematics against docs/robot.md,
self-collision, clearance of the rest pose, and its PD servos in a short simulation."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Box, ProximityProperties, Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

try:
    from youbot_drake import youbot_model as ym
except ImportError:  # not installed: run from the source tree
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from youbot_drake import youbot_model as ym

# Heights above the floor with the arm straight up (docs/robot.md), m.
J1_Z, J2_Z, J3_Z, J4_Z = 0.246, 0.401, 0.536, 0.632
TIP_Z = 0.246 + 0.155 + 0.135 + 0.207
ARM_X = -0.166  # J0 axis, base frame
KINEMATIC_TOL_M = 0.005


def build(time_step=1e-3, with_floor=False):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=time_step, discrete_contact_approximation="sap")
    plant, scene_graph = AddMultibodyPlant(config, builder)
    youbot = ym.add_youbot(plant)
    if with_floor:
        # A 0.1 m slab whose top is the floor (z = 0), for distance queries.
        plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform([0, 0, -0.05]), Box(10, 10, 0.1), "floor", ProximityProperties()
        )
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, youbot


@pytest.fixture(scope="module")
def model():
    diagram, plant, scene_graph, youbot = build(with_floor=True)
    context = diagram.CreateDefaultContext()
    return diagram, plant, scene_graph, youbot, context


def set_arm(plant, plant_context, youbot, angles):
    for name, angle in zip(ym.ARM_JOINTS, angles):
        plant.GetJointByName(name, youbot).set_angle(plant_context, angle)


def world_position(plant, plant_context, frame_name, youbot):
    return plant.GetFrameByName(frame_name, youbot).CalcPoseInWorld(plant_context).translation()


# ---------------------------------------------------------------- structure


EXPECTED_JOINTS = {
    # name: (type, lower, upper)
    ym.BASE_X: (PrismaticJoint, -np.inf, np.inf),
    ym.BASE_Y: (PrismaticJoint, -np.inf, np.inf),
    ym.BASE_YAW: (RevoluteJoint, -np.inf, np.inf),
    **{name: (RevoluteJoint, lo, hi) for name, (lo, hi) in zip(ym.ARM_JOINTS, ym.ARM_LIMITS_RAD)},
    ym.FINGER_LEFT: (PrismaticJoint, 0.0, 0.0375),
    ym.FINGER_RIGHT: (PrismaticJoint, 0.0, 0.0375),
    ym.CAMERA_YAW: (RevoluteJoint, -np.pi, np.pi),
}


def test_model_is_named_youbot_and_hangs_from_the_world(model):
    _, plant, _, youbot, _ = model
    assert plant.GetModelInstanceName(youbot) == ym.MODEL_NAME
    assert plant.GetJointByName(ym.BASE_X, youbot).parent_body().index() == plant.world_body().index()
    assert not plant.GetFloatingBaseBodies()


@pytest.mark.parametrize("name", sorted(EXPECTED_JOINTS))
def test_joint_type_and_limits(model, name):
    _, plant, _, youbot, _ = model
    joint_type, lower, upper = EXPECTED_JOINTS[name]
    joint = plant.GetJointByName(name, youbot)
    assert isinstance(joint, joint_type)
    assert joint.position_lower_limits()[0] == pytest.approx(lower)
    assert joint.position_upper_limits()[0] == pytest.approx(upper)


def test_base_joint_axes_are_world_x_y_z(model):
    _, plant, _, youbot, _ = model
    for name, expected in zip(ym.BASE_JOINTS, np.eye(3)):
        joint = plant.GetJointByName(name, youbot)
        axis = joint.revolute_axis() if isinstance(joint, RevoluteJoint) else joint.translation_axis()
        axis_world = joint.frame_on_parent().CalcRotationMatrixInWorld(plant.CreateDefaultContext()) @ axis
        np.testing.assert_allclose(axis_world, expected, atol=1e-12)


def test_every_actuated_joint_has_pd_gains(model):
    _, plant, _, youbot, _ = model
    names = ym.actuated_joint_names(plant, youbot)
    assert sorted(names) == sorted(EXPECTED_JOINTS)
    for index in plant.GetJointActuatorIndices(youbot):
        actuator = plant.get_joint_actuator(index)
        assert actuator.has_controller(), actuator.name()
        gains = actuator.get_controller_gains()
        assert gains.d > 0, actuator.name()
        if actuator.joint().name() in ym.BASE_JOINTS:
            assert gains.p == 0.0  # velocity servo
        else:
            assert gains.p > 0, actuator.name()
        assert 0 < actuator.effort_limit() < np.inf, actuator.name()


def test_finger_squeeze_is_about_20_newtons(model):
    _, plant, _, youbot, _ = model
    for name in ym.FINGER_JOINTS:
        actuator = next(
            plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(youbot)
            if plant.get_joint_actuator(i).joint().name() == name
        )
        assert actuator.effort_limit() == pytest.approx(20.0, rel=0.25)


def test_masses(model):
    _, plant, _, youbot, context = model
    plant_context = plant.GetMyContextFromRoot(context)
    assert plant.GetBodyByName(ym.BASE_LINK, youbot).default_mass() == pytest.approx(20.0, rel=0.1)
    for name in ("base_x_link", "base_y_link"):
        assert plant.GetBodyByName(name, youbot).default_mass() == 0.0
    arm = sum(plant.GetBodyByName(n, youbot).default_mass() for n in ym.ARM_LINKS[1:] + ym.FINGER_LINKS)
    assert 4.0 < arm < 6.5  # the public youBot arm: about 5 kg moving
    assert 24.0 < plant.CalcTotalMass(plant_context, [youbot]) < 32.0


# ---------------------------------------------------------------- kinematics (base at the origin)


def test_candle_pose_matches_youbot_md(model):
    _, plant, _, youbot, context = model
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, youbot, np.zeros(plant.num_positions(youbot)))
    tip = world_position(plant, plant_context, ym.GRIPPER_TIP_FRAME, youbot)
    np.testing.assert_allclose(tip, [ARM_X + 0.033, 0.0, TIP_Z], atol=KINEMATIC_TOL_M)
    for joint_name, z in zip(ym.ARM_JOINTS[1:], (J1_Z, J2_Z, J3_Z, J4_Z)):
        origin = plant.GetJointByName(joint_name, youbot).frame_on_child().CalcPoseInWorld(plant_context)
        np.testing.assert_allclose(origin.translation(), [ARM_X + 0.033, 0.0, z], atol=KINEMATIC_TOL_M)
    j0 = plant.GetJointByName(ym.ARM_JOINTS[0], youbot).frame_on_child().CalcPoseInWorld(plant_context)
    assert j0.translation()[:2] == pytest.approx([ARM_X, 0.0], abs=KINEMATIC_TOL_M)
    assert j0.translation()[2] == pytest.approx(0.145, abs=KINEMATIC_TOL_M)  # on the chassis top
    arm_base = world_position(plant, plant_context, ym.ARM_BASE_FRAME, youbot)
    np.testing.assert_allclose(arm_base, j0.translation(), atol=1e-9)
    # The approach axis points up, out of the gripper.
    R_tip = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, youbot).CalcPoseInWorld(plant_context).rotation()
    np.testing.assert_allclose(R_tip.col(2), [0, 0, 1], atol=1e-9)


def test_base_frame_height_and_base_joints(model):
    _, plant, _, youbot, context = model
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, youbot, np.zeros(plant.num_positions(youbot)))
    base = plant.GetFrameByName(ym.BASE_LINK, youbot)
    np.testing.assert_allclose(base.CalcPoseInWorld(plant_context).translation(), [0, 0, ym.BASE_HEIGHT_M])
    plant.GetJointByName(ym.BASE_X, youbot).set_translation(plant_context, 1.0)
    plant.GetJointByName(ym.BASE_Y, youbot).set_translation(plant_context, -2.0)
    plant.GetJointByName(ym.BASE_YAW, youbot).set_angle(plant_context, 0.5)
    X = base.CalcPoseInWorld(plant_context)
    np.testing.assert_allclose(X.translation(), [1.0, -2.0, ym.BASE_HEIGHT_M], atol=1e-12)
    np.testing.assert_allclose(X.rotation().matrix(), RotationMatrix.MakeZRotation(0.5).matrix(), atol=1e-12)


def test_positive_pitch_leans_the_arm_forward(model):
    _, plant, _, youbot, context = model
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for joint in ym.ARM_JOINTS[1:4]:
        plant.SetPositions(plant_context, youbot, np.zeros(plant.num_positions(youbot)))
        x0 = world_position(plant, plant_context, ym.GRIPPER_TIP_FRAME, youbot)[0]
        plant.GetJointByName(joint, youbot).set_angle(plant_context, 0.3)
        assert world_position(plant, plant_context, ym.GRIPPER_TIP_FRAME, youbot)[0] > x0 + 0.01, joint
    plant.SetPositions(plant_context, youbot, np.zeros(plant.num_positions(youbot)))
    plant.GetJointByName(ym.ARM_JOINTS[0], youbot).set_angle(plant_context, np.pi / 2)
    plant.GetJointByName(ym.ARM_JOINTS[1], youbot).set_angle(plant_context, 0.5)
    tip = world_position(plant, plant_context, ym.GRIPPER_TIP_FRAME, youbot)
    assert tip[1] > 0.1  # J0 = +90 deg turns the arm to the left (+y)


def test_hokuyo_and_camera_frames(model):
    _, plant, _, youbot, context = model
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, youbot, np.zeros(plant.num_positions(youbot)))
    base = plant.GetFrameByName(ym.BASE_LINK, youbot)
    hokuyo = plant.GetFrameByName(ym.HOKUYO_FRAME, youbot).CalcPoseInWorld(plant_context)
    np.testing.assert_allclose(hokuyo.translation(), [0.23, 0.0, 0.174], atol=1e-3)
    np.testing.assert_allclose(hokuyo.translation()[:2], ym.HOKUYO_OFFSET_XY, atol=1e-9)  # the mapper's
    np.testing.assert_allclose(hokuyo.rotation().matrix(), np.eye(3), atol=1e-12)
    camera = plant.GetFrameByName(ym.CAMERA_FRAME, youbot)
    X_WC = camera.CalcPoseInWorld(plant_context)
    np.testing.assert_allclose(X_WC.translation(), [0.25, 0.0, 0.226], atol=1e-3)
    # Drake's camera convention: z forward (base +x), x right (base -y), y down.
    R = X_WC.rotation().matrix()
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)
    # Turning camera_yaw turns the optical axis about the base's z.
    plant.GetJointByName(ym.CAMERA_YAW, youbot).set_angle(plant_context, 0.7)
    R_BC = camera.CalcPose(plant_context, base).rotation().matrix()
    np.testing.assert_allclose(R_BC[:, 2], [np.cos(0.7), np.sin(0.7), 0], atol=1e-12)


# ---------------------------------------------------------------- geometry


def youbot_geometries(plant, scene_graph, youbot, body_names):
    inspector = scene_graph.model_inspector()
    ids = []
    for name in body_names:
        frame_id = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(name, youbot).index())
        ids += inspector.GetGeometries(frame_id, Role.kProximity)
    return ids


def min_distance(query_object, ids_a, ids_b):
    return min(query_object.ComputeSignedDistancePairClosestPoints(a, b).distance for a in ids_a for b in ids_b)


def test_no_self_collision_candidates(model):
    _, plant, scene_graph, youbot, _ = model
    inspector = scene_graph.model_inspector()
    bodies = [plant.get_body(i).name() for i in plant.GetBodyIndices(youbot)]
    own = set(youbot_geometries(plant, scene_graph, youbot, bodies))
    assert len(own) > 10
    assert not [pair for pair in inspector.GetCollisionCandidates() if set(pair) <= own]


def test_pad_contact_properties(model):
    _, plant, scene_graph, youbot, _ = model
    inspector = scene_graph.model_inspector()
    pads = youbot_geometries(plant, scene_graph, youbot, ym.FINGER_LINKS)
    assert len(pads) == 2
    for geometry in pads:
        props = inspector.GetProximityProperties(geometry)
        assert props.HasProperty("hydroelastic", "compliance_type")  # compliant: see the grasp test
        assert 1e5 <= props.GetProperty("hydroelastic", "hydroelastic_modulus") <= 1e6
        assert props.GetProperty("material", "hunt_crossley_dissipation") > 0
        assert 0.8 <= props.GetProperty("material", "coulomb_friction").static_friction() <= 1.0


def test_sensor_housings_are_hidden_from_the_renderers(model):
    # The lidar and the camera render from inside their housings.
    _, plant, scene_graph, youbot, _ = model
    inspector = scene_graph.model_inspector()

    def names(body, role):
        frame_id = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(body, youbot).index())
        return {inspector.GetName(g).split("::")[-1] for g in inspector.GetGeometries(frame_id, role)}

    assert not names(ym.CAMERA_LINK, Role.kPerception)
    assert names(ym.CAMERA_LINK, Role.kIllustration) == {"casing"}
    assert {"hokuyo", "camera_post"} <= names(ym.BASE_LINK, Role.kIllustration)
    assert not {"hokuyo", "camera_post"} & names(ym.BASE_LINK, Role.kPerception)
    assert "chassis" in names(ym.BASE_LINK, Role.kPerception)


def test_finger_position_is_half_the_opening(model):
    diagram, plant, scene_graph, youbot, context = model
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, youbot, np.zeros(plant.num_positions(youbot)))
    left, right = (youbot_geometries(plant, scene_graph, youbot, [n]) for n in ym.FINGER_LINKS)
    for q in (0.01, 0.025, 0.0375):
        for name in ym.FINGER_JOINTS:
            plant.GetJointByName(name, youbot).set_translation(plant_context, q)
        query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
        assert min_distance(query, left, right) == pytest.approx(2 * q, abs=1e-6)
        # The gripper tip is midway between the pads.
        tip = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, youbot)
        mids = [
            plant.GetFrameByName(n, youbot).CalcPose(plant_context, tip).translation() for n in ym.FINGER_LINKS
        ]
        np.testing.assert_allclose((mids[0] + mids[1]) / 2, 0, atol=1e-12)


@pytest.mark.parametrize("arm", [np.zeros(5), np.array(ym.REST_POSE_RAD)], ids=["candle", "rest"])
def test_robot_clears_the_floor_and_its_own_chassis_and_camera(model, arm):
    diagram, plant, scene_graph, youbot, context = model
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, youbot, np.zeros(plant.num_positions(youbot)))
    set_arm(plant, plant_context, youbot, arm)
    for name in ym.FINGER_JOINTS:
        plant.GetJointByName(name, youbot).set_translation(plant_context, ym.GRIPPER_OPEN_M / 2)
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    # This query ignores collision filters: it measures what the self-collision filter hides.
    moving_arm = youbot_geometries(plant, scene_graph, youbot, ym.ARM_LINKS[1:] + ym.FINGER_LINKS)
    chassis_and_camera = youbot_geometries(plant, scene_graph, youbot, [ym.BASE_LINK, ym.CAMERA_LINK])
    assert min_distance(query, moving_arm, chassis_and_camera) > 0.01
    floor = scene_graph.model_inspector().GetGeometryIdByName(
        plant.GetBodyFrameIdOrThrow(plant.world_body().index()), Role.kProximity, "floor"
    )
    bodies = [plant.get_body(i).name() for i in plant.GetBodyIndices(youbot)]
    assert min_distance(query, [floor], youbot_geometries(plant, scene_graph, youbot, bodies)) > 0.02


# ---------------------------------------------------------------- dynamics


def desired_state(plant, youbot, arm, base_velocity=(0.0, 0.0, 0.0), finger=ym.FINGER_TRAVEL_M, camera=0.0):
    """x_d = [q_d, v_d] for the youBot's PD actuators, in the plant's actuator order."""
    wanted = {
        ym.BASE_X: (0.0, base_velocity[0]),
        ym.BASE_Y: (0.0, base_velocity[1]),
        ym.BASE_YAW: (0.0, base_velocity[2]),
        ym.CAMERA_YAW: (camera, 0.0),
        ym.FINGER_LEFT: (finger, 0.0),
        ym.FINGER_RIGHT: (finger, 0.0),
        **{name: (angle, 0.0) for name, angle in zip(ym.ARM_JOINTS, arm)},
    }
    names = ym.actuated_joint_names(plant, youbot)
    return np.array([wanted[n][0] for n in names] + [wanted[n][1] for n in names])


def at_rest_fingers_open(time_step=1e-3):
    """A diagram of the model alone, the arm at rest and the fingers wide open."""
    diagram, plant, _, youbot = build(time_step=time_step)
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    set_arm(plant, plant_context, youbot, ym.REST_POSE_RAD)
    for name in ym.FINGER_JOINTS:
        plant.GetJointByName(name, youbot).set_translation(plant_context, ym.FINGER_TRAVEL_M)
    return diagram, context, plant, youbot, plant_context


@pytest.fixture(scope="module")
def simulation():
    diagram, context, plant, youbot, plant_context = at_rest_fingers_open()
    return Simulator(diagram, context), plant, youbot, plant_context


def joint_values(plant, youbot, plant_context, names):
    return np.array([plant.GetJointByName(n, youbot).GetOnePosition(plant_context) for n in names])


def test_arm_holds_the_rest_pose_and_base_stands_still(simulation):
    simulator, plant, youbot, plant_context = simulation
    port = plant.get_desired_state_input_port(youbot)
    port.FixValue(plant_context, desired_state(plant, youbot, ym.REST_POSE_RAD))
    assert not plant.get_actuation_input_port(youbot).HasValue(plant_context)
    simulator.AdvanceTo(1.0)
    arm_error = joint_values(plant, youbot, plant_context, ym.ARM_JOINTS) - ym.REST_POSE_RAD
    assert np.max(np.abs(arm_error)) < 1e-3
    base = joint_values(plant, youbot, plant_context, ym.BASE_JOINTS)
    assert np.max(np.abs(base)) < 1e-3


def test_base_tracks_a_commanded_velocity(simulation):
    simulator, plant, youbot, plant_context = simulation
    plant.get_desired_state_input_port(youbot).FixValue(
        plant_context, desired_state(plant, youbot, ym.REST_POSE_RAD, base_velocity=(0.3, 0.0, 0.0))
    )
    simulator.AdvanceTo(simulator.get_context().get_time() + 1.0)
    v_x = plant.GetJointByName(ym.BASE_X, youbot).get_translation_rate(plant_context)
    assert v_x == pytest.approx(0.3, rel=0.02)
    arm_error = joint_values(plant, youbot, plant_context, ym.ARM_JOINTS) - ym.REST_POSE_RAD
    assert np.max(np.abs(arm_error)) < 1e-3


def test_fingers_close_at_about_4_cm_per_second():
    diagram, context, plant, youbot, plant_context = at_rest_fingers_open()
    plant.get_desired_state_input_port(youbot).FixValue(
        plant_context, desired_state(plant, youbot, ym.REST_POSE_RAD, finger=0.0)
    )
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.5)
    fingers = joint_values(plant, youbot, plant_context, ym.FINGER_JOINTS)
    np.testing.assert_allclose(fingers, ym.FINGER_TRAVEL_M - 0.04 * 0.5, atol=0.002)
    simulator.AdvanceTo(1.5)
    np.testing.assert_allclose(joint_values(plant, youbot, plant_context, ym.FINGER_JOINTS), 0.0, atol=2e-4)


OBJECT_SDF = """<?xml version="1.0"?>
<sdf version="1.9"><model name="object"><link name="object">
  <inertial><mass>0.2</mass><inertia><ixx>8e-5</ixx><iyy>8e-5</iyy><izz>8e-5</izz>
    <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
  <collision name="object"><geometry><box><size>0.05 0.05 0.05</size></box></geometry>
    <drake:proximity_properties><drake:rigid_hydroelastic/>
      <drake:mu_dynamic>0.8</drake:mu_dynamic><drake:mu_static>0.8</drake:mu_static>
    </drake:proximity_properties></collision>
</link></model></sdf>"""


def test_gripper_holds_a_5cm_box_with_its_compliant_pads():
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=2e-3, discrete_contact_approximation="sap", contact_model="hydroelastic_with_fallback"
    )
    plant, _ = AddMultibodyPlant(config, builder)
    youbot = ym.add_youbot(plant)
    Parser(plant).AddModelsFromString(OBJECT_SDF, "sdf")
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    # Arm out to the left, gripper pointing down, clear of the chassis.
    arm = (np.pi / 2, 1.3, 0.5, np.pi - 1.8, 0.0)
    set_arm(plant, plant_context, youbot, arm)
    for name in ym.FINGER_JOINTS:
        plant.GetJointByName(name, youbot).set_translation(plant_context, 0.026)
    tip = plant.GetFrameByName(ym.GRIPPER_TIP_FRAME, youbot)
    box = plant.GetBodyByName("object")
    plant.SetFreeBodyPose(plant_context, box, tip.CalcPoseInWorld(plant_context))
    plant.get_desired_state_input_port(youbot).FixValue(plant_context, desired_state(plant, youbot, arm, finger=0.0))

    def box_in_tip():
        return (tip.CalcPoseInWorld(plant_context).inverse() @ box.EvalPoseInWorld(plant_context)).translation()

    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.5)
    held = box_in_tip()
    assert np.linalg.norm(held) < 0.01  # caught within a few mm of where it started
    simulator.AdvanceTo(1.5)
    assert np.linalg.norm(box_in_tip() - held) < 5e-4  # no slip while held
    contacts = plant.get_contact_results_output_port().Eval(plant_context)
    assert contacts.num_hydroelastic_contacts() == 2  # a rigid box touches only compliant geometry
    y_travel = tip.CalcPoseInWorld(plant_context).rotation().col(1)  # the fingers' travel
    squeeze = [abs(contacts.hydroelastic_contact_info(i).F_Ac_W().translational() @ y_travel) for i in range(2)]
    np.testing.assert_allclose(squeeze, 20.0, rtol=0.1)  # the fingers' effort limit
    np.testing.assert_allclose(joint_values(plant, youbot, plant_context, ym.FINGER_JOINTS), 0.025, atol=1e-3)


def test_a_step_command_moves_the_arm_at_about_90_deg_per_second_without_overshoot():
    diagram, plant, _, youbot = build(time_step=1e-3)
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    target = np.radians([90.0, 40.0, -60.0, 50.0, 30.0])
    plant.get_desired_state_input_port(youbot).FixValue(plant_context, desired_state(plant, youbot, target))
    simulator = Simulator(diagram, context)
    top_speed = np.zeros(5)
    overshoot = np.zeros(5)
    while simulator.get_context().get_time() < 1.5:
        simulator.AdvanceTo(simulator.get_context().get_time() + 0.01)
        q = joint_values(plant, youbot, plant_context, ym.ARM_JOINTS)
        v = np.array([plant.GetJointByName(n, youbot).GetOneVelocity(plant_context) for n in ym.ARM_JOINTS])
        top_speed = np.maximum(top_speed, np.abs(v))
        overshoot = np.maximum(overshoot, np.sign(target) * (q - target))
    assert np.all((1.3 < top_speed) & (top_speed < 2.0)), top_speed
    assert np.all(overshoot < 2e-3), overshoot
    np.testing.assert_allclose(joint_values(plant, youbot, plant_context, ym.ARM_JOINTS), target, atol=1e-3)
    base = joint_values(plant, youbot, plant_context, ym.BASE_JOINTS)
    assert np.max(np.abs(base)) < 1e-3  # the swing barely pushes the base
