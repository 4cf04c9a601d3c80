"""The GraspController through its ports: requests and encoders fixed, its own simulator
advanced tick by tick, the commands and the status read back. And one pick in the station.

Test data: house_2022's table 1 objects as the "perceived" input (their poses from the
scenario file), the base pose where base_pose_beside puts it; the encoders read what the arm
was told (an ideal arm) unless a test fixes them.
"""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake import planar, scripted, ticks
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.base_placement import approach_yaw, base_pose_beside, place_spots
from youbot_drake.autonomy.manipulation.grasp_controller import GraspController, GraspRequest, GraspSettings
from youbot_drake.autonomy.manipulation.kinematics import world_from_base
from youbot_drake.autonomy.manipulation.pick_and_place import carry_configuration, plan_pick, plan_place
from youbot_drake.station.scenario import load_scenario

PERIOD_S = 0.05
TABLE_TOP_Z = 0.185
TABLE1 = np.array([-3.0, -6.0])
TARGET_TABLE = np.array([-4.5, 2.0])


def pick_request(house, name="redRectangle", request_id=1, **changes):
    obj = next(o for o in house.house.objects if o.name == name)
    center = np.array(obj.xyz_m)
    a = approach_yaw(center, obj.shape, math.radians(obj.rpy_deg[2]), TABLE1)
    base = base_pose_beside(TABLE1, center, a).as_array()
    fields = dict(base_pose=base, target_xyz=center, approach_yaw_rad=a, object_width_m=min(obj.size_m[:2]),
                  table_top_z_m=TABLE_TOP_Z)
    fields.update(changes)
    return GraspRequest(request_id, "pick", **fields)


def place_request(request_id, height_m=0.06):
    spot = place_spots(TARGET_TABLE, 5)[0]
    a = approach_yaw(spot, "cylinder", None, TARGET_TABLE)
    base = base_pose_beside(TARGET_TABLE, spot, a).as_array()
    return GraspRequest(request_id, "place", base, [*spot, TABLE_TOP_Z + height_m / 2], a, table_top_z_m=TABLE_TOP_Z)


class Bench:
    """The controller alone in a simulator. Each tick the arm encoder reads the arm command
    (an ideal arm) unless `arm_measured` is set; the opening encoder reads `opening_m`."""

    def __init__(self, kin, settings=GraspSettings()):
        self.controller = GraspController(PERIOD_S, kin, settings)
        self.sim = Simulator(self.controller)
        self.context = self.sim.get_mutable_context()
        self.opening_m = ym.GRIPPER_OPEN_M
        self.arm_measured = None
        self.statuses = []  # (t, status) at every change
        self._fix()
        self.sim.Initialize()

    def port(self, name):
        return self.controller.GetOutputPort(name).Eval(self.context)

    @property
    def status(self):
        return self.port("status")

    @property
    def arm(self):
        return self.port("youbot.arm_command").copy()

    @property
    def gripper(self):
        return float(self.port("youbot.gripper_command")[0])

    def request(self, request):
        self.controller.GetInputPort("request").FixValue(self.context, request)

    def _fix(self):
        arm = self.arm if self.arm_measured is None else self.arm_measured
        self.controller.GetInputPort("youbot.arm_position_measured").FixValue(self.context, arm)
        self.controller.GetInputPort("youbot.gripper_opening_measured").FixValue(self.context, [self.opening_m])

    def tick(self):
        """Advance to just after the next tick."""
        self._fix()
        t = self.context.get_time()
        next_tick = (math.floor((t - ticks.ACTION_S) / PERIOD_S + 1e-9) + 1) * PERIOD_S + ticks.ACTION_S
        self.sim.AdvanceTo(next_tick + 1e-4)
        if not self.statuses or self.statuses[-1][1] != self.status:
            self.statuses.append((self.context.get_time(), self.status))

    def until(self, done, max_s=60.0):
        """Tick until done(self) holds; returns the time."""
        end = self.context.get_time() + max_s
        while not done(self):
            assert self.context.get_time() < end, f"not done after {max_s} s: {self.status}"
            self.tick()
        return self.context.get_time()

    def until_state(self, *states, max_s=60.0):
        return self.until(lambda b: b.status.state in states, max_s)

    def until_stage(self, stage, max_s=60.0):
        return self.until(lambda b: b.status.state == "busy" and b.status.message == stage, max_s)

    def messages(self):
        return [s.message if s.state == "busy" else s.state for _, s in self.statuses]


