"""A sweep's results: one row per run (summary.csv, summary.json), and the report a person
reads (report.md: success rates per milestone and house, medians and 90th percentiles, the
failures with their folders; report.png: the same as plots).

A run succeeds by the issue's targets: exploring, it finished by itself with coverage >= 0.98
and no collision; the whole mission, it finished with every source object placed and none
dropped. Everything is read from the runs' folders, so a resumed or interrupted sweep reports
every run it has.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from youbot_drake.outputs import strict_json, write_file, write_metrics
from youbot_drake.sweep.plan import RunSpec, finished_metrics, recorded_failure

MIN_COVERAGE = 0.98
COLUMNS = ["scenario", "seed", "localization", "command", "tables", "milestone", "status", "success", "failure",
           "folder", "finished", "sim_time_s", "wall_time_s", "realtime_factor", "coverage", "coverage_strict",
           "occupied_precision", "occupied_recall", "collisions", "pose_rmse_m", "objects_placed", "objects_total",
           "objects_dropped"]
# The figures report.md gives medians and 90th percentiles of.
FIGURES = [("sim_time_s", "simulated time (s)"), ("coverage", "coverage"), ("pose_rmse_m", "pose error RMSE (m)"),
           ("objects_placed", "objects placed")]


def run_success(spec: RunSpec, m: dict) -> tuple[bool, str]:
    """(success, why not) of a finished run's metrics."""
    if m.get("failure"):
        return False, f"the mission failed: {m['failure']}"
    if not m.get("finished"):
        return False, f"did not finish within --max-sim-time {spec.max_sim_time_s:g} s"
    if spec.command == "explore":
        if m.get("collisions"):
            return False, f"{m['collisions']} collisions"
        coverage = m.get("coverage")
        if coverage is None or coverage < MIN_COVERAGE:
            return False, f"coverage {coverage if coverage is None else round(coverage, 3)} < {MIN_COVERAGE}"
        return True, ""
    placed, total, dropped = m.get("objects_placed"), m.get("objects_total"), m.get("objects_dropped")
    if placed != total or dropped:
        return False, f"{placed} of {total} objects placed, {dropped} dropped"
    return True, ""


def collect_rows(specs: list[RunSpec], out: Path) -> list[dict]:
    rows = []
    for spec in specs:
        folder = spec.folder(out)
        row = {"scenario": spec.scenario, "seed": spec.seed, "localization": spec.localization, "command": spec.command,
               "tables": spec.tables, "milestone": spec.milestone, "folder": str(folder)}
        m = finished_metrics(folder)
        if m is not None:
            success, why = run_success(spec, m)
            status = "failed" if m.get("failure") else ("finished" if m.get("finished") else "time limit")
            row |= {"status": status, "success": success, "failure": why}
            row |= {k: m.get(k) for k in COLUMNS if k not in row}
        else:
            failure = recorded_failure(folder)
            status = failure["status"] if failure else "not run"
            why = failure["reason"] if failure else "the sweep stopped before this run"
            row |= {"status": status, "success": False, "failure": why}
        rows.append({k: row.get(k) for k in COLUMNS})
    return rows


def _numbers(rows, key) -> np.ndarray:
    values = [r[key] for r in rows if isinstance(r.get(key), (int, float)) and not isinstance(r[key], bool)]
    values = np.array([v for v in values if math.isfinite(v)], dtype=float)
    return values


def _stat(values: np.ndarray, q: float) -> str:
    return f"{np.percentile(values, q):.3g}" if values.size else "n/a"


