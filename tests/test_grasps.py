"""Grasps beyond the upright side grasp (youbot_drake/autonomy/manipulation/grasps.py, the top
grasp and the obstacles of pick_and_place.py and kinematics.py): the kinds of objects and the
grasp options they offer, the blocking test and the pick order on house_2022's packed table 2,
IK for a top grasp and for grasps of a lying box, plans kept clear of (or refused through)
obstacle boxes, the request's new fields through the controller's ports, and one lying box
picked from table 2 and put down on a table in the station.

Test data: table 2's five objects as "perceived" boxes (their poses from the scenario file,
or from the simulation once settled), the base where base_pose_beside puts it for the option.
"""

import math

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from youbot_drake import scripted
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation import grasps
from youbot_drake.autonomy.manipulation.arm_motion import PlanFailure, lowest_clearance_m
from youbot_drake.autonomy.manipulation.base_placement import (
    base_pose_beside,
    base_pose_reaching_back,
    chassis_clearance_m,
)
from youbot_drake.autonomy.manipulation.grasp_controller import GraspRequest
from youbot_drake.autonomy.manipulation.kinematics import IkFailure, ObstacleBox, world_from_base
from youbot_drake.autonomy.manipulation.pick_and_place import (
    GRASP_KINDS,
    TOP_CARRY,
    TopGrasp,
    approach_direction,
    plan_pick,
    plan_place,
)
from youbot_drake.autonomy.mission.packed import STAGED_BOX_FLOOR_M

from test_grasp_controller import Bench

TABLE2 = np.array([-1.0, -6.0])
TABLE_TOP_Z = 0.185


@pytest.fixture(scope="module")
def table2(house):
    """name -> (ObstacleBox, shape) of table 2's objects at their scenario poses."""
    names, objects = scripted.table_boxes(house, "Table2")
    return dict(zip(names, objects))


def others(table2, name):
    return [b for n, (b, _) in table2.items() if n != name]


def stand_for(option):
    grasp, _ = GRASP_KINDS[option.kind]
    return base_pose_beside(TABLE2, option.target_W, option.approach_yaw_rad, reach_m=grasp.base_reach_m)


def plan_option(kin, option, box, obstacles=(), start_q=ym.REST_POSE_RAD, base=None):
    grasp, carry = GRASP_KINDS[option.kind]
    base = stand_for(option) if base is None else base
    return base, plan_pick(kin, base, option.target_W, option.approach_yaw_rad, TABLE_TOP_Z, start_q, grasp, carry,
                           obstacles_W=obstacles, object_box_W=box, object_width_m=option.width_m)


def lying_box(center_xy, yaw_rad, length_m):
    """A 0.05 x 0.05 x length box lying on a table top, its long axis at `yaw_rad`."""
    R = RotationMatrix(RollPitchYaw(0.0, math.pi / 2, yaw_rad))  # the box's z (its length) horizontal
    return ObstacleBox.of([*center_xy, TABLE_TOP_Z + 0.025], R, [0.025, 0.025, length_m / 2])


# ---------------------------------------------------------------- kinds and options


def test_the_kinds_of_table_2s_objects(table2, house):
    kinds = {n: grasps.object_kind(b, s) for n, (b, s) in table2.items()}
    assert kinds == {"blueRectangle": "lying_box", "purpleRectangle": "lying_box", "whiteRectangle": "tilted_box",
                     "yellowCylinder": "cylinder", "purpleCylinder": "cylinder"}
    _, table1 = scripted.table_boxes(house, "Table1")
    assert {grasps.object_kind(b, s) for b, s in table1 if s == "box"} == {"upright_box"}


def test_a_long_lying_box_is_taken_across_its_width_along_its_long_axis(table2):
    box, shape = table2["blueRectangle"]  # 0.14 m, lying along world x
    options = grasps.grasp_options(box, shape, TABLE_TOP_Z)
    assert {round(math.degrees(o.approach_yaw_rad)) % 360 for o in options} == {0, 180}
    assert all(o.width_m == pytest.approx(0.05) for o in options)
    for o in options:
        # The side grasp's palm would meet the near end: the tip stops short of the centre,
        # the pads (0.021 m along the approach each way) still on the box; the top grasp's palm
        # passes over the box, so it closes at the centre.
        shift = np.linalg.norm(np.subtract(o.target_W[:2], box.center[:2]))
        if o.kind == "side":
            assert 0.03 < shift < 0.07 - 0.021
        else:
            assert shift == pytest.approx(0.0)


