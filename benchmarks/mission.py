"""The whole mission's benchmark (milestone 2.i): `youbot-drake run`, measured.

    python -m benchmarks.mission [--localization gps beacons] [--seeds 0 1 2] [--scenarios house_2022 house_diagonal]
                                 [--tables easy|all] [--baseline REV]

Each run is the whole mission (runs/explore.py with manipulate): explore, find the tables,
find the target with the camera, move the easy table's objects onto it (--tables all: the
packed table's too, milestone 2.ii, against that issue's targets). The first scenario
runs every seed, the others the first seed. The table compares every figure with the
issue's targets; the report goes to out/bench/mission.json. With --baseline REV each run is run
first by REV's code (benchmarks/baseline.py), and the report compares the two.
"""

import argparse
from pathlib import Path

from benchmarks.baseline import baseline_tree, compare, run_baseline
from benchmarks.report import report_runs, write_report
from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario

TARGETS = [  # (metric, test, target): the manipulation issues' (#12: the easy table in 450 s)
    ("objects_placed", lambda v: v == 5, "5 of 5"), ("objects_dropped", lambda v: v == 0, "0"),
    ("objects_knocked_over", lambda v: v == 0, "0"),
    ("sim_time_s", lambda v: v <= 450, "<= 450"), ("realtime_factor", lambda v: v >= 3, ">= 3"),
]
TARGETS_ALL = [  # the packed table's issue (13): both tables, with the back platform
    ("objects_placed", lambda v: v == 10, "10 of 10"), ("objects_dropped", lambda v: v == 0, "0"),
    ("objects_knocked_over", lambda v: v == 0, "0"), ("sim_time_s", lambda v: v <= 800, "<= 800"),
]
# Compared with --baseline: the speed, and what must not change.
BASELINE_COLUMNS = ["realtime_factor", "wall_time_s", "sim_time_s", "objects_placed", "objects_dropped",
                    "coverage", "occupied_precision", "collisions"]
COLUMNS = ["objects_placed", "objects_dropped", "objects_knocked_over", "grasp_attempts", "sim_time_s",
           "explored_at_s", "wall_time_s", "realtime_factor", "coverage", "occupied_precision", "collisions",
           "tick_ms_median", "pose_rmse_m"]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--localization", nargs="+", default=["gps", "beacons"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--scenarios", nargs="+", default=["house_2022", "house_diagonal"])
    parser.add_argument("--max-sim-time", type=float, default=1200.0)
    parser.add_argument("--tables", choices=("easy", "all"), default="easy")
    parser.add_argument("--out", default="out/bench")
    parser.add_argument("--baseline", metavar="REV", help="also run REV's code, alternating with this tree's")
    args = parser.parse_args(argv)
    if args.baseline and args.tables != "easy":
        parser.error("--baseline: compares the easy table's mission only (older revisions have no --tables all)")
    old_tree = baseline_tree(args.baseline) if args.baseline else None
    old_runs = []
    out = Path(args.out)
    runs = []
    for localization in args.localization:
        for name in args.scenarios:
            for seed in (args.seeds if name == args.scenarios[0] else args.seeds[:1]):
                if old_tree is not None:
                    print(f"{name}, {localization}, seed {seed}, {args.baseline}:", flush=True)
                    old = run_baseline(old_tree, "benchmarks.mission", [
                        "--localization", localization, "--seeds", str(seed), "--scenarios", name,
                        "--max-sim-time", str(args.max_sim_time)], "mission")
                    old_runs.append(old["runs"][0])
                print(f"{name}, {localization}, seed {seed}:", flush=True)
                m = run_exploration(load_scenario(name), out / "mission" / f"{name}_{localization}_seed{seed}",
                                    ExploreOptions(localization=localization, seed=seed,
                                                   manipulate=ManipulationSettings(tables=args.tables),
                                                   max_sim_time_s=args.max_sim_time, progress_every_s=60))
                m["explored_at_s"] = next((t for t, p in m["phases"] if p == "navigation_finished"), float("nan"))
                print(f"  placed {m['objects_placed']} of {m['objects_total']}, dropped {m['objects_dropped']}, "
                      f"{m['sim_time_s']:.0f} s simulated, {m['realtime_factor']:.1f}x real time", flush=True)
                runs.append(m)
    name = "mission" if args.tables == "easy" else "mission_all"
    report_runs(out, name, "the whole mission" + (" (both tables)" if args.tables == "all" else ""), runs,
                TARGETS if args.tables == "easy" else TARGETS_ALL, COLUMNS, keys=("scenario", "localization", "seed"))
    if old_tree is not None:
        medians = compare(f"the whole mission against {args.baseline}", old_runs, runs, BASELINE_COLUMNS,
                          ("scenario", "localization", "seed"))
        write_report(out, "mission_baseline", {"rev": args.baseline, "baseline_runs": old_runs, "runs": runs,
                                               "median": medians})


if __name__ == "__main__":
    main()
