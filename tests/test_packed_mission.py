"""The packed table's phases (mission/packed.py) stepped alone on a synthetic map: the planner
and the grasp controller are played by the test, the table's model is house_2022's table 2 as
segmentation estimates it (its ground truth, moved onto the synthetic table)."""

import math
from types import SimpleNamespace

import numpy as np
from pydrake.math import RollPitchYaw

from youbot_drake.autonomy.mission.base_poses import model_view_poses
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.autonomy.mission.state_machine import Readings
from youbot_drake.autonomy.mission.transitions import next_phase
from youbot_drake.autonomy.perception.objects import ObjectEstimate
from youbot_drake.station.scenario import load_scenario
from mission_bench import MissionBench
from synthetic_maps import TABLE_XY, room_with_table

S = ManipulationSettings(tables="all")


def table_2_estimates():
    """Table 2's objects as full-pose estimates (kind, rotation, sizes), on the synthetic table."""
    scenario = load_scenario("house_2022")
    (table,) = (t for t in scenario.house.tables if t.name == "Table2")
    shift = np.array([*(TABLE_XY - table.center_xy), 0.0])
    out = []
    for o in (o for o in scenario.house.objects if o.table == "Table2"):
        R = RollPitchYaw(np.radians(o.rpy_deg)).ToRotationMatrix().matrix()
        tilt = math.degrees(math.acos(min(1.0, abs(R[2, 2]))))
        kind = "cylinder" if o.shape == "cylinder" else "upright_box" if tilt < 15 else \
            "lying_box" if tilt > 75 else "tilted_box"
        top = np.abs(R[2]) @ (np.array(o.size_m) / 2) * 2
        out.append((o.name, ObjectEstimate(np.array(o.xyz_m) + shift, float(top), tuple(o.size_m[:2]), o.shape, 0.0,
                                           200, lying=kind == "lying_box", kind=kind, rotation=R,
                                           size_m=tuple(o.size_m))))
    return out


class PackedBench(MissionBench):
    """The mission in fetch with the packed table its source, its model made; the target is elsewhere."""

    def __init__(self):
        super().__init__("fetch", S, [1.0, 1.2, -math.pi / 2])
        m = self.m
        m.tables = [SimpleNamespace(center_xy=TABLE_XY), SimpleNamespace(center_xy=np.array([-1.5, 1.5]))]
        m.source = m.packed = 0
        m.target = 1
        self.names, estimates = zip(*table_2_estimates())
        m.objects = list(estimates)
        m.objects_seen = list(estimates)
        m._packed_present = set(range(len(estimates)))
        m.packed_models = 1


def test_the_free_lying_box_is_picked_first_with_its_four_neighbours_as_obstacles():
    bench = PackedBench()
    assert bench.tick() == "fetch"
    m = bench.m
    assert bench.names[m._object] == "purpleRectangle"
    assert m._option.kind == "side"
    assert bench.mission.goal.kind == "pose"
    bench.planner_says("arrived")
    assert bench.tick() == "pick"
    bench.tick()
    request = bench.mission.grasp_request
    assert request.kind == "pick" and request.grasp_kind == "side"
    assert len(request.obstacles) == 4 and request.object_box is not None
    assert request.target_xyz == tuple(float(v) for v in m._option.target_W)
    assert math.isclose(request.object_width_m, m._option.width_m)
    bench.arm_says("held", "held at 49 mm")
    assert bench.tick() == "carry"
    assert m._pushed == () and not m._remodel  # a clean pick: the model holds for the next


def _picked_with(outcome: str, pushed=()):
    """The bench's first pick played to `outcome`, with its pads said to push `pushed` aside."""
    bench = PackedBench()
    bench.tick()
    bench.m._pushed = tuple(pushed)
    bench.planner_says("arrived")
    bench.tick()
    bench.tick()
    bench.arm_says(outcome, outcome)
    bench.tick()
    return bench.m


