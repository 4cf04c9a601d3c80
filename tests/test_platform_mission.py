"""The mission's use of the platform, phase handler by phase handler: the grasp controller's
answers are given by hand, the requests the handlers make are read back."""

import math
import types

import numpy as np
from pydrake.math import RigidTransform

from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation.grasp_controller import GraspStatus
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.mission.manipulate import Manipulation, ManipulationSettings, Tools
from youbot_drake.autonomy.mission.state_machine import Mission, Readings
from youbot_drake.autonomy.mission.steps import Look
from youbot_drake.autonomy.perception.objects import ObjectEstimate
from youbot_drake.autonomy.planning.planner import PlannerStatus


def box(x, height_m=0.06):
    return ObjectEstimate(np.array([x, 0.5, 0.185 + height_m / 2]), height_m, (0.05, 0.05), "box", 0.0, 50)


def open_floor():
    """A map of free floor all round (the table at the origin is the disc the docking checks keep clear of)."""
    grid = OccupancyGrid(GridSettings(size_m=6.0))
    grid.logodds[:] = grid.settings.min_logodds
    return grid


class Scene:
    """A Manipulation with the source table at the origin and objects on it, a Mission for its
    requests, and readings whose grasp status the test sets."""

    def __init__(self, objects, **settings):
        self.mission = Mission(manipulate=True)
        self.m = self.mission.manipulation
        self.m.tables = [types.SimpleNamespace(center_xy=np.zeros(2))]
        self.m.source, self.m.target = 0, 0
        self.m.objects = list(objects)
        self.tools = Tools(kinematics=None, settings=ManipulationSettings(**{"use_platform": True, **settings}))
        self.grasp = GraspStatus()
        self.planner = PlannerStatus(0, "idle")
        # No map here: fetch's choice is the test's (by default, nothing to drive to). The
        # place spots' docking is checked on `grid` if a test gives one.
        self.m._choose_object = lambda t, r, tools, besides=None: None
        self.grid = None

    def call(self, phase, t=1.0):
        r = Readings(np.array([0.0, 0.0, 0.0]), np.eye(3), self.grid, self.planner, grasp=self.grasp)
        return getattr(self.m, phase)(t, r, self.tools, self.mission)

    def answer(self, state, message=""):
        """The grasp controller's outcome of the last request."""
        self.grasp = GraspStatus(self.mission.grasp_request.id, state, message)

    @property
    def request(self):
        return self.mission.grasp_request


def pick(scene, i, outcome="held"):
    scene.m._object = i
    assert scene.call("pick") is None
    assert scene.request.kind == "pick"
    scene.answer(outcome)
    return scene.call("pick")


def test_objects_are_staged_while_others_are_left_then_unstaged_one_by_one_after_each_place():
    scene = Scene([box(0.0), box(0.1, 0.14), box(0.2)])
    for i in (0, 1):  # staged, each with another object still to fetch
        assert pick(scene, i) == "to_platform"
        assert scene.call("stage") is None
        request = scene.request
        assert (request.kind, request.slot) == ("stage", len(scene.m.staged))
        assert request.object_height_m == scene.m.objects[i].height_m
        scene.answer("staged")
        assert scene.call("stage") == "staged"
    assert scene.m.staged == {0: 0, 1: 1}
    assert scene.m._left(scene.tools.settings) == [2]  # the staged ones are not fetched again
    assert pick(scene, 2) == "grasped"  # the last one: carried in hand
    for spot, (expected_slot, then) in enumerate(((0, "placed_more"), (1, "placed_more"), (None, "placed"))):
        scene.m._place = (np.array([0.0, 0.3]), 0.0, spot)  # carry's choice: the plan's next spot
        assert scene.call("place") is None
        scene.answer("placed")
        assert scene.call("place") == then
        if expected_slot is None:
            break
        assert scene.call("unstage") is None
        request = scene.request
        assert (request.kind, request.slot, request.object_width_m) == ("unstage", expected_slot, 0.05)
        scene.answer("held")
        assert scene.call("unstage") == "unstaged"
        assert scene.m._object == expected_slot  # slot k held object k here
    assert scene.m.placed == 3 and scene.m.staged == {}
    assert scene.request.kind == "rest"  # only once the platform is empty


