"""Bad input as a new user gives it (issue 17): one line naming the file or flag and the key,
exit 2 and nothing written; a mission that runs out of time exits 1 and says so.

Each row is a small mutation of a shipped scenario (house_2022 as a dict), a saved map or a
command line. The CLI runs in this process (its checks come before anything is built), so a
traceback would fail the row as an exception.
"""

import copy
import errno
import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml

from youbot_drake import cli, outputs
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid
from youbot_drake.station.scenario import HOUSES_DIR

HOUSE = yaml.safe_load((HOUSES_DIR / "house_2022.yaml").read_text())


def _set(path, value):
    """A mutation: sets d[a][b]... (a dotted path with [i] indices) to value."""
    keys = [int(k) if k.isdigit() else k for k in re.findall(r"[^.\[\]]+", path)]

    def mutate(d):
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return mutate


def _delete(path):
    keys = [int(k) if k.isdigit() else k for k in re.findall(r"[^.\[\]]+", path)]

    def mutate(d):
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]
    return mutate


def _all(*mutations):
    def mutate(d):
        for m in mutations:
            m(d)
    return mutate


def _free_object(xyz):
    """house.objects[0] with no table, at xyz."""
    return _all(_delete("house.objects[0].table"), _set("house.objects[0].xyz_m", xyz))


def _beacons(*xy):
    return _set("house.beacons", [{"name": f"B{i}", "xyz_m": [x, y, 0.05]} for i, (x, y) in enumerate(xy)])


def _walls_through_one_spot(n):
    return _set("house.walls", HOUSE["house"]["walls"][:4] + [
        {"name": f"W{i}", "center_xy": [3.0, 3.0], "yaw_deg": 180 * i / n, "length_m": 2.0} for i in range(n)])


