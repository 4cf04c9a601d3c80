"""What every benchmark does last: write its figures as JSON into the output folder."""

import json
from pathlib import Path


def write_report(out_dir, name: str, data) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {path}")
    return path


def report_runs(out_dir, name: str, title: str, runs: list, targets, columns, keys=("scenario", "seed")) -> list:
    """Prints the runs as a table (one row per run, named by `keys`), each figure against its
    target (metric, test, what it should be), then writes the runs, the medians of `columns`
    and the misses. Returns the misses: (key values..., metric)."""
    import statistics

    print(f"\n{title} (targets: " + ", ".join(f"{k} {t}" for k, _, t in targets) + ")")
    print(" ".join(f"{k:15s}" for k in keys) + " " + " ".join(f"{c[:12]:>12s}" for c in columns))
    for m in runs:
        cells = [f"{m[c]!s:>12s}" if isinstance(m[c], bool) else f"{float(m[c]):12.3f}" for c in columns]
        print(" ".join(f"{m[k]!s:15s}" for k in keys) + " " + " ".join(cells))
    misses = [(*(m[k] for k in keys), metric) for m in runs for metric, ok, _ in targets if not ok(m[metric])]
    print("all targets met" if not misses else
          "missed: " + "; ".join(" ".join(map(str, miss[:-1])) + f": {miss[-1]}" for miss in misses))
    summary = {c: statistics.median(float(m[c]) for m in runs) for c in columns}
    write_report(out_dir, name, {"runs": runs, "median": summary, "missed": misses})
    return misses
