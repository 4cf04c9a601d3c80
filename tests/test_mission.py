"""The whole mission's manipulation half, in simulation: from a saved map, pick and place.

The map is one `youbot-drake explore` wrote for house_2022 with GPS (tests/data); the robot
reads only its sensors, and the test scores where the objects ended from ground truth.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from youbot_drake.evaluation.true_map import true_map
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario

MAP = Path(__file__).parent / "data" / "house_2022_gps" / "map"


def test_from_a_map_beside_table_1_it_moves_one_object_upright_onto_the_target_table(tmp_path):
    scenario = load_scenario("house_2022")
    scenario.robot_start.xy_m = [-3.0, -4.9]  # 1.1 m north of table 1, facing it
    scenario.robot_start.yaw_deg = -90.0
    options = ExploreOptions(localization="gps", max_sim_time_s=400.0, quiet=True,
                             manipulate=ManipulationSettings(max_objects=1),
                             initial_grid=OccupancyGrid.from_ros_map(MAP))
    m = run_exploration(scenario, tmp_path, options)
    log = "\n".join(f"{t:.1f} {text}" for t, text in m["mission_log"])
    assert m["phases"][-1][1] == "done", log
    assert m["failure"] is None
    moved = [name for name, o in m["object_outcomes"].items() if o["where"] == "target"]
    assert len(moved) == 1, log
    assert m["object_outcomes"][moved[0]]["upright"]
    assert m["objects_placed"] == 1 and m["objects_dropped"] == 0 and m["objects_knocked_over"] == 0
    assert m["objects_upright"] == 1
    assert m["grasp_attempts"] <= 2, log
    assert len(m["grasp_failures"]) == m["grasp_attempts"] - 1  # each with its reason
    assert m["object_outcomes"][moved[0]]["mission"]["left_because"] == "placed"
    assert all(o["where"] == "Table1" for name, o in m["object_outcomes"].items()
               if o["table"] == "Table1" and name not in moved)  # resting where they stood
    assert m["collisions"] == 0
    start = {o.name: np.array(o.xyz_m) for o in scenario.house.objects}
    for name, o in m["object_outcomes"].items():  # the others stand where they stood
        if name not in moved:
            assert np.linalg.norm(np.array(o["xyz"][:2]) - start[name][:2]) < 0.01, name
    with Image.open(tmp_path / "tables.png") as picture:  # the map and a close-up of each of the three tables
        assert picture.size == (1560, 480)
        colours = {c for _, c in picture.convert("RGB").getcolors(1 << 22)}
    assert {(0x18, 0x64, 0xAB), (0x2B, 0x8A, 0x3E), (0xC9, 0x2A, 0x2A)} <= colours  # target, spread, packed
    assert sorted(m["table_roles"].values()) == ["empty", "packed", "spread"]


def test_a_map_without_three_tables_stops_the_mission_with_a_clear_message(tmp_path):
    scenario = load_scenario("small_house")  # one table
    truth = true_map(scenario, size_m=8.0)
    grid = OccupancyGrid(GridSettings(size_m=8.0))
    s = grid.settings
    grid.logodds[truth.reachable_free] = s.min_logodds
    grid.logodds[truth.occupied] = s.max_logodds
    grid.to_ros_map(tmp_path / "map")
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "youbot_drake", "manipulate", "--map", str(tmp_path),
                             "--scenario", "small_house", "--localization", "gps", "--out", str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 1, result.stderr
    assert "the mission failed: fewer than 2 tables on the map" in result.stderr
    assert "Traceback" not in result.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["phases"][-1][1] == "failed" and m["objects_placed"] == 0


@pytest.mark.slow
def test_from_a_map_beside_the_packed_table_its_free_lying_box_is_picked_and_placed_on_the_target_table(tmp_path):
    """Milestone 2.ii's first step: the robot stands 1.1 m north of table 2, models it from three
    sides with colours, picks the object the pick order frees first (the short lying box) with
    the other four as obstacles, and puts it down on the target table."""
    scenario = load_scenario("house_2022")
    scenario.robot_start.xy_m = [-1.0, -4.9]
    scenario.robot_start.yaw_deg = -90.0
    options = ExploreOptions(localization="gps", max_sim_time_s=500.0, quiet=True,
                             manipulate=ManipulationSettings(max_objects=1, tables="packed"),
                             initial_grid=OccupancyGrid.from_ros_map(MAP))
    m = run_exploration(scenario, tmp_path, options)
    log = "\n".join(f"{t:.1f} {text}" for t, text in m["mission_log"])
    assert m["phases"][-1][1] == "done", log
    assert m["failure"] is None, log
    assert m["packed_table_models"] == 1
    moved = [name for name, o in m["object_outcomes"].items() if o["where"] == "target"]
    assert moved == ["purpleRectangle"], log
    assert m["object_outcomes"]["purpleRectangle"]["mission"]["left_because"] == "placed"
    assert m["objects_dropped"] == 0 and m["objects_knocked_over"] == 0
    assert m["objects_unmatched"] == 0  # five estimates, each of one object
    assert all(o["where"] == "Table2" for name, o in m["object_outcomes"].items()
               if o["table"] == "Table2" and name not in moved)
    assert m["collisions"] == 0