def test_a_short_lying_box_is_also_taken_across_its_end_faces(table2):
    box, shape = table2["purpleRectangle"]  # 0.06 m: fits the 0.07 m opening
    options = grasps.grasp_options(box, shape, TABLE_TOP_Z)
    by_width = {}
    for o in options:
        by_width.setdefault(round(o.width_m, 3), set()).add(round(math.degrees(o.approach_yaw_rad)) % 360)
    assert by_width == {0.05: {0, 180}, 0.06: {90, 270}}


def test_a_tilted_box_is_taken_across_its_two_vertical_faces(table2):
    box, shape = table2["whiteRectangle"]  # turned 45 deg about world x
    R = box.pose().rotation().matrix()
    options = grasps.grasp_options(box, shape, TABLE_TOP_Z)
    assert options
    for o in options:
        # The fingers close along the tilt axis (the box's x, horizontal), on the faces it is
        # normal to, which are vertical and 0.05 m apart.
        fingers = approach_direction(o.approach_yaw_rad + math.pi / 2, 0.0)
        assert abs(fingers @ R[:, 0]) == pytest.approx(1.0, abs=1e-9)
        assert abs(R[2, 0]) < 1e-9
        assert o.width_m == pytest.approx(0.05)
        assert o.width_m < ym.GRIPPER_OPEN_M - 2 * grasps.FIT_MARGIN_M


def test_a_box_wider_than_the_gripper_offers_no_grasp_across_that_side():
    box = lying_box([0.0, 0.0], 0.0, 0.14)
    assert all(o.width_m < 0.07 for o in grasps.grasp_options(box, "box", TABLE_TOP_Z))
    cube = ObstacleBox.of([0, 0, TABLE_TOP_Z + 0.05], np.eye(3), [0.05, 0.05, 0.05])  # 0.10 m
    assert grasps.grasp_options(cube, "box", TABLE_TOP_Z) == []


def test_a_short_lying_box_fitted_a_few_mm_long_keeps_its_grasp_across_its_length():
    """Views a few mm out of register run a box's fitted length long (house_diagonal, beacons,
    seed 0: table 2's 0.06 m lying box at 0.0644 m); the grasp across its length, its one free
    grasp on table 2, is still offered. One as long as the open gripper is not."""
    widths = [o.width_m for o in grasps.grasp_options(lying_box([0.0, 0.0], 0.0, 0.0644), "box", TABLE_TOP_Z)]
    assert widths.count(pytest.approx(0.0644)) == 4  # from either end, side and top
    assert all(o.width_m == pytest.approx(0.05)
               for o in grasps.grasp_options(lying_box([0.0, 0.0], 0.0, 0.068), "box", TABLE_TOP_Z))


# ---------------------------------------------------------------- blocking and pick order


def test_a_neighbour_in_a_pads_path_blocks_and_one_aside_does_not():
    box = ObstacleBox.of([0.0, 0.0, TABLE_TOP_Z + 0.03], np.eye(3), [0.025, 0.025, 0.03])
    option = grasps.GraspOption("side", 0.0, box.center, 0.05)  # moving in along +x; pads at y = +/-0.041
    beside = ObstacleBox.of([0.0, 0.077, TABLE_TOP_Z + 0.03], np.eye(3), [0.025, 0.025, 0.03])  # 5 mm off a pad
    touching = ObstacleBox.of([-0.02, 0.062, TABLE_TOP_Z + 0.03], np.eye(3), [0.025, 0.025, 0.03])
    behind = ObstacleBox.of([-0.30, 0.0, TABLE_TOP_Z + 0.03], np.eye(3), [0.025, 0.025, 0.03])
    low = ObstacleBox.of([-0.06, 0.0, TABLE_TOP_Z + 0.005], np.eye(3), [0.02, 0.08, 0.005])  # under the palm
    assert grasps.blockers(option, [beside, touching, behind, low], TABLE_TOP_Z) == [1]
    assert grasps.blockers(option, [beside], TABLE_TOP_Z, margin_m=0.0) == []
    assert grasps.blockers(option, [beside], TABLE_TOP_Z, margin_m=0.01) == [0]


