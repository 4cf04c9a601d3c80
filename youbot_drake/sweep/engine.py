"""Running a sweep's runs as Ray tasks: locally on K cores, or on a cluster.

Each run is one Ray task that starts the CLI in a subprocess (`python -m
youbot_drake.sweep.child explore ...`: the CLI, dying with its worker), in a scratch folder of
the worker, with the scenario's text handed over with the task: a cluster's workers need the
package installed, not the driver's files. The subprocess keeps
a crash (a segfault in the physics, a Python error) or a hang away from the worker: a run
past its timeout is stopped (SIGTERM, then SIGKILL) and recorded as a failure, and so is any
other exit but 0 and 1. The task returns the run's files; the driver writes them into the
run's folder (outputs.staged_folder: all or nothing), so a Ctrl-C leaves every finished run
whole and the next sweep skips it.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from youbot_drake.outputs import staged_folder, write_file, write_metrics
from youbot_drake.sweep.plan import PlanError, RunSpec, finished_metrics

# The last lines of a run's output kept with a failure, to say why.
TAIL_LINES = 20
# After SIGTERM a run has this long to clean up before SIGKILL.
TERMINATE_GRACE_S = 10.0
# Local Ray's shared-memory object store: a run returns its files (well under 1 MB); Ray's
# default would take 30 % of the machine's memory.
OBJECT_STORE_BYTES = 256 * 1024**2


def _tail(text: str) -> str:
    return "\n".join((text or "").strip().splitlines()[-TAIL_LINES:])


def run_one(spec: dict, scenario_text: str) -> dict:
    """One run (a RunSpec as a dict): the CLI in a subprocess; returns its status, its output's
    tail and its files ({name: bytes}). Runs in a Ray worker (or anywhere)."""
    spec = RunSpec(**spec)
    with tempfile.TemporaryDirectory(prefix="youbot-sweep-") as tmp:
        scenario = Path(tmp) / f"{spec.scenario}.yaml"
        scenario.write_text(scenario_text, encoding="utf-8")
        out = Path(tmp) / "out"
        # The run dies with this worker (Ray kills a cancelled task's worker): sweep/child.py.
        argv = [sys.executable, "-m", "youbot_drake.sweep.child", *spec.argv(str(scenario), str(out))]
        start = time.monotonic()
        process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   start_new_session=True)
        try:
            stdout, stderr = process.communicate(timeout=spec.timeout_s)
            timed_out = False
        except subprocess.TimeoutExpired:
            process.terminate()
            try:
                stdout, stderr = process.communicate(timeout=TERMINATE_GRACE_S)
            except subprocess.TimeoutExpired:
                process.kill()
                stdout, stderr = process.communicate()
            timed_out = True
        wall = time.monotonic() - start
        code = process.returncode
        files = {}
        if not timed_out and code in (0, 1) and out.is_dir():
            files = {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}
    if timed_out:
        status, reason = "timeout", f"no result within the run's timeout of {spec.timeout_s:g} s (wall)"
    elif code in (0, 1) and "metrics.json" in files:
        status, reason = "done", ""
    elif code == 2:
        status, reason = "refused", _tail(stderr).splitlines()[-1] if stderr.strip() else "exit 2"
    else:
        how = f"signal {-code}" if code < 0 else f"exit {code}"
        last = _tail(stderr).splitlines()[-1] if stderr.strip() else "no output"
        status, reason = "crashed", f"{how}: {last}"
    return {"status": status, "reason": reason, "returncode": code, "wall_time_s": wall, "files": files,
            "stdout_tail": _tail(stdout), "stderr_tail": _tail(stderr), "host": os.uname().nodename}


def store_result(spec: RunSpec, result: dict, out: Path) -> None:
    """Writes a run's files into its folder (or, for a failure, failure.json there)."""
    folder = spec.folder(out)
    log = f"$ youbot-drake {' '.join(spec.argv(spec.scenario_file, str(folder)))}\n\n{result['stdout_tail']}\n" \
          f"\n{result['stderr_tail']}\n"
    if result["status"] == "done":
        with staged_folder(folder) as scratch:
            for name, data in result["files"].items():
                (scratch / name).write_bytes(data)
            (scratch / "sweep.log").write_text(log)
        (folder / "failure.json").unlink(missing_ok=True)
        return
    failure = {k: result[k] for k in ("status", "reason", "returncode", "wall_time_s", "host")}
    failure |= {"spec": dc.asdict(spec), "stderr_tail": result["stderr_tail"]}
    write_file(folder / "failure.json", lambda tmp: write_metrics(tmp, failure))
    write_file(folder / "sweep.log", lambda tmp: Path(tmp).write_text(log))