NAN, INF = float("nan"), float("inf")
# (id, command, mutation of house_2022, what the one line must match)
SCENARIO_ROWS = [
    # Silent wrong results.
    ("arm all 720", "sim", _set("robot_start.arm_deg", [720] * 5), r"robot_start\.arm_deg\[0\]: expected an angle within"),
    ("arm all 180", "sim", _set("robot_start.arm_deg", [180] * 5), r"robot_start\.arm_deg\[0\]: expected an angle"),
    ("arm J0 720", "sim", _set("robot_start.arm_deg", [720, 30.91, 52.42, 72.68, 0]), r"robot_start\.arm_deg\[0\]"),
    ("control period inf", "sim", _set("control_period_s", INF), r"control_period_s: expected a finite number"),
    ("beacons at one spot", "explore --localization beacons", _beacons((1, 1), (1, 1), (1.1, 1)),
     r"house\.beacons: expected beacons spread over .*--localization beacons"),
    ("beacons collinear", "run", _beacons((-7, -7), (0, 0), (7, 7)), r"house\.beacons: expected beacons not on one line"),
    ("beacon 100 m out", "explore --localization beacons", _set("house.beacons[0].xyz_m", [100, 0, 0.05]),
     r"house\.beacons\[0\]\.xyz_m: expected a point inside"),
    ("house larger than the map", "explore", _set("house.size_m", 20.0), r"house\.size_m: expected a house of at most 16 m"),
    ("start beyond 8 m", "explore", _all(_set("house.size_m", 20.0), _set("robot_start.xy_m", [9.0, 0.0])),
     r"house\.size_m: expected a house of at most 16 m"),
    ("object below the floor", "sim", _set("house.objects[0].xyz_m", [-2.75, -5.8, -1.0]),
     r"house\.objects\[0\]\.xyz_m: expected an object resting on or above table Table1's top"),
    ("object outside the house", "sim", _free_object([20.0, 0.0, 0.03]), r"house\.objects\[0\]\.xyz_m: expected a point inside"),
    ("object inside a wall", "sim", _free_object([-5.5, -3.5, 0.03]), r"house\.objects\[0\]\.xyz_m: .*not in Wall5"),
    ("object off its table", "sim", _set("house.objects[0].xyz_m", [0.0, -6.0, 0.215]),
     r"house\.objects\[0\]\.xyz_m: expected a point over its table Table1"),
    ("table outside the house", "sim", _set("house.tables[2].center_xy", [20.0, 0.0]),
     r"house\.tables\[2\]\.center_xy: expected a table wholly on"),
    ("overlapping tables", "sim", _set("house.tables[1].center_xy", [-2.6, -6.0]),
     r"house\.tables\[1\]\.center_xy: .*not overlapping Table1"),
    ("table inside a wall", "sim", _set("house.tables[2].center_xy", [-1.5, 2.0]),
     r"house\.tables\[2\]\.center_xy: .*not in Wall10"),
    ("time step 1 s", "sim", _set("plant_config", {"time_step": 1.0, "discrete_contact_approximation": "sap"}),
     r"plant_config\.time_step: expected a step in \(0, 0\.01\] s"),
    ("no walls", "explore", _set("house.walls", []), r"house\.walls: expected walls around the house"),
    ("wall without center_xy", "sim", _delete("house.walls[4].center_xy"), r"house\.walls\[4\]\.center_xy: missing"),
    ("mass inf", "sim", _set("house.objects[0].mass_kg", INF), r"house\.objects\[0\]\.mass_kg: expected a finite number"),
    ("chassis off the floor", "sim", _all(_set("house.size_m", 0.5), _set("house.walls", []), _set("house.tables", []),
                                          _set("house.objects", []), _set("house.beacons", []),
                                          _set("robot_start.xy_m", [0.0, 0.0])),
     r"robot_start: expected a pose where the robot's chassis is on the 0.5 m floor"),
    ("seed below 0", "sim", _set("seed", -1), r"seed: expected a whole number >= 0"),
    # Tracebacks.
    ("two walls one name", "sim", _set("house.walls[1].name", "Wall1"), r"house\.walls\[1\]\.name: .*taken by house\.walls\[0\]"),
    ("two tables one name", "sim", _set("house.tables[2].name", "Table1"), r"house\.tables\[2\]\.name: .*taken by"),
    ("two beacons one name", "sim", _set("house.beacons[1].name", "Beacon1"), r"house\.beacons\[1\]\.name: .*taken by"),
    ("table named like a wall", "sim", _set("house.tables[2].name", "Wall3"), r"house\.tables\[2\]\.name: .*taken by house\.walls\[2\]"),
    ("walls without names", "sim", _all(_delete("house.walls[0].name"), _delete("house.walls[1].name")),
     r"house\.walls\[0\]\.name: missing"),
    ("wall named floor", "sim", _set("house.walls[0].name", "floor"), r"house\.walls\[0\]\.name: .*taken by the floor"),
    ("object named house", "sim", _set("house.objects[0].name", "house"), r"house\.objects\[0\]\.name: expected a name other than"),
    ("XML characters in a name", "sim", _set("house.walls[0].name", 'A<B & "C"'), r"house\.walls\[0\]\.name: expected a name of letters"),
    ("wall centre nan", "sim", _set("house.walls[0].center_xy", [NAN, 7.45]), r"house\.walls\[0\]\.center_xy\[0\]: expected a finite"),
    ("wall yaw inf", "sim", _set("house.walls[0].yaw_deg", INF), r"house\.walls\[0\]\.yaw_deg: expected a finite"),
    ("wall length nan", "sim", _set("house.walls[0].length_m", NAN), r"house\.walls\[0\]\.length_m: expected a finite"),
    ("table centre nan", "sim", _set("house.tables[0].center_xy", [NAN, 0]), r"house\.tables\[0\]\.center_xy\[0\]: expected a finite"),
    ("beacon position nan", "sim", _set("house.beacons[0].xyz_m", [0, NAN, 0.05]), r"house\.beacons\[0\]\.xyz_m\[1\]"),
    ("object position nan", "sim", _set("house.objects[0].xyz_m", [NAN, 0, 0.2]), r"house\.objects\[0\]\.xyz_m\[0\]"),
    ("object rotation inf", "sim", _set("house.objects[0].rpy_deg", [0, INF, 0]), r"house\.objects\[0\]\.rpy_deg\[1\]"),
    ("object size nan", "sim", _set("house.objects[0].size_m", [0.05, 0.05, NAN]), r"house\.objects\[0\]\.size_m\[2\]"),
    ("house size nan", "sim", _set("house.size_m", NAN), r"house\.size_m: expected a finite"),
    ("start yaw nan", "sim", _set("robot_start.yaw_deg", NAN), r"robot_start\.yaw_deg: expected a finite"),
    ("arm start inf", "sim", _set("robot_start.arm_deg", [0, 30, 50, 70, INF]), r"robot_start\.arm_deg\[4\]: expected a finite"),
    ("colour above 1", "sim", _set("house.objects[0].color_rgba", [2, 0, 0, 1]), r"house\.objects\[0\]\.color_rgba: expected four numbers in \[0, 1\]"),
    ("time step nan", "sim", _set("plant_config", {"time_step": NAN, "discrete_contact_approximation": "sap"}),
     r"plant_config\.time_step: expected a finite number"),
    # Minor.
    ("table diameter inf", "sim", _set("house.tables[0].diameter_m", INF), r"house\.tables\[0\]\.diameter_m: expected a finite"),
    ("too few beacons names the file", "run", _set("house.beacons", []), r"house\.beacons: expected at least 3 beacons"),
    ("2000 walls through one spot", "sim", _walls_through_one_spot(2000), r"house\.walls: expected at most 200 walls"),
]


