"""The command line: `youbot-drake COMMAND ...` (also `python -m youbot_drake`).

Commands:
  sim      build the station for a scenario, drive a short scripted motion, write metrics
           (and, with --record, a replay).
  explore  the robot explores the house on its own and maps it (1.i with GPS, 1.ii/1.iii
           with beacons through a particle filter);
           writes metrics.json, map.png, map.pgm + map.yaml (and, with --record, a replay).
  run      the whole mission (2.i): explore, find the tables and the target table, move the
           easy table's objects onto it; writes the same files and tables.png.
  manipulate  the mission from a map saved by `explore` (--map DIR): tables and objects only.

A user's mistake (bad scenario, unwritable output folder, missing map) prints one line and
exits 2; a mission the robot gives up on (no three tables on its map, say) writes its outputs,
says why on stderr and exits 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from youbot_drake.station.scenario import ScenarioError, available_scenarios, load_scenario

EXIT_USAGE = 2
EXIT_MISSION_FAILED = 1  # the robot gave up (no three tables on its map, say); metrics say why


class UsageError(Exception):
    """A mistake in what the user asked for; the message says what to do instead."""


def _output_dir(path: str) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise UsageError(f"--out {path}: cannot write there ({e.strerror})") from None
    return out


def run_sim(args) -> dict:
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import VectorLogSink

    from youbot_drake.scripted import scripted_motion
    from youbot_drake.station.simulation import StationSimulation
    from youbot_drake.station.station import make_station
    from youbot_drake.visualization import Replay, make_meshcat

    scenario = load_scenario(args.scenario)
    out = _output_dir(args.out)
    if args.duration <= 0:
        raise UsageError(f"--duration {args.duration}: expected a positive number of seconds")
    meshcat = make_meshcat() if (args.meshcat or args.record) else None
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", flush=True)

    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, meshcat))
    pose_log = builder.AddSystem(VectorLogSink(3, publish_period=scenario.control_period_s))
    builder.Connect(station.GetOutputPort("ground_truth.youbot_pose"), pose_log.get_input_port())
    sim = StationSimulation(builder.Build(), station, scenario)
    replay = Replay(station, meshcat) if args.record else None

    def on_step(sim):
        drive, arm, gripper = scripted_motion(sim.time)
        for port, value in (("drive_command", drive), ("arm_command", arm), ("gripper_command", [gripper])):
            station.GetInputPort(f"youbot.{port}").FixValue(sim.station_context, value)

    wall_start = time.perf_counter()
    for second in range(1, int(np.ceil(args.duration)) + 1):
        sim.advance_to(min(second, args.duration), on_step)
        print(f"  sim {sim.time:6.1f} s / {args.duration:g} s", flush=True)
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
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    print(f"wrote {out / 'metrics.json'}: {sim_time:.1f} s simulated in {wall:.1f} s "
          f"({metrics['realtime_factor']:.1f}x real time)")
    if replay is not None:
        path = replay.write(args.record)
        print(f"wrote {path} (open it in a browser)")
    return metrics


def run_explore(args, manipulate: bool = False, initial_grid=None) -> dict:
    from youbot_drake.autonomy.diagram import LOCALIZATION_MILESTONE
    from youbot_drake.runs.explore import ExploreOptions, run_exploration
    from youbot_drake.visualization import make_meshcat

    if args.localization not in LOCALIZATION_MILESTONE:
        raise UsageError(f"--localization {args.localization}: expected one of {', '.join(LOCALIZATION_MILESTONE)}")
    if args.max_sim_time <= 0:
        raise UsageError(f"--max-sim-time {args.max_sim_time}: expected a positive number of seconds")
    scenario = load_scenario(args.scenario)
    if args.localization != "gps" and len(scenario.house.beacons) < 3:
        raise UsageError(f"--localization {args.localization}: scenario {scenario.name!r} has "
                         f"{len(scenario.house.beacons)} beacons (house.beacons); beacon localization needs 3")
    out = _output_dir(args.out)
    meshcat = make_meshcat() if (args.meshcat or args.record) else None
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    what = "the mission in" if manipulate else "exploring"
    print(f"{what} {scenario.name} with {args.localization} (milestone {LOCALIZATION_MILESTONE[args.localization]}), "
          f"seed {args.seed}", flush=True)
    options = ExploreOptions(localization=args.localization, seed=args.seed, max_sim_time_s=args.max_sim_time,
                             record=args.record, meshcat=meshcat, manipulate=manipulate, initial_grid=initial_grid)
    metrics = run_exploration(scenario, out, options)
    if args.record:
        Path(args.record).parent.mkdir(parents=True, exist_ok=True)
        (out / "replay.html").replace(args.record)
    print(f"{'finished' if metrics['finished'] else 'stopped at the time limit'} after {metrics['sim_time_s']:.1f} s "
          f"simulated ({metrics['realtime_factor']:.1f}x real time): coverage {metrics['coverage']:.3f}, "
          f"occupied precision {metrics['occupied_precision']:.3f} recall {metrics['occupied_recall']:.3f}, "
          f"{metrics['path_length_m']:.1f} m driven, {metrics['collisions']} collisions")
    if manipulate:
        print(f"objects placed {metrics['objects_placed']} of {metrics['objects_total']}, dropped "
              f"{metrics['objects_dropped']}, {metrics['grasp_attempts']} grasp attempts; "
              f"phase {metrics['phases'][-1][1]}")
        print(f"wrote {out}/metrics.json, map.png, tables.png, map.pgm, map.yaml")
        if metrics["failure"]:
            print(f"youbot-drake {args.command}: the mission failed: {metrics['failure']}", file=sys.stderr)
    else:
        print(f"wrote {out}/metrics.json, map.png, map.pgm, map.yaml")
    return metrics


def run_mission(args) -> dict:
    return run_explore(args, manipulate=True)


def run_manipulate(args) -> dict:
    from youbot_drake.autonomy.mapping.occupancy_grid import OccupancyGrid

    stem = Path(args.map) / "map"
    if not stem.with_suffix(".yaml").exists():
        raise UsageError(f"--map {args.map}: no map.yaml there (write one with `youbot-drake explore --out DIR`)")
    try:
        grid = OccupancyGrid.from_ros_map(stem)
    except ValueError as e:
        raise UsageError(f"--map {args.map}: {e}") from None
    return run_explore(args, manipulate=True, initial_grid=grid)


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="youbot-drake", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    sim = commands.add_parser("sim", help="build the station, drive a short scripted motion, write metrics")
    sim.add_argument("--scenario", default="house_2022",
                     help=f"a scenario name ({', '.join(available_scenarios())}) or a YAML file")
    sim.add_argument("--duration", type=float, default=10.0, help="simulated seconds (default 10)")
    sim.add_argument("--out", default="out/sim", help="output folder (default out/sim)")
    sim.add_argument("--record", metavar="FILE.html", help="write a Meshcat replay that opens in a browser")
    sim.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat")
    sim.set_defaults(run=run_sim)

    explore = commands.add_parser("explore", help="explore and map the house on its own")
    explore.add_argument("--localization", default="gps",
                         help="how the robot knows its pose: gps (1.i), beacons (1.ii), beacons-5m (1.iii)")
    explore.add_argument("--scenario", default="house_2022",
                         help=f"a scenario name ({', '.join(available_scenarios())}) or a YAML file")
    explore.add_argument("--out", default="out/explore", help="output folder (default out/explore)")
    explore.add_argument("--seed", type=int, default=0, help="seeds the sensors' noise (default 0)")
    explore.add_argument("--max-sim-time", type=float, default=600.0, help="simulated seconds at most (default 600)")
    explore.add_argument("--record", metavar="FILE.html", help="write a Meshcat replay that opens in a browser")
    explore.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat")
    explore.set_defaults(run=run_explore)

    for name, run, text, localization, time_limit in (
            ("run", run_mission, "the whole mission: explore, then move the objects (2.i)", "beacons", 1200.0),
            ("manipulate", run_manipulate, "the mission from a saved map: tables and objects only", "beacons", 900.0)):
        command = commands.add_parser(name, help=text)
        if name == "manipulate":
            command.add_argument("--map", required=True, metavar="DIR",
                                 help="a folder with map.yaml + map.pgm written by `youbot-drake explore`")
        command.add_argument("--localization", default=localization,
                             help=f"gps (1.i), beacons (1.ii), beacons-5m (1.iii); default {localization}")
        command.add_argument("--scenario", default="house_2022",
                             help=f"a scenario name ({', '.join(available_scenarios())}) or a YAML file")
        command.add_argument("--out", default=f"out/{name}", help=f"output folder (default out/{name})")
        command.add_argument("--seed", type=int, default=0, help="seeds the sensors' noise (default 0)")
        command.add_argument("--max-sim-time", type=float, default=time_limit,
                             help=f"simulated seconds at most (default {time_limit:g})")
        command.add_argument("--record", metavar="FILE.html", help="write a Meshcat replay that opens in a browser")
        command.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat")
        command.set_defaults(run=run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        metrics = args.run(args)
    except (ScenarioError, UsageError) as e:
        print(f"youbot-drake {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_MISSION_FAILED if metrics.get("failure") else 0
