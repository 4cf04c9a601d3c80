"""The house generator: its floor plans, its checks, and the course's assumptions held by the
houses it writes (measured over 200 of them, independently of the generator's own checks
where the evaluator or the validation can measure them)."""

import math
import subprocess
import sys

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake.evaluation.true_map import true_map
from youbot_drake.houses import checks
from youbot_drake.houses.generate import generate_house, write_houses
from youbot_drake.houses.layout import Cut, Layout, LayoutSettings, make_layout, polygon_area, polygon_width, split_polygon
from youbot_drake.station import validation
from youbot_drake.station.scenario import load_scenario, parse_scenario
from youbot_drake.station.station import make_station

COUNT = 200
SEED = 11


@pytest.fixture(scope="module")
def generated():
    return [generate_house(SEED, i) for i in range(COUNT)]


@pytest.fixture(scope="module")
def houses(generated):
    """The scenarios as parsed from the very text written (generate_house parses it)."""
    return [g.scenario for g in generated]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("houses")
    return folder, write_houses(4, SEED, folder, report=lambda line: None)


# ---------------------------------------------------------------------------------------
# Floor plans


def test_a_square_cut_by_a_diagonal_line_gives_two_convex_parts_of_its_area():
    square = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    left, right, chord = split_polygon(square, (2, 2), (1, 1))
    assert polygon_area(left) == pytest.approx(8) and polygon_area(right) == pytest.approx(8)
    assert sorted(map(tuple, np.round([c for c, _ in chord], 9))) == [(0, 0), (4, 4)]
    assert polygon_width(square) == pytest.approx(4)
    assert split_polygon(square, (10, 10), (1, 0)) is None


def test_layouts_tile_the_square_with_rooms_and_doors_as_set():
    s = LayoutSettings()
    for seed in range(30):
        layout = make_layout(np.random.default_rng(seed), s)
        if layout is None:
            continue
        areas = [polygon_area(r) for r in layout.rooms]
        assert min(areas) >= s.min_room_area_m2 and min(map(polygon_width, layout.rooms)) >= s.min_room_width_m
        assert sum(areas) == pytest.approx(polygon_area(layout.outer))
        assert s.rooms[0] <= len(layout.rooms) <= s.rooms[1] and len(layout.cuts) == len(layout.rooms) - 1
        assert any(c.diagonal for c in layout.cuts)
        for c in layout.cuts:
            assert s.door_width_m[0] - 1e-9 <= c.door_width_m <= s.door_width_m[1] + 1e-9
            assert min(np.linalg.norm(c.door_a - c.a), np.linalg.norm(c.b - c.door_b)) >= s.min_piece_m - 1e-9


# ---------------------------------------------------------------------------------------
# The checks find what is wrong

TWO_ROOMS = """
name: two_rooms
house:
  size_m: 15.0
  walls:
  - {name: N, center_xy: [0.0, 7.45], yaw_deg: 0, length_m: 15.0}
  - {name: S, center_xy: [0.0, -7.45], yaw_deg: 0, length_m: 15.0}
  - {name: E, center_xy: [7.45, 0.0], yaw_deg: 90, length_m: 15.0}
  - {name: W, center_xy: [-7.45, 0.0], yaw_deg: 90, length_m: 15.0}
  - {name: MidS, center_xy: [0.0, -3.725], yaw_deg: 90, length_m: 7.45}
  - {name: MidN, center_xy: [0.0, %(north_centre)s], yaw_deg: 90, length_m: %(north_length)s}
  tables: [%(tables)s]
robot_start: {xy_m: [-4.0, 0.0], yaw_deg: 0}
"""


def _two_rooms(door_m: float, tables: str = ""):
    """A house cut in two by a wall along x = 0 with one door from y = 0 to door_m."""
    north = 7.45 - door_m
    text = TWO_ROOMS % {"north_centre": 7.45 - north / 2, "north_length": north, "tables": tables}
    half = 7.45
    rooms = [np.array([[-half, -half], [0, -half], [0, half], [-half, half]]),
             np.array([[0, -half], [half, -half], [half, half], [0, half]])]
    cut = Cut(np.array([0, -half]), np.array([0, half]), np.array([0, 0.0]), np.array([0, door_m]), False)
    return parse_scenario(text), Layout(rooms[0], rooms, [cut])


def test_a_door_narrower_than_a_metre_is_found_and_a_closed_room_too():
    scenario, layout = _two_rooms(0.8)
    problems = checks.house_problems(scenario, layout, 0.2, 0.2)
    assert ("doors[0]", "a door at least 1 m wide", 0.8) in problems
    assert any(key == "rooms[1]" for key, _, _ in problems)  # the east room: behind a door the disc does not pass
    scenario, layout = _two_rooms(1.2)
    assert checks.house_problems(scenario, layout, 0.2, 0.2) == []


