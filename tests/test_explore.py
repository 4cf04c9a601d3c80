"""Exploration with GPS (milestone 1.i), end to end on a small house, and its command."""

import json
import subprocess
import sys

import pytest
from PIL import Image

from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario


@pytest.fixture(scope="module")
def small_house_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("explore")
    metrics = run_exploration(load_scenario("small_house"), out, ExploreOptions(max_sim_time_s=150, quiet=True))
    return out, metrics


def test_the_robot_explores_the_small_house_to_completion(small_house_run):
    out, m = small_house_run
    assert m["finished"], m
    assert m["coverage"] > 0.95
    assert m["occupied_precision"] > 0.95 and m["occupied_recall"] > 0.95
    assert m["collisions"] == 0
    assert m["pose_rmse_m"] < 0.01  # GPS
    assert m["phases"][-1][1] == "navigation_finished"


def test_the_run_writes_its_outputs(small_house_run):
    out, m = small_house_run
    written = json.loads((out / "metrics.json").read_text())
    for key in ["milestone", "localization", "scenario", "seed", "finished", "sim_time_s", "wall_time_s",
                "realtime_factor", "coverage", "occupied_precision", "occupied_recall", "path_length_m",
                "collisions", "tick_ms_median", "tick_ms_p95", "pose_rmse_m"]:
        assert key in written, key
    assert written["milestone"] == "1.i" and written["localization"] == "gps"
    with Image.open(out / "map.png") as picture:  # the map with the driven and the estimated paths
        assert picture.size == (840, 840)
        colours = {c for _, c in picture.convert("RGB").getcolors(1 << 22)}
    assert {(0xE8, 0x59, 0x0C), (0x19, 0x71, 0xC2)} <= colours
    assert (out / "map.pgm").is_file() and "resolution" in (out / "map.yaml").read_text()
    assert not list(out.glob(".partial-*"))


def explore(*args):
    return subprocess.run([sys.executable, "-m", "youbot_drake", "explore", *args],
                          capture_output=True, text=True, timeout=300)


def test_unknown_localization_exits_2(tmp_path):
    result = explore("--localization", "telepathy", "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "--localization telepathy" in result.stderr
    assert not (tmp_path / "o").exists()


def test_a_start_inside_a_wall_exits_2(tmp_path):
    scenario = tmp_path / "walled.yaml"
    scenario.write_text("house: {size_m: 6, walls: [{name: Blocker, center_xy: [0, 0], yaw_deg: 90, length_m: 3}]}\n"
                        "robot_start: {xy_m: [0.1, 0]}\n")
    result = explore("--scenario", str(scenario), "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "robot_start" in result.stderr and "Blocker" in result.stderr
    assert not (tmp_path / "o").exists()


def test_an_unwritable_output_folder_exits_2_and_writes_nothing(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    result = explore("--scenario", "small_house", "--out", str(blocker / "run"))
    assert result.returncode == 2 and "Traceback" not in result.stderr and "--out" in result.stderr
    assert blocker.read_text() == ""


def test_with_a_plan_latency_the_plans_run_on_the_second_core_and_the_house_is_explored(tmp_path):
    from youbot_drake.autonomy.planning import plan_worker

    worker = plan_worker.shared()
    submitted = worker._sent
    m = run_exploration(load_scenario("small_house"), tmp_path,
                        ExploreOptions(max_sim_time_s=150, quiet=True, plan_latency_s=0.4))
    assert m["finished"] and m["coverage"] > 0.95 and m["collisions"] == 0, m
    assert plan_worker.shared() is worker and worker._sent - submitted == m["plans"] > 0


def test_a_plan_latency_out_of_range_exits_2(tmp_path):
    result = explore("--plan-latency", "-0.1", "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "--plan-latency -0.1" in result.stderr
    assert not (tmp_path / "o").exists()