def test_table_2s_most_accessible_object_is_the_short_lying_box_from_the_north(table2):
    names = list(table2)
    order = grasps.pick_order(list(table2.values()), TABLE2, TABLE_TOP_Z)
    first = order[0]
    print("\n" + "\n".join(f"{names[e.index]}: {len(e.free)} of {len(e.options)} options free, blocked by "
                            f"{sorted(names[j] for j in e.blocking)}" for e in order))
    assert names[first.index] == "purpleRectangle"
    assert not first.blocking
    assert {(o.kind, round(math.degrees(o.approach_yaw_rad))) for o in first.free} == {("side", -90), ("top", -90)}
    # Every other object waits for a neighbour to go first.
    assert all(not e.free for e in order[1:])
    # With it gone, its neighbours are freed from it.
    rest = {n: v for n, v in table2.items() if n != "purpleRectangle"}
    again = grasps.pick_order(list(rest.values()), TABLE2, TABLE_TOP_Z)
    assert all("purpleRectangle" not in (list(rest)[j] for j in e.blocking) for e in again)


def test_pads_push_a_low_cylinder_aside_but_not_a_box_a_deep_one_or_one_under_the_palm():
    box = ObstacleBox.of([0.0, 0.0, TABLE_TOP_Z + 0.03], np.eye(3), [0.025, 0.025, 0.03])
    option = grasps.GraspOption("side", 0.0, box.center, 0.05)  # moving in along +x; pads at y = +/-0.041
    cylinder = ObstacleBox.of([0.0, 0.062, TABLE_TOP_Z + 0.05], np.eye(3), [0.025, 0.025, 0.05])  # 10 mm into a pad
    deep = ObstacleBox.of([0.0, 0.045, TABLE_TOP_Z + 0.05], np.eye(3), [0.025, 0.025, 0.05])  # 27 mm into it
    short = ObstacleBox.of([0.0, -0.062, TABLE_TOP_Z + 0.015], np.eye(3), [0.025, 0.025, 0.015])  # pushed high on it
    palm = ObstacleBox.of([-0.07, 0.0, TABLE_TOP_Z + 0.05], np.eye(3), [0.025, 0.025, 0.05])  # under the palm
    neighbours = [cylinder, cylinder, deep, short, palm]
    shapes = ["cylinder", "box", "cylinder", "cylinder", "cylinder"]
    blocking, pushed = grasps.pushed_aside(option, neighbours, shapes, TABLE_TOP_Z)
    assert pushed == [0] and blocking == [1, 2, 3, 4]
    assert sorted(blocking + pushed) == grasps.blockers(option, neighbours, TABLE_TOP_Z)


def test_with_the_short_lying_box_gone_the_tilted_box_is_taken_pushing_the_cylinders_aside(table2):
    rest = {n: v for n, v in table2.items() if n != "purpleRectangle"}
    names = list(rest)
    order = grasps.pick_order(list(rest.values()), TABLE2, TABLE_TOP_Z, kinds=("side",))
    first = order[0]
    assert names[first.index] == "whiteRectangle" and not first.free
    ((option, pushed),) = first.pushing
    assert round(math.degrees(option.approach_yaw_rad)) == -90  # from the north, the fingers across its vertical faces
    assert sorted(names[j] for j in pushed) == ["purpleCylinder", "yellowCylinder"]
    # With it gone too, both cylinders are free from the north; the long lying box waits (no base pose).
    again = {n: v for n, v in rest.items() if n != "whiteRectangle"}
    names = list(again)
    free = {names[e.index] for e in grasps.pick_order(list(again.values()), TABLE2, TABLE_TOP_Z, kinds=("side",))
            if e.free}
    assert free == {"purpleCylinder", "yellowCylinder"}


# ---------------------------------------------------------------- IK: the top grasp and lying boxes


def check_reached(kin, base, plan, option, pitch_rad):
    X_WB = world_from_base(base.as_array())
    lo, hi = np.array(ym.ARM_LIMITS_RAD).T
    for m in plan.motions:
        qs = np.array([m.arm_at(t) for t in np.linspace(0.0, m.duration_s, 30)])
        assert np.all(qs >= lo - 1e-9) and np.all(qs <= hi + 1e-9), m.name
    X = X_WB @ kin.tip_in_base(plan.approach.end_q)
    assert np.linalg.norm(X.translation() - plan.grasp_tip_W) < 1e-3
    assert plan.grasp_tip_W[:2] == pytest.approx(option.target_W[:2])
    want = approach_direction(option.approach_yaw_rad, pitch_rad)
    assert X.rotation().col(2) @ want > math.cos(math.radians(0.5))
    assert abs(X.rotation().col(1)[2]) < math.sin(math.radians(0.5))  # the fingers close horizontally


