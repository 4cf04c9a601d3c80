"""Speed of the beacon particle filter: one filter step, and the estimator system's update.

    python -m benchmarks.filter_speed [--steps 400] [--out out/bench]

The robot drives a loop in house_2022 (0.4 m/s, turning at 0.3 rad/s), its readings drawn as
the course's sensors give them: beacon ranges with N(0, 0.01 m) noise, the exact compass,
odometry with a few % of noise on each step's increment. Measured, as medians over the steps
after a warm-up:
- one filter step (predict + weight + resample when due, ParticleFilter.step) with 1000 and
  5000 particles, with all three beacons heard (1.ii) and with the 5 m range limit (1.iii);
- the BeaconPoseEstimator's update (the filter step, its estimate, the trilateration baseline),
  as it records on its `tick_seconds` port, and a whole control period of the system alone in a
  Simulator (that update plus Drake's copy of the abstract state).
Target: a filter step under 1 ms with 1000 particles (the control tick has 50 ms).
"""

import argparse
import math
import statistics
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from benchmarks.report import write_report
from youbot_drake import ticks
from youbot_drake.autonomy.estimation.beacons import BeaconPoseEstimator
from youbot_drake.autonomy.estimation.particle_filter import ParticleFilter, ParticleFilterSettings, relative_pose
from youbot_drake.station.sensors.beacons import beacon_ranges
from youbot_drake.planar import compose
from youbot_drake.station.sensors.odometry import twist_displacement

BEACONS = np.array([[0.0, -7.3, 0.05], [7.3, 0.0, 0.05], [-7.3, 5.0, 0.05]])  # house_2022
BASE_Z = 0.096
PERIOD_S = 0.05
START = (-2.0, -3.0, 0.0)
TWIST = (0.4, 0.0, 0.3)
TARGETS_MS = {"filter_step_1000_ms": 1.0}
WARM_UP = 20


def readings(steps: int, max_range_m: float, seed: int = 0):
    """(odometry poses [T, 3], ranges [T, 3], compass [T]) along the loop."""
    rng = np.random.default_rng(seed)
    true, odometry = [np.array(START)], [np.zeros(3)]
    for _ in range(steps):
        step = twist_displacement(TWIST, PERIOD_S)
        true.append(compose(true[-1], step))
        odometry.append(compose(odometry[-1], step * (1 + 0.02 * rng.standard_normal(3))))
    true = np.array(true)
    ranges = np.array([beacon_ranges([x, y, BASE_Z], BEACONS, rng.normal(0, 0.01, 3), max_range_m) for x, y, _ in true])
    compass = (true[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return np.array(odometry), ranges, compass


def time_filter_steps(n_particles: int, max_range_m: float, steps: int) -> list[float]:
    odometry, ranges, compass = readings(steps, max_range_m)
    pf = ParticleFilter(ParticleFilterSettings(n_particles=n_particles), np.random.default_rng(0), max_range_m)
    pf.initialize(ranges[0], BEACONS, compass[0])
    seconds = []
    for k in range(1, steps + 1):
        delta = relative_pose(odometry[k - 1], odometry[k])
        start = time.perf_counter()
        pf.step(delta, ranges[k], BEACONS, compass[k])
        seconds.append(time.perf_counter() - start)
    return seconds[WARM_UP:]


def time_system(n_particles: int, max_range_m: float, steps: int) -> tuple[list[float], list[float]]:
    """(the estimator's own update times, wall time of whole control periods)."""
    odometry, ranges, compass = readings(steps, max_range_m)
    estimator = BeaconPoseEstimator(PERIOD_S, ParticleFilterSettings(n_particles=n_particles), max_range_m, seed=0)
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    ports = {name: estimator.GetInputPort(name) for name in ("beacons.ranges", "compass.yaw", "odometry.pose")}
    estimator.GetInputPort("beacons.positions").FixValue(context, BEACONS.ravel())

    def fix(k):
        ports["beacons.ranges"].FixValue(context, ranges[k])
        ports["compass.yaw"].FixValue(context, [compass[k]])
        ports["odometry.pose"].FixValue(context, odometry[k])

    fix(0)
    simulator.Initialize()
    periods, updates = [], []
    tick_seconds = estimator.GetOutputPort("tick_seconds")
    for k in range(1, steps + 1):
        fix(k)
        start = time.perf_counter()
        simulator.AdvanceTo(k * PERIOD_S + ticks.ESTIMATOR_S + 1e-4)
        periods.append(time.perf_counter() - start)
        updates.append(float(tick_seconds.Eval(context)[0]))
    return updates[WARM_UP:], periods[WARM_UP:]


def summary(seconds: list[float]) -> dict:
    ms = sorted(s * 1000 for s in seconds)
    return {"median": statistics.median(ms), "p10": ms[len(ms) // 10], "p90": ms[(9 * len(ms)) // 10], "steps": len(ms)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    results = {}
    for n in (1000, 5000):
        for label, max_range_m in (("", math.inf), ("_short_range", 5.0)):
            results[f"filter_step_{n}{label}_ms"] = summary(time_filter_steps(n, max_range_m, args.steps))
        update, period = time_system(n, math.inf, args.steps)
        results[f"system_update_{n}_ms"] = summary(update)
        results[f"system_period_{n}_ms"] = summary(period)
    print("beacon particle filter, ms (median, p10-p90):")
    for label, r in results.items():
        target = TARGETS_MS.get(label)
        print(f"  {label:34s} {r['median']:6.3f}  ({r['p10']:.3f}-{r['p90']:.3f}, {r['steps']} steps"
              + (f"; target < {target:g})" if target else ")"))
    results["targets_ms"] = TARGETS_MS
    write_report(args.out, "filter_speed", results)


if __name__ == "__main__":
    main()
