"""Where a run's time goes: the process time of each stage, for this tree and an older one.

    python -m benchmarks.phases [--localization gps] [--scenario house_2022] [--runs 3] [--mission]
                                [--baseline REV]

Wall-clock speed on a shared machine moves with the other processes' load; the process's own
CPU time moves much less. Each run is one `youbot-drake explore` (seed 0; with --mission the
whole mission, the easy table) in a subprocess, with the stages' methods wrapped to add up
their process time (time.process_time): the whole simulation loop, and in it the lidar's
scans, the object sleep, the estimator's, the mapper's, the mission's, the planner's and the
grasp controller's ticks (the explorer's plans inside the planner's), Drake's copies of the
mission's state, the camera, the driver, the beacon and odometry sensors and the contact
results the run reads every period (runs/explore.py's on_step: their solve is the plant's next
step's, which reuses it); what is left is the plant, Drake's own work and the small systems. With --baseline REV the runs alternate between REV's code
(a worktree, benchmarks/baseline.py) and this tree's, and the report gives each stage's
median and the ratio. The report goes to out/bench/phases_<localization>.json.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

# Only the standard library at the top: the subprocess runs this file against another tree.

# stage: the (module, class, method)s that are its work, in this tree's layout and in older ones'
# (4fbdbcd: no station/ or autonomy/ packages, and the mission system planned); a tree that
# has none of a stage's leaves it out.
STAGES = {
    "simulation loop": [("youbot_drake.station.simulation", "StationSimulation", "advance_to"),
                        ("youbot_drake.simulation", "StationSimulation", "advance_to")],
    "lidar": [("youbot_drake.station.sensors.lidar", "HokuyoLidar", "_scan"),
              ("youbot_drake.sensors.lidar", "HokuyoLidar", "_scan")],
    "object sleep": [("youbot_drake.station.simulation", "ObjectSleep", "update"),
                     ("youbot_drake.simulation", "ObjectSleep", "update")],
    "estimator": [("youbot_drake.autonomy.estimation.gps", "GpsPoseEstimator", "_update"),
                  ("youbot_drake.autonomy.estimation.beacons", "BeaconPoseEstimator", "_update"),
                  ("youbot_drake.estimation.gps", "GpsPoseEstimator", "_update"),
                  ("youbot_drake.estimation.beacons", "BeaconPoseEstimator", "_update")],
    "mapper": [("youbot_drake.autonomy.mapping.mapper", "Mapper", "_update"),
               ("youbot_drake.mapping.mapper", "Mapper", "_update")],
    "planner": [("youbot_drake.autonomy.planning.planner", "Planner", "_update")],
    "plans (in the planner's ticks)": [("youbot_drake.autonomy.planning.explore", "Explorer", "_plan"),
                                       ("youbot_drake.mission.explore", "Explorer", "_plan")],
    "mission": [("youbot_drake.autonomy.mission.state_machine", "MissionStateMachine", "_update")],
    "the mission's state copies": [("youbot_drake.autonomy.mission.state_machine", "Mission", "__deepcopy__")],
    "grasp controller": [("youbot_drake.autonomy.manipulation.grasp_controller", "GraspController", "_update")],
    "camera": [("youbot_drake.station.sensors.camera", "RgbdCamera", "_tick")],
    "driver": [("youbot_drake.station.driver", "YoubotDriver", "_update")],
    "beacon and odometry sensors": [("youbot_drake.station.sensors.beacons", "BeaconRangeSensor", "_update"),
                                    ("youbot_drake.station.sensors.odometry", "WheelOdometry", "_update")],
}
# The run's own work between periods (runs/explore.py's on_step: the contact results it reads
# for the collision count), timed around StationSimulation.advance_to's on_step.
ON_STEP = "the run's reads each period (contact results)"
INNER = ("simulation loop", "plans (in the planner's ticks)")  # not a part of the loop beside the others


def _child(localization: str, scenario: str, mission: str = "explore") -> None:
    """In the subprocess (PYTHONPATH on the tree to measure): one run, its stages' times as JSON on stdout."""
    import functools
    import importlib
    import tempfile
    import time

    totals = {}

    def wrap(owner, name, stage):
        inner = getattr(owner, name)

        @functools.wraps(inner)
        def timed(*args, **kwargs):
            start = time.process_time()
            try:
                return inner(*args, **kwargs)
            finally:
                totals[stage] = totals.get(stage, 0.0) + time.process_time() - start

        setattr(owner, name, timed)

    def time_on_step(owner):
        inner = owner.advance_to

        @functools.wraps(inner)
        def advance_to(self, t_end, on_step=None):
            if on_step is None:
                return inner(self, t_end)

            def timed(sim):
                start = time.process_time()
                try:
                    on_step(sim)
                finally:
                    totals[ON_STEP] = totals.get(ON_STEP, 0.0) + time.process_time() - start

            return inner(self, t_end, timed)

        owner.advance_to = advance_to

    for module in ("youbot_drake.station.simulation", "youbot_drake.simulation"):
        try:
            time_on_step(importlib.import_module(module).StationSimulation)
        except (ImportError, AttributeError):
            continue
    for stage, places in STAGES.items():
        for module, cls, method in places:
            try:
                owner = getattr(importlib.import_module(module), cls)
            except (ImportError, AttributeError):
                continue
            if hasattr(owner, method):
                wrap(owner, method, stage)
    from youbot_drake.runs.explore import ExploreOptions, run_exploration
    try:
        from youbot_drake.station.scenario import load_scenario
    except ImportError:
        from youbot_drake.scenario import load_scenario

    with tempfile.TemporaryDirectory() as out:
        m = run_exploration(load_scenario(scenario), Path(out), ExploreOptions(
            localization=localization, seed=0, manipulate=mission == "mission",
            max_sim_time_s=1200 if mission == "mission" else 400, quiet=True))
    print(json.dumps({"sim_time_s": m["sim_time_s"], "wall_time_s": m["wall_time_s"],
                      "path_length_m": m["path_length_m"], "coverage": m["coverage"], "stages_s": totals}))


