"""`--baseline REV` for the speed benchmarks: the same benchmark, run by an older revision's code.

The old code runs from a git worktree of REV (made once, beside the repository's own temporary
files, and reused), in a subprocess with PYTHONPATH on that worktree, one unit of work at a
time (a round of the station's configurations, one exploration or mission run), alternating
with the new code's run of the same unit in the same minutes: the machine's load then weighs
on both alike. The old revision's benchmark must take the arguments it is given (4fbdbcd's do).
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent


def baseline_tree(rev: str) -> Path:
    """A worktree of `rev` (a commit, tag or branch) in the system's temporary folder."""
    commit = subprocess.run(["git", "-C", str(REPOSITORY), "rev-parse", "--verify", f"{rev}^{{commit}}"],
                            capture_output=True, text=True)
    if commit.returncode != 0:
        sys.exit(f"--baseline {rev}: not a revision of {REPOSITORY} ({commit.stderr.strip()})")
    sha = commit.stdout.strip()
    tree = Path(tempfile.gettempdir()) / f"youbot-drake-baseline-{sha[:12]}"
    if not (tree / "youbot_drake").is_dir():
        subprocess.run(["git", "-C", str(REPOSITORY), "worktree", "add", "--detach", str(tree), sha],
                       check=True, capture_output=True)
    return tree


def run_baseline(tree: Path, module: str, args: list[str], report: str) -> dict:
    """Runs `python -m module args --out DIR` in the old worktree; returns its JSON report DIR/report.json."""
    with tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, PYTHONPATH=str(tree))
        done = subprocess.run([sys.executable, "-m", module, *args, "--out", out], cwd=tree, env=env,
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"the baseline's {module} {' '.join(args)} failed:\n{done.stderr[-3000:]}")
        return json.loads((Path(out) / f"{report}.json").read_text())


def compare(title: str, old: list[dict], new: list[dict], columns: list[str], keys: tuple) -> dict:
    """Prints each run old -> new and the medians of `columns` old, new and new / old; returns the medians."""
    print(f"\n{title}: baseline -> this tree, run by run (alternated), then medians")
    for o, n in zip(old, new):
        name = " ".join(str(n[k]) for k in keys)
        cells = "  ".join(f"{c} {_fmt(o.get(c))} -> {_fmt(n.get(c))}" for c in columns)
        print(f"  {name:28s} {cells}")
    medians = {}
    for c in columns:
        a = statistics.median(float(o[c]) for o in old)
        b = statistics.median(float(n[c]) for n in new)
        medians[c] = {"baseline": a, "new": b, "new_over_baseline": b / a if a else float("nan")}
        print(f"  median {c:24s} {a:10.3f} -> {b:10.3f}   x{medians[c]['new_over_baseline']:.2f}")
    return medians


def _fmt(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    return f"{float(value):.3f}"
