"""Drive the youBot by hand in Meshcat; the map builds live as you drive (GPS milestone sensors).

    .venv/bin/python examples/teleop.py [--scenario house_2022]

Open the printed URL, click into the 3D view, and drive with the keys it prints (W/S forward
and back, A/D sideways, Q/E turn, X stop); the arm's joint sliders and the gripper's buttons are
in the control panel (M switches the arm to the gripper tip's x, y, z, solved by IK). Ctrl-C quits.
"""

import argparse

from youbot_drake.station.scenario import load_scenario
from youbot_drake.teleop import bindings, run_teleop
from youbot_drake.visualization import make_meshcat


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="house_2022")
    args = parser.parse_args()
    meshcat = make_meshcat()
    print(f"Meshcat: {meshcat.web_url()}")
    print(bindings())
    print("Ctrl-C to quit")
    run_teleop(load_scenario(args.scenario), meshcat)


if __name__ == "__main__":
    main()
