"""A sweep's plan: every combination of scenarios, seeds and localisations as one run, each
with its own folder, and which of them are done already.

A run is the same command line a user would type (`youbot-drake explore|run ...`); its folder
is OUT/runs/SCENARIO/COMMAND_LOCALIZATION_seedS. A run is done when its folder holds a
complete metrics.json (the CLI writes it last and atomically); a run that crashed or hung
holds only `failure.json` and is tried again by the next sweep.
"""

from __future__ import annotations

import dataclasses as dc
import json
import re
from pathlib import Path

from youbot_drake.station.scenario import scenario_path

COMMANDS = ("explore", "run")
TABLES = ("easy", "all")
# Keys every metrics.json of explore and run holds: a file without them is not a finished run.
METRICS_KEYS = ("finished", "sim_time_s", "coverage", "collisions")


class PlanError(ValueError):
    """A sweep that cannot be planned (a flag or a scenario); the message names it."""


@dc.dataclass(frozen=True)
class RunSpec:
    scenario: str  # the scenario's name (its file's stem)
    scenario_file: str  # absolute path
    seed: int
    localization: str
    command: str  # explore | run
    tables: str  # easy | all (run only; "" for explore)
    max_sim_time_s: float
    timeout_s: float
    plan_latency_s: float = 0.0  # --plan-latency (0: plans in the planner's tick)

    @property
    def key(self) -> str:
        what = self.command if self.command == "explore" else f"run-{self.tables}"
        # A run with a plan latency goes its own way: its own folder, so that a sweep resumed
        # with another latency does not take it for finished.
        latency = f"_latency{self.plan_latency_s:g}" if self.plan_latency_s > 0 else ""
        return f"{self.scenario}/{what}_{self.localization}_seed{self.seed}{latency}"

    def folder(self, out: Path) -> Path:
        return Path(out) / "runs" / self.key

    def argv(self, scenario_file: str, out: str) -> list[str]:
        """The run's command line after `youbot-drake`."""
        args = [self.command, "--scenario", scenario_file, "--seed", str(self.seed), "--localization",
                self.localization, "--max-sim-time", f"{self.max_sim_time_s:g}", "--out", out]
        args += ["--tables", self.tables] if self.command == "run" else []
        return args + (["--plan-latency", f"{self.plan_latency_s:g}"] if self.plan_latency_s > 0 else [])

    @property
    def milestone(self) -> str:
        from youbot_drake.autonomy.diagram import LOCALIZATION_MILESTONE

        if self.command == "explore":
            return LOCALIZATION_MILESTONE[self.localization]
        return "2.ii" if self.tables == "all" else "2.i"


def parse_seeds(text: str) -> list[int]:
    """'0-9', '3', '0,2,5-7' -> sorted unique seeds."""
    seeds = set()
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise PlanError(f"--seeds {text}: expected whole numbers >= 0 and ranges such as 0-9, "
                            f"separated by commas (got {part.strip()!r})")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def scenario_files(items: list[str]) -> list[Path]:
    """Files as given, folders as their *.yaml (sorted), bare names from models/house/."""
    files = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(path.glob("*.yaml"))
            if not found:
                raise PlanError(f"--scenarios {item}: a folder with no *.yaml scenario in it")
            files += found
        else:
            files.append(scenario_path(item))
    names: dict[str, Path] = {}
    for f in files:
        if f.stem in names and names[f.stem].resolve() != f.resolve():
            raise PlanError(f"--scenarios: two scenarios named {f.stem} ({names[f.stem]} and {f}): "
                            "expected unique file names (each names its runs' folders)")
        names[f.stem] = f
    return [Path(p).resolve() for p in names.values()]


def plan_runs(files: list[Path], seeds: list[int], localizations: list[str], command: str, tables: str,
              max_sim_time_s: float, timeout_s: float, plan_latency_s: float = 0.0) -> list[RunSpec]:
    return [RunSpec(f.stem, str(f), seed, loc, command, tables if command == "run" else "", max_sim_time_s, timeout_s,
                    plan_latency_s)
            for f in files for loc in localizations for seed in seeds]


def finished_metrics(folder: Path) -> dict | None:
    """The run's metrics when its folder holds a complete metrics.json, else None."""
    try:
        metrics = json.loads((Path(folder) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(metrics, dict) or any(k not in metrics for k in METRICS_KEYS):
        return None
    return metrics


def recorded_failure(folder: Path) -> dict | None:
    try:
        failure = json.loads((Path(folder) / "failure.json").read_text())
    except (OSError, ValueError):
        return None
    return failure if isinstance(failure, dict) else None
