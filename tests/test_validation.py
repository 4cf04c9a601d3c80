"""The scenario's geometry checks as plain functions (station/validation.py)."""

import math

import numpy as np
import pytest

from youbot_drake.station import validation as v
from youbot_drake.station.scenario import Beacon, GraspObject, House, Table, Wall, available_scenarios, load_scenario


@pytest.mark.parametrize("name", available_scenarios())
def test_every_shipped_scenario_passes_every_check(name):
    s = load_scenario(name)
    assert v.finite_problems(s) == [] and v.world_problems(s) == []
    assert v.mission_problems(s, map_size_m=16.0, beacons=True) == []


def test_box_distance_is_zero_inside_and_euclidean_outside_an_oriented_box():
    # A 2 x 0.2 m box turned 90 deg: it runs along y.
    box = dict(center_xy=(1.0, 1.0), yaw_rad=math.pi / 2, half_extents=(1.0, 0.1))
    assert v.box_distance((1.05, 1.9), **box) == 0.0
    assert v.box_distance((1.5, 1.0), **box) == pytest.approx(0.4)
    assert v.box_distance((1.0, 2.5), **box) == pytest.approx(0.5)
    assert v.box_distance((1.4, 2.3), **box) == pytest.approx(math.hypot(0.3, 0.3))


def test_wall_corners_of_a_diagonal_wall():
    corners = v.wall_corners(Wall(name="w", center_xy=[0, 0], yaw_deg=45, length_m=2 * math.sqrt(2), thickness_m=0.0))
    np.testing.assert_allclose(np.sort(corners[:, 0]), [-1, -1, 1, 1], atol=1e-12)


@pytest.mark.parametrize("shape, size, rpy, half", [
    ("box", [0.05, 0.05, 0.14], [0, 0, 0], 0.07),
    ("box", [0.05, 0.05, 0.14], [180, 90, 180], 0.025),  # lying on its side
    ("box", [0.05, 0.05, 0.08], [45, 0, 0], (0.025 + 0.04) / math.sqrt(2)),
    ("cylinder", [0.05, 0.05, 0.10], [0, 0, 30], 0.05),
    ("cylinder", [0.05, 0.05, 0.10], [90, 0, 0], 0.025),  # rolled over
])
def test_object_half_height_follows_its_rotation(shape, size, rpy, half):
    assert v.object_half_height(GraspObject(name="o", shape=shape, size_m=size, rpy_deg=rpy)) == pytest.approx(half)


def _house(**kw):
    return House(size_m=6.0, walls=[Wall(name="W", center_xy=[0.0, 0.0], length_m=2.0)], **kw)


def test_objects_rest_on_their_table_or_the_floor_inside_the_house_and_clear_of_walls():
    table = Table(name="T", center_xy=[2.0, 2.0], diameter_m=0.8, height_m=0.2)
    ok = [GraspObject(name="a", table="T", size_m=[0.1, 0.1, 0.1], xyz_m=[2.1, 2.0, 0.25]),
          GraspObject(name="b", size_m=[0.1, 0.1, 0.1], xyz_m=[-2.0, -2.0, 0.05]),
          GraspObject(name="c", size_m=[0.1, 0.1, 0.1], xyz_m=[-2.0, 2.0, 1.0])]  # above the floor: it drops
    assert v.object_problems(_house(tables=[table], objects=ok)) == []
    bad = {"sunk into its table": GraspObject(name="a", table="T", size_m=[0.1] * 3, xyz_m=[2.0, 2.0, 0.2]),
           "below the floor": GraspObject(name="b", size_m=[0.1] * 3, xyz_m=[-2.0, -2.0, -0.2]),
           "outside the house": GraspObject(name="c", size_m=[0.1] * 3, xyz_m=[3.5, 0.0, 0.05]),
           "in the wall": GraspObject(name="d", size_m=[0.1] * 3, xyz_m=[0.5, 0.0, 0.05]),
           "in the table's side": GraspObject(name="e", size_m=[0.1] * 3, xyz_m=[2.43, 2.0, 0.05]),
           "not over its table": GraspObject(name="f", table="T", size_m=[0.1] * 3, xyz_m=[0.0, 2.0, 0.25])}
    for why, obj in bad.items():
        problems = v.object_problems(_house(tables=[table], objects=[obj]))
        assert [p[0] for p in problems] == ["house.objects[0].xyz_m"], why


def test_tables_stand_on_the_floor_clear_of_walls_and_of_each_other():
    assert v.table_problems(_house(tables=[Table(name="A", center_xy=[2, 2]), Table(name="B", center_xy=[1.1, 2])])) == []
    for tables, expected in (([Table(name="A", center_xy=[2.8, 0])], "wholly on"),
                             ([Table(name="A", center_xy=[0, 0.3])], "not in W"),
                             ([Table(name="A", center_xy=[2, 2]), Table(name="B", center_xy=[1.5, 2])], "not overlapping A")):
        (problem,) = v.table_problems(_house(tables=tables))
        assert expected in problem[1]


def test_walls_lie_on_the_floor_and_are_counted():
    assert v.wall_problems(House(size_m=6, walls=[Wall(name="edge", center_xy=[0, 2.95], length_m=6)])) == []
    (problem,) = v.wall_problems(House(size_m=6, walls=[Wall(name="out", center_xy=[0, 2.95], length_m=6.5)]))
    assert problem[0] == "house.walls[0]"
    many = House(size_m=6, walls=[Wall(name=f"w{i}", length_m=1) for i in range(v.MAX_WALLS + 1)])
    assert v.wall_problems(many)[0][0] == "house.walls"


@pytest.mark.parametrize("xy, ok", [
    ([(0, -7.3), (7.3, 0), (-7.3, 5)], True),  # house_2022's
    ([(1, 1), (1.2, 1), (1, 1.3)], False),  # within 1 m: one spot
    ([(-5, -5), (0, 0), (5, 5.5)], False),  # 0.35 m off a line
    ([(-5, -5), (0, 0), (5, 5)], False),
    ([(-5, 0), (5, 0)], False),  # two beacons: two positions fit
])
def test_beacons_localise_when_spread_and_off_one_line(xy, ok):
    assert (v.beacon_geometry_problems(xy) == []) == ok


def test_names_unique_across_walls_tables_and_beacons_and_safe_in_xml():
    house = House(walls=[Wall(name="A")], tables=[Table(name="B")], beacons=[Beacon(name="C")],
                  objects=[GraspObject(name="A")])  # an object is a model of its own: its name may repeat
    assert v.name_problems(house) == []
    for house, key in ((House(walls=[Wall(name="A")], beacons=[Beacon(name="A")]), "house.beacons[0].name"),
                       (House(walls=[Wall(name="a/b")]), "house.walls[0].name"),
                       (House(tables=[Table(name="x::y")]), "house.tables[0].name"),
                       (House(objects=[GraspObject(name="youbot")]), "house.objects[0].name"),
                       (House(objects=[GraspObject(name="o"), GraspObject(name="o")]), "house.objects[1].name")):
        assert [p[0] for p in v.name_problems(house)] == [key]


def test_nonfinite_numbers_are_found_with_their_key_path():
    house = House(walls=[Wall(name="w", center_xy=[0.0, float("nan")])], objects=[GraspObject(name="o", mass_kg=math.inf)])
    assert [p[0] for p in v.nonfinite_problems(house, "house")] == ["house.walls[0].center_xy[1]", "house.objects[0].mass_kg"]
