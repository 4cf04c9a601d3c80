"""Sweeps: the plan, resuming, the summary and report, and two tiny runs on a local Ray (a
resume that skips them, a run past its timeout recorded as a failure)."""

import csv
import dataclasses as dc
import json
import subprocess
import sys
from pathlib import Path

import pytest

from youbot_drake.sweep.engine import run_one, store_result
from youbot_drake.sweep.plan import PlanError, finished_metrics, parse_seeds, plan_runs, scenario_files
from youbot_drake.sweep.report import collect_rows, report_markdown, run_success

HOUSES = Path(__file__).resolve().parents[1] / "models" / "house"


def youbot_drake(*args):
    return subprocess.run([sys.executable, "-m", "youbot_drake", *args], capture_output=True, text=True, timeout=600)


def test_seeds_are_ranges_and_lists():
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("5,0-1, 3") == [0, 1, 3, 5]
    for bad in ("3-1", "x", "-2", "1,,2"):
        with pytest.raises(PlanError, match="--seeds"):
            parse_seeds(bad)


def test_scenarios_from_files_folders_and_names_each_name_once(tmp_path):
    (tmp_path / "b.yaml").write_text("name: b\n")
    (tmp_path / "a.yaml").write_text("name: a\n")
    files = scenario_files([str(tmp_path), "small_house"])
    assert [f.name for f in files] == ["a.yaml", "b.yaml", "small_house.yaml"]
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "a.yaml").write_text("name: a\n")
    with pytest.raises(PlanError, match="two scenarios named a"):
        scenario_files([str(tmp_path), str(tmp_path / "other")])
    (tmp_path / "empty").mkdir()
    with pytest.raises(PlanError, match="no \\*.yaml"):
        scenario_files([str(tmp_path / "empty")])


def test_every_combination_is_one_run_with_its_own_folder(tmp_path):
    files = [HOUSES / "small_house.yaml", HOUSES / "house_2022.yaml"]
    specs = plan_runs(files, [0, 1, 2], ["gps", "beacons"], "run", "easy", 1200.0, 2520.0)
    assert len(specs) == 12 and len({s.folder(tmp_path) for s in specs}) == 12
    s = specs[0]
    assert s.folder(tmp_path) == tmp_path / "runs" / "small_house" / "run-easy_gps_seed0"
    assert s.argv("F", "O") == ["run", "--scenario", "F", "--seed", "0", "--localization", "gps", "--max-sim-time",
                                "1200", "--out", "O", "--tables", "easy"]
    assert s.milestone == "2.i"
    assert plan_runs(files[:1], [0], ["beacons"], "explore", "easy", 600.0, 1320.0)[0].milestone == "1.ii"
    # With a plan latency the run goes its own way: its own folder, and the flag passed on.
    (late,) = plan_runs(files[:1], [0], ["gps"], "explore", "easy", 600.0, 1320.0, plan_latency_s=0.4)
    assert late.folder(tmp_path) == tmp_path / "runs" / "small_house" / "explore_gps_seed0_latency0.4"
    assert late.argv("F", "O")[-2:] == ["--plan-latency", "0.4"]


def test_a_run_is_finished_only_with_a_complete_metrics_file(tmp_path):
    assert finished_metrics(tmp_path) is None
    (tmp_path / "metrics.json").write_text('{"finished": true, "sim_time_s": 3')  # cut short
    assert finished_metrics(tmp_path) is None
    (tmp_path / "metrics.json").write_text('{"finished": true}')
    assert finished_metrics(tmp_path) is None
    (tmp_path / "metrics.json").write_text(json.dumps({"finished": True, "sim_time_s": 3.0, "coverage": 1.0,
                                                       "collisions": 0}))
    assert finished_metrics(tmp_path)["coverage"] == 1.0


def test_success_is_the_issues_targets():
    (explore,) = plan_runs([HOUSES / "small_house.yaml"], [0], ["gps"], "explore", "easy", 600.0, 1320.0)
    (run,) = plan_runs([HOUSES / "small_house.yaml"], [0], ["gps"], "run", "easy", 1200.0, 2520.0)
    good = {"finished": True, "coverage": 0.99, "collisions": 0}
    assert run_success(explore, good) == (True, "")
    assert run_success(explore, good | {"coverage": 0.97})[0] is False
    assert run_success(explore, good | {"collisions": 1}) == (False, "1 collisions")
    assert "--max-sim-time" in run_success(explore, good | {"finished": False})[1]
    placed = {"finished": True, "objects_placed": 5, "objects_total": 5, "objects_dropped": 0, "collisions": 2}
    assert run_success(run, placed) == (True, "")
    assert run_success(run, placed | {"objects_placed": 4}) == (False, "4 of 5 objects placed, 0 dropped")
    assert run_success(run, placed | {"failure": "no three tables"}) == (False, "the mission failed: no three tables")