def test_with_nothing_left_to_fetch_the_platform_is_unloaded():
    scene = Scene([box(0.0), box(0.1)])
    assert pick(scene, 0) == "to_platform"
    scene.call("stage")
    scene.answer("staged")
    scene.call("stage")
    # The other one cannot be had after all (fetch chooses on the map: here, by hand): with
    # none left and an object on the platform, fetch unloads it.
    scene.m._give_up(1, "out of reach")
    assert scene.call("fetch") == "unload"
    assert scene.call("unstage") is None and scene.request.kind == "unstage"
    scene.answer("missed")  # not where it was staged: given up, nothing left to unstage
    assert scene.call("unstage") is None
    assert scene.m.staged == {}
    assert scene.call("unstage") == "emptied"


def test_without_the_platform_or_with_a_full_one_the_object_in_hand_is_carried():
    scene = Scene([box(0.0), box(0.1)], use_platform=False)
    assert pick(scene, 0) == "grasped"
    scene = Scene([box(0.1 * k) for k in range(5)])
    scene.m.staged = {k: k for k in range(len(ym.PLATFORM_SLOTS_B))}
    assert pick(scene, 3) == "grasped"  # all three slots taken: a trip carries four
    scene = Scene([box(0.0), box(0.1)], max_objects=1)
    assert pick(scene, 0) == "grasped"  # the one object asked for


def test_a_stage_that_fails_carries_the_object_and_a_missed_pick_with_objects_staged_does_not_rest():
    scene = Scene([box(0.0), box(0.1), box(0.2)])
    assert pick(scene, 0) == "to_platform"
    scene.call("stage")
    scene.answer("failed", "no arm motion")
    assert scene.call("stage") == "not_staged"
    assert scene.m.staged == {} and scene.m._object == 0
    scene.m.staged = {0: 2}
    assert pick(scene, 1, "missed") == "missed"
    assert scene.request.kind == "pick"  # no rest request: the rest pose's gripper is under the middle slot
    assert math.isfinite(scene.request.object_width_m)


def unstage(scene, outcome, message=""):
    """One unstage: the request's slot, and the handler's event once the controller answers."""
    assert scene.call("unstage") is None and scene.request.kind == "unstage"
    slot = scene.request.slot
    scene.answer(outcome, message)
    return slot, scene.call("unstage")


def test_an_unstage_with_no_arm_motion_keeps_the_object_tries_the_others_first_then_again():
    scene = Scene([box(0.0), box(0.1), box(0.2)])
    scene.m.staged = {0: 0, 1: 1}
    assert unstage(scene, "failed", "no arm motion for the unstage") == (0, None)
    assert scene.m.staged == {0: 0, 1: 1} and 0 not in scene.m.given_up  # still in its slot
    assert unstage(scene, "held") == (1, "unstaged")  # the other slot first
    assert scene.m.staged == {0: 0} and scene.m._object == 1
    scene.m._object = None
    assert unstage(scene, "held") == (0, "unstaged")  # then the first again
    assert scene.m.staged == {} and scene.m.left_on_platform == {}


def test_an_object_no_unstage_can_take_out_stays_on_the_platform_and_the_log_says_so():
    scene = Scene([box(0.0), box(0.1), box(0.2)])
    scene.m.staged = {2: 0}
    for _ in range(scene.tools.settings.max_attempts):
        assert unstage(scene, "failed", "no arm motion for the unstage") == (2, None)
    assert scene.call("unstage") == "emptied"
    assert scene.m.staged == {} and scene.m.left_on_platform == {2: 0}
    assert "left on the platform" in scene.m.given_up[0]
    assert any("stays on the platform in slot 2" in message for _, message in scene.m.log)
    # Its slot is not free for the next object, and the arm does not go to rest over it.
    assert pick(scene, 1) == "to_platform"
    assert scene.call("stage") is None and scene.request.slot == 0


def test_the_base_drives_on_to_the_next_object_while_the_arm_stages_the_one_in_hand():
    scene = Scene([box(0.0), box(0.1), box(0.2)])
    chosen = []

    def choose(t, r, tools, besides=None):
        chosen.append(besides)
        return 2, (np.array([1.0, 2.0, 0.5]), np.array([1.0, 1.7]))

    scene.m._choose_object = choose
    assert pick(scene, 0) == "to_platform"
    assert scene.call("stage") is None
    assert scene.request.kind == "stage" and chosen == [0]  # the one in hand is not chosen
    goal = scene.mission.goal
    assert goal.kind == "pose" and np.allclose(goal.pose, [1.0, 2.0, 0.5])  # at once, with the stage
    scene.answer("staged")
    assert scene.call("stage") is None  # staged; the phase lasts as long as the drive
    assert scene.m.staged == {0: 0} and scene.m._object == 2 and scene.m._step.goal_id == goal.id
    scene.tools = Tools(kinematics=types.SimpleNamespace(camera_in_base=lambda yaw: RigidTransform()),
                        settings=scene.tools.settings)
    scene.planner = PlannerStatus(goal.id, "arrived")
    assert scene.call("stage") == "staged"
    assert isinstance(scene.m._step, Look) and scene.m._object == 2  # fetch takes the close look
    # A stage that fails: the object stays in hand, carried; the drive is dropped for carry's own.
    scene = Scene([box(0.0), box(0.1), box(0.2)])
    scene.m._choose_object = choose
    assert pick(scene, 0) == "to_platform"
    scene.call("stage")
    scene.answer("failed", "no arm motion for the stage")
    assert scene.call("stage") == "not_staged"
    assert scene.m._object == 0 and scene.m._then is None


