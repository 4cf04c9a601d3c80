"""Milestone 1.i: the youBot explores a house it has never seen, with GPS, and maps it.

    .venv/bin/python examples/explore_gps.py [--scenario house_2022] [--meshcat]

It drives to the nearest worthwhile frontier of its map until none it can reach is left, then
stops by itself. The map (with the path it drove) is written to out/examples/explore_gps/map.png,
with metrics.json and the map in ROS map_server format beside it. With --meshcat, watch it live
(the URL is printed); a replay is always written to replay.html in the same folder.
"""

import argparse
from pathlib import Path

from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario
from youbot_drake.visualization import make_meshcat


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="house_2022")
    parser.add_argument("--meshcat", action="store_true", help="print a URL to watch the run live")
    parser.add_argument("--out", default="out/examples/explore_gps")
    args = parser.parse_args()
    meshcat = make_meshcat()
    if args.meshcat:
        print(f"watch it at {meshcat.web_url()}")
    out = Path(args.out)
    metrics = run_exploration(load_scenario(args.scenario), out,
                              ExploreOptions(localization="gps", record="replay", meshcat=meshcat))
    print(f"coverage {metrics['coverage']:.3f} after {metrics['sim_time_s']:.0f} s simulated; "
          f"the map is {out / 'map.png'}, the replay {out / 'replay.html'}")


if __name__ == "__main__":
    main()
