"""The sweep benchmark: the issue's sweeps over random houses against their targets, and the
sweep's speed-up with workers. About an hour of CPU: run it on a quiet machine.

    python -m benchmarks.sweep [--only explore_gps explore_beacons run_easy run_all speedup] [--workers 2]

Each sweep is `youbot-drake sweep` (youbot_drake/sweep/) over houses written by `youbot-drake
houses --seed 0` into OUT/sweep/houses; the sweeps' folders are OUT/sweep/NAME (a second call
resumes them: finished runs are skipped). `speedup` runs three houses once with 1 worker and
once with 2 (fresh folders) and reports the wall times. The report goes to OUT/sweep.json.
"""

import argparse
import json
import shutil
from pathlib import Path

from benchmarks.report import write_report
from youbot_drake import cli
from youbot_drake.houses.generate import write_houses

HOUSES_SEED = 0
# name: (houses, sweep flags, target share of successful runs) — the issue's.
SWEEPS = {
    "explore_gps": (20, ["--command", "explore", "--localization", "gps", "--seeds", "0"], 0.95),
    "explore_beacons": (10, ["--command", "explore", "--localization", "beacons", "--seeds", "0"], 0.95),
    "run_easy": (10, ["--command", "run", "--tables", "easy", "--localization", "beacons", "--seeds", "0"], 0.90),
    "run_all": (10, ["--command", "run", "--tables", "all", "--localization", "beacons", "--seeds", "0"], 0.90),
}
SPEEDUP_HOUSES = 3


def _houses(out: Path, count: int) -> list[str]:
    folder = out / "houses"
    paths = sorted(folder.glob("*.yaml"))
    if len(paths) < count:
        paths = write_houses(count, HOUSES_SEED, folder, report=lambda line: None)
    return [str(p) for p in sorted(paths)[:count]]


def _sweep(files, flags, folder: Path, workers: int) -> dict:
    code = cli.main(["sweep", "--scenarios", *files, *flags, "--workers", str(workers), "--out", str(folder)])
    if code == 2:
        return {"refused": True}
    summary = json.loads((folder / "summary.json").read_text())
    runs = summary["runs"]
    ok = sum(bool(r["success"]) for r in runs)
    return {"runs": len(runs), "succeeded": ok, "share": ok / len(runs), "wall_time_s": summary["wall_time_s"],
            "ran_now": summary["ran"], "failures": [(r["scenario"], r["status"], r["failure"]) for r in runs
                                                    if not r["success"]]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", default=[*SWEEPS, "speedup"], choices=[*SWEEPS, "speedup"])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    out = Path(args.out) / "sweep"
    report = {}
    for name in (n for n in args.only if n in SWEEPS):
        count, flags, target = SWEEPS[name]
        print(f"\n{name}: {count} random houses, {' '.join(flags)} (target: {target:.0%} succeed)", flush=True)
        result = _sweep(_houses(out, count), flags, out / name, args.workers)
        if result.get("refused"):
            print(f"{name}: refused by the CLI (see the line above); not measured")
        else:
            result["target"] = target
            result["met"] = result["share"] >= target
            print(f"{name}: {result['succeeded']} of {result['runs']} succeeded ({result['share']:.0%}, target "
                  f"{target:.0%}: {'met' if result['met'] else 'MISSED'}); wall time {result['wall_time_s']:.0f} s")
        report[name] = result
    if "speedup" in args.only:
        files = _houses(out, SPEEDUP_HOUSES)
        flags = ["--command", "explore", "--localization", "gps", "--seeds", "0", "--max-sim-time", "400"]
        walls = {}
        for workers in (1, 2):
            folder = out / f"speedup_{workers}"
            shutil.rmtree(folder, ignore_errors=True)  # measured from scratch, not resumed
            walls[workers] = _sweep(files, flags, folder, workers)["wall_time_s"]
        report["speedup"] = {"houses": SPEEDUP_HOUSES, "wall_time_s": walls, "speedup_2_vs_1": walls[1] / walls[2]}
        print(f"\nspeed-up: {SPEEDUP_HOUSES} houses, 1.i gps: {walls[1]:.0f} s with 1 worker, {walls[2]:.0f} s with 2: "
              f"{walls[1] / walls[2]:.2f}x")
    write_report(args.out, "sweep", report)


if __name__ == "__main__":
    main()