def test_the_base_drives_on_to_the_next_spot_while_the_arm_unstages():
    from youbot_drake.autonomy.mission.place_plan import PlaceSpot

    scene = Scene([box(0.0), box(0.1), box(0.2)])
    scene.grid = open_floor()
    spots = [PlaceSpot(np.array([-0.3, 0.3 * k]), 0.0, np.array([-0.9, 0.3 * k, 0.0]), np.array([-1.2, 0.3 * k]))
             for k in range(3)]
    scene.m._spots, scene.m._next_spot = spots, 1
    scene.m.staged = {0: 0, 1: 1}
    assert scene.call("unstage") is None
    assert scene.request.kind == "unstage" and scene.request.slot == 0
    goal = scene.mission.goal
    assert goal.kind == "pose" and np.allclose(goal.pose, spots[1].base)
    scene.answer("missed")  # not in its slot: the next one, the drive still under way
    assert scene.call("unstage") is None
    assert scene.call("unstage") is None and scene.request.slot == 1
    assert scene.mission.goal.id == goal.id
    scene.answer("held")
    assert scene.call("unstage") is None  # held; the phase lasts as long as the drive
    assert scene.m._step.goal_id == goal.id and scene.m._place[2] == 1
    scene.planner = PlannerStatus(goal.id, "arrived")
    assert scene.call("unstage") == "unstaged"
    assert scene.call("carry") == "at_place"  # at spot 1 already
    # The last one missed: the spot is left for the next object and fetch drives on.
    scene = Scene([box(0.0), box(0.1), box(0.2)])
    scene.grid = open_floor()
    scene.m._spots, scene.m._next_spot, scene.m.staged = spots, 1, {2: 0}
    scene.call("unstage")
    scene.answer("missed")
    scene.call("unstage")
    assert scene.call("unstage") == "emptied"
    assert scene.m._next_spot == 1 and scene.m._place is None and scene.m._then is None


def test_with_the_packed_table_to_come_the_easy_tables_last_object_rides_on_the_platform_to_it():
    scene = Scene([box(0.0)], tables="all")
    m = scene.m
    m.packed = 1
    m.tables.append(types.SimpleNamespace(center_xy=np.array([2.0, 0.0])))
    assert pick(scene, 0) == "to_platform"  # the last of the easy table: the packed one's come next
    scene.call("stage")
    scene.answer("staged")
    assert scene.call("stage") == "staged"
    assert m.staged == {0: 0}
    m.packed = None  # without a packed table to go on to, the same object is carried in hand
    scene.m.staged = {}
    scene.m.objects = [box(0.0)]
    assert pick(scene, 0) == "grasped"


def test_a_place_spot_the_map_now_blocks_is_passed_over_for_the_next():
    """The place plan is made on the map of the first carry; a spot whose docking the map now
    blocks (something seen since beside its base pose) is passed over, with a note, and the
    base drives to the next one."""
    from youbot_drake.autonomy.mission.place_plan import PlaceSpot

    scene = Scene([box(0.0)])
    scene.grid = open_floor()
    spots = [PlaceSpot(np.array([-0.3, 0.3 * k]), 0.0, np.array([-0.9, 0.3 * k, 0.0]), np.array([-1.2, 0.3 * k]))
             for k in range(2)]
    scene.grid.logodds[tuple(scene.grid.world_to_cell(np.array([-1.25, 0.0])))] = scene.grid.settings.max_logodds
    scene.m._spots, scene.m._next_spot, scene.m._object = spots, 0, 0
    assert scene.call("carry") is None
    assert np.allclose(scene.mission.goal.pose, spots[1].base) and scene.m._place[2] == 1
    assert any("place spot 0: no clear docking move" in message for _, message in scene.m.log)