def test_a_table_in_the_doorway_closes_it_and_a_table_in_a_corner_cannot_be_reached_all_round():
    scenario, layout = _two_rooms(1.2, "{name: T, center_xy: [0.6, 0.6], role: target}")
    problems = checks.house_problems(scenario, layout, 0.2, 0.2)
    assert any(key == "doors[0]" and "passes" in expected for key, expected, _ in problems)
    scenario, layout = _two_rooms(1.2, "{name: T, center_xy: [-6.9, -6.9], role: easy}")
    (problem,) = checks.house_problems(scenario, layout, 0.2, 0.2)
    assert problem[0] == "house.tables[0]" and problem[2] < 360
    # The same corner is fine for the target table: a quarter of its rim is within reach.
    scenario, layout = _two_rooms(1.2, "{name: T, center_xy: [-6.9, -6.9], role: target}")
    assert checks.house_problems(scenario, layout, 0.2, 0.2) == []


def test_the_course_house_passes_the_reach_checks_of_its_tables():
    house = load_scenario("house_2022")
    floor = checks.rasterise(house.house)
    centres, swept = checks.reachable(floor, house.robot_start.xy_m)
    assert checks.table_problems(house.house, centres, floor) == []
    assert checks.object_top_problems(house.house, 0.2) == []
    assert checks.beacon_wall_problems(house.house, 0.2) == []
    assert swept.sum() / floor.free.sum() > 0.95


# ---------------------------------------------------------------------------------------
# The houses written: the course's assumptions


def test_houses_are_15_m_closed_squares_with_rooms_and_some_diagonal_walls(houses):
    course = load_scenario("house_2022").house
    diagonal = 0
    for h in houses:
        assert h.house.size_m == 15.0
        outer = [(w.center_xy, w.yaw_deg % 180, w.length_m) for w in h.house.walls[:4]]
        assert outer == [(w.center_xy, w.yaw_deg % 180, w.length_m) for w in course.walls[:4]]
        assert len(h.house.walls) >= 4 + 2 * 3  # at least 4 rooms: 3 cuts of two pieces
        diagonal += any(w.yaw_deg % 90 > 1 for w in h.house.walls[4:])
    assert diagonal == len(houses)


def test_every_free_region_is_reachable_by_the_robot(houses):
    """The evaluator's own true map: the floor the chassis sweeps from the start is all the
    free floor but corners and slivers (a room behind a shut door would be 5 % at least)."""
    worst = 1.0
    for h in houses:
        truth = true_map(h, size_m=15.0, resolution_m=0.05)
        free = ~truth.occupied
        worst = min(worst, truth.reachable_free.sum() / free.sum())
    assert worst > 0.95


def test_doors_are_a_metre_wide_at_least(houses):
    """Measured on the walls as written: the gap between the two pieces of each cut."""
    for h in houses:
        interior = h.house.walls[4:]
        for a, b in zip(interior[::2], interior[1::2]):
            assert a.yaw_deg == b.yaw_deg
            ends_a, ends_b = _ends(a), _ends(b)
            gap = min(math.dist(p, q) for p in ends_a for q in ends_b)
            assert gap >= 1.0 - 1e-3, (h.name, a.name, b.name, gap)


def _ends(wall):
    yaw = math.radians(wall.yaw_deg)
    d = np.array([math.cos(yaw), math.sin(yaw)]) * wall.length_m / 2
    return [np.array(wall.center_xy) - d, np.array(wall.center_xy) + d]


def test_three_course_tables_the_target_anywhere_even_near_walls(houses):
    near = 0
    for h in houses:
        tables = h.house.tables
        assert [t.role for t in tables] == ["easy", "hard", "target"]
        assert all(t.diameter_m == 0.8 and t.height_m == 0.185 for t in tables)
        for t in tables[:2]:  # room all round the source tables, as in the course's house
            assert min(validation.wall_distance(t.center_xy, w) for w in h.house.walls) - 0.4 >= 1.0 - 1e-3
        gap = min(validation.wall_distance(tables[2].center_xy, w) for w in h.house.walls) - 0.4
        assert gap >= 0.15 - 1e-3
        near += gap < 0.4
    assert 0.2 * len(houses) < near < 0.6 * len(houses)