def test_ik_for_a_top_grasp_of_the_short_lying_box(kin, table2):
    box, shape = table2["purpleRectangle"]
    option = next(o for o in grasps.grasp_options(box, shape, TABLE_TOP_Z, ("top",))
                  if round(math.degrees(o.approach_yaw_rad)) == -90)
    base, plan = plan_option(kin, option, box)
    check_reached(kin, base, plan, option, TopGrasp().pitch_down_rad)
    X_WB = world_from_base(base.as_array())
    lifted = (X_WB @ kin.tip_in_base(plan.lift.end_q)).translation()
    assert lifted - plan.grasp_tip_W == pytest.approx([0.0, 0.0, TopGrasp().lift_m], abs=1.5e-3)
    # Carried at the top grasp's own carry pose, J1 + J2 + J3 held from the grasp: it stays lying.
    held = np.array([m.arm_at(t) for m in (plan.lift, plan.to_carry) for t in np.linspace(0, m.duration_s, 40)])
    assert np.ptp(held[:, 1:4].sum(axis=1)) < math.radians(0.5)
    carry_tip = kin.tip_in_base(plan.to_carry.end_q).translation()
    assert carry_tip[2] == pytest.approx(TOP_CARRY.height_m, abs=1e-3)


def test_ik_for_a_gripper_straight_down_turns_j4_to_the_grasps_yaw(kin):
    # Straight down reaches only 0.12-0.21 m from the J0 axis (pick_and_place's docstring); there
    # J4 sets the fingers' yaw about the tool axis.
    x0 = kin.arm_base_in_base[0]
    target = np.array([x0, 0.18, 0.119])
    for yaw_deg in (0.0, 40.0, -70.0):
        fingers = approach_direction(math.pi + math.radians(yaw_deg), 0.0)
        q = kin.solve(target, [0.0, 0.0, -1.0], fingers, seed_q=[math.pi / 2, 0.3, 1.2, 1.6, 0.0])
        X = kin.tip_in_base(q)
        np.testing.assert_allclose(X.translation(), target, atol=1e-3)
        assert X.rotation().col(2) @ [0, 0, -1] > math.cos(math.radians(0.5))
        assert abs(X.rotation().col(1) @ fingers) > math.cos(math.radians(0.5))
        # The tool's z points down: J4 turns the fingers clockwise seen from above.
        assert q[4] == pytest.approx(-math.radians(yaw_deg), abs=math.radians(1.0))


@pytest.mark.parametrize("kind", ["side", "top"])
def test_ik_for_a_long_lying_box_across_its_width_straddles_it_untouched(kin, kind):
    # table 2's blue box as it would lie near the east rim (0.01 m inside), its long axis pointing
    # at the edge: the top grasp's base stands 0.32 m from it, so no further in.
    box = lying_box(TABLE2 + [0.32, 0.0], 0.0, 0.14)
    option = next(o for o in grasps.grasp_options(box, "box", TABLE_TOP_Z, (kind,))
                  if abs(math.remainder(o.approach_yaw_rad - math.pi, 2 * math.pi)) < 1e-6)  # from the east
    base, plan = plan_option(kin, option, box)
    check_reached(kin, base, plan, option, GRASP_KINDS[kind][0].pitch_down_rad)
    # At the grasp, the open gripper (pads, palm, wrist) clears the box it straddles.
    kin.set_obstacles([box.moved(world_from_base(base.as_array()).inverse())])
    kin.set_fingers(ym.GRIPPER_OPEN_M)
    try:
        clear = kin.clearance_m(plan.approach.end_q)
    finally:
        kin.set_obstacles(())
        kin.set_fingers(ym.GRIPPER_CLOSED_M)
    print(f"\n{kind}: the open gripper at the grasp clears the box by {clear * 1e3:.1f} mm")
    assert 0.0 < clear < 0.012  # the pads 10 mm from its sides at most