def _task_failure(spec: RunSpec, error: Exception) -> dict:
    """A Ray task that died itself (its worker crashed or was killed): a failure like any."""
    first = str(error).strip().splitlines()[0] if str(error).strip() else ""
    return {"status": "crashed", "reason": f"the Ray task failed: {type(error).__name__}: {first}"[:300],
            "returncode": None, "wall_time_s": None, "files": {}, "stdout_tail": "", "stderr_tail": str(error)[-2000:],
            "host": None}


def run_on_ray(specs: list[RunSpec], out: Path, workers: int, address: str | None = None, progress: bool = True,
               log=print) -> dict:
    """Runs the specs whose folders hold no finished run; returns {"ran", "skipped",
    "interrupted", "wall_time_s", "ray_version"}. Ctrl-C cancels what is left and returns."""
    start = time.monotonic()
    todo = [s for s in specs if finished_metrics(s.folder(out)) is None]
    skipped = len(specs) - len(todo)
    where = f"the Ray cluster at {address}" if address else f"a local Ray with {workers} worker{'s' * (workers > 1)}"
    log(f"{len(specs)} runs: {skipped} finished already (skipped), {len(todo)} to run on {where}")
    summary = {"ran": 0, "skipped": skipped, "interrupted": False, "ray_version": None}
    if not todo:
        summary["wall_time_s"] = time.monotonic() - start
        return summary

    import ray
    from tqdm import tqdm

    summary["ray_version"] = ray.__version__
    # The runs print nothing through Ray: each one's output is kept in its folder (sweep.log).
    init = dict(address=address) if address else dict(num_cpus=workers, include_dashboard=False,
                                                      object_store_memory=OBJECT_STORE_BYTES)
    try:
        ray.init(**init, log_to_driver=False, logging_level="ERROR")
    except Exception as e:  # Ray's errors for an address with no cluster vary by version
        if address:
            raise PlanError(f"--address {address}: no Ray cluster to connect to there ({type(e).__name__}: "
                            f"{str(e).strip().splitlines()[0] if str(e).strip() else 'no detail'})") from None
        raise
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_one)
        texts = {f: Path(f).read_text(encoding="utf-8") for f in {s.scenario_file for s in todo}}
        refs = {task.remote(dc.asdict(s), texts[s.scenario_file]): s for s in todo}
        pending = list(refs)
        failed = 0
        with tqdm(total=len(specs), initial=skipped, unit="run", disable=not progress, dynamic_ncols=True,
                  file=sys.stderr) as bar:
            try:
                while pending:
                    ready, pending = ray.wait(pending, num_returns=1, timeout=1.0)
                    for ref in ready:
                        spec = refs[ref]
                        try:
                            result = ray.get(ref)
                        except Exception as e:  # the task's worker died: recorded, the sweep goes on
                            result = _task_failure(spec, e)
                        store_result(spec, result, out)
                        summary["ran"] += 1
                        failed += result["status"] != "done"
                        bar.set_postfix_str(f"{failed} failed; last {spec.key} ({result['status']})")
                        bar.update(1)
            except KeyboardInterrupt:
                summary["interrupted"] = True
                for ref in pending:
                    with contextlib.suppress(Exception):
                        ray.cancel(ref, force=True)
    finally:
        ray.shutdown()
    summary["wall_time_s"] = time.monotonic() - start
    return summary