def test_the_course_object_sets_spread_upright_and_packed_lying_tilted_touching(houses):
    course = {o.name: o for o in load_scenario("house_2022").house.objects}
    layouts = set()
    for h in houses:
        tables = {t.name: t for t in h.house.tables}
        easy = [o for o in h.house.objects if tables[o.table].role == "easy"]
        hard = [o for o in h.house.objects if tables[o.table].role == "hard"]
        assert sorted(o.name for o in easy + hard) == sorted(course)
        for o in easy + hard:
            c = course[o.name]
            assert (o.shape, o.size_m, o.mass_kg, o.color_rgba) == (c.shape, c.size_m, c.mass_kg, c.color_rgba)
        for o in easy:
            assert o.rpy_deg[:2] == [0.0, 0.0]
            assert 0.31 - 1e-3 <= math.dist(o.xyz_m[:2], tables[o.table].center_xy) <= 0.36 + 1e-3
        assert min(math.dist(a.xyz_m[:2], b.xyz_m[:2]) for i, a in enumerate(easy) for b in easy[:i]) >= 0.2 - 1e-3
        pitches = sorted(abs(o.rpy_deg[1]) for o in hard)
        rolls = sorted(abs(o.rpy_deg[0]) % 180 for o in hard if abs(o.rpy_deg[1]) < 1)
        assert pitches == [0, 0, 0, 90, 90] and rolls == [0, 0, 45]
        middle = np.mean([o.xyz_m[:2] for o in hard], axis=0)
        assert max(math.dist(o.xyz_m[:2], middle) for o in hard) < 0.08  # packed: the course's is 0.07
        layouts.add(tuple(np.round(np.subtract(easy[0].xyz_m[:2], tables[easy[0].table].center_xy), 3)))
    assert len(layouts) == len(houses)  # the placements vary


def test_objects_rest_on_their_tops_in_the_simulation():
    for index in range(3):
        scenario = generate_house(SEED, index).scenario
        station = make_station(scenario)
        plant = station.GetSubsystemByName("plant")
        simulator = Simulator(station)
        context = plant.GetMyContextFromRoot(simulator.get_context())
        bodies = [plant.GetBodyByName(o.name) for o in scenario.house.objects]
        start = [plant.EvalBodyPoseInWorld(context, b).translation() for b in bodies]
        simulator.AdvanceTo(2.0)
        for obj, body, x0 in zip(scenario.house.objects, bodies, start):
            x = plant.EvalBodyPoseInWorld(context, body).translation()
            assert np.linalg.norm(x - x0) < 0.005, f"{scenario.name} {obj.name} moved {np.linalg.norm(x - x0) * 1e3:.1f} mm"


def test_beacons_on_three_outer_walls_and_a_free_start(houses):
    for h in houses:
        xy = np.array([b.xyz_m[:2] for b in h.house.beacons])
        assert len(xy) == 3 and np.all(7.5 - np.abs(xy).max(axis=1) <= 0.2 + 1e-9)
        sides = {(int(np.argmax(np.abs(p))), bool(p[np.argmax(np.abs(p))] > 0)) for p in xy}
        assert len(sides) == 3
        assert validation.beacon_geometry_problems(xy) == []
        floor = checks.rasterise(h.house)
        assert floor.clearance_m[floor.cell(h.robot_start.xy_m)] > checks.CLEARANCE_RADIUS_M


def test_every_house_builds_a_station(houses):
    for h in houses:
        station = make_station(h)
        assert station.GetSubsystemByName("plant").num_bodies() > len(h.house.objects)


def test_written_files_load_as_generated_and_the_same_seed_writes_the_same(written, generated, tmp_path):
    folder, paths = written
    for path, house in zip(paths, generated):
        assert path.read_text() == house.text  # house i does not depend on how many were asked for
        loaded = load_scenario(path)
        assert (loaded.house, loaded.robot_start) == (house.scenario.house, house.scenario.robot_start)
        assert (folder / f"{path.stem}.png").stat().st_size > 10_000
    again = write_houses(2, SEED, tmp_path / "again", report=lambda line: None)
    for mine, theirs in zip(paths, again):
        assert mine.read_text() == theirs.read_text()
        assert (folder / f"{mine.stem}.png").read_bytes() == (tmp_path / "again" / f"{theirs.stem}.png").read_bytes()
    assert generate_house(SEED + 1, 0).text != paths[0].read_text()


def test_the_houses_command_writes_scenarios_and_pictures(tmp_path):
    out = tmp_path / "houses"
    result = subprocess.run([sys.executable, "-m", "youbot_drake", "houses", "--count", "2", "--seed", "5",
                             "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["house_s5_000.png", "house_s5_000.yaml",
                                                    "house_s5_001.png", "house_s5_001.yaml"]
    assert "house_s5_001" in result.stdout
    bad = subprocess.run([sys.executable, "-m", "youbot_drake", "houses", "--count", "0", "--out", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--count 0: expected" in bad.stderr
