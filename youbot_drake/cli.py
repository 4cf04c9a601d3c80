"""The command line: `youbot-drake COMMAND ...` (also `python -m youbot_drake`).

Commands:
  sim      build the station for a scenario, drive a short scripted motion, write metrics
           (and, with --record, a replay).
  explore  the robot explores the house on its own and maps it (1.i with GPS, 1.ii/1.iii
           with beacons through a particle filter, 1.iv with neither: SLAM);
           writes metrics.json, map.png, map.pgm + map.yaml (and, with --record, a replay).
  run      the whole mission (2.i, 2.ii): explore, find the tables and the target table, move
           both source tables' objects onto it (--tables easy: the easy table's alone, 2.i);
           writes the same files and tables.png.
  manipulate  the mission from a map saved by `explore` (--map DIR): tables and objects only.
  houses   writes random scenario files that follow the course's assumptions, with pictures.
  sweep    runs every combination of scenarios, seeds and localisations as tasks on Ray;
           writes each run's folder, summary.csv/json, report.md and report.png.
  teleop   drive the youBot by hand in Meshcat (keys, arm sliders, gripper buttons) while
           the GPS milestone's estimator and mapper build the map live; until Ctrl-C.

Exit codes: 0 the run finished; 1 the mission failed (the robot gave up, or --max-sim-time
came first): the outputs are written and one line on stderr says why; 2 a user's mistake (a
bad scenario, flag or map, an output path that cannot be written): one line naming the file
or flag, the key and what was expected, checked before anything is built, nothing written;
130 Ctrl-C and 143 SIGTERM: one line, nothing half-written. docs/usage.md lists the checks.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from youbot_drake.outputs import OutputError, move_file, staged_folder, write_file, write_metrics
from youbot_drake.station.scenario import ScenarioError, available_scenarios, load_scenario, scenario_path

EXIT_MISSION_FAILED = 1  # the robot gave up (fewer than two tables on its map, say) or ran out of time
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shells' convention
EXIT_TERMINATED = 143  # 128 + SIGTERM
# A saved map's cell size: explore writes 0.05 m; the planner's inflation and the table
# finder need a few cells across the 0.8 m doorways and tables, and a finer map than 2 cm
# costs memory for nothing.
MAP_RESOLUTION_RANGE_M = (0.02, 0.1)
# --tables: the easy table (2.i) or both source tables (2.ii).
TABLE_CHOICES = ("easy", "all")
MESHCAT_HELP = ("show the run live in Meshcat, with a pause button and a real-time-rate slider; at the end the "
                "server stays up until Ctrl-C (only when run from a terminal)")
PLAN_LATENCY_HELP = ("exploration's plans on a second process, taken S seconds after they are asked for (say 0.4: "
                     "about x0.85 the wall time, but the run takes its own way; default 0: plans in the planner's "
                     "tick)")
# Longer than a replan period, a plan would land after the next was due.
MAX_PLAN_LATENCY_S = 1.0


class UsageError(Exception):
    """A mistake in what the user asked for; the message says what to do instead."""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that `finally` blocks clean up."""


def _writable_ancestor(path: Path) -> Path:
    """The nearest existing ancestor of path (which need not exist)."""
    for p in [path, *path.parents]:
        if p.exists():
            return p
    return Path("/")


def _probe(folder: Path) -> None:
    """Raises OSError unless a file can be created in folder (and removes it again)."""
    fd, name = tempfile.mkstemp(prefix=".write-test-", dir=folder)
    os.close(fd)
    os.unlink(name)


def _check_writable(flag: str, path: str, folder: Path, creating: str) -> None:
    """Raises UsageError unless `folder` (which need not exist yet) can be created and written."""
    base = _writable_ancestor(folder)
    if not base.is_dir():
        raise UsageError(f"{flag} {path}: cannot create {creating} ({base} is a file)")
    try:
        _probe(base)
    except OSError as e:
        raise UsageError(f"{flag} {path}: cannot write there ({e.strerror})") from None


def _output_dir(path: str) -> Path:
    """Checks --out without creating anything: it is created when the outputs are written."""
    if not path.strip():
        raise UsageError(f"--out {path!r}: expected a folder name")
    out = Path(os.path.abspath(path))
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {path}: expected a folder, and it is a file")
    _check_writable("--out", path, out, "a folder there")
    return out


