"""SLAM offline (milestone 1.iv): record a run's sensor readings once, replay the SLAM core on
them as often as needed.

    python -m benchmarks.slam_replay record --scenario house_2022 --localization gps --out FILE.npz
    python -m benchmarks.slam_replay replay FILE.npz
    python -m benchmarks.slam_replay mapper FILE.npz --scenario house_2022 [--interleave 1 2 3]

`record` drives an exploration (by default with GPS, so the path does not depend on the SLAM
being tuned) and logs, every control period, what 1.iv lets the robot read (odometry.pose and the
lidar) beside the true pose. `replay` runs estimation.slam.Slam on the readings and prints the
pose error (in the world, through the true start pose), the loop closures, and the core's time
per period. The estimate does not steer the recorded run: a replay measures the estimator on
a fixed path, not the whole loop. `mapper` draws the recorded scans at the true poses (a GPS
recording: the world frame) with each MapperSettings.ray_interleave given, and prints the map's
coverage, precision and recall against the true map, and the drawing's time per period.
"""

import argparse
import math
import time

import numpy as np


def record(scenario_name: str, localization: str, out: str, max_sim_time_s: float, seed: int) -> None:
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import VectorLogSink

    from youbot_drake.autonomy.diagram import LOCALIZATION_MILESTONE, connect_autonomy, make_autonomy
    from youbot_drake.station.scenario import load_scenario
    from youbot_drake.station.simulation import StationSimulation
    from youbot_drake.station.station import make_station

    scenario = load_scenario(scenario_name)
    scenario.seed = seed
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario))
    autonomy = builder.AddSystem(make_autonomy(localization, scenario.control_period_s, seed=seed,
                                               num_beacons=len(scenario.house.beacons)))
    connect_autonomy(builder, station, autonomy, LOCALIZATION_MILESTONE[localization])
    period = scenario.control_period_s
    logs = {}
    for name in ("odometry.pose", "hokuyo.ranges", "hokuyo.hit", "hokuyo.angles", "ground_truth.youbot_pose"):
        port = station.GetOutputPort(name)
        # Logged just after the estimator would read them (ticks.ESTIMATOR_S): the same readings.
        logs[name] = builder.AddSystem(VectorLogSink(port.size(), publish_period=period))
        builder.Connect(port, logs[name].get_input_port())
    sim = StationSimulation(builder.Build(), station, scenario)
    mission_system = autonomy.GetSubsystemByName("mission")
    mission_context = mission_system.GetMyContextFromRoot(sim.context)
    while sim.time < max_sim_time_s:
        sim.advance_to(sim.time + 5.0)
        if mission_system.mission(mission_context).finished:
            break
    data = {name.replace(".", "_"): log.FindLog(sim.context).data() for name, log in logs.items()}
    start = np.array([*scenario.robot_start.xy_m, math.radians(scenario.robot_start.yaw_deg)])
    np.savez_compressed(out, start=start, period=period, **data)
    print(f"wrote {out}: {data['odometry_pose'].shape[1]} periods")


def replay(path: str, settings=None, quiet: bool = False) -> dict:
    from youbot_drake.autonomy.estimation.slam import Slam, SlamSettings
    from youbot_drake.planar import compose, wrap_angle

    d = np.load(path)
    slam = Slam(settings or SlamSettings())
    angles = d["hokuyo_angles"][:, -1]
    # A log at the start of period k holds the sensors of period k - 1 (they sample 0.5 ms in)
    # and the true pose at period k: readings in column k were taken at the true pose k - 1.
    odometry, ranges, hit, truth = d["odometry_pose"], d["hokuyo_ranges"], d["hokuyo_hit"], d["ground_truth_youbot_pose"]
    errors, yaw_errors, ticks, closures_at = [], [], [], []
    for k in range(1, odometry.shape[1]):
        start = time.perf_counter()
        before = slam.loop_closures
        pose = slam.step(odometry[:, k], angles, ranges[:, k], hit[:, k])
        ticks.append(time.perf_counter() - start)
        if slam.loop_closures > before:
            closures_at.append(k)
        world = compose(d["start"], pose)
        errors.append(math.hypot(*(world[:2] - truth[:2, k - 1])))
        yaw_errors.append(float(wrap_angle(world[2] - truth[2, k - 1])))
    errors, yaw_errors, ticks = np.array(errors), np.array(yaw_errors), np.array(ticks)
    out = {"pose_rmse_m": float(np.sqrt(np.mean(errors**2))), "pose_max_m": float(errors.max()),
           "yaw_rmse_deg": math.degrees(float(np.sqrt(np.mean(yaw_errors**2)))),
           "loop_closures": slam.loop_closures, "optimizations": slam.optimizations, "keyframes": len(slam.keyframes),
           "searches": slam.searches, "tick_ms_median": float(np.median(ticks) * 1e3),
           "tick_ms_p95": float(np.percentile(ticks, 95) * 1e3), "errors": errors, "yaw_errors": yaw_errors,
           "closures_at": closures_at, "slam": slam}
    if not quiet:
        print({k: v for k, v in out.items() if not isinstance(v, (np.ndarray, list)) and k != "slam"})
    return out


def mapper(path: str, scenario_name: str, interleaves=(1, 2, 3)) -> dict:
    from youbot_drake.autonomy.mapping.mapper import MapperSettings, sensor_pose
    from youbot_drake.autonomy.mapping.occupancy_grid import OccupancyGrid
    from youbot_drake.evaluation.true_map import map_quality, true_map
    from youbot_drake.station.scenario import load_scenario

    d = np.load(path)
    truth_map = true_map(load_scenario(scenario_name))
    angles = d["hokuyo_angles"][:, -1]
    truth, ranges, hit = d["ground_truth_youbot_pose"], d["hokuyo_ranges"], d["hokuyo_hit"] > 0.5
    s = MapperSettings()
    out = {}
    for k in interleaves:
        grid, ticks = OccupancyGrid(s.grid), []
        for i in range(1, truth.shape[1]):  # as the Mapper does (readings of column i: true pose i - 1)
            first = (i - 1) % k
            start = time.perf_counter()
            grid.update_scan(sensor_pose(truth[:, i - 1]), angles[first::k], ranges[first::k, i], hit[first::k, i],
                             s.max_range_m)
            grid.clear_disc(truth[:2, i - 1], s.footprint_radius_m)
            ticks.append(time.perf_counter() - start)
        quality = map_quality(truth_map, grid.free(), grid.occupied())
        out[k] = {**{key: round(v, 4) for key, v in quality.items() if isinstance(v, float)},
                  "tick_ms_median": round(float(np.median(ticks) * 1e3), 3)}
        print(f"ray_interleave {k}: {out[k]}")
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    r = sub.add_parser("record")
    r.add_argument("--scenario", default="house_2022")
    r.add_argument("--localization", default="gps")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--max-sim-time", type=float, default=400.0)
    r.add_argument("--out", required=True)
    p = sub.add_parser("replay")
    p.add_argument("file")
    m = sub.add_parser("mapper")
    m.add_argument("file")
    m.add_argument("--scenario", default="house_2022")
    m.add_argument("--interleave", type=int, nargs="+", default=[1, 2, 3])
    args = parser.parse_args(argv)
    if args.what == "record":
        record(args.scenario, args.localization, args.out, args.max_sim_time, args.seed)
    elif args.what == "mapper":
        mapper(args.file, args.scenario, args.interleave)
    else:
        replay(args.file)


if __name__ == "__main__":
    main()