def test_the_table_is_modelled_again_after_a_pick_that_pushed_neighbours_aside_or_missed():
    assert _picked_with("held", pushed=(0, 4))._remodel
    assert _picked_with("missed")._remodel
    assert not _picked_with("held")._remodel


def test_a_plan_the_controller_refuses_is_not_tried_again_and_with_no_free_grasp_left_each_object_says_why():
    bench = PackedBench()
    bench.tick()
    bench.planner_says("arrived")
    bench.tick()
    bench.tick()
    first = bench.m._option
    bench.arm_says("failed", "the approach comes 2 mm from an obstacle")
    assert bench.tick() == "fetch"
    assert not bench.m._remodel  # no arm motion was made: the model holds
    assert first in bench.m._failed_options[bench.m._object]
    for _ in range(400):  # every pick refused: the lying box's other free options in turn
        if bench.mission.phase == "done":
            break
        if bench.mission.goal.kind == "pose" and bench.planner.goal_id != bench.mission.goal.id:
            bench.planner_says("arrived")
        request = bench.mission.grasp_request
        if request.id != bench.arm.request_id:
            bench.arm_says("failed" if request.kind == "pick" else "at_rest", "refused")
        bench.tick()
    m = bench.m
    assert bench.mission.phase == "done"
    assert m.placed == 0 and not m._remodel
    reasons = {bench.names[i]: why for i, why in m.given_up.items()}
    assert set(reasons) == set(bench.names)
    assert "blocked by" in reasons["whiteRectangle"]
    assert "failed" in reasons["purpleRectangle"] or "grasps missed" in reasons["purpleRectangle"]


def test_with_both_tables_the_easy_table_done_leads_to_the_packed_one_and_a_pick_to_a_new_model():
    assert next_phase("fetch", "next_table") == "model_table"
    assert next_phase("fetch", "remodel") == "model_table"
    bench = PackedBench()
    m = bench.m
    m.source, m._remodel = 0, True
    assert bench.tick() == "model_table"
    assert len(m._views) == S.model_views  # the room is open all round


def test_view_poses_go_round_the_table_from_the_robots_side():
    grid = room_with_table()
    poses = model_view_poses(grid, np.array([1.0, 1.5, 0.0]), TABLE_XY, 1.1, 3, here=True)
    assert len(poses) == 3
    assert np.allclose(poses[0][:2], TABLE_XY + [0.0, 1.1])
    for p in poses:
        assert math.isclose(np.linalg.norm(p[:2] - TABLE_XY), 1.1)
        assert abs(math.remainder(p[2] - math.atan2(*(TABLE_XY - p[:2])[::-1]), 2 * math.pi)) < 1e-9