def _record_path(path: str | None) -> Path | None:
    """Checks --record before the run: a file path whose folder can be written."""
    if path is None:
        return None
    if not path.strip():
        raise UsageError(f"--record {path!r}: expected a file name (FILE.html)")
    record = Path(os.path.abspath(path))
    if record.is_dir():
        raise UsageError(f"--record {path}: expected a file name (FILE.html), and it is a folder")
    _check_writable("--record", path, record.parent, "its folder")
    return record


def _seconds(flag: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f"{flag} {value}: expected a positive, finite number of seconds")
    return value


def _plan_latency(value: float) -> float:
    if not (math.isfinite(value) and 0 <= value <= MAX_PLAN_LATENCY_S):
        raise UsageError(f"--plan-latency {value}: expected seconds from 0 to {MAX_PLAN_LATENCY_S:g} "
                         "(0: plans in the planner's tick)")
    return value


def _figure(value, digits: int = 3) -> str:
    """A metric for the summary line: 'n/a' when it is not a number (nothing to measure)."""
    return f"{value:.{digits}f}" if value is not None and math.isfinite(value) else "n/a"


def run_sim(args) -> dict:
    scenario = load_scenario(args.scenario)
    duration = _seconds("--duration", args.duration)
    out = _output_dir(args.out)
    record = _record_path(args.record)

    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import VectorLogSink

    from youbot_drake.scripted import scripted_motion
    from youbot_drake.station.simulation import StationSimulation
    from youbot_drake.station.station import make_station
    from youbot_drake.visualization import InteractiveControls, Panel, Replay, keep_serving, make_meshcat

    meshcat = make_meshcat() if (args.meshcat or record) else None
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", flush=True)

    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, meshcat))
    pose_log = builder.AddSystem(VectorLogSink(3, publish_period=scenario.control_period_s))
    builder.Connect(station.GetOutputPort("ground_truth.youbot_pose"), pose_log.get_input_port())
    sim = StationSimulation(builder.Build(), station, scenario)
    replay = Replay(station, meshcat) if record else None
    controls = InteractiveControls(Panel(meshcat)) if args.meshcat else None

    def on_step(sim):
        if controls is not None:
            controls.on_step(sim)
        drive, arm, gripper = scripted_motion(sim.time)
        for port, value in (("drive_command", drive), ("arm_command", arm), ("gripper_command", [gripper])):
            station.GetInputPort(f"youbot.{port}").FixValue(sim.station_context, value)

    wall_start = time.perf_counter()
    for second in range(1, int(np.ceil(duration)) + 1):
        sim.advance_to(min(second, duration), on_step)
        print(f"  sim {sim.time:6.1f} s / {duration:g} s", flush=True)
    wall = time.perf_counter() - wall_start
    sim_time = sim.time
    log = pose_log.FindLog(sim.context)
    metrics = {
        "command": "sim",
        "scenario": scenario.name,
        "time_step_s": scenario.plant_config.time_step,
        "sim_time_s": sim_time,
        "wall_time_s": wall,
        "realtime_factor": sim_time / wall if wall > 0 else float("inf"),
        "final_pose": [float(v) for v in log.data()[:, -1]],
    }
    with staged_folder(out) as scratch:
        write_metrics(scratch / "metrics.json", metrics)
    print(f"wrote {Path(args.out) / 'metrics.json'}: {sim_time:.1f} s simulated in {wall:.1f} s "
          f"({_figure(metrics['realtime_factor'], 1)}x real time)")
    if replay is not None:
        write_file(record, replay.write)
        print(f"wrote {args.record} (open it in a browser)")
    if args.meshcat:
        keep_serving(meshcat)
    return metrics


def _check_for_mission(args, scenario, localization: str) -> None:
    """The mission's own needs (a closed house its map holds, beacons that localise)."""
    from youbot_drake.autonomy.diagram import START_FRAME_MODES
    from youbot_drake.autonomy.estimation.slam import SLAM_GRID_SIZE_M
    from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings
    from youbot_drake.station.validation import mission_problems

    # A map centred on the start holds a house half its size wherever the start lies in it.
    map_size_m = SLAM_GRID_SIZE_M / 2 if localization in START_FRAME_MODES else GridSettings().size_m
    problems = mission_problems(scenario, map_size_m, beacons=localization in ("beacons", "beacons-5m"))
    for key, expected, got in problems:
        why = f" (--localization {localization})" if key == "house.beacons" else ""
        raise ScenarioError(f"{scenario_path(args.scenario)}: {key}: expected {expected}{why}, got {got!r}")