def test_the_long_lying_box_of_table_2_is_reached_with_the_base_backed_up_to_the_table(kin, table2):
    # blueRectangle, 0.14 m along world x, 0.2 m inside table 2's north rim: across its length
    # (from the north) it is too long for the fingers, and from the west or the east the base
    # side-on cannot stand near enough; its rear to the table, the arm reaching back, it can.
    box, shape = table2["blueRectangle"]
    (e,) = grasps.pick_order([(box, shape)], TABLE2, TABLE_TOP_Z, kinds=("side",))
    assert not e.free and not e.pushing
    (option,) = e.reaching_back
    assert option.approach_yaw_rad == pytest.approx(0.0)  # from the west, closed near its west end
    grasp, carry = GRASP_KINDS["side"]
    with pytest.raises(ValueError):
        base_pose_beside(TABLE2, option.target_W, option.approach_yaw_rad, reach_m=grasp.base_reach_m)
    base = base_pose_reaching_back(TABLE2, option.target_W, option.approach_yaw_rad, grasp.back_reach_m)
    assert chassis_clearance_m(base, TABLE2, 0.4) > 0.04
    bearing = math.remainder(option.approach_yaw_rad - base.yaw_rad, 2 * math.pi)
    assert math.radians(145) < abs(bearing) < math.radians(169)
    # Two cylinders stand on the platform (the mission stages them first): the held box, reaching
    # 0.095 m out past the tip, turns over their pockets to the carry pose, raised clear of them
    # (the plan refuses a motion within 3 mm of an obstacle).
    X_WB = world_from_base(base.as_array())
    low = STAGED_BOX_FLOOR_M  # over the pocket's rim, the robot's own body
    staged = [ObstacleBox.of(X_WB @ kin.slots_in_base[k] @ np.array([0.0, 0.0, (h + low) / 2]),
                             (X_WB @ kin.slots_in_base[k]).rotation(), [0.025, 0.025, (h - low) / 2])
              for k, h in ((0, 0.10), (1, 0.06))]
    _, plan = plan_option(kin, option, box, obstacles=staged, base=base)
    check_reached(kin, base, plan, option, grasp.pitch_down_rad)
    assert abs(plan.approach.end_q[0]) > math.radians(145)  # J0 turned back over the rear
    X_BG = kin.tip_in_base(plan.to_carry.end_q)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]).T
    corners = X_BG @ (plan.held_box_G.pose() @ (signs * np.array(plan.held_box_G.half_sizes_m)[:, None]))
    assert corners[2].min() > ym.PLATFORM_FLOOR_Z_M + ym.PLATFORM_MAX_OBJECT_HEIGHT_M  # over the tallest it holds
    assert X_BG.translation()[2] > carry.height_m + 0.05
    # The reach is that pose's, within a cm: 0.03 m further the arm does not get there.
    far = base_pose_reaching_back(TABLE2, option.target_W, option.approach_yaw_rad, grasp.back_reach_m + 0.03)
    with pytest.raises(IkFailure):
        plan_option(kin, option, box, base=far)


# ---------------------------------------------------------------- obstacles


@pytest.mark.parametrize("kind", ["side", "top"])
def test_the_packed_tables_plans_keep_clear_of_the_neighbours(kin, table2, kind):
    box, shape = table2["purpleRectangle"]
    option = next(o for o in grasps.grasp_options(box, shape, TABLE_TOP_Z, (kind,))
                  if round(math.degrees(o.approach_yaw_rad)) == -90)
    obstacles = others(table2, "purpleRectangle")
    base, plan = plan_option(kin, option, box, obstacles)
    X_BW = world_from_base(base.as_array()).inverse()
    kin.set_obstacles([o.moved(X_BW) for o in obstacles])
    try:
        kin.set_fingers(ym.GRIPPER_OPEN_M)
        reach = min(lowest_clearance_m(kin, m)[0] for m in (plan.to_pre_grasp, plan.approach))
        kin.set_fingers(option.width_m)
        kin.set_held(plan.held_box_G)
        carry = lowest_clearance_m(kin, plan.to_carry)[0]
    finally:
        kin.set_obstacles(())
        kin.set_held(None)
    print(f"\n{kind}: clearance from the neighbours {reach * 1e3:.1f} mm reaching in, "
          f"{carry * 1e3:.1f} mm carrying the box away")
    assert reach >= GRASP_KINDS[kind][0].obstacle_clearance_m - 1e-4
    assert carry >= GRASP_KINDS[kind][0].obstacle_clearance_m - 1e-4
    # The held box sits between the pads, centred, as it lay.
    assert np.linalg.norm(plan.held_box_G.center) < 0.02


