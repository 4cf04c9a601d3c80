"""The grasp scene's real-time factor and slip: the scripted pick-lift-hold on house_2022's table 1.

    python -m benchmarks.grasp_speed [--runs 3] [--time-step 0.005] [--out out/bench]

Each run builds the station with the youBot beside table 1, solves the arm's IK and runs the
whole script of youbot_drake/scripted.py (settle, pre-grasp, approach, close, lift 10 cm,
hold 5 s; 13.5 s simulated). The real-time factor is simulated time over the wall time of
the simulation alone (the build and the IK solves are reported apart). Each configuration
runs several times; the report gives the median and the spread, and the slip of the object
in the gripper_tip frame from grasp closed to the end of the hold.
"""

import argparse
import statistics

import numpy as np

from youbot_drake.scripted import run_grasp

from benchmarks.report import write_report

CONFIGS = {
    "box (redRectangle), objects sleep (default)": dict(object_name="redRectangle"),
    "cylinder (redCylinder), objects sleep (default)": dict(object_name="redCylinder"),
    "box (redRectangle), full physics": dict(object_name="redRectangle", sleep_objects=False),
}


def one_run(object_name: str, sleep_objects: bool = True, time_step_s: float | None = None) -> dict:
    record = run_grasp(object_name, time_step_s=time_step_s, sleep_objects=sleep_objects)
    solves = record.script.ik_solve_times_s
    return {
        "simulated_s": float(record.times_s[-1] - record.times_s[0]),
        "wall_time_s": record.wall_time_s,
        "realtime_factor": record.realtime_factor,
        "slip_mm": record.slip_m() * 1e3,
        "opening_held_mm": float(record.opening_m[-1] * 1e3),
        "lifted_mm": float((record.object_z_m[-1] - record.object_z_m[0]) * 1e3),
        "ik_solves": len(solves),
        "ik_median_ms": float(np.median(solves) * 1e3),
        "ik_max_ms": float(np.max(solves) * 1e3),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--time-step", type=float, default=None, help="plant time step, s (default: the scenario's)")
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    results = {}
    for label, kwargs in CONFIGS.items():
        runs = []
        for i in range(args.runs):
            runs.append(one_run(time_step_s=args.time_step, **kwargs))
            print(f"  {label} run {i + 1}: {runs[-1]['realtime_factor']:.1f}x real time, "
                  f"slip {runs[-1]['slip_mm']:.3f} mm", flush=True)
        results[label] = {
            "runs": runs,
            "median_realtime_factor": statistics.median(r["realtime_factor"] for r in runs),
            "median_slip_mm": statistics.median(r["slip_mm"] for r in runs),
            "median_ik_ms": statistics.median(r["ik_median_ms"] for r in runs),
        }
    step = f"time step {args.time_step:g} s" if args.time_step else "the scenario's time step"
    print(f"\ngrasp scene (pick, lift 10 cm, hold 5 s), {step}, median of {args.runs}:")
    print(f"  {'configuration':48s} {'real time':>10s} {'slip mm':>8s} {'IK ms':>6s}")
    for label, r in results.items():
        factors = ", ".join(f"{x['realtime_factor']:.1f}" for x in r["runs"])
        print(f"  {label:48s} {r['median_realtime_factor']:9.1f}x {r['median_slip_mm']:8.3f} "
              f"{r['median_ik_ms']:6.2f}  (runs: {factors})")
    write_report(args.out, "grasp_speed", results)


if __name__ == "__main__":
    main()
