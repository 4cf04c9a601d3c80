"""Speed of the lidar-against-the-map cores (estimation/scan_matching.py) on a house-sized grid.

    python -m benchmarks.scan_matching_speed [--repeats 30] [--size-m 16] [--out out/bench]

The house, the lidar and the drive are planning_speed's (a 15 x 15 m house of rooms, corridors
and three tables; 512 rays over 240 deg, 5 m; scans ray-cast in 1 cm steps). The map is built
with update_scan along the drive at the true poses. Measured, as medians:
- building the LikelihoodField, on the map half-way through the drive and at its end;
- scan_log_likelihood of one scan for 1000 poses x 64 rays (a particle filter's update),
  bilinear, nearest and surface lookups, and with the beacon estimator's settings (32 rays,
  surface, grazing rays left out);
- match_scan (window +- 0.3 m, +- 0.1 rad) from guesses 0.2 m and 4 deg off the true pose, on
  scans along the drive, with the errors of the matches, and the errors' Mahalanobis distance
  in each match's covariance (is the tempered covariance honest?). Along a corridor a match
  may miss by up to the window: its covariance says so. The house's wall faces lie on cell
  edges, which update_scan maps half a cell to their +x / +y side, and the ray caster's 1 cm
  steps put endpoints up to 1 cm behind the faces: errors of a few centimetres are the map's.
The control tick's budget is 50 ms; the field is to be rebuilt about once a second.
"""

import argparse
import math
import statistics
import time

import numpy as np

from benchmarks.planning_speed import RANGE_M, cast, house_map, lidar_angles, route_poses
from benchmarks.report import write_report
from youbot_drake.autonomy.estimation.beacons import ScanMatchingSettings
from youbot_drake.autonomy.estimation.scan_matching import LikelihoodField, match_scan, scan_log_likelihood
from youbot_drake.autonomy.mapping.mapper import sensor_pose
from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid


def median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--size-m", type=float, default=16.0, help="the grid's side (m), centred on the house")
    parser.add_argument("--particles", type=int, default=1000)
    parser.add_argument("--matches", type=int, default=40, help="scans along the drive to match")
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)

    # Hits tracked, as the mapper does when the estimator matches scans ("surface" lookups).
    grid = OccupancyGrid(GridSettings(resolution_m=0.05, size_m=args.size_m, track_hits=True), (0.0, 0.0))
    truth = house_map(grid)
    angles = lidar_angles()
    poses = np.array(route_poses())
    scans = [cast(truth, grid, sensor_pose(p), angles) for p in poses]

    build_ms = {}
    for k, (pose, (ranges, hit)) in enumerate(zip(poses, scans)):
        grid.update_scan(sensor_pose(pose), angles, ranges, hit, RANGE_M)
        grid.clear_disc(pose[:2], 0.3)
        if k == len(poses) // 2:
            build_ms["half-way through the drive"] = median_ms(lambda: LikelihoodField(grid), args.repeats)
    build_ms["the whole house known"] = median_ms(lambda: LikelihoodField(grid), args.repeats)
    field = LikelihoodField(grid)

    rng = np.random.default_rng(0)
    k = len(poses) // 3
    ranges, hit = scans[k]
    particles = poses[k] + rng.normal(0, [0.1, 0.1, 0.05], size=(args.particles, 3))
    score_ms = {interpolation: median_ms(lambda: scan_log_likelihood(field, particles, angles, ranges, hit,
                                                                     interpolation=interpolation), args.repeats)
                for interpolation in ("bilinear", "nearest", "surface")}
    # The beacon estimator's weighing, with its settings (estimation/beacons.py).
    sm = ScanMatchingSettings()
    estimator_field = LikelihoodField(grid, sm.field)
    estimator_ms = median_ms(lambda: scan_log_likelihood(
        estimator_field, particles, angles, ranges, hit, max_rays=sm.max_rays, effective_rays=sm.effective_rays,
        interpolation=sm.interpolation, min_incidence_rad=sm.min_incidence_rad), args.repeats)

    match_times, xy_errors, yaw_errors, minor_std, major_std, mahalanobis = [], [], [], [], [], []
    for k in np.linspace(0, len(poses) - 1, args.matches).astype(int):
        ranges, hit = scans[k]
        heading = rng.uniform(0, 2 * math.pi)
        guess = poses[k] + np.array([0.2 * math.cos(heading), 0.2 * math.sin(heading),
                                     math.radians(4) * rng.choice([-1.0, 1.0])])
        start = time.perf_counter()
        match = match_scan(field, guess, angles, ranges, hit)
        match_times.append(time.perf_counter() - start)
        xy_errors.append(float(np.hypot(*(match.pose[:2] - poses[k][:2]))))
        yaw_errors.append(abs(math.remainder(match.pose[2] - poses[k][2], 2 * math.pi)))
        major_std.append(match.xy_std_m[0])
        error = match.pose - poses[k]
        error[2] = math.remainder(error[2], 2 * math.pi)
        mahalanobis.append(float(math.sqrt(error @ np.linalg.solve(match.covariance, error))))
        minor_std.append(match.xy_std_m[1])

    report = {
        "grid": {"size_m": args.size_m, "resolution_m": 0.05, "cells": list(grid.shape)},
        "field": {"sigma_m": field.settings.sigma_m, "max_distance_m": field.settings.max_distance_m},
        "field_build_ms": build_ms,
        "scan_log_likelihood_ms": {"poses": args.particles, "rays": 64, **score_ms},
        "estimator_weighing_ms": {"poses": args.particles, "rays": sm.max_rays, "interpolation": sm.interpolation,
                                  "median": estimator_ms},
        "match_scan": {
            "scans": len(match_times),
            "median_ms": statistics.median(match_times) * 1e3,
            "p90_ms": float(np.percentile(match_times, 90) * 1e3),
            "xy_error_m": {"median": statistics.median(xy_errors), "max": max(xy_errors)},
            "yaw_error_deg": {"median": math.degrees(statistics.median(yaw_errors)),
                              "max": math.degrees(max(yaw_errors))},
            "xy_std_major_m_median": statistics.median(major_std),
            "xy_std_minor_m_median": statistics.median(minor_std),
            # The error in the match's own covariance: about 1.5 (a 3-D Gaussian's median) when
            # the covariance is honest, far more when it is overconfident.
            "mahalanobis_error_median": statistics.median(mahalanobis),
        },
    }
    print(f"grid {grid.shape[0]} x {grid.shape[1]} ({args.size_m:g} m at 0.05 m), medians:")
    for label, ms in build_ms.items():
        print(f"  field build, {label}: {ms:.2f} ms")
    for interpolation, ms in score_ms.items():
        print(f"  scan_log_likelihood, {args.particles} poses x 64 rays, {interpolation}: {ms:.2f} ms")
    print(f"  the beacon estimator's weighing ({args.particles} particles x {sm.max_rays} rays, {sm.interpolation}): "
          f"{estimator_ms:.2f} ms")
    m = report["match_scan"]
    print(f"  match_scan: {m['median_ms']:.1f} ms (p90 {m['p90_ms']:.1f} ms); error median "
          f"{m['xy_error_m']['median'] * 100:.1f} cm, max {m['xy_error_m']['max'] * 100:.1f} cm, "
          f"yaw median {m['yaw_error_deg']['median']:.2f} deg, max {m['yaw_error_deg']['max']:.2f} deg; "
          f"Mahalanobis median {m['mahalanobis_error_median']:.2f}")
    write_report(args.out, "scan_matching_speed" if args.size_m == 16.0 else f"scan_matching_speed_{args.size_m:g}m",
                 report)


if __name__ == "__main__":
    main()
