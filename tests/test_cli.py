"""The command line as a user runs it: outputs written, mistakes answered with exit code 2."""

import base64
import json
import re
import subprocess
import sys

import pytest

from youbot_drake.station.scenario import load_scenario


def youbot_drake(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "youbot_drake", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def meshcat_commands(html: str) -> list[bytes]:
    """The scene commands a replay file carries (base64 msgpack messages)."""
    return [base64.b64decode(m) for m in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)]


def test_sim_writes_metrics_and_a_replay_with_the_scene(tmp_path):
    out = tmp_path / "run"
    replay = tmp_path / "replay.html"
    result = youbot_drake("sim", "--scenario", "house_2022", "--duration", "2", "--out", str(out), "--record", str(replay))
    assert result.returncode == 0, result.stderr
    assert "sim    2.0 s" in result.stdout  # progress
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["sim_time_s"] == pytest.approx(2.0)
    assert metrics["wall_time_s"] > 0
    assert metrics["realtime_factor"] == pytest.approx(2.0 / metrics["wall_time_s"])
    html = replay.read_text()
    assert html.startswith("<!DOCTYPE html>") and "MeshCat" in html
    commands = meshcat_commands(html)
    objects = b"".join(c for c in commands if b"set_object" in c)
    for name in ["youbot/base_link/", "youbot/arm_link_3/", "youbot/gripper_finger_left/",
                 "house/house/house/Wall10_visual", "house/house/house/TargetTable_visual"]:
        assert f"/drake/scene/{name}".encode() in objects, name
    for obj in load_scenario("house_2022").house.objects:
        assert f"/drake/scene/{obj.name}/".encode() in objects, obj.name
    assert any(b"set_animation" in c for c in commands), "the replay has no animation"


@pytest.mark.parametrize(
    "content, expected",
    [
        (None, r"missing\.yaml: no such scenario file"),
        ("house: {walls: [{name: w, center_xy: [0, 0], lenght_m: 3}]}\n", r"house\.walls\[0\]\.lenght_m: unknown key"),
        ("house: [unclosed\n", r"not valid YAML"),
        ("extra_models:\n- add_model: {name: sofa, file: package://youbot_drake/sofa.sdf}\n",
         r"extra_models\[0\]\.add_model\.file: expected a model file that exists"),
    ],
)
def test_bad_scenario_exits_2_with_one_clear_line(tmp_path, content, expected):
    path = tmp_path / "missing.yaml"
    if content is not None:
        path.write_text(content)
    result = youbot_drake("sim", "--scenario", str(path), "--duration", "0.1", "--out", str(tmp_path / "o"))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert str(path) in line and re.search(expected, line), line


def test_output_path_that_is_a_file_exits_2(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    result = youbot_drake("sim", "--duration", "0.1", "--out", str(blocker / "run"))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "--out" in result.stderr


@pytest.mark.parametrize("make_map, expected", [
    (None, r"--map .*: no map\.yaml there"),
    ("image: map.pgm\nresolution: fast\norigin: [0, 0, 0]\n", r"--map .*map\.yaml.*resolution"),
])
def test_manipulate_with_a_missing_or_corrupt_map_exits_2_with_one_clear_line(tmp_path, make_map, expected):
    if make_map is not None:
        (tmp_path / "map.yaml").write_text(make_map)
    result = youbot_drake("manipulate", "--map", str(tmp_path), "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    assert re.search(expected, result.stderr), result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("record", ["out/replay.html", "elsewhere/replay.html"])
def test_explore_names_the_replay_in_its_wrote_line_and_moves_it_into_place(tmp_path, record):
    result = youbot_drake("explore", "--scenario", "small_house", "--max-sim-time", "0.2", "--out", "out",
                          "--record", record, cwd=tmp_path)
    assert result.returncode == 1  # the time limit came first: a failed mission, and it says so
    assert "did not finish within --max-sim-time 0.2 s" in result.stderr
    (wrote,) = [line for line in result.stdout.splitlines() if line.startswith("wrote ")]
    assert "out/metrics.json" in wrote and "replay.html" in wrote, wrote
    assert (tmp_path / record).read_text().startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        ["metrics.json", "map.png", "map.pgm", "map.yaml", *(["replay.html"] if record.startswith("out/") else [])])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("command", [["run"], ["manipulate", "--map", "out/explore"]])
def test_the_platform_is_on_unless_turned_off(command):
    from youbot_drake.cli import _manipulation, make_parser

    assert _manipulation(make_parser().parse_args(command)).use_platform
    assert _manipulation(make_parser().parse_args([*command, "--platform"])).use_platform
    assert not _manipulation(make_parser().parse_args([*command, "--no-platform"])).use_platform


@pytest.mark.parametrize("command", [["run"], ["manipulate", "--map", "out/explore"]])
def test_tables_is_both_tables_unless_easy_is_asked_for_and_another_value_exits_2(command, capsys):
    from youbot_drake.cli import _manipulation, make_parser

    assert _manipulation(make_parser().parse_args(command)).tables == "all"
    assert _manipulation(make_parser().parse_args([*command, "--tables", "easy"])).tables == "easy"
    with pytest.raises(SystemExit) as exit:
        make_parser().parse_args([*command, "--tables", "hard"])
    assert exit.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "--tables" in line and "'hard'" in line