def _check_map(args, scenario, grid) -> None:
    """A saved map must hold the whole house at a cell size the robot's program can use."""
    lo, hi = MAP_RESOLUTION_RANGE_M
    if not lo <= grid.resolution_m <= hi:
        raise UsageError(f"--map {args.map}: map.yaml resolution: expected a cell size in [{lo}, {hi}] m "
                         f"(explore writes 0.05), got {grid.resolution_m!r}")
    half = scenario.house.size_m / 2
    (x0, y0), size = grid.lower_left_xy, grid.settings.size_m
    if not (x0 <= -half and y0 <= -half and x0 + size >= half and y0 + size >= half):
        raise UsageError(f"--map {args.map}: map.yaml origin and map.pgm size: expected a map covering the "
                         f"house's floor (x and y in [{-half:g}, {half:g}] m), got x [{x0:g}, {x0 + size:g}], "
                         f"y [{y0:g}, {y0 + size:g}] m")


def run_explore(args, manipulate: bool = False) -> dict:
    from youbot_drake.autonomy.diagram import LOCALIZATION_MILESTONE

    if args.localization not in LOCALIZATION_MILESTONE:
        raise UsageError(f"--localization {args.localization}: expected one of {', '.join(LOCALIZATION_MILESTONE)}")
    max_sim_time = _seconds("--max-sim-time", args.max_sim_time)
    plan_latency = _plan_latency(getattr(args, "plan_latency", 0.0))
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: expected a whole number >= 0")
    _check_tables(args)
    scenario = load_scenario(args.scenario)
    _check_for_mission(args, scenario, args.localization)
    initial_grid = _saved_map(args, scenario) if getattr(args, "map", None) is not None else None
    out = _output_dir(args.out)
    record = _record_path(args.record)
    seed = scenario.seed if args.seed is None else args.seed

    from youbot_drake.runs.explore import ExploreOptions, run_exploration
    from youbot_drake.visualization import keep_serving, make_meshcat

    meshcat = make_meshcat() if (args.meshcat or record) else None
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    what = "the mission in" if manipulate else "exploring"
    print(f"{what} {scenario.name} with {args.localization} (milestone {LOCALIZATION_MILESTONE[args.localization]}), "
          f"seed {seed}", flush=True)
    options = ExploreOptions(localization=args.localization, seed=seed, max_sim_time_s=max_sim_time,
                             record=str(record) if record else None, meshcat=meshcat, manipulate=manipulate,
                             initial_grid=initial_grid, interactive=args.meshcat, plan_latency_s=plan_latency)
    metrics = run_exploration(scenario, out, options)
    files = ["metrics.json", "map.png", *(["tables.png"] if manipulate else []),
             *(["pose_error.png"] if args.localization == "slam" else []), "map.pgm", "map.yaml"]
    if record is not None:
        if record != out / "replay.html":
            _move_replay(out / "replay.html", record)
        if record.parent == out:
            files.append(record.name)
    print(f"{'finished' if metrics['finished'] else 'stopped at the time limit'} after {metrics['sim_time_s']:.1f} s "
          f"simulated ({_figure(metrics['realtime_factor'], 1)}x real time): coverage {_figure(metrics['coverage'])}, "
          f"occupied precision {_figure(metrics['occupied_precision'])} "
          f"recall {_figure(metrics['occupied_recall'])}, "
          f"{metrics['path_length_m']:.1f} m driven, {metrics['collisions']} collisions")
    if manipulate:
        print(f"objects placed {metrics['objects_placed']} of {metrics['objects_total']}, dropped "
              f"{metrics['objects_dropped']}, {metrics['grasp_attempts']} grasp attempts; "
              f"phase {metrics['phases'][-1][1]}")
    print(f"wrote {Path(args.out)}/{', '.join(files)}"
          + (f" and {args.record} (open it in a browser)" if record is not None and record.parent != out else ""))
    if metrics.get("failure"):
        print(f"youbot-drake {args.command}: the mission failed: {metrics['failure']}", file=sys.stderr)
    elif not metrics["finished"]:
        task = "the mission" if manipulate else "exploring"
        print(f"youbot-drake {args.command}: {task} did not finish within --max-sim-time {max_sim_time:g} s",
              file=sys.stderr)
    if args.meshcat:
        keep_serving(meshcat)
    return metrics


