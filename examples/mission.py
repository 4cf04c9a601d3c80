"""Milestones 2.i and 2.ii, the whole mission: explore, find the tables and the empty target
table, and carry the objects of both source tables onto it with the arm (--tables easy: the
easy table's five only).

    .venv/bin/python examples/mission.py [--localization beacons] [--scenario house_2022] [--tables all|easy] [--meshcat]

It prints its progress (phase, objects placed) and writes into out/examples/mission/:
metrics.json (objects placed and dropped, grasp attempts, the map's quality, the pose error,
the mission's log), map.png, tables.png (the tables found and the objects the camera saw)
and replay.html.
"""

import argparse
from pathlib import Path

from youbot_drake.autonomy.mission.manipulate import ManipulationSettings
from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario
from youbot_drake.visualization import make_meshcat


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--localization", default="beacons", help="gps, beacons or beacons-5m")
    parser.add_argument("--scenario", default="house_2022")
    parser.add_argument("--tables", choices=("all", "easy"), default="all",
                        help="all: both source tables (default); easy: the easy table alone")
    parser.add_argument("--meshcat", action="store_true", help="print a URL to watch the run live")
    args = parser.parse_args()
    out = Path("out/examples/mission")
    meshcat = make_meshcat()
    if args.meshcat:
        print(f"watch it at {meshcat.web_url()}")
    m = run_exploration(load_scenario(args.scenario), out, ExploreOptions(
        localization=args.localization, manipulate=ManipulationSettings(tables=args.tables),
        max_sim_time_s=1200.0, record="replay", meshcat=meshcat))
    print(f"placed {m['objects_placed']} of {m['objects_total']} objects, dropped {m['objects_dropped']}, "
          f"in {m['sim_time_s']:.0f} s simulated; see {out / 'tables.png'} and {out / 'replay.html'}")
    for t, text in m["mission_log"]:
        print(f"  {t:6.1f} s  {text}")


if __name__ == "__main__":
    main()
