"""Milestones 1.ii and 1.iii: explore without GPS, localised by a particle filter on three noisy
beacon ranges, the compass and wheel odometry.

    .venv/bin/python examples/explore_beacons.py [--short-range] [--scenario house_2022] [--meshcat]

With --short-range (1.iii) a beacon beyond 5 m is not heard: the start hears one beacon, so the
robot first wanders carefully (the localize phase) until its estimate is sharp, and only then
maps and explores. map.png shows the true and the estimated path; metrics.json has the pose
error beside the trilateration baseline's.
"""

import argparse
from pathlib import Path

from youbot_drake.runs.explore import ExploreOptions, run_exploration
from youbot_drake.station.scenario import load_scenario
from youbot_drake.visualization import make_meshcat


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short-range", action="store_true", help="milestone 1.iii: beacons heard within 5 m")
    parser.add_argument("--scenario", default="house_2022")
    parser.add_argument("--meshcat", action="store_true", help="print a URL to watch the run live")
    args = parser.parse_args()
    localization = "beacons-5m" if args.short_range else "beacons"
    out = Path("out/examples") / f"explore_{localization}"
    meshcat = make_meshcat()
    if args.meshcat:
        print(f"watch it at {meshcat.web_url()}")
    m = run_exploration(load_scenario(args.scenario), out,
                        ExploreOptions(localization=localization, record="replay", meshcat=meshcat))
    print(f"coverage {m['coverage']:.3f}; pose error RMSE {m['pose_rmse_m'] * 100:.1f} cm "
          f"({m['pose_rmse_localized_m'] * 100:.1f} cm once localised at {m['localized_at_s']:.1f} s); "
          f"see {out / 'map.png'}")


if __name__ == "__main__":
    main()