def _run(argv, capsys):
    code = cli.main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _assert_one_line(err, pattern):
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.search(pattern, lines[0]), lines[0]
    return lines[0]


@pytest.mark.parametrize("command, mutate, pattern", [row[1:] for row in SCENARIO_ROWS],
                         ids=[row[0] for row in SCENARIO_ROWS])
def test_a_bad_scenario_is_refused_in_one_line_naming_file_and_key(tmp_path, capsys, command, mutate, pattern):
    data = copy.deepcopy(HOUSE)
    mutate(data)
    path = tmp_path / "house.yaml"
    path.write_text(yaml.safe_dump(data))
    code, _, err = _run([*command.split(), "--scenario", str(path), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    line = _assert_one_line(err, pattern)
    assert str(path) in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["house.yaml"]  # nothing written


def test_a_scenario_that_is_not_utf8_is_refused(tmp_path, capsys):
    path = tmp_path / "house.yaml"
    path.write_bytes("name: caf\u00e9\n".encode("latin-1"))
    code, _, err = _run(["sim", "--scenario", str(path), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    _assert_one_line(err, re.escape(str(path)) + r": expected UTF-8 text")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["house.yaml"]


COMMAND_ROWS = [
    ("max-sim-time nan", "explore --max-sim-time nan", r"--max-sim-time nan: expected a positive, finite"),
    ("max-sim-time inf", "run --max-sim-time inf", r"--max-sim-time inf: expected a positive, finite"),
    ("duration nan", "sim --duration nan", r"--duration nan: expected a positive, finite"),
    ("duration inf", "sim --duration inf", r"--duration inf: expected a positive, finite"),
    ("seed -1", "explore --seed -1", r"--seed -1: expected a whole number >= 0"),
    ("seed not a number", "run --seed one", r"argument --seed: invalid int value"),
    ("empty out", "sim --out=", r"--out '': expected a folder name"),
    ("record an existing folder", "explore --record {tmp}", r"--record .*: expected a file name .*it is a folder"),
    ("record beside a file", "sim --record {tmp}/a_file/replay.html", r"--record .*: cannot create its folder"),
    ("out under a file", "run --out {tmp}/a_file/out", r"--out .*: cannot create a folder there"),
]


@pytest.mark.parametrize("command, pattern", [row[1:] for row in COMMAND_ROWS], ids=[row[0] for row in COMMAND_ROWS])
def test_a_bad_flag_is_refused_in_one_line_naming_it(tmp_path, capsys, command, pattern):
    (tmp_path / "a_file").write_text("")
    argv = command.format(tmp=tmp_path).split()
    if "--out" not in command:
        argv += ["--out", str(tmp_path / "out")]
    try:
        code, _, err = _run(argv, capsys)
    except SystemExit as e:  # argparse's own refusals
        code, err = e.code, capsys.readouterr().err
    assert code == 2
    _assert_one_line(err, pattern)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def _saved_map(folder, resolution_m=0.05, size_m=16.0, center_xy=(0.0, 0.0)):
    folder.mkdir()
    OccupancyGrid(GridSettings(resolution_m=resolution_m, size_m=size_m), center_xy).to_ros_map(folder / "map")
    return folder


MAP_ROWS = [
    ("tiny map", dict(size_m=1.0), r"map\.yaml origin and map\.pgm size: expected a map covering the house"),
    ("one-pixel map", dict(resolution_m=0.05, size_m=0.05), r"expected a map covering the house"),
    ("far origin", dict(center_xy=(100.0, 100.0)), r"expected a map covering the house"),
    ("huge resolution", dict(resolution_m=2.0, size_m=16.0), r"map\.yaml resolution: expected a cell size in"),
    ("tiny resolution", dict(resolution_m=0.001, size_m=0.2), r"map\.yaml resolution: expected a cell size in"),
]


@pytest.mark.parametrize("grid, pattern", [row[1:] for row in MAP_ROWS], ids=[row[0] for row in MAP_ROWS])
def test_a_saved_map_that_does_not_hold_the_house_is_refused(tmp_path, capsys, grid, pattern):
    folder = _saved_map(tmp_path / "map", **grid)
    code, _, err = _run(["manipulate", "--map", str(folder), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    _assert_one_line(err, r"--map .*: " + pattern)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map"]


def test_a_map_yaml_syntax_error_is_one_line(tmp_path, capsys):
    folder = _saved_map(tmp_path / "map")
    (folder / "map.yaml").write_text("image: map.pgm\nresolution: [0.05\norigin: [0, 0, 0]\n")
    code, _, err = _run(["manipulate", "--map", str(folder), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    _assert_one_line(err, r"--map .*map\.yaml: not valid YAML at line \d+, column \d+")


def test_the_scenarios_seed_is_used_unless_seed_is_given(tmp_path, capsys, monkeypatch):
    import youbot_drake.runs.explore as explore

    seeds = []

    class Stop(Exception):
        pass

    def fake_run(scenario, out, options):
        seeds.append(options.seed)
        raise Stop

    monkeypatch.setattr(explore, "run_exploration", fake_run)
    path = tmp_path / "house.yaml"
    path.write_text(yaml.safe_dump({**HOUSE, "seed": 7}))
    for extra, expected in (([], 7), (["--seed", "3"], 3)):
        with pytest.raises(Stop):
            cli.main(["explore", "--scenario", str(path), "--out", str(tmp_path / "out"), *extra])
        assert seeds[-1] == expected
    assert "seed 3" in capsys.readouterr().out


def test_reaching_max_sim_time_is_a_failed_mission_that_says_so(tmp_path, capsys):
    code, out, err = _run(["explore", "--scenario", "small_house", "--max-sim-time", "0.2",
                           "--out", str(tmp_path / "out")], capsys)
    assert code == 1
    _assert_one_line(err, r"explore: exploring did not finish within --max-sim-time 0\.2 s")
    assert "stopped at the time limit" in out
    text = (tmp_path / "out" / "metrics.json").read_text()
    metrics = json.loads(text, parse_constant=lambda c: pytest.fail(f"metrics.json holds {c}"))
    assert metrics["finished"] is False
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


# ---------------------------------------------------------------------------------------
# Outputs: strict JSON, a full disk, a rename across filesystems, signals.


def test_metrics_json_is_strict_json_with_null_for_nan_and_inf(tmp_path):
    outputs.write_metrics(tmp_path / "m.json", {"a": float("nan"), "b": [np.float64("inf"), 1.5], "c": np.int64(3)})
    text = (tmp_path / "m.json").read_text()
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {"a": None, "b": [None, 1.5], "c": 3}


def test_a_full_disk_while_writing_outputs_leaves_nothing(tmp_path):
    out = tmp_path / "deep" / "out"
    with pytest.raises(outputs.OutputError, match=re.escape(str(out)) + r": cannot write the outputs \(No space left"):
        with outputs.staged_folder(out) as scratch:
            (scratch / "metrics.json").write_text("{}")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert list(tmp_path.iterdir()) == []


def test_a_file_written_in_place_is_whole_or_absent(tmp_path):
    def fail(path):
        path.write_text("half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with pytest.raises(outputs.OutputError, match=r"replay\.html: cannot write it"):
        outputs.write_file(tmp_path / "r" / "replay.html", fail)
    assert list(tmp_path.iterdir()) == []
    outputs.write_file(tmp_path / "replay.html", lambda p: p.write_text("whole"))
    assert [p.name for p in tmp_path.iterdir()] == ["replay.html"]


def test_a_rename_across_filesystems_copies(tmp_path, monkeypatch):
    real_replace = os.replace
    calls = []

    def replace(src, dst):
        calls.append(src)
        if len(calls) == 1:
            raise OSError(errno.EXDEV, os.strerror(errno.EXDEV))
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    (tmp_path / "a").write_text("replay")
    outputs.move_file(tmp_path / "a", tmp_path / "b")
    assert [p.name for p in tmp_path.iterdir()] == ["b"] and (tmp_path / "b").read_text() == "replay"


def test_summary_figures_that_are_not_numbers_read_n_a():
    assert cli._figure(float("nan")) == "n/a" and cli._figure(None) == "n/a" and cli._figure(0.5) == "0.500"


@pytest.mark.parametrize("signum, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_ctrl_c_and_sigterm_print_one_line_and_leave_nothing(tmp_path, signum, code, word):
    process = subprocess.Popen([sys.executable, "-m", "youbot_drake", "sim", "--scenario", "small_house",
                                "--duration", "60", "--out", str(tmp_path / "out")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = process.stdout.readline()  # the first second's progress: the run is under way
    assert "sim" in line, process.stderr.read()
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    assert process.returncode == code
    err = "\n".join(l for l in err.splitlines() if not l.startswith("INFO:drake"))
    _assert_one_line(err, rf"youbot-drake sim: {word}")
    assert list(tmp_path.iterdir()) == []
