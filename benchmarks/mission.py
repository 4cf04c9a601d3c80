"""The whole mission's benchmark (milestone 2.i): `youbot-drake run`, measured.

    python -m benchmarks.mission [--localization gps beacons] [--seeds 0 1 2] [--scenarios house_2022 house_diagonal]

Each run is the whole mission (runs/explore.py with manipulate): explore, find the tables,
find the target with the camera, move the easy table's objects onto it. The first scenario
runs every seed, the others the first seed. The table compares every figure with the
issue's targets; the report goes to out/bench/mission.json.
"""

import argparse
from pathlib import Path

from benchmarks.report import report_runs
from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario

TARGETS = [  # (metric, test, target): the manipulation issue's
    ("objects_placed", lambda v: v == 5, "5 of 5"), ("objects_dropped", lambda v: v == 0, "0"),
    ("sim_time_s", lambda v: v <= 900, "<= 900 (15 min)"), ("realtime_factor", lambda v: v >= 3, ">= 3"),
]
COLUMNS = ["objects_placed", "objects_dropped", "objects_knocked_over", "grasp_attempts", "sim_time_s",
           "explored_at_s", "wall_time_s", "realtime_factor", "coverage", "occupied_precision", "collisions",
           "tick_ms_median", "pose_rmse_m"]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--localization", nargs="+", default=["gps", "beacons"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--scenarios", nargs="+", default=["house_2022", "house_diagonal"])
    parser.add_argument("--max-sim-time", type=float, default=1200.0)
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    out = Path(args.out)
    runs = []
    for localization in args.localization:
        for name in args.scenarios:
            for seed in (args.seeds if name == args.scenarios[0] else args.seeds[:1]):
                print(f"{name}, {localization}, seed {seed}:", flush=True)
                m = run_exploration(load_scenario(name), out / "mission" / f"{name}_{localization}_seed{seed}",
                                    ExploreOptions(localization=localization, seed=seed, manipulate=True,
                                                   max_sim_time_s=args.max_sim_time, progress_every_s=60))
                m["explored_at_s"] = next((t for t, p in m["phases"] if p == "navigation_finished"), float("nan"))
                print(f"  placed {m['objects_placed']} of {m['objects_total']}, dropped {m['objects_dropped']}, "
                      f"{m['sim_time_s']:.0f} s simulated, {m['realtime_factor']:.1f}x real time", flush=True)
                runs.append(m)
    report_runs(out, "mission", "the whole mission", runs, TARGETS, COLUMNS, keys=("scenario", "localization", "seed"))


if __name__ == "__main__":
    main()