def test_the_report_counts_runs_not_run_as_failures(tmp_path):
    specs = plan_runs([HOUSES / "small_house.yaml"], [0, 1], ["gps"], "explore", "easy", 600.0, 1320.0)
    folder = specs[0].folder(tmp_path)
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps({"finished": True, "sim_time_s": 40.0, "coverage": 0.995,
                                                     "collisions": 0, "pose_rmse_m": 0.001}))
    rows = collect_rows(specs, tmp_path)
    assert [(r["status"], r["success"]) for r in rows] == [("finished", True), ("not run", False)]
    text = report_markdown(rows, {"engine": "ray", "where": "local", "wall_time_s": 1.0})
    assert "| 1.i | gps | 2 | 1/2 (50 %) |" in text
    assert "| 1.i | gps | simulated time (s) | 40 | 40 | 1 |" in text
    assert "seed 1: **not run**" in text


def test_a_sweep_on_local_ray_resumes_and_records_a_timeout(tmp_path):
    """Two tiny runs on a local Ray; the same sweep again skips both; a third run, given 0.5 s
    of wall time, is recorded as a failure and the sweep goes on to write its reports."""
    out = tmp_path / "sweep"
    common = ["sweep", "--scenarios", str(HOUSES / "small_house.yaml"), "--localization", "gps",
              "--command", "explore", "--max-sim-time", "2", "--workers", "2", "--out", str(out)]
    first = youbot_drake(*common, "--seeds", "0-1")
    assert first.returncode == 0, first.stderr
    assert "2 runs: 0 finished already (skipped), 2 to run on a local Ray with 2 workers" in first.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["engine"] == "ray" and len(summary["runs"]) == 2
    for row, seed in zip(summary["runs"], (0, 1)):
        assert (row["scenario"], row["seed"], row["localization"], row["milestone"]) == ("small_house", seed, "gps", "1.i")
        assert row["status"] == "time limit" and row["sim_time_s"] == pytest.approx(2.0)
        metrics = json.loads((Path(row["folder"]) / "metrics.json").read_text())
        assert metrics["seed"] == seed and metrics["scenario"] == "small_house"
        assert (Path(row["folder"]) / "map.png").is_file() and (Path(row["folder"]) / "sweep.log").is_file()
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/metrics.json")}

    again = youbot_drake(*common, "--seeds", "0-2", "--timeout", "0.5", "--workers", "1")
    assert again.returncode == 0, again.stderr
    assert "3 runs: 2 finished already (skipped), 1 to run" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/metrics.json")} == stamps
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["time limit", "time limit", "timeout"]
    failure = json.loads((out / "runs" / "small_house" / "explore_gps_seed2" / "failure.json").read_text())
    assert failure["status"] == "timeout" and "0.5 s" in failure["reason"]
    report = (out / "report.md").read_text()
    assert "seed 2: **timeout**" in report and str(out / "runs" / "small_house" / "explore_gps_seed2") in report
    assert (out / "report.png").stat().st_size > 10_000


def test_sweep_mistakes_exit_2_before_any_run(tmp_path):
    cases = [(["--seeds", "3-1"], "--seeds 3-1"), (["--localization", "gps,radar"], "--localization gps,radar"),
             (["--workers", "0"], "--workers 0"), (["--command", "run", "--tables", "hard"], "--tables"),
             (["--plan-latency", "2"], "--plan-latency 2"),
             (["--localization", "beacons", "--scenarios", str(tmp_path / "nob.yaml")], "house.beacons")]
    (tmp_path / "nob.yaml").write_text("house: {size_m: 6, walls: [{name: w, center_xy: [0, 2.9], length_m: 6}]}\n")
    for extra, expected in cases:
        args = ["sweep", "--scenarios", "small_house", "--out", str(tmp_path / "out"), *extra]
        if "--scenarios" in extra:
            args = ["sweep", "--out", str(tmp_path / "out"), *extra]
        result = youbot_drake(*args)
        assert result.returncode == 2, (extra, result.stderr)
        assert expected in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "out").exists()


def test_a_run_the_cli_refuses_is_recorded_with_its_reason_and_tried_again(tmp_path):
    """run_one, as a Ray task calls it: a scenario without beacons for beacon localisation."""
    (spec,) = plan_runs([tmp_path / "nob.yaml"], [0], ["beacons"], "explore", "easy", 5.0, 120.0)
    text = "house: {size_m: 6, walls: [{name: w, center_xy: [0, 2.9], length_m: 6}]}\n"
    result = run_one(dc.asdict(spec), text)
    assert result["status"] == "refused" and result["returncode"] == 2 and "house.beacons" in result["reason"]
    store_result(spec, result, tmp_path / "sweep")
    (row,) = collect_rows([spec], tmp_path / "sweep")
    assert (row["status"], row["success"]) == ("refused", False) and "house.beacons" in row["failure"]
    assert finished_metrics(spec.folder(tmp_path / "sweep")) is None  # so the next sweep tries it again
