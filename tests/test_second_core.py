"""The premise of benchmarks/second_core.py and of ticks.py's order: what the autonomy works out
in a control period reaches the station only at the next period's start, so the station and
the autonomy stepped as two simulators in lockstep (the station's steps on a thread while the
autonomy ticks) make the same run as the one Diagram, to the bit."""

import numpy as np

from benchmarks.second_core import lockstep, one_diagram
from youbot_drake.station.scenario import load_scenario


def test_lockstep_on_two_threads_is_the_same_run():
    _, pose = one_diagram("gps", mission=False, duration_s=4.0)
    _, threaded = lockstep("gps", mission=False, duration_s=4.0, threaded=True)
    start = load_scenario("house_2022").robot_start.xy_m
    assert np.linalg.norm(pose[:2] - start) > 0.05  # it has driven off
    np.testing.assert_array_equal(threaded, pose)
