"""The manipulation score (evaluation/objects.py): where each object ended, from ground truth, and
what the mission did with it. Objects are set by hand on house_2022's station."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from youbot_drake.evaluation.objects import lowest_point_z, manipulation_score, mission_record, object_outcomes
from youbot_drake.station.station import make_station

TOP = 0.185
TARGET = (-4.5, 2.0)


def by_name(house, name):
    return next(o for o in house.house.objects if o.name == name)


def pose(xyz, rpy_deg=(0, 0, 0)):
    return RigidTransform(RollPitchYaw(np.radians(rpy_deg)), np.asarray(xyz, dtype=float))


def test_the_lowest_point_of_boxes_and_cylinders_turned_any_way(house):
    box, cylinder = by_name(house, "blueRectangle"), by_name(house, "redCylinder")  # 0.05 x 0.05 x 0.14, 0.05 x 0.10
    assert lowest_point_z(box, pose([0, 0, 1.0])) == pytest.approx(1.0 - 0.07)
    assert lowest_point_z(box, pose([0, 0, 1.0], (90, 0, 0))) == pytest.approx(1.0 - 0.025)  # lying
    assert lowest_point_z(box, pose([0, 0, 1.0], (0, 0, 33))) == pytest.approx(1.0 - 0.07)  # yaw: no change
    assert lowest_point_z(cylinder, pose([0, 0, 1.0], (0, 90, 0))) == pytest.approx(1.0 - 0.025)  # on its side
    tilt = math.radians(30)
    assert lowest_point_z(cylinder, pose([0, 0, 1.0], (30, 0, 0))) == pytest.approx(
        1.0 - 0.05 * math.cos(tilt) - 0.025 * math.sin(tilt))


@pytest.fixture(scope="module")
def scene(house):
    station = make_station(house)
    context = station.CreateDefaultContext()
    plant = station.GetSubsystemByName("plant")
    plant_context = station.GetMutableSubsystemContext(plant, context)
    start = {o.name: plant.GetBodyByName(o.name).EvalPoseInWorld(plant_context) for o in house.house.objects}
    return plant, plant_context, start


def test_placed_in_any_orientation_upright_only_standing_dropped_and_knocked_over(house, scene):
    plant, context, start = scene
    moves = {  # name -> where it is put (the other objects stay where they started)
        "redRectangle": pose([TARGET[0] + 0.28, TARGET[1], TOP + 0.03]),  # placed upright (0.06 m tall)
        "yellowRectangle": pose([TARGET[0], TARGET[1] + 0.28, TOP + 0.025], (90, 0, 0)),  # placed lying
        "greenRectangle": pose([TARGET[0] - 0.28, TARGET[1], TOP + 0.03 + 0.02]),  # held 2 cm above the top
        "redCylinder": pose([-2.0, -5.0, 0.025], (90, 0, 0)),  # on the floor, on its side
    }
    for name, X in moves.items():
        plant.SetFreeBodyPose(context, plant.GetBodyByName(name), X)
    out = object_outcomes(plant, context, house, start)
    assert out["redRectangle"]["where"] == "target" and out["redRectangle"]["upright"]
    assert out["yellowRectangle"]["where"] == "target" and not out["yellowRectangle"]["upright"]
    assert out["greenRectangle"]["where"] == "elsewhere"  # not resting: held
    assert out["redCylinder"]["where"] == "floor"
    assert out["blueCylinder"]["where"] == "Table1"  # resting where it started
    assert out["blueRectangle"]["where"] == "Table2" and not out["blueRectangle"]["upright"]  # lying from the start
    score = manipulation_score(out, house)
    assert score == {"objects_total": 5, "objects_placed": 2, "objects_upright": 1, "objects_on_target_not_upright": 1,
                     "objects_dropped": 1, "objects_knocked_over": 2}  # yellow lying, red cylinder fallen
    for name in moves:  # put back for the next test
        plant.SetFreeBodyPose(context, plant.GetBodyByName(name), start[name])


@pytest.mark.parametrize("roll_deg, knocked", [(0, False), (90, False), (-90, True), (180, True)])
def test_the_leaning_box_set_on_a_face_it_leaned_between_is_not_knocked_over(house, scene, roll_deg, knocked):
    plant, context, start = scene
    white = plant.GetBodyByName("whiteRectangle")  # 0.05 x 0.05 x 0.08, leaning 45 deg about x
    X = pose([TARGET[0], TARGET[1], 0.0], (roll_deg, 0, 0))  # its bottom face down on the top
    X.set_translation([TARGET[0], TARGET[1], TOP - lowest_point_z(by_name(house, "whiteRectangle"), X)])
    plant.SetFreeBodyPose(context, white, X)
    out = object_outcomes(plant, context, house, start)
    assert out["whiteRectangle"]["where"] == "target"
    assert manipulation_score(out, house, ("easy", "hard"))["objects_knocked_over"] == int(knocked)
    plant.SetFreeBodyPose(context, white, start["whiteRectangle"])


def test_the_mission_record_names_each_object_and_every_failed_grasp(house, scene):
    plant, context, start = scene
    out = object_outcomes(plant, context, house, start)
    red, green = np.array(by_name(house, "redRectangle").xyz_m), np.array(by_name(house, "greenRectangle").xyz_m)
    manipulation = SimpleNamespace(
        objects_seen=[SimpleNamespace(center_xyz=red + [0.01, 0.0, 0.0]), SimpleNamespace(center_xyz=green),
                      SimpleNamespace(center_xyz=np.array([0.0, 0.0, 0.2]))],  # the third: a ghost
        attempts={0: 1, 1: 3}, given_up={0: "placed", 1: "3 grasps missed"}, put_back=[],
        grasp_failures=[(10.0, 1, "missed: fingers at 12.0 mm: missed"), (20.0, 1, "missed: slipped out"),
                        (30.0, 1, "missed: fingers at 11.0 mm: missed")])
    record = mission_record(manipulation, out, start)
    assert record["objects_unmatched"] == 1 and record["objects_put_back"] == 0
    assert [f[1] for f in record["grasp_failures"]] == ["greenRectangle"] * 3
    assert record["grasp_failures"][1] == [20.0, "greenRectangle", 1, "missed: slipped out"]
    assert out["redRectangle"]["mission"] == {"index": 0, "grasp_attempts": 1, "grasp_failures": [],
                                              "left_because": "placed"}
    assert out["greenRectangle"]["mission"]["left_because"] == "3 grasps missed"
    assert len(out["greenRectangle"]["mission"]["grasp_failures"]) == 3
    assert "mission" not in out["yellowRectangle"]  # never seen by the mission


def test_an_object_seen_twice_keeps_the_record_of_the_estimate_the_mission_placed(house, scene):
    """A phantom near a placed object (a part of it taken for another object, left once the
    real one was placed) does not overwrite the object's record, whichever came later or
    nearer; it counts as a ghost."""
    plant, context, start = scene
    red = np.array(by_name(house, "redRectangle").xyz_m)
    for order in ((0, 1), (1, 0)):  # (the real one's index, the phantom's)
        out = object_outcomes(plant, context, house, start)
        real = SimpleNamespace(center_xyz=red + [0.02, 0.0, 0.0])
        phantom = SimpleNamespace(center_xyz=red + [0.005, 0.0, 0.0])
        r, p = order
        seen = [real, phantom] if r == 0 else [phantom, real]
        manipulation = SimpleNamespace(objects_seen=seen, attempts={r: 1}, put_back=[],
                                       given_up={r: "placed", p: "no free grasp"},
                                       grasp_failures=[(5.0, p, "missed: fingers at 3.0 mm: missed")])
        record = mission_record(manipulation, out, start)
        assert out["redRectangle"]["mission"] == {"index": r, "grasp_attempts": 1, "grasp_failures": [],
                                                  "left_because": "placed"}
        assert record["objects_unmatched"] == 1
        assert record["grasp_failures"] == [[5.0, "redRectangle", p, "missed: fingers at 3.0 mm: missed"]]
