"""The grasp scene's real-time factor and slip: the scripted pick on house_2022's table 1.

    python -m benchmarks.grasp_speed [--runs 3] [--time-step 0.005] [--out out/bench]

Each run builds the station with the youBot beside table 1 and a GraspController on its arm,
and runs youbot_drake/scripted.py's pick (the controller plans it, then reaches, closes,
lifts 10 cm and moves into the carry pose) and a 5 s hold there: about 19.5 s simulated. The
real-time factor is simulated time over the wall time of the simulation (the build is left
out; the controller's planning, inside its first tick, is in it). Each configuration runs
several times; the report gives the median and the spread,
and the slip of the object in the gripper_tip frame from grasp closed to the top of the
straight lift (`slip_lift_mm`) and to the end of the hold in the carry pose (`slip_mm`; the
swing into the carry pose shifts the object in the pads by about a millimetre).
Last, the wall time of planning a pick and a place alone, and of each IK solve in them
(`plan_times`); the same for the packed table 2's purpleRectangle with the side and the top
grasp, without and with the other four objects as obstacles (`packed_plan_times`: the IK
solves that keep the clearance are timed apart); and `--packed-runs` runs (default 1) of the
packed table's pick and place in the station per grasp kind (scripted.run_packed_pick_and_place:
slip from the lift to the place, where the box was put down, the wall time).
"""

import argparse
import math
import statistics
import time

import numpy as np

from youbot_drake import scripted
from youbot_drake import youbot_model as ym
from youbot_drake.autonomy.manipulation import grasps
from youbot_drake.autonomy.manipulation.base_placement import approach_yaw, base_pose_beside, place_spots
from youbot_drake.autonomy.manipulation.kinematics import YoubotKinematics
from youbot_drake.autonomy.manipulation.pick_and_place import GRASP_KINDS, plan_pick, plan_place
from youbot_drake.scripted import run_grasp
from youbot_drake.station.scenario import load_scenario

from benchmarks.report import write_report

CONFIGS = {
    "box (redRectangle), objects sleep (default)": dict(object_name="redRectangle"),
    "cylinder (redCylinder), objects sleep (default)": dict(object_name="redCylinder"),
    "box (redRectangle), full physics": dict(object_name="redRectangle", sleep_objects=False),
}


def one_run(object_name: str, sleep_objects: bool = True, time_step_s: float | None = None) -> dict:
    record = run_grasp(object_name, time_step_s=time_step_s, sleep_objects=sleep_objects)
    return {
        "simulated_s": float(record.times_s[-1] - record.times_s[0]),
        "wall_time_s": record.wall_time_s,
        "realtime_factor": record.realtime_factor,
        "slip_lift_mm": record.slip_m(record.lift_top_s) * 1e3,
        "slip_mm": record.slip_m() * 1e3,
        "opening_held_mm": float(record.opening_m[-1] * 1e3),
        "lifted_mm": float((record.object_z_m[-1] - record.object_z_m[0]) * 1e3),
    }


def plan_times(runs: int) -> dict:
    """Wall time (ms) of plan_pick for table 1's redRectangle from the rest pose and of
    plan_place on the target table from the carry pose, each the median of `runs`."""
    house = load_scenario("house_2022")
    obj = next(o for o in house.house.objects if o.name == "redRectangle")
    table1, target = np.array([-3.0, -6.0]), np.array([-4.5, 2.0])
    a = approach_yaw(obj.xyz_m, obj.shape, math.radians(obj.rpy_deg[2]), table1)
    base = base_pose_beside(table1, obj.xyz_m, a)
    spot = place_spots(target, 5)[0]
    a_place = approach_yaw(spot, "cylinder", None, target)
    place_base = base_pose_beside(target, spot, a_place)
    kin = YoubotKinematics()
    solve, solve_ms = kin.solve, []

    def timed_solve(*args, **kwargs):  # each IK solve's wall time, on this instance only
        start = time.perf_counter()
        q = solve(*args, **kwargs)
        solve_ms.append((time.perf_counter() - start) * 1e3)
        return q

    kin.solve = timed_solve
    pick_ms, place_ms = [], []
    for _ in range(runs):
        start = time.perf_counter()
        pick = plan_pick(kin, base, obj.xyz_m, a, 0.185, ym.REST_POSE_RAD)
        middle = time.perf_counter()
        plan_place(kin, place_base, [*spot, 0.185 + 0.03], a_place, 0.185, pick.to_carry.end_q)
        place_ms.append((time.perf_counter() - middle) * 1e3)
        pick_ms.append((middle - start) * 1e3)
    return {"pick_ms": statistics.median(pick_ms), "place_ms": statistics.median(place_ms),
            "ik_solves_per_pick_and_place": len(solve_ms) // runs, "ik_median_ms": float(np.median(solve_ms)),
            "ik_max_ms": float(np.max(solve_ms))}


