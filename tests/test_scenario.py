"""Scenario files: the reference house loads; a user's mistakes give one clear error."""

import textwrap

import pytest

from youbot_drake.station.scenario import ScenarioError, load_scenario, parse_scenario


def test_house_2022_matches_the_reference_scene():
    s = load_scenario("house_2022")
    assert s.name == "house_2022"
    assert len(s.house.walls) == 10
    assert [t.role for t in s.house.tables] == ["easy", "hard", "target"]
    assert len(s.house.objects) == 10
    assert sum(o.table == "Table1" for o in s.house.objects) == 5
    assert [b.xyz_m for b in s.house.beacons] == [[0.0, -7.3, 0.05], [7.3, 0.0, 0.05], [-7.3, 5.0, 0.05]]
    assert s.robot_start.xy_m == [-2.125, -4.975] and s.robot_start.yaw_deg == -90
    assert s.plant_config.discrete_contact_approximation == "sap"


def _write(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_missing_file_names_the_file():
    with pytest.raises(ScenarioError, match=r"nope\.yaml: no such scenario file.*house_2022"):
        load_scenario("/tmp/nope.yaml")


def test_malformed_yaml_names_the_file(tmp_path):
    path = _write(tmp_path, "house: [walls: {\n")
    with pytest.raises(ScenarioError, match=rf"{path}: not valid YAML"):
        load_scenario(path)


@pytest.mark.parametrize(
    "text, key",
    [
        ("hose: {}\n", r"hose: unknown key \(expected one of: name, description"),
        ("house: {walls: [{name: w, lenght_m: 2}]}\n", r"house\.walls\[0\]\.lenght_m: unknown key"),
        ("house: {walls: [{center_xy: [0, oops]}]}\n", r"house\.walls\[0\]\.center_xy\[1\]: expected a number"),
        ("house: {objects: [{name: a, shape: cone}]}\n", r"house\.objects\[0\]\.shape: expected box or cylinder"),
        ("house: {objects: [{name: a, table: Nowhere}]}\n", r"house\.objects\[0\]\.table: expected one of the tables"),
        ("plant_config: {time_stepp: 0.001}\n", r"plant_config: .*time_stepp"),
        ("plant_config: {discrete_contact_approximation: tamsi}\n", r"discrete_contact_approximation: expected 'sap'"),
        ("robot_start: {xy_m: [20, 0]}\n", r"robot_start\.xy_m: expected a point inside"),
        ("house: {walls: [{name: W, center_xy: [1, 0], yaw_deg: 90, length_m: 3}]}\nrobot_start: {xy_m: [0.8, 0]}\n",
         r"robot_start: expected a pose where the robot's chassis is clear of walls and tables, not on W"),
        ("house: {tables: [{name: T, center_xy: [0, 0.6]}]}\nrobot_start: {xy_m: [0, 0], yaw_deg: 90}\n",
         r"robot_start: .* not on T"),
        (
            "extra_models:\n- add_model: {name: chair, file: package://youbot_drake/no/chair.sdf}\n",
            r"extra_models\[0\]\.add_model\.file: expected a model file that exists",
        ),
    ],
)
def test_bad_key_names_file_and_key(tmp_path, text, key):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    message = str(error.value)
    assert message.startswith(f"{path}: ")
    assert "\n" not in message.strip()
    assert __import__("re").search(key, message), message


def test_a_new_house_is_just_a_file():
    s = parse_scenario(
        textwrap.dedent(
            """
            name: tiny
            house:
              size_m: 4
              walls: [{name: diagonal, center_xy: [0, 0], yaw_deg: 45, length_m: 2}]
            robot_start: {xy_m: [1.2, -1.2], yaw_deg: 0}
            """
        )
    )
    assert s.house.walls[0].yaw_deg == 45 and s.house.size_m == 4
    assert s.house.objects == [] and s.robot_start.arm_deg[1] == pytest.approx(30.91)


@pytest.mark.parametrize("name", __import__("youbot_drake.station.scenario", fromlist=["x"]).available_scenarios())
def test_every_shipped_scenario_loads_and_builds(name):
    from youbot_drake.evaluation.true_map import true_map
    from youbot_drake.station.station import make_station

    s = load_scenario(name)
    make_station(s)
    truth = true_map(s)
    assert truth.reachable_free.sum() * truth.resolution_m**2 > 20.0  # m^2 of floor to explore