def tip_W(kin, request, q):
    return (world_from_base(request.base_pose) @ kin.tip_in_base(q)).translation()


# ---------------------------------------------------------------- before any request


def test_without_a_request_it_holds_the_rest_pose_open(kin):
    bench = Bench(kin)
    for _ in range(3):
        bench.tick()
    assert bench.status.state == "idle" and bench.status.request_id == 0
    np.testing.assert_allclose(bench.arm, ym.REST_POSE_RAD)
    assert bench.gripper == ym.GRIPPER_OPEN_M


def test_a_request_is_acted_on_at_the_action_tick_of_its_period(kin, house):
    bench = Bench(kin)
    bench.request(pick_request(house))
    bench.sim.AdvanceTo(ticks.ACTION_S - 1e-4)
    assert bench.status.state == "idle"
    bench.sim.AdvanceTo(ticks.ACTION_S + 1e-4)
    assert bench.status.state == "busy" and bench.status.message == "reach"
    assert bench.status.request_id == 1


# ---------------------------------------------------------------- pick


def test_a_pick_reaches_closes_lifts_and_holds_in_the_carry_pose(kin, house):
    bench = Bench(kin)
    request = pick_request(house)
    bench.request(request)
    bench.tick()
    assert bench.gripper == ym.GRIPPER_OPEN_M
    t_close = bench.until_stage("close")
    # The reach ended at the grasp point: the tip at the object's centre (0.06 m tall: raised
    # to 0.035 m over the table top), gripper told to close.
    assert bench.gripper == ym.GRIPPER_CLOSED_M
    grasp = np.array([*request.target_xyz[:2], TABLE_TOP_Z + 0.035])
    assert np.linalg.norm(tip_W(kin, request, bench.arm) - grasp) < 1e-3
    bench.opening_m = 0.0491  # the fingers stopped on the 0.05 m box
    t_lift = bench.until_stage("lift")
    assert t_lift - t_close == pytest.approx(GraspSettings().close_s, abs=PERIOD_S + 1e-6)
    assert bench.gripper == ym.GRIPPER_CLOSED_M
    bench.until_state("held")
    assert bench.status.message == "fingers at 49.1 mm: held"
    assert bench.messages() == ["reach", "close", "lift", "held"]
    np.testing.assert_allclose(bench.arm, carry_configuration(kin), atol=1e-9)
    assert bench.gripper == ym.GRIPPER_CLOSED_M


def test_a_pick_plays_the_plan_the_mission_played(kin, house):
    # The same plan from the same start: at the close, the arm is where plan_pick's approach ends.
    bench = Bench(kin)
    request = pick_request(house)
    plan = plan_pick(kin, request.base_pose, request.target_xyz, request.approach_yaw_rad, TABLE_TOP_Z,
                       ym.REST_POSE_RAD)
    bench.request(request)
    t0 = bench.until_stage("reach")
    t_close = bench.until_stage("close")
    np.testing.assert_allclose(bench.arm, plan.approach.end_q, atol=1e-9)
    reach_s = plan.to_pre_grasp.duration_s + plan.approach.duration_s
    # The close starts at the first tick after the reach and its 0.3 s settle.
    assert reach_s + 0.3 < t_close - t0 <= reach_s + 0.3 + PERIOD_S + 1e-6