def write_csv(path: Path, rows: list[dict]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in strict_json(rows):
        writer.writerow({k: "" if r[k] is None else r[k] for k in COLUMNS})
    write_file(path, lambda tmp: Path(tmp).write_text(buffer.getvalue()))


def _groups(rows, key):
    out: dict = {}
    for r in rows:
        out.setdefault(r[key] if isinstance(key, str) else tuple(r[k] for k in key), []).append(r)
    return out


def _rate(rows) -> str:
    ok = sum(bool(r["success"]) for r in rows)
    return f"{ok}/{len(rows)} ({100 * ok / len(rows):.0f} %)"


def report_markdown(rows: list[dict], info: dict) -> str:
    lines = ["# Sweep report", "",
             f"Engine: {info.get('engine')} {info.get('ray_version') or ''}, {info.get('where')}; {len(rows)} runs "
             f"({info.get('ran', 0)} run now, {info.get('skipped', 0)} finished before); wall time "
             f"{info.get('wall_time_s', float('nan')):.0f} s" + (" (interrupted)" if info.get("interrupted") else "") + ".",
             "", "A run succeeds: explore, finished by itself with coverage >= 0.98 and 0 collisions; run, finished "
             "with every source object placed and none dropped.", "",
             "## Success rates", "", "| milestone | localization | runs | success |", "|---|---|---|---|"]
    for (milestone, loc), group in sorted(_groups(rows, ("milestone", "localization")).items()):
        lines.append(f"| {milestone} | {loc} | {len(group)} | {_rate(group)} |")
    lines += ["", "### Per house", "", "| house | milestone | localization | success |", "|---|---|---|---|"]
    for (house, milestone, loc), group in sorted(_groups(rows, ("scenario", "milestone", "localization")).items()):
        lines.append(f"| {house} | {milestone} | {loc} | {_rate(group)} |")
    lines += ["", "## Figures (runs that finished, time limit included)", "",
              "| milestone | localization | figure | median | 90th percentile | runs |", "|---|---|---|---|---|---|"]
    for (milestone, loc), group in sorted(_groups(rows, ("milestone", "localization")).items()):
        for key, label in FIGURES:
            values = _numbers(group, key)
            if key == "objects_placed" and not values.size:
                continue
            lines.append(f"| {milestone} | {loc} | {label} | {_stat(values, 50)} | {_stat(values, 90)} | {values.size} |")
    failures = [r for r in rows if not r["success"]]
    lines += ["", f"## Failures ({len(failures)})", ""]
    if not failures:
        lines.append("None.")
    for r in failures:
        lines.append(f"- {r['scenario']} {r['milestone']} {r['localization']} seed {r['seed']}: **{r['status']}**, "
                     f"{r['failure']} (`{r['folder']}`)")
    return "\n".join(lines) + "\n"


def save_report_picture(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted(_groups(rows, ("milestone", "localization")).items())
    labels = [f"{m}\n{loc}" for (m, loc), _ in groups]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), dpi=100)
    ax = axes.flat[0]
    rates = [100 * sum(bool(r["success"]) for r in g) / len(g) for _, g in groups]
    ax.bar(labels, rates, color="#2b8a3e")
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%)")
    ax.set_title("success rate per milestone")
    houses = sorted({r["scenario"] for r in rows})
    ax = axes.flat[1]
    for k, (_, g) in enumerate(groups):
        by_house = _groups(g, "scenario")
        ax.scatter(range(len(houses)), [100 * np.mean([bool(r["success"]) for r in by_house.get(h, [])])
                                        if h in by_house else np.nan for h in houses], label=labels[k].replace("\n", " "),
                   s=14)
    ax.set_xticks(range(len(houses)), houses, rotation=90, fontsize=6)
    ax.set_ylim(-5, 105)
    ax.set_ylabel("success (%)")
    ax.set_title("success rate per house")
    ax.legend(fontsize=7)
    for ax, (key, label) in zip(axes.flat[2:], FIGURES):
        data = [_numbers(g, key) for _, g in groups]
        if any(d.size for d in data):
            ax.boxplot([d if d.size else [np.nan] for d in data], tick_labels=labels)
            for k, d in enumerate(data):
                ax.scatter(np.full(d.size, k + 1) + np.random.default_rng(k).uniform(-0.12, 0.12, d.size), d, s=8,
                           color="#1971c2", alpha=0.6, zorder=3)
        else:
            ax.text(0.5, 0.5, "no run measured this", ha="center", va="center", transform=ax.transAxes, color="grey")
            ax.set_xticks([])
            ax.set_yticks([])
        ax.set_title(label)
    fig.suptitle(f"sweep: {len(rows)} runs, {sum(bool(r['success']) for r in rows)} succeeded")
    fig.tight_layout()
    write_file(path, lambda tmp: fig.savefig(tmp, format="png"))
    plt.close(fig)


def write_reports(out: Path, rows: list[dict], info: dict) -> None:
    """summary.csv, summary.json ({"engine": ..., "runs": [...]}), report.md, report.png."""
    out = Path(out)
    write_csv(out / "summary.csv", rows)
    write_file(out / "summary.json", lambda tmp: write_metrics(tmp, {**info, "runs": rows}))
    write_file(out / "report.md", lambda tmp: Path(tmp).write_text(report_markdown(rows, info)))
    save_report_picture(rows, out / "report.png")