def test_a_look_keeps_each_points_colour_and_where_the_camera_stood():
    from pydrake.math import RigidTransform

    from youbot_drake.autonomy.mission.shots import Shot
    from youbot_drake.autonomy.mission.steps import CameraCommand, Look, LookSettings

    class Kin:  # the camera 0.2 m above the world's origin, looking along x
        def camera_in_world(self, yaw, pose):
            return RigidTransform([0.0, 0.0, 0.2])

    points_S = np.array([[1.0, 0.0, 0.0], [np.nan, np.nan, np.nan], [1.0, 0.3, 0.0]]).T.ravel()  # ahead, none, left
    image = np.zeros((4, 4, 4), np.uint8)
    image[:, :2] = (255, 0, 0, 255)  # the left half red (the camera's y is left)
    image[:, 2:] = (0, 0, 255, 255)  # the right half blue
    look, camera = Look([Shot(0.0, math.pi / 4)], 0.0), CameraCommand()
    settings = LookSettings(settle_s=0.0)
    calls = []

    def color():
        calls.append(1)
        return image

    assert not look.step(0.0, camera, 0.0, 0.0, points_S, np.zeros(3), Kin(), settings, color_image=color)
    assert not calls  # no frame yet: the image is not read
    assert look.step(0.05, camera, 0.0, 1.0, points_S, np.zeros(3), Kin(), settings, color_image=color)
    assert len(calls) == 1
    assert np.allclose(look.points_W, [[1.0, 0.0, 0.2], [1.0, 0.3, 0.2]])
    assert np.allclose(look.colors, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # on the axis: the pixel right of it
    assert np.allclose(look.views_W, [[0.0, 0.0, 0.2]] * 2)


def test_upright_cylinders_ride_on_the_platform_while_another_object_has_an_option_the_last_goes_in_hand():
    bench = PackedBench()
    m = bench.m
    for name in ("purpleRectangle", "whiteRectangle"):  # placed already
        m.objects[bench.names.index(name)] = None
    m._packed_present = {i for i, o in enumerate(m.objects) if o is not None}
    bench.tick()
    first = m._object
    assert bench.names[first] in ("yellowCylinder", "purpleCylinder")
    bench.planner_says("arrived")
    bench.tick()
    bench.tick()
    bench.arm_says("held", "held at 47 mm")
    assert bench.tick() == "stage"
    goal = bench.mission.goal
    bench.tick()
    request = bench.mission.grasp_request
    assert request.kind == "stage" and request.slot == 0
    assert bench.mission.goal == goal  # no drive on: the next choice is the packed table's own
    bench.arm_says("staged", "staged")
    assert bench.tick() == "fetch"
    assert m.staged == {0: first}
    bench.tick()
    second = m._object
    assert bench.names[second] in ("yellowCylinder", "purpleCylinder") and second != first
    assert first not in m._packed_present  # on the platform, not on the table
    bench.planner_says("arrived")
    bench.tick()
    bench.tick()
    # The long lying box on the table and the staged cylinder on the platform.
    assert len(bench.mission.grasp_request.obstacles) == 2
    bench.arm_says("held", "held at 47 mm")
    # The long lying box has an option the base reaches back for: the second cylinder is staged too.
    assert bench.tick() == "stage"
    bench.tick()
    assert bench.mission.grasp_request.slot == 1
    bench.arm_says("staged", "staged")
    assert bench.tick() == "fetch"
    bench.tick()
    last = m._object
    assert bench.names[last] == "blueRectangle"
    assert m._option.kind == "side" and math.isclose(math.cos(m._option.approach_yaw_rad), 1.0)  # from the west
    goal = bench.mission.goal
    # Its rear to the table, turned so the arm reaches back within J0's limits.
    bearing = math.remainder(m._option.approach_yaw_rad - goal.pose[2], 2 * math.pi)
    assert math.radians(145) < abs(bearing) < math.radians(169)
    bench.planner_says("arrived")
    bench.tick()
    bench.tick()
    request = bench.mission.grasp_request
    assert request.kind == "pick" and len(request.obstacles) == 2  # the two staged cylinders
    bench.arm_says("held", "held at 49 mm")
    assert bench.tick() == "carry"  # nothing left on the table: the last goes in hand


def test_objects_blocked_on_a_model_made_before_the_last_picks_are_modelled_again_before_they_are_given_up():
    import dataclasses as dc

    from youbot_drake.autonomy.mission import packed

    bench = PackedBench()
    m = bench.m
    white = m.objects[bench.names.index("whiteRectangle")]
    m.objects[bench.names.index("purpleRectangle")] = None  # placed
    # The tilted box seen twice, 19 mm apart (house_2022, beacons, seed 0): every object is blocked.
    m.objects.append(dc.replace(white, center_xyz=white.center_xyz + [0.008, -0.018, 0.0]))
    m._packed_present = {i for i, o in enumerate(m.objects) if o is not None}
    r = Readings(bench.pose, np.zeros(9), bench.grid, bench.planner, grasp=bench.arm)
    m._stale = True
    assert packed._choose(m, 0.0, r, bench.tools) == "remodel"
    assert not m.given_up
    assert bench.tick() == "fetch" and m._remodel
    assert bench.tick() == "model_table"
    m._stale = False  # the model made again holds the same: now they are given up, each with its reason
    assert packed._choose(m, 0.0, r, bench.tools) is None
    assert any("blocked by" in why for why in m.given_up.values())


def test_free_options_with_no_clear_base_pose_on_a_stale_model_are_modelled_again_before_they_are_given_up(monkeypatch):
    from youbot_drake.autonomy.mission import packed

    bench = PackedBench()
    m = bench.m
    monkeypatch.setattr(packed, "docked_for", lambda *args, **kwargs: None)  # nowhere clear to stand
    r = Readings(bench.pose, np.zeros(9), bench.grid, bench.planner, grasp=bench.arm)
    m._stale = True
    assert packed._choose(m, 0.0, r, bench.tools) == "remodel"
    m._stale = False
    assert packed._choose(m, 0.0, r, bench.tools) is None
    assert "no clear base pose" in m.given_up[bench.names.index("purpleRectangle")]


def test_reaching_back_an_object_that_rides_on_the_platform_goes_before_one_that_cannot(monkeypatch):
    from youbot_drake.autonomy.manipulation import grasps
    from youbot_drake.autonomy.mission import packed

    bench = PackedBench()
    m = bench.m
    for name in ("purpleRectangle", "whiteRectangle", "purpleCylinder"):  # placed already
        m.objects[bench.names.index(name)] = None
    m._packed_present = {i for i, o in enumerate(m.objects) if o is not None}
    blue, yellow = bench.names.index("blueRectangle"), bench.names.index("yellowCylinder")
    # As a beacons model had them (house_2022, seed 0): the cylinder's free grasps with no clear
    # base pose, both objects with an option only reaching back, the long box first in the order.
    monkeypatch.setattr(packed, "docked_for", lambda *args, **kwargs: None)
    entries = dict(packed._pick_order(m, S))
    yellow_back = next(o for o in entries[yellow].free if math.cos(o.approach_yaw_rad) < -0.5)  # from the east
    order = [(blue, entries[blue]),
             (yellow, grasps.Accessibility(yellow, entries[yellow].options, (), frozenset(), (), (yellow_back,)))]
    monkeypatch.setattr(packed, "_pick_order", lambda *args, **kwargs: order)
    r = Readings(bench.pose, np.zeros(9), bench.grid, bench.planner, grasp=bench.arm)
    i, option, pushed, _ = packed._choose(m, 0.0, r, bench.tools)
    assert (i, option) == (yellow, yellow_back) and pushed == ()
    m._object, m._option = i, option
    assert packed.stageable(m)


def test_a_new_object_in_a_model_made_again_has_the_table_modelled_once_more_before_giving_up(monkeypatch):
    import dataclasses as dc

    from youbot_drake.autonomy.mission import packed

    bench = PackedBench()
    m = bench.m
    seen = [o for o in m.objects]
    cylinder = seen[bench.names.index("yellowCylinder")]
    ghost = dc.replace(cylinder, center_xyz=cylinder.center_xyz + [-0.04, 0.0, 0.0], kind="tilted_box", shape="box")
    monkeypatch.setattr(packed, "segment_objects", lambda *args, **kwargs: list(seen) + [ghost])
    m._packed_points = (np.zeros((1, 3)),) * 3
    packed._build_model(m, 0.0)
    assert m._stale and m.objects[-1] is ghost  # new: this model may be wrong
    monkeypatch.setattr(packed, "segment_objects", lambda *args, **kwargs: list(seen) + [ghost])
    m._packed_points = (np.zeros((1, 3)),) * 3
    packed._build_model(m, 0.0)
    assert not m._stale and len(m.objects) == len(seen) + 1  # seen again, matched: it stands


def test_a_docked_pose_for_a_packed_grasp_keeps_clear_of_the_table_as_the_disc_it_is():
    from youbot_drake.autonomy.manipulation.grasps import GraspOption
    from youbot_drake.autonomy.mission import packed
    from youbot_drake.autonomy.mission.base_poses import docked_pose, passable_floor

    grid = room_with_table()
    # A cylinder 0.17 m inside the rim, taken from the north (house_2022's yellow cylinder, with
    # the long lying box gone): the chassis side-on stands 0.08 m off the rim, nearer the rim's
    # lidar cells (up to a cell and a half outside it) than the 0.05 m asked for.
    option = GraspOption("side", -math.pi / 2, (TABLE_XY[0], TABLE_XY[1] + 0.23, 0.215), 0.05)
    passable = passable_floor(grid)
    assert docked_pose(grid, passable, TABLE_XY, option.target_W[:2], [option.approach_yaw_rad], S.staging_m,
                       S.min_clearance_m) is None
    pose, staging = packed.docked_for(grid, passable, TABLE_XY, option, S.staging_m, S.min_clearance_m)
    assert pose[1] > TABLE_XY[1] + 0.23 + 0.4 and abs(math.remainder(pose[2], math.pi)) < 1e-9  # north, side-on


class BothTablesBench(PackedBench):
    """PackedBench with an easy table too (table 2, standing where the packed one does on the
    synthetic map) and one easy object on it, ahead of the packed table's objects."""

    def __init__(self):
        super().__init__()
        m = self.m
        m.tables.append(SimpleNamespace(center_xy=TABLE_XY))
        easy = ObjectEstimate(np.array([*(TABLE_XY + [0.3, 0.0]), 0.215]), 0.06, (0.05, 0.05), "cylinder", 0.0, 100)
        m.objects = [easy] + m.objects
        m.objects_seen = list(m.objects)
        m._packed_present = {i + 1 for i in m._packed_present}
        m._packed_first = 1
        self.names = ("easy",) + self.names


def test_a_trip_starts_at_the_easy_table_while_it_has_objects_and_their_platform_full_goes_to_the_packed_one():
    bench = BothTablesBench()
    m = bench.m
    m.easy = 2
    # After a trip, the platform empty: the easy table's object is fetched first.
    assert bench.tick() == "fetch"
    assert m.source == 2 and m._object == 0 and bench.mission.goal.kind == "pose"
    assert any("back to the easy table" in message for _, message in m.log)
    # The platform full (three staged), the hand stays free for the packed table's next object:
    # on to it, modelled already, with no new model.
    bench = BothTablesBench()
    m = bench.m
    m.easy = m.source = 2
    m.staged = {0: 101, 1: 102, 2: 103}
    assert m._choose_object(0.0, Readings(bench.pose, np.zeros(9), bench.grid, bench.planner, grasp=bench.arm),
                            bench.tools) is None
    assert bench.tick() == "fetch" and m.source == m.packed == 0
    assert bench.tick() == "fetch"
    assert bench.names[m._object] == "purpleRectangle" and m.packed_models == 1
    # Nothing staged and no packed object left: the easy table's object goes in hand as before.
    bench = BothTablesBench()
    m = bench.m
    m.easy = m.source = 2
    for i in range(1, len(m.objects)):
        m.objects[i] = None
    m._packed_present = set()
    m.staged = {0: 101, 1: 102, 2: 103}
    bench.tick()
    assert m.source == 2 and m._object == 0


def test_on_the_easy_table_with_the_packed_table_not_yet_modelled_a_full_platform_leads_there():
    bench = BothTablesBench()
    m = bench.m
    m.source, m.packed_models, m._packed_first = 2, 0, None
    m.objects = m.objects[:1]
    m._packed_present = set()
    m.staged = {0: 101, 1: 102, 2: 103}
    assert bench.tick() == "model_table"
    assert m.source == m.packed == 0 and m.easy == 2