def packed_plan_times(runs: int) -> dict:
    """Wall time (ms, median of `runs`) of plan_pick for table 2's purpleRectangle from the rest
    pose, per grasp kind, without and with the other objects as obstacles, and of the IK solves
    in them with and without the clearance constraint."""
    house = load_scenario("house_2022")
    names, objects = scripted.table_boxes(house, "Table2")
    mine = names.index("purpleRectangle")
    box, shape = objects[mine]
    obstacles = [b for j, (b, _) in enumerate(objects) if j != mine]
    kin = YoubotKinematics()
    solve, solve_ms = kin.solve, {"plain": [], "clear": []}

    def timed_solve(*args, **kwargs):
        start = time.perf_counter()
        q = solve(*args, **kwargs)
        which = "clear" if kwargs.get("min_clearance_m") is not None else "plain"
        solve_ms[which].append((time.perf_counter() - start) * 1e3)
        return q

    kin.solve = timed_solve
    out = {}
    for kind in ("side", "top"):
        option = next(o for o in grasps.grasp_options(box, shape, 0.185, (kind,))
                      if round(math.degrees(o.approach_yaw_rad)) == -90)
        grasp, carry = GRASP_KINDS[kind]
        base = base_pose_beside([-1.0, -6.0], option.target_W, option.approach_yaw_rad, reach_m=grasp.base_reach_m)
        for label, obs in (("alone", ()), ("with 4 obstacles", obstacles)):
            times = []
            for _ in range(runs):
                start = time.perf_counter()
                plan_pick(kin, base, option.target_W, option.approach_yaw_rad, 0.185, ym.REST_POSE_RAD, grasp, carry,
                          obstacles_W=obs, object_box_W=box, object_width_m=option.width_m)
                times.append((time.perf_counter() - start) * 1e3)
            out[f"{kind} {label}"] = statistics.median(times)
    out["ik_median_ms"] = float(np.median(solve_ms["plain"]))
    out["ik_with_clearance_median_ms"] = float(np.median(solve_ms["clear"]))
    out["ik_with_clearance_max_ms"] = float(np.max(solve_ms["clear"]))
    return out


def packed_run(kind: str) -> dict:
    record = scripted.run_packed_pick_and_place("Table2", kinds=(kind,))
    final = record.final_pose.translation()
    return {"object": record.object_name, "slip_mm": record.slip_m("lift", "lower") * 1e3,
            "placed_off_mm": float(np.linalg.norm(final[:2] - np.array(record.place.target_xyz[:2])) * 1e3),
            "placed_z_m": float(final[2]), "simulated_s": float(record.times_s[-1]), "wall_time_s": record.wall_time_s}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--time-step", type=float, default=None, help="plant time step, s (default: the scenario's)")
    parser.add_argument("--packed-runs", type=int, default=1, help="runs of the packed table per grasp kind")
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    results = {}
    for label, kwargs in CONFIGS.items():
        runs = []
        for i in range(args.runs):
            runs.append(one_run(time_step_s=args.time_step, **kwargs))
            print(f"  {label} run {i + 1}: {runs[-1]['realtime_factor']:.1f}x real time, "
                  f"slip {runs[-1]['slip_lift_mm']:.3f} mm at the lift's top, {runs[-1]['slip_mm']:.3f} mm "
                  f"in the carry pose", flush=True)
        results[label] = {
            "runs": runs,
            "median_realtime_factor": statistics.median(r["realtime_factor"] for r in runs),
            "median_slip_lift_mm": statistics.median(r["slip_lift_mm"] for r in runs),
            "median_slip_mm": statistics.median(r["slip_mm"] for r in runs),
        }
    step = f"time step {args.time_step:g} s" if args.time_step else "the scenario's time step"
    print(f"\ngrasp scene (pick into the carry pose, hold 5 s), {step}, median of {args.runs}:")
    print(f"  {'configuration':48s} {'real time':>10s} {'slip mm: lift':>13s} {'carry':>6s}")
    for label, r in results.items():
        factors = ", ".join(f"{x['realtime_factor']:.1f}" for x in r["runs"])
        print(f"  {label:48s} {r['median_realtime_factor']:9.1f}x {r['median_slip_lift_mm']:13.3f} "
              f"{r['median_slip_mm']:6.3f}  (runs: {factors})")
    plans = plan_times(max(args.runs, 5))
    print(f"  planning alone: pick {plans['pick_ms']:.0f} ms, place {plans['place_ms']:.0f} ms "
          f"({plans['ik_solves_per_pick_and_place']} IK solves, median {plans['ik_median_ms']:.2f} ms, "
          f"max {plans['ik_max_ms']:.1f} ms)")
    results["plan_times"] = plans
    packed = packed_plan_times(max(args.runs, 5))
    print("  packed table 2, purpleRectangle, plan_pick: " + ", ".join(
        f"{k} {v:.0f} ms" for k, v in packed.items() if not k.startswith("ik")) +
        f" (IK median {packed['ik_median_ms']:.2f} ms, with the clearance constraint "
        f"{packed['ik_with_clearance_median_ms']:.2f} ms, max {packed['ik_with_clearance_max_ms']:.1f} ms)")
    results["packed_plan_times"] = packed
    for kind in ("side", "top"):
        runs = [packed_run(kind) for _ in range(args.packed_runs)]
        for r in runs:
            print(f"  packed table 2, {kind} grasp of {r['object']}: slip {r['slip_mm']:.2f} mm from the lift to "
                  f"the place, put down {r['placed_off_mm']:.1f} mm from the spot at z {r['placed_z_m']:.4f} m; "
                  f"{r['simulated_s']:.1f} s simulated in {r['wall_time_s']:.0f} s")
        results[f"packed {kind}"] = runs
    write_report(args.out, "grasp_speed", results)


if __name__ == "__main__":
    main()