def test_fingers_closed_on_nothing_back_out_open(kin, house):
    bench = Bench(kin)
    request = pick_request(house)
    bench.request(request)
    bench.until_stage("close")
    bench.opening_m = 0.0005
    bench.until_stage("back_out")
    assert bench.gripper == ym.GRIPPER_OPEN_M
    bench.until_state("missed")
    assert bench.status.message == "fingers at 0.5 mm: missed"
    assert bench.gripper == ym.GRIPPER_OPEN_M
    # Backed out along the approach to the pre-grasp point.
    grasp = np.array([*request.target_xyz[:2], TABLE_TOP_Z + 0.035])
    plan = plan_pick(kin, request.base_pose, request.target_xyz, request.approach_yaw_rad, TABLE_TOP_Z,
                       ym.REST_POSE_RAD)
    pre = grasp - GraspSettings().grasp.approach_m * plan.approach_W
    assert np.linalg.norm(tip_W(kin, request, bench.arm) - pre) < 1e-3


def test_an_object_that_slips_out_while_lifting_is_a_miss(kin, house):
    bench = Bench(kin)
    bench.request(pick_request(house))
    bench.until_stage("close")
    bench.opening_m = 0.0491
    bench.until_stage("lift")
    bench.tick()
    bench.opening_m = 0.002  # it fell out: the fingers shut
    bench.until_state("missed", "held")
    assert bench.status.state == "missed"
    assert "slipped out while lifting" in bench.status.message
    assert bench.gripper == ym.GRIPPER_OPEN_M


# ---------------------------------------------------------------- place and rest


def held(bench, house):
    bench.request(pick_request(house))
    bench.until_stage("close")
    bench.opening_m = 0.0491
    bench.until_state("held")


def test_a_place_lowers_opens_and_retreats_then_rest_plays_its_to_rest(kin, house):
    bench = Bench(kin)
    held(bench, house)
    request = place_request(2)
    plan = plan_place(kin, request.base_pose, request.target_xyz, request.approach_yaw_rad, TABLE_TOP_Z,
                        carry_configuration(kin), grasp_offset_z_m=0.005)  # how the 0.06 m box was held
    bench.request(request)
    bench.until_stage("open")
    np.testing.assert_allclose(bench.arm, plan.lower.end_q, atol=1e-9)
    assert bench.gripper == ym.GRIPPER_OPEN_M
    bench.until_state("placed")
    assert bench.messages()[-4:] == ["lower", "open", "retreat", "placed"]
    np.testing.assert_allclose(bench.arm, plan.retreat.end_q, atol=1e-9)
    assert bench.gripper == ym.GRIPPER_OPEN_M
    bench.request(GraspRequest(3, "rest"))
    bench.tick()
    t0 = bench.statuses[-1][0]
    assert bench.status.message == "to_rest"
    t1 = bench.until_state("at_rest")
    np.testing.assert_allclose(bench.arm, ym.REST_POSE_RAD, atol=1e-12)
    assert t1 - t0 == pytest.approx(plan.to_rest.duration_s, abs=PERIOD_S + 1e-6)  # the plan's own move


def test_rest_from_anywhere_is_a_joint_move_to_the_rest_pose(kin, house):
    bench = Bench(kin)
    bench.request(pick_request(house))
    bench.until_stage("close")
    bench.opening_m = 0.0005
    bench.until_state("missed")
    bench.request(GraspRequest(2, "rest"))
    bench.tick()
    start = bench.arm
    assert bench.status == type(bench.status)(2, "busy", "to_rest")
    arms = []
    bench.until(lambda b: arms.append(b.arm) or b.status.state == "at_rest")
    arms = np.array(arms)
    np.testing.assert_allclose(arms[-1], ym.REST_POSE_RAD, atol=1e-12)
    # A straight line in joint space: each joint's share of the way is the same at every tick.
    share = (arms - start) / (np.array(ym.REST_POSE_RAD) - start)
    moved = np.abs(np.array(ym.REST_POSE_RAD) - start) > 1e-3
    assert np.ptp(share[:, moved], axis=1).max() < 1e-9
    assert np.all(np.diff(share[:, moved][:, 0]) >= -1e-12)