def _move_replay(src: Path, dst: Path) -> None:
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
        move_file(src, dst)
    except OSError as e:
        raise OutputError(f"{dst}: cannot write the replay ({e.strerror or e}); it is in {src}") from None


def _manipulation(args):
    """What the mission moves the objects with: the platform on the robot's back, unless --no-platform."""
    from youbot_drake.autonomy.mission.manipulate import ManipulationSettings

    return ManipulationSettings(use_platform=args.platform, tables=args.tables)


def run_mission(args) -> dict:
    return run_explore(args, manipulate=_manipulation(args))


def _saved_map(args, scenario):
    from youbot_drake.autonomy.mapping.occupancy_grid import OccupancyGrid

    stem = Path(args.map) / "map"
    if not stem.with_suffix(".yaml").exists():
        raise UsageError(f"--map {args.map}: no map.yaml there (write one with `youbot-drake explore --out DIR`)")
    try:
        grid = OccupancyGrid.from_ros_map(stem)
    except ValueError as e:
        raise UsageError(f"--map {args.map}: {e}") from None
    _check_map(args, scenario, grid)
    return grid


def run_manipulate(args) -> dict:
    """The mission from the map in --map (run_explore reads and checks it)."""
    return run_explore(args, manipulate=_manipulation(args))


def run_houses(args) -> dict:
    if args.count < 1:
        raise UsageError(f"--count {args.count}: expected a whole number >= 1")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: expected a whole number >= 0")
    out = _output_dir(args.out)

    from youbot_drake.houses.generate import write_houses

    print(f"{args.count} random houses of seed {args.seed}:", flush=True)
    paths = write_houses(args.count, args.seed, out, report=lambda line: print(line, flush=True))
    print(f"wrote {len(paths)} scenario files and their pictures into {args.out}")
    return {"finished": True}


def run_sweep(args) -> dict:
    from youbot_drake.autonomy.diagram import LOCALIZATION_MILESTONE
    from youbot_drake.sweep.plan import PlanError, parse_seeds, plan_runs, scenario_files

    localizations = [loc.strip() for loc in args.localization.split(",") if loc.strip()]
    for loc in localizations or [args.localization]:
        if loc not in LOCALIZATION_MILESTONE:
            raise UsageError(f"--localization {args.localization}: expected a comma-separated list of "
                             f"{', '.join(LOCALIZATION_MILESTONE)}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: expected a whole number >= 1")
    _check_tables(args)
    default_time = 600.0 if args.command_to_run == "explore" else 1200.0
    max_sim_time = _seconds("--max-sim-time", default_time if args.max_sim_time is None else args.max_sim_time)
    # A run slower than half real time (a loaded machine runs at 1-6x) is taken as hung.
    timeout = _seconds("--timeout", args.timeout) if args.timeout is not None else 2 * max_sim_time + 120
    plan_latency = _plan_latency(args.plan_latency)
    try:
        seeds = parse_seeds(args.seeds)
        files = scenario_files(args.scenarios)
    except PlanError as e:
        raise UsageError(str(e)) from None
    for f in files:  # a scenario that cannot be used is the user's mistake: before any run
        scenario = load_scenario(f)
        for loc in localizations:
            _check_for_mission(argparse.Namespace(scenario=str(f)), scenario, loc)
    out = _output_dir(args.out)
    specs = plan_runs(files, seeds, localizations, args.command_to_run, args.tables, max_sim_time, timeout,
                      plan_latency)

    from youbot_drake.sweep.engine import run_on_ray
    from youbot_drake.sweep.report import collect_rows, write_reports

    workers = args.workers or os.cpu_count() or 1
    try:
        ran = run_on_ray(specs, out, workers, args.address, progress=not args.no_progress,
                         log=lambda line: print(line, flush=True))
    except PlanError as e:
        raise UsageError(str(e)) from None
    rows = collect_rows(specs, out)
    where = f"cluster {args.address}" if args.address else f"local, {workers} worker{'s' * (workers > 1)}"
    write_reports(out, rows, {"engine": "ray", "where": where, **ran})
    ok = sum(bool(r["success"]) for r in rows)
    print(f"{ok} of {len(rows)} runs succeeded; wall time {ran['wall_time_s']:.0f} s; wrote {args.out}/summary.csv, "
          "summary.json, report.md, report.png")
    if ran["interrupted"]:
        print("youbot-drake sweep: interrupted (Ctrl-C); the finished runs are kept, the next sweep skips them",
              file=sys.stderr)
    return {"finished": True, "interrupted": ran["interrupted"]}


