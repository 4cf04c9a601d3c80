"""The station's real-time factor: the youBot driving through house_2022 at 0.5 m/s.

    python -m benchmarks.station_speed [--runs 3] [--duration 60] [--out out/bench] [--baseline REV]

The route follows the south room back and forth (ground truth steers it: this measures the
world, not the robot's program), arm at rest. The default station scans with the lidar at
20 Hz (the scenario's default); the camera captures on request, and nothing requests here.
"sensors idle" sets both sensors' periods to 1e6 s (one scan at the start), so the difference
between the two is what the lidar costs. Each configuration runs several times; the report
gives the median and the spread, and the ratios measured in the same session. With
--baseline REV each round of the three configurations runs first with REV's code, then with
this tree's (benchmarks/baseline.py), and the report compares the two.
"""

import argparse
import statistics
import time

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from youbot_drake.station.scenario import load_scenario
from youbot_drake.station.simulation import StationSimulation
from youbot_drake.station.station import make_station

from benchmarks.baseline import baseline_tree, run_baseline
from benchmarks.report import write_report

SPEED_M_S = 0.5
# East-west along the south room, clear of tables 1 and 2 (y = -6 +/- 0.4).
ROUTE_X = [6.0, -6.5, 6.0, -6.5]


IDLE_PERIOD_S = 1e6
DEFAULT = "driving, lidar at 20 Hz, objects sleep (default)"
IDLE = "driving, sensors idle, objects sleep"
FULL = "driving, lidar at 20 Hz, full physics"


def drive_route(duration_s: float, sleep_objects: bool, time_step: float | None = None,
                sensors_idle: bool = False) -> dict:
    scenario = load_scenario("house_2022")
    if time_step:
        scenario.plant_config.time_step = time_step
    if sensors_idle:
        scenario.sensors.lidar.period_s = IDLE_PERIOD_S
        scenario.sensors.camera.period_s = IDLE_PERIOD_S
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario))
    sim = StationSimulation(builder.Build(), station, scenario, sleep_objects=sleep_objects)
    drive = station.GetInputPort("youbot.drive_command")
    pose = station.GetOutputPort("ground_truth.youbot_pose")
    y_line = scenario.robot_start.xy_m[1]
    leg = [0]
    travelled = [0.0, None]

    def steer(sim):
        x, y, yaw = pose.Eval(sim.station_context)
        if travelled[1] is not None:
            travelled[0] += np.hypot(x - travelled[1][0], y - travelled[1][1])
        travelled[1] = (x, y)
        goal = np.array([ROUTE_X[leg[0] % len(ROUTE_X)], y_line])
        error = goal - (x, y)
        if np.linalg.norm(error) < 0.2:
            leg[0] += 1
        v_world = error / max(np.linalg.norm(error), 1e-9) * min(SPEED_M_S, 1.5 * np.linalg.norm(error))
        c, s = np.cos(yaw), np.sin(yaw)
        drive.FixValue(sim.station_context, [c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1], 0.0])

    start = time.perf_counter()
    sim.advance_to(duration_s, steer)
    wall = time.perf_counter() - start
    return {"wall_time_s": wall, "realtime_factor": duration_s / wall, "path_m": travelled[0]}


def median_of(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--out", default="out/bench")
    parser.add_argument("--baseline", metavar="REV", help="also run REV's code, alternating with this tree's")
    args = parser.parse_args(argv)
    configs = {
        DEFAULT: dict(sleep_objects=True),
        IDLE: dict(sleep_objects=True, sensors_idle=True),
        FULL: dict(sleep_objects=False),
    }
    old_tree = baseline_tree(args.baseline) if args.baseline else None
    runs = {label: [] for label in configs}
    old_runs = {label: [] for label in configs}
    # Round by round: each configuration once, REV's code before this tree's.
    for i in range(args.runs):
        if old_tree is not None:
            old = run_baseline(old_tree, "benchmarks.station_speed", ["--runs", "1", "--duration", str(args.duration)],
                               "station_speed")
            for label in configs:
                old_runs[label].append(old[label]["runs"][0])
                print(f"  {label} run {i + 1}, {args.baseline}: {old_runs[label][-1]['realtime_factor']:.1f}x real time",
                      flush=True)
        for label, kwargs in configs.items():
            runs[label].append(drive_route(args.duration, **kwargs))
            print(f"  {label} run {i + 1}: {runs[label][-1]['realtime_factor']:.1f}x real time, "
                  f"{runs[label][-1]['path_m']:.1f} m driven", flush=True)
    results = {label: {"runs": r, "median_realtime_factor": median_of(r, "realtime_factor")} for label, r in runs.items()}
    print(f"\nstation real-time factor, {args.duration:g} s simulated at 0.5 m/s, median of {args.runs}:")
    for label, r in results.items():
        factors = [x["realtime_factor"] for x in r["runs"]]
        print(f"  {label:50s} {r['median_realtime_factor']:6.1f}x  (runs: {', '.join(f'{f:.1f}' for f in factors)})")
    rtf = {label: r["median_realtime_factor"] for label, r in results.items()}
    print(f"  sleeping objects / full physics: {rtf[DEFAULT] / rtf[FULL]:.2f}x")
    # Wall time per simulated second, idle vs scanning: the lidar's share, per scan at 20 Hz.
    per_scan_ms = (1 / rtf[DEFAULT] - 1 / rtf[IDLE]) / 20 * 1e3
    print(f"  the lidar at 20 Hz: {rtf[IDLE] / rtf[DEFAULT]:.2f}x slower than idle, "
          f"{per_scan_ms:.1f} ms of wall time per scan")
    if old_tree is not None:
        print(f"\nagainst {args.baseline} (the same rounds, alternated):")
        for label in configs:
            old = median_of(old_runs[label], "realtime_factor")
            results[label]["baseline"] = {"rev": args.baseline, "runs": old_runs[label], "median_realtime_factor": old}
            print(f"  {label:50s} {old:6.1f}x -> {rtf[label]:6.1f}x   x{rtf[label] / old:.2f}  "
                  "(old runs: " + ", ".join(f"{r['realtime_factor']:.1f}" for r in old_runs[label]) + ")")
    write_report(args.out, "station_speed", results)


if __name__ == "__main__":
    main()
