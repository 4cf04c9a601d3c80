"""Grasp feasibility: the scripted pick (youbot_drake/scripted.py: the GraspController asked
from ground truth) takes a box and a cylinder from house_2022's table 1, lifts each into the
carry pose and holds it there 5 s, objects asleep as usual."""

import math

import numpy as np
import pytest

from youbot_drake import scripted
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.base_placement import base_pose_beside, chassis_clearance_m
from youbot_drake.autonomy.manipulation.kinematics import YoubotKinematics, world_from_base
from youbot_drake.autonomy.manipulation.pick_and_place import carry_configuration, tip_height_for

TABLE1 = np.array([-3.0, -6.0])


def by_name(scenario, name):
    return next(o for o in scenario.house.objects if o.name == name)


# ---------------------------------------------------------------- the plain steps


def test_a_box_is_approached_along_its_face_normal_nearest_the_tables_centre(house):
    box = by_name(house, "redRectangle")  # yaw 20 deg; the table's centre lies at 218.7 deg
    assert math.degrees(scripted.approach_yaw(box, TABLE1)) % 360 == pytest.approx(200.0)
    cylinder = by_name(house, "redCylinder")
    inward = math.atan2(TABLE1[1] - cylinder.xyz_m[1], TABLE1[0] - cylinder.xyz_m[0])
    assert scripted.approach_yaw(cylinder, TABLE1) == pytest.approx(inward)


@pytest.mark.parametrize("name", ["redRectangle", "greenRectangle", "redCylinder", "blueCylinder"])
def test_base_pose_beside_the_table_puts_the_object_on_the_left_within_reach(house, name):
    obj = by_name(house, name)
    a = scripted.approach_yaw(obj, TABLE1)
    base = base_pose_beside(TABLE1, obj.xyz_m, a)
    assert chassis_clearance_m(base, TABLE1, 0.4) >= 0.05
    to_object = np.array(obj.xyz_m[:2]) - base.arm_base_xy()
    assert np.linalg.norm(to_object) == pytest.approx(0.44)
    bearing = math.atan2(to_object[1], to_object[0]) - base.yaw_rad
    assert math.remainder(bearing, 2 * math.pi) == pytest.approx(math.pi / 2)  # body +y: the left


def test_a_base_pose_too_close_to_the_table_is_refused(house):
    obj = by_name(house, "redRectangle")
    with pytest.raises(ValueError, match="between chassis and table"):
        base_pose_beside(TABLE1, obj.xyz_m, scripted.approach_yaw(obj, TABLE1), reach_m=0.25)


# ---------------------------------------------------------------- the grasps


@pytest.fixture(scope="module", params=["redRectangle", "redCylinder"])
def grasp(request):
    return scripted.run_grasp(request.param)


def test_the_object_is_lifted_into_the_carry_pose_and_held_without_slipping(grasp):
    name = grasp.object_name
    closed = grasp.closed_index()
    slip, slip_lift = grasp.slip_m(), grasp.slip_m(grasp.lift_top_s)
    print(f"\n{name}: slip from grasp closed (t = {grasp.times_s[closed]:.2f} s) {slip_lift * 1e3:.3f} mm at the "
          f"lift's top (t = {grasp.lift_top_s:.2f} s), {slip * 1e3:.3f} mm at the end of the hold in the carry pose "
          f"(t = {grasp.times_s[-1]:.2f} s); opening {grasp.opening_m[-1] * 1e3:.1f} mm")
    assert grasp.times_s[closed] < grasp.lift_start_s  # closed before the lift
    assert slip_lift < 1e-3 and slip < 2e-3
    # The tip went from the grasp point to the carry pose, and the object with it.
    kin = YoubotKinematics()
    carry_W = world_from_base(grasp.request.base_pose) @ kin.tip_in_base(carry_configuration(kin)).translation()
    grasp_z = tip_height_for(grasp.request.target_xyz[2], grasp.request.table_top_z_m)
    assert grasp.object_z_m[-1] - grasp.object_z_m[0] == pytest.approx(carry_W[2] - grasp_z, abs=0.005)
    assert grasp.times_s[-1] - grasp.lift_end_s >= 5.0 - 1e-9  # the hold (times are sums of control periods)


def test_the_fingers_hold_the_object_not_thin_air(grasp):
    width = 0.05  # table 1's boxes and cylinders are 5 cm across
    held = grasp.opening_m[grasp.closed_index():]
    assert np.all((width - 0.005 < held) & (held < width + 0.001)), (held.min(), held.max())


def test_the_object_is_clear_of_the_table_during_the_hold(grasp):
    hold = grasp.hold_steps()
    assert hold.sum() >= 100  # 5 s at 20 Hz
    assert not grasp.object_touches_house[hold].any()
    assert grasp.object_touches_house[grasp.times_s < grasp.close_s].any()  # it stood on it


def test_only_the_fingers_touch_anything_and_only_the_object(grasp):
    name = grasp.object_name
    assert grasp.robot_contacts == {(finger, name) for finger in ym.FINGER_LINKS}


def test_the_other_objects_stay_where_they_stood(grasp):
    # 5 mm: what the station asks of objects at rest (table 2's tilted box settles by ~3 mm).
    assert max(grasp.others_moved_m.values()) < 0.005, grasp.others_moved_m
    assert max(grasp.others_tilted_rad.values()) < math.radians(2.0), grasp.others_tilted_rad


def test_the_base_holds_its_pose_while_the_arm_works(grasp):
    assert grasp.base_drift_m < 2e-3