def _check_tables(args) -> None:
    """--tables: easy (table 1's objects, 2.i) or all (both source tables, 2.ii)."""
    tables = getattr(args, "tables", "all")
    if tables not in TABLE_CHOICES:
        raise UsageError(f"--tables {tables}: expected one of {', '.join(TABLE_CHOICES)}")


def run_teleop(args) -> dict:
    scenario = load_scenario(args.scenario)
    _check_for_mission(args, scenario, "gps")
    if args.duration is not None:
        _seconds("--duration", args.duration)

    from youbot_drake.teleop import bindings, run_teleop as teleop
    from youbot_drake.visualization import make_meshcat

    meshcat = make_meshcat()
    print(f"Meshcat: {meshcat.web_url()}", flush=True)
    print(bindings(), flush=True)
    print("Ctrl-C to quit" if args.duration is None else f"for {args.duration:g} s simulated", flush=True)
    simulated = teleop(scenario, meshcat, duration_s=args.duration)
    print(f"teleop: {simulated:.1f} s driven", flush=True)
    return {}


class _Parser(argparse.ArgumentParser):
    """argparse's mistakes in one line, like the others (its default prints the usage too)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="youbot-drake", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sim = commands.add_parser("sim", help="build the station, drive a short scripted motion, write metrics")
    sim.add_argument("--scenario", default="house_2022",
                     help=f"a scenario name ({', '.join(available_scenarios())}) or a YAML file")
    sim.add_argument("--duration", type=float, default=10.0, help="simulated seconds (default 10)")
    sim.add_argument("--out", default="out/sim", help="output folder (default out/sim)")
    sim.add_argument("--record", metavar="FILE.html", help="write a Meshcat replay that opens in a browser")
    sim.add_argument("--meshcat", action="store_true", help=MESHCAT_HELP)
    sim.set_defaults(run=run_sim)

    explore = commands.add_parser("explore", help="explore and map the house on its own")
    explore.add_argument("--localization", default="gps",
                         help="how the robot knows its pose: gps (1.i), beacons (1.ii), beacons-5m (1.iii), "
                              "slam (1.iv)")
    explore.add_argument("--scenario", default="house_2022",
                         help=f"a scenario name ({', '.join(available_scenarios())}) or a YAML file")
    explore.add_argument("--out", default="out/explore", help="output folder (default out/explore)")
    explore.add_argument("--seed", type=int, default=None,
                         help="seeds the sensors' noise (default: the scenario's seed, 0 if it has none)")
    explore.add_argument("--max-sim-time", type=float, default=600.0, help="simulated seconds at most (default 600)")
    explore.add_argument("--record", metavar="FILE.html", help="write a Meshcat replay that opens in a browser")
    explore.add_argument("--meshcat", action="store_true", help=MESHCAT_HELP)
    explore.add_argument("--plan-latency", type=float, default=0.0, metavar="S", help=PLAN_LATENCY_HELP)
    explore.set_defaults(run=run_explore)

    for name, run, text, localization, time_limit in (
            ("run", run_mission, "the whole mission: explore, then move the objects (2.i, 2.ii)", "beacons", 1200.0),
            ("manipulate", run_manipulate, "the mission from a saved map: tables and objects only", "beacons", 900.0)):
        command = commands.add_parser(name, help=text)
        if name == "manipulate":
            command.add_argument("--map", required=True, metavar="DIR",
                                 help="a folder with map.yaml + map.pgm written by `youbot-drake explore`")
        command.add_argument("--localization", default=localization,
                             help=f"gps (1.i), beacons (1.ii), beacons-5m (1.iii), slam (1.iv); default {localization}")
        command.add_argument("--scenario", default="house_2022",
                             help=f"a scenario name ({', '.join(available_scenarios())}) or a YAML file")
        command.add_argument("--out", default=f"out/{name}", help=f"output folder (default out/{name})")
        command.add_argument("--seed", type=int, default=None,
                             help="seeds the sensors' noise (default: the scenario's seed, 0 if it has none)")
        command.add_argument("--max-sim-time", type=float, default=time_limit,
                             help=f"simulated seconds at most (default {time_limit:g})")
        command.add_argument("--record", metavar="FILE.html", help="write a Meshcat replay that opens in a browser")
        command.add_argument("--meshcat", action="store_true", help=MESHCAT_HELP)
        command.add_argument("--tables", choices=TABLE_CHOICES, default="all",
                             help="all: both source tables' objects (2.i and 2.ii, the default); easy: the easy table's only (2.i)")
        command.add_argument("--platform", action=argparse.BooleanOptionalAction, default=True,
                             help="stage up to three objects on the robot's back platform and carry four a trip "
                                  "(default; --no-platform: one at a time, in hand)")
        if name == "run":
            command.add_argument("--plan-latency", type=float, default=0.0, metavar="S", help=PLAN_LATENCY_HELP)
        command.set_defaults(run=run)

    houses = commands.add_parser("houses", help="write random houses (scenario files and pictures)")
    houses.add_argument("--count", type=int, default=10, help="how many houses (default 10)")
    houses.add_argument("--seed", type=int, default=0, help="the same seed writes the same houses (default 0)")
    houses.add_argument("--out", default="out/houses", help="output folder (default out/houses)")
    houses.set_defaults(run=run_houses)

    sweep = commands.add_parser("sweep", help="run many scenarios x seeds x localisations as tasks on Ray")
    sweep.add_argument("--scenarios", nargs="+", required=True, metavar="FILE|DIR",
                       help="scenario files, folders of them (every *.yaml) or scenario names")
    sweep.add_argument("--seeds", default="0", help="seeds, as 0-9 or 0,3,5-7 (default 0)")
    sweep.add_argument("--localization", default="gps", help="comma-separated: gps,beacons,beacons-5m (default gps)")
    sweep.add_argument("--command", dest="command_to_run", choices=("explore", "run"), default="explore",
                       help="what each run is: explore (1.i-1.iii) or run, the whole mission (default explore)")
    sweep.add_argument("--tables", choices=TABLE_CHOICES, default="all", help="for --command run (default all)")
    sweep.add_argument("--max-sim-time", type=float, default=None,
                       help="simulated seconds at most per run (default: the command's, 600 or 1200)")
    sweep.add_argument("--timeout", type=float, default=None,
                       help="wall seconds at most per run before it counts as hung (default 2 x max-sim-time + 120)")
    sweep.add_argument("--workers", type=int, default=None, help="local Ray: runs at once (default: the cores)")
    sweep.add_argument("--address", default=None, help="a Ray cluster's address (ray://HOST:10001 or auto)")
    sweep.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument("--plan-latency", type=float, default=0.0, metavar="S", help=PLAN_LATENCY_HELP)
    sweep.set_defaults(run=run_sweep)

    teleop = commands.add_parser("teleop", help="drive the youBot by hand in Meshcat; the map builds as you drive")
    teleop.add_argument("--scenario", default="house_2022",
                        help=f"a scenario name ({', '.join(available_scenarios())}) or a YAML file")
    teleop.add_argument("--duration", type=float, default=None,
                        help="simulated seconds, then stop (default: until Ctrl-C)")
    teleop.set_defaults(run=run_teleop)
    return parser


# The signals received during the run, in order. A signal's exception raised while pybind11
# converts a call's arguments is taken for a failed conversion and comes out as a TypeError
# (seen on a loaded machine: SIGTERM during FixValue); main() knows it was the signal by this.
_received: list[int] = []


def _on_signal(signum, frame):
    _received.append(signum)
    raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    _received.clear()
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            metrics = args.run(args)
        except Exception:
            if not _received:
                raise
            raise (KeyboardInterrupt() if _received[0] == signal.SIGINT else Terminated()) from None
    except (ScenarioError, UsageError, OutputError) as e:
        print(f"youbot-drake {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"youbot-drake {args.command}: interrupted (Ctrl-C); nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        print(f"youbot-drake {args.command}: terminated (SIGTERM); nothing written", file=sys.stderr)
        return EXIT_TERMINATED
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if metrics.get("interrupted"):
        return EXIT_INTERRUPTED
    if metrics.get("failure") or not metrics.get("finished", True):
        return EXIT_MISSION_FAILED
    return 0