@pytest.mark.parametrize("kind", ["side", "top"])
@pytest.mark.parametrize("base_off", [(0.0, 0.0, 0.0), (0.01, -0.01, math.radians(2.0)), (-0.01, 0.01, -math.radians(2.0))])
def test_the_packed_plans_survive_estimate_errors(kin, table2, kind, base_off):
    # The neighbours estimated 4 mm bigger each way, the base standing 1.4 cm and 2 deg off.
    box, shape = table2["purpleRectangle"]
    option = next(o for o in grasps.grasp_options(box, shape, TABLE_TOP_Z, (kind,))
                  if round(math.degrees(o.approach_yaw_rad)) == -90)
    grown = [ObstacleBox(o.center, o.rotation, tuple(h + 0.004 for h in o.half_sizes_m))
             for o in others(table2, "purpleRectangle")]
    base = stand_for(option).as_array() + base_off
    grasp, carry = GRASP_KINDS[kind]
    plan = plan_pick(kin, base, option.target_W, option.approach_yaw_rad, TABLE_TOP_Z, ym.REST_POSE_RAD, grasp, carry,
                     obstacles_W=grown, object_box_W=box, object_width_m=option.width_m)
    X = world_from_base(base) @ kin.tip_in_base(plan.approach.end_q)
    assert np.linalg.norm(X.translation() - plan.grasp_tip_W) < 1e-3


def test_clearance_is_the_distance_from_the_open_fingers(kin):
    approach = approach_direction(math.pi / 2, math.radians(20.0))
    target = np.array([-0.166, 0.40, 0.13])
    q = kin.solve(target, approach, [-1.0, 0.0, 0.0])
    # A box 3 mm beyond the open left pad's outer face (0.035 + 0.012 m from the tip, along -x).
    box = ObstacleBox.of([-0.166 + 0.047 + 0.003 + 0.02, 0.40, 0.13], np.eye(3), [0.02, 0.02, 0.03])
    kin.set_obstacles([box])
    try:
        kin.set_fingers(ym.GRIPPER_OPEN_M)
        assert kin.clearance_m(q) == pytest.approx(0.003, abs=5e-4)
        kin.set_fingers(ym.GRIPPER_CLOSED_M)
        assert kin.clearance_m(q) > 0.003 + 0.008  # the palm's edge is next (0.05 m off the tip)
        kin.set_obstacles(())
        assert kin.clearance_m(q) == 0.05  # nothing within the query's reach
    finally:
        kin.set_obstacles(())


def test_an_obstacle_where_the_gripper_would_go_refuses_the_plan(kin, table2):
    box, shape = table2["purpleRectangle"]
    option = next(o for o in grasps.grasp_options(box, shape, TABLE_TOP_Z, ("side",))
                  if round(math.degrees(o.approach_yaw_rad)) == -90)
    base = stand_for(option)
    plan_option(kin, option, box, base=base)  # plans without it
    # A box on the approach's line, 5 cm back from the grasp: the straight approach goes through it.
    on_the_way = np.array(option.target_W) + [0.0, 0.05, 0.02]
    wall = ObstacleBox.of(on_the_way, np.eye(3), [0.05, 0.01, 0.03])
    with pytest.raises(IkFailure):
        plan_option(kin, option, box, [wall], base=base)
    # Nothing left on the kinematics after a refused plan: the same plan works again.
    assert kin.obstacles == ()
    plan_option(kin, option, box, base=base)


def test_a_joint_space_move_through_an_obstacle_is_refused(kin, table2):
    box, shape = table2["purpleRectangle"]
    option = next(o for o in grasps.grasp_options(box, shape, TABLE_TOP_Z, ("side",))
                  if round(math.degrees(o.approach_yaw_rad)) == -90)
    base, plan = plan_option(kin, option, box)
    # A box where the tip passes midway through the move to the pre-grasp (above the chassis,
    # far from every pose the IK solves for).
    m = plan.to_pre_grasp
    X_WB = world_from_base(base.as_array())
    mid = X_WB @ kin.tip_in_base(m.arm_at(0.5 * m.duration_s)).translation()
    in_the_way = ObstacleBox.of(mid, np.eye(3), [0.03, 0.03, 0.03])
    with pytest.raises(PlanFailure, match="to_pre_grasp: the arm comes .* from an obstacle"):
        plan_option(kin, option, box, [in_the_way], base=base)


