"""Exploration benchmark (milestones 1.i-1.iv): full runs, measured.

    python -m benchmarks.exploration [--localization gps] [--seeds 0 1 2] [--scenarios house_2022 house_diagonal]
                                     [--baseline REV] [--plan-latency S]

Each run is `youbot-drake explore` (runs/explore.py) to completion or the time limit; the
table compares every figure with the issue's targets and the whole report goes to
out/bench/exploration_<localization>.json. With --baseline REV each run is run first by REV's
code (benchmarks/baseline.py), and the report compares the two.
"""

import argparse
from pathlib import Path

from benchmarks.baseline import baseline_tree, compare, run_baseline
from benchmarks.report import report_runs, write_report
from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario

TARGETS = {  # (metric, test, target): the navigation issue's, for 1.i with GPS
    "gps": [("finished", lambda v: v is True, "true"), ("coverage", lambda v: v >= 0.99, ">= 0.99"),
            ("occupied_precision", lambda v: v >= 0.95, ">= 0.95"), ("occupied_recall", lambda v: v >= 0.95, ">= 0.95"),
            ("collisions", lambda v: v == 0, "0"), ("sim_time_s", lambda v: v <= 180, "<= 180"),
            ("tick_ms_median", lambda v: v < 5, "< 5"), ("realtime_factor", lambda v: v >= 5, ">= 5")],
    # The localization issue's, for 1.ii and 1.iii (pose_vs_trilateration: pose_rmse / trilateration_rmse).
    "beacons": [("finished", lambda v: v is True, "true"), ("coverage", lambda v: v >= 0.99, ">= 0.99"),
                ("occupied_precision", lambda v: v >= 0.95, ">= 0.95"),
                ("occupied_recall", lambda v: v >= 0.95, ">= 0.95"),
                ("pose_vs_trilateration", lambda v: v <= 0.5, "<= 0.5"), ("collisions", lambda v: v == 0, "0"),
                ("tick_ms_median", lambda v: v < 5, "< 5")],
    "beacons-5m": [("finished", lambda v: v is True, "true"), ("coverage", lambda v: v >= 0.98, ">= 0.98"),
                   ("pose_rmse_m", lambda v: v <= 0.05, "<= 0.05"),
                   ("pose_rmse_localized_m", lambda v: v <= 0.05, "<= 0.05 (after the localize phase)"),
                   ("collisions", lambda v: v == 0, "0"),
                   ("tick_ms_median", lambda v: v < 5, "< 5")],
    # The SLAM issue's, for 1.iv (the start is known exactly in the map frame: nothing is excused).
    "slam": [("finished", lambda v: v is True, "true"), ("coverage", lambda v: v >= 0.99, ">= 0.99"),
             ("occupied_precision", lambda v: v >= 0.95, ">= 0.95"),
             ("occupied_recall", lambda v: v >= 0.95, ">= 0.95"),
             ("pose_rmse_m", lambda v: v <= 0.05, "<= 0.05"), ("yaw_rmse_deg", lambda v: v <= 1.0, "<= 1"),
             ("collisions", lambda v: v == 0, "0"), ("tick_ms_median", lambda v: v <= 5, "<= 5")],
}
# Compared with --baseline: the speed, and what must not change.
BASELINE_COLUMNS = ["realtime_factor", "wall_time_s", "sim_time_s", "coverage", "occupied_precision",
                    "occupied_recall", "collisions", "pose_rmse_m"]
COLUMNS = ["finished", "sim_time_s", "coverage", "coverage_strict", "occupied_precision", "occupied_recall",
           "collisions", "path_length_m", "tick_ms_median", "tick_ms_p95", "realtime_factor", "pose_rmse_m",
           "pose_p95_m", "yaw_rmse_deg", "trilateration_rmse_m", "pose_vs_trilateration", "localized_at_s",
           "pose_rmse_localized_m", "pose_max_localized_m", "loop_closures", "graph_optimizations"]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--localization", default="gps")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--scenarios", nargs="+", default=["house_2022", "house_diagonal"])
    parser.add_argument("--max-sim-time", type=float, default=400.0)
    parser.add_argument("--out", default="out/bench")
    parser.add_argument("--baseline", metavar="REV", help="also run REV's code, alternating with this tree's")
    parser.add_argument("--plan-latency", type=float, default=0.0, metavar="S",
                        help="this tree's exploration plans on the second core, taken S s later (default 0)")
    args = parser.parse_args(argv)
    old_tree = baseline_tree(args.baseline) if args.baseline else None
    old_runs = []
    out = Path(args.out)
    runs = []
    for name in args.scenarios:
        seeds = args.seeds if name == args.scenarios[0] else args.seeds[:1]
        for seed in seeds:
            if old_tree is not None:
                print(f"{name}, seed {seed}, {args.baseline}:", flush=True)
                old = run_baseline(old_tree, "benchmarks.exploration", [
                    "--localization", args.localization, "--seeds", str(seed), "--scenarios", name,
                    "--max-sim-time", str(args.max_sim_time)], f"exploration_{args.localization}")
                old_runs.append(old["runs"][0])
            print(f"{name}, seed {seed}:", flush=True)
            run_out = out / f"exploration_{args.localization}" / f"{name}_seed{seed}"
            metrics = run_exploration(load_scenario(name), run_out, ExploreOptions(
                localization=args.localization, seed=seed, max_sim_time_s=args.max_sim_time, progress_every_s=30,
                plan_latency_s=args.plan_latency))
            tri = metrics.get("trilateration_rmse_m", float("nan"))
            metrics["pose_vs_trilateration"] = metrics["pose_rmse_m"] / tri if tri == tri and tri > 0 else float("nan")
            metrics.setdefault("trilateration_rmse_m", float("nan"))
            for key in ("loop_closures", "graph_optimizations"):  # SLAM's alone
                metrics.setdefault(key, float("nan"))
            runs.append(metrics)
    report_runs(out, f"exploration_{args.localization}", f"exploration with {args.localization}", runs,
                TARGETS.get(args.localization, []), COLUMNS)
    if old_tree is not None:
        medians = compare(f"exploration with {args.localization} against {args.baseline}", old_runs, runs,
                          BASELINE_COLUMNS, ("scenario", "seed"))
        write_report(out, f"exploration_{args.localization}_baseline",
                     {"rev": args.baseline, "baseline_runs": old_runs, "runs": runs, "median": medians})


if __name__ == "__main__":
    main()