def run(tree: Path, localization: str, scenario: str, mission: bool = False) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", localization, scenario,
                           "mission" if mission else "explore"],
                          cwd=tree, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"the run in {tree} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def rows(result: dict) -> dict:
    """Each stage's process time (s), and what the loop spent outside them ("the rest")."""
    measured = result["stages_s"]
    stages = {k: measured[k] for k in (*STAGES, ON_STEP) if k in measured and k != "simulation loop"}
    loop = measured["simulation loop"]
    inside = sum(v for k, v in stages.items() if k not in INNER)
    return {**stages, "the rest (plant, Drake, other systems)": loop - inside, "simulation loop": loop}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--localization", default="gps")
    parser.add_argument("--scenario", default="house_2022")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--mission", action="store_true", help="the whole mission (the easy table), not exploration")
    parser.add_argument("--out", default="out/bench")
    parser.add_argument("--baseline", metavar="REV", help="also run REV's code, alternating with this tree's")
    parser.add_argument("--child", nargs=3, metavar=("LOCALIZATION", "SCENARIO", "KIND"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return _child(*args.child)
    from benchmarks.baseline import REPOSITORY, baseline_tree
    from benchmarks.report import write_report

    trees = {"this tree": REPOSITORY}
    if args.baseline:
        trees = {args.baseline: baseline_tree(args.baseline), **trees}
    results = {name: [] for name in trees}
    for i in range(args.runs):
        for name, tree in trees.items():
            r = run(tree, args.localization, args.scenario, args.mission)
            results[name].append(r)
            print(f"run {i + 1}, {name}: {r['sim_time_s']:.1f} s simulated, loop {r['stages_s']['simulation loop']:.2f} s "
                  f"process time, {r['wall_time_s']:.1f} s wall, path {r['path_length_m']:.3f} m", flush=True)
    medians = {name: {} for name in trees}
    for name, runs in results.items():
        table = [rows(r) for r in runs]
        for stage in table[0]:
            medians[name][stage] = statistics.median(t.get(stage, 0.0) for t in table)
    kind = "mission" if args.mission else "exploration"
    print(f"\n{args.localization} {kind} of {args.scenario}: median process time (s) of {args.runs} runs"
          + (", alternated" if args.baseline else ""))
    names = list(trees)
    print(f"  {'stage':48s}" + "".join(f"{n:>14s}" for n in names) + ("       ratio" if len(names) == 2 else ""))
    for stage in dict.fromkeys(s for n in names for s in medians[n]):
        cells = [medians[n].get(stage, float("nan")) for n in names]
        ratio = f"{cells[1] / cells[0]:12.2f}" if len(names) == 2 and cells[0] else ""
        print(f"  {stage:48s}" + "".join(f"{c:14.2f}" for c in cells) + ratio)
    name = f"phases_mission_{args.localization}" if args.mission else f"phases_{args.localization}"
    write_report(Path(args.out), name, {"runs": results, "median_s": medians})


if __name__ == "__main__":
    main()