# ---------------------------------------------------------------- what it refuses


def test_an_unreachable_pick_fails_with_the_reason_and_no_motion(kin, house):
    bench = Bench(kin)
    far = pick_request(house)
    base = np.array(far.base_pose)
    away = base - [*planar.rotate([0.3, 0.0], far.approach_yaw_rad), 0.0]  # 0.3 m back from the object
    bench.request(GraspRequest(1, "pick", away, far.target_xyz, far.approach_yaw_rad, far.object_width_m, TABLE_TOP_Z))
    bench.tick()
    assert bench.status.state == "failed"
    assert "no arm motion for the pick" in bench.status.message
    assert "no arm configuration puts the gripper tip" in bench.status.message
    for _ in range(3):
        bench.tick()
    np.testing.assert_allclose(bench.arm, ym.REST_POSE_RAD)
    assert bench.gripper == ym.GRIPPER_OPEN_M


def test_the_same_id_again_is_ignored(kin, house):
    bench = Bench(kin)
    held(bench, house)
    arm = bench.arm
    bench.request(GraspRequest(1, "rest"))  # a new request under the old id
    for _ in range(5):
        bench.tick()
    assert bench.status.state == "held" and bench.status.request_id == 1
    np.testing.assert_allclose(bench.arm, arm)
    bench.request(GraspRequest(2, "rest"))
    bench.tick()
    assert bench.status.state == "busy" and bench.status.request_id == 2


@pytest.mark.parametrize("changes, match", [
    (dict(kind="grab"), "kind"),
    (dict(object_width_m=0.09), "object_width_m"),
    (dict(target_xyz=(1.0, 2.0)), "target_xyz"),
    (dict(base_pose=None), "base_pose"),
    (dict(table_top_z_m=math.nan), "table_top_z_m"),
])
def test_a_malformed_request_is_refused_naming_the_field(house, changes, match):
    request = pick_request(house)
    fields = {f: getattr(request, f) for f in ("id", "kind", "base_pose", "target_xyz", "approach_yaw_rad",
                                               "object_width_m", "table_top_z_m")}
    fields.update(changes)
    with pytest.raises(ValueError, match=match):
        GraspRequest(**fields)


# ---------------------------------------------------------------- in the station


def test_in_the_station_it_picks_a_box_and_lifts_it_off_the_table(house):
    scenario = load_scenario("house_2022")
    scripted.stand_beside(scenario, "redRectangle")
    sim, station, controller = scripted.arm_scene(scenario)
    controller_context = controller.GetMyMutableContextFromRoot(sim.context)
    pose = station.GetOutputPort("ground_truth.youbot_pose").Eval(sim.station_context).copy()
    request = dc.replace(pick_request(house), base_pose=tuple(pose))
    controller.GetInputPort("request").FixValue(controller_context, request)
    body = sim.plant.GetBodyByName("redRectangle")
    z0 = body.EvalPoseInWorld(sim.plant_context).translation()[2]
    status = controller.GetOutputPort("status")
    while status.Eval(controller_context).state == "busy" or sim.time < 0.1:
        assert sim.time < 30.0, status.Eval(controller_context)
        sim.advance_to(sim.time + scenario.control_period_s)
    final = status.Eval(controller_context)
    assert final.state == "held", final
    X_WO = body.EvalPoseInWorld(sim.plant_context)
    tip = sim.plant.GetFrameByName(ym.GRIPPER_TIP_FRAME).CalcPoseInWorld(sim.plant_context)
    assert np.linalg.norm((tip.inverse() @ X_WO).translation()) < 0.01  # in the gripper
    assert X_WO.translation()[2] - z0 > 0.10  # off the table, up to the carry pose
    assert X_WO.rotation().col(2)[2] > math.cos(math.radians(3.0))  # upright