def test_a_place_keeps_clear_of_what_stands_on_the_table(kin, table2):
    box, shape = table2["purpleRectangle"]
    option = next(o for o in grasps.grasp_options(box, shape, TABLE_TOP_Z, ("side",))
                  if round(math.degrees(o.approach_yaw_rad)) == -90)
    base, pick = plan_option(kin, option, box)
    # Put down 0.10 m west of where it was, 22 mm from the purple cylinder, along the arm's bearing.
    spot = np.array(option.target_W[:2]) + [-0.10, 0.0]
    to_spot = spot - base.arm_base_xy()
    args = (kin, base, [*spot, TABLE_TOP_Z + 0.025], math.atan2(to_spot[1], to_spot[0]), TABLE_TOP_Z,
            pick.to_carry.end_q, pick.grasp_offset_z_m)
    plan_place(*args, obstacles_W=others(table2, "purpleRectangle"), held_box_G=pick.held_box_G,
               held_opening_m=0.06)
    # A box standing on the spot: the held box would come down into it.
    there = ObstacleBox.of([*spot, TABLE_TOP_Z + 0.03], np.eye(3), [0.025, 0.025, 0.03])
    with pytest.raises(IkFailure):
        plan_place(*args, obstacles_W=[there], held_box_G=pick.held_box_G, held_opening_m=0.06)


# ---------------------------------------------------------------- the request and the controller


def test_requests_name_a_grasp_kind_and_obstacle_boxes():
    old = GraspRequest(1, "pick", (0, 0, 0), (1, 0, 0.2), 0.0, 0.05, TABLE_TOP_Z)
    assert old.grasp_kind == "side" and old.obstacles == () and old.object_box is None
    box = ObstacleBox.of([1, 0.1, 0.2], np.eye(3), [0.025] * 3)
    new = GraspRequest(1, "pick", (0, 0, 0), (1, 0, 0.2), 0.0, 0.05, TABLE_TOP_Z, grasp_kind="top", obstacles=[box])
    assert new.obstacles == (box,)
    with pytest.raises(ValueError, match="grasp_kind"):
        GraspRequest(1, "pick", (0, 0, 0), (1, 0, 0.2), 0.0, 0.05, TABLE_TOP_Z, grasp_kind="sideways")
    with pytest.raises(ValueError, match="obstacles"):
        GraspRequest(1, "pick", (0, 0, 0), (1, 0, 0.2), 0.0, 0.05, TABLE_TOP_Z, obstacles=[(1, 0, 0)])
    with pytest.raises(ValueError, match="half_sizes_m"):
        ObstacleBox.of([0, 0, 0], np.eye(3), [0.1, 0.0, 0.1])


def packed_request(table2, kind, request_id=1, obstacles=None):
    box, shape = table2["purpleRectangle"]
    option = next(o for o in grasps.grasp_options(box, shape, TABLE_TOP_Z, (kind,))
                  if round(math.degrees(o.approach_yaw_rad)) == -90)
    base = stand_for(option)
    obstacles = others(table2, "purpleRectangle") if obstacles is None else obstacles
    return option, GraspRequest(request_id, "pick", base.as_array(), option.target_W, option.approach_yaw_rad,
                                option.width_m, TABLE_TOP_Z, grasp_kind=kind, obstacles=obstacles, object_box=box)


def test_the_controller_plays_the_top_grasp_a_request_asks_for(kin, table2):
    option, request = packed_request(table2, "top")
    bench = Bench(kin)
    bench.request(request)
    bench.until_stage("close")
    X = world_from_base(request.base_pose) @ kin.tip_in_base(bench.arm)
    assert X.rotation().col(2) @ approach_direction(option.approach_yaw_rad, TopGrasp().pitch_down_rad) > \
        math.cos(math.radians(0.5))
    assert X.translation()[:2] == pytest.approx(option.target_W[:2], abs=1e-3)
    bench.opening_m = 0.059  # closed on the 0.06 m box (measured in the station)
    bench.until_state("held")
    assert kin.tip_in_base(bench.arm).translation()[2] == pytest.approx(TOP_CARRY.height_m, abs=1e-3)
    # The place goes with the grasp the object was taken with, whatever the request says.
    spot = np.array(option.target_W[:2])
    bench.request(GraspRequest(2, "place", request.base_pose, (*spot, TABLE_TOP_Z + 0.025), option.approach_yaw_rad,
                               table_top_z_m=TABLE_TOP_Z))
    bench.until_stage("open")
    X = world_from_base(request.base_pose) @ kin.tip_in_base(bench.arm)
    assert X.rotation().col(2) @ approach_direction(option.approach_yaw_rad, TopGrasp().pitch_down_rad) > \
        math.cos(math.radians(0.5))


def test_a_pick_through_an_obstacle_fails_with_no_motion(kin, table2):
    box, _ = table2["purpleRectangle"]
    wall = ObstacleBox.of(np.array(box.center) + [0.0, 0.05, 0.02], np.eye(3), [0.05, 0.01, 0.03])
    _, request = packed_request(table2, "side", obstacles=[wall])
    bench = Bench(kin)
    rest = bench.arm
    bench.request(request)
    bench.tick()
    assert bench.status.state == "failed" and "no arm motion for the pick" in bench.status.message
    np.testing.assert_allclose(bench.arm, rest)


# ---------------------------------------------------------------- in the station


@pytest.fixture(scope="module", params=["side", "top"])
def packed_run(request):
    return scripted.run_packed_pick_and_place("Table2", kinds=(request.param,))


@pytest.mark.slow
def test_a_lying_box_from_the_packed_table_is_picked_and_put_down_lying(packed_run):
    run = packed_run
    slip = run.slip_m("lift", "lower")
    X = run.final_pose
    target = np.array(run.place.target_xyz)
    held_mm = run.opening_m[run.times_s >= run.stage_start_s["lift"]][0] * 1e3
    off_mm = np.linalg.norm(X.translation() - target) * 1e3
    print(f"\n{run.option.kind} grasp of {run.object_name}: held at {held_mm:.1f} mm, slip {slip * 1e3:.2f} mm "
          f"from the lift to the place; put down {off_mm:.1f} mm from the spot; neighbours moved "
          f"{max(run.others_moved_m.values()) * 1e3:.2f} mm at most; {run.wall_time_s:.0f} s wall")
    assert run.object_name == "purpleRectangle"
    assert [s for s in ("held", "placed", "at_rest") if s in run.stage_start_s] == ["held", "placed", "at_rest"]
    assert slip < 3e-3
    # On the target table, where it was put, lying as it lay (its long axis horizontal).
    assert np.linalg.norm(X.translation()[:2] - target[:2]) < 0.01
    assert X.translation()[2] == pytest.approx(TABLE_TOP_Z + 0.025, abs=2e-3)
    assert abs(X.rotation().matrix()[2, 2]) < math.sin(math.radians(3.0))
    # Only the fingers touched anything, and only the box; its neighbours stayed put.
    assert run.robot_contacts == {(finger, "purpleRectangle") for finger in ym.FINGER_LINKS}
    assert max(run.others_moved_m.values()) < 0.002


def test_a_box_from_kind_and_yaw_is_the_box_of_its_rotation(table2):
    made = {
        "blueRectangle": grasps.box_of(table2["blueRectangle"][0].center, [0.05, 0.05, 0.14], "lying_box", 0.0),
        "whiteRectangle": grasps.box_of(table2["whiteRectangle"][0].center, [0.05, 0.05, 0.08], "tilted_box", 0.0,
                                        math.radians(45.0)),
        "purpleCylinder": grasps.box_of(table2["purpleCylinder"][0].center, [0.05, 0.05, 0.10], "cylinder"),
    }
    for name, box in made.items():
        truth, shape = table2[name]
        assert grasps.object_kind(box, shape) == grasps.object_kind(truth, shape)
        # The same solid: the same corners, in some order.
        a, b = (np.sort(np.round(grasps.footprint(x), 6), axis=0) for x in (box, truth))
        np.testing.assert_allclose(a, b, atol=1e-6)
        assert grasps._top_z(box) == pytest.approx(grasps._top_z(truth))
    with pytest.raises(ValueError, match="kind"):
        grasps.box_of([0, 0, 0], [0.05, 0.05, 0.05], "sphere")
