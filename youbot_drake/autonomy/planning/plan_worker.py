"""The second core: a planning search run in another process while the simulation goes on.

A plan is asked for at one control tick and taken at a later one (ExploreSettings'
plan_latency_s): the robot keeps to its last plan meanwhile, as a robot whose planner runs
beside its controller does. The result is taken when the tick comes, waiting for it if the
other process is not done yet, so a run does not depend on how fast either process is: the
same inputs give the same run, whichever core did the work and however loaded the machine is.

`PlanWorker` is that process: a Python started with `-m` on this module, which reads
`(ticket, function, args)` pickles from its standard input (having imported the modules
named on its command line) and writes `(ticket, ok, result)`
pickles to its standard output, one job at a time, in order. The functions are plain cores
(module-level, so a pickle names them); their arguments and results pickle (numpy arrays,
dataclasses, the OccupancyGrid). One worker serves every planner in a process (`shared()`),
started with the first planner so that it is ready by the first plan; it ends when its
standard input closes (this process ending, or `close`).
"""

from __future__ import annotations

import atexit
import os
import pickle
import subprocess
import sys
import threading
import traceback

# Results kept after they are taken: a copy of a Drake state (the simulator copies the planner's
# state at every update) may take the same ticket as the state it was copied from.
_KEPT_RESULTS = 8


class PlanWorkerError(RuntimeError):
    """A job failed in the worker (its traceback in the message), or the worker died."""


# What the worker imports before its first job (a job's pickle would import its function's module
# then, and the first plan would wait for it): the planners' modules.
PRELOAD = ("youbot_drake.autonomy.planning.explore",)


class PlanWorker:
    """A planning process: `submit(function, *args)` gives a ticket, `result(ticket)` the
    function's return value (waiting for it), or raises PlanWorkerError with the worker's
    traceback. Jobs run one at a time in the order submitted. The worker imports the modules
    `preload` at its start."""

    def __init__(self, preload=PRELOAD):
        env = dict(os.environ)
        # The worker imports this package from where this process found it.
        package_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
        env["PYTHONPATH"] = os.pathsep.join([package_root, *filter(None, [env.get("PYTHONPATH")])])
        # One thread for numpy in the worker: it has one core to itself, and the simulation the other.
        for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env[name] = "1"
        self._process = subprocess.Popen([sys.executable, "-m", __name__, *preload], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, env=env)
        self._next_ticket = 0
        self._sent = 0  # jobs written; their results come back in this order
        self._received = 0
        self._results: dict[int, tuple[bool, object]] = {}
        self._lock = threading.Lock()

    def submit(self, function, *args) -> int:
        with self._lock:
            ticket = self._next_ticket
            self._next_ticket += 1
            try:
                pickle.dump((ticket, function, args), self._process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self._process.stdin.flush()
            except (BrokenPipeError, OSError) as error:
                raise PlanWorkerError(f"the planning worker is gone ({error}); exit code {self._process.poll()}")
            self._sent += 1
            return ticket

    def result(self, ticket: int):
        with self._lock:
            while ticket not in self._results:
                if ticket >= self._sent or ticket < self._received - _KEPT_RESULTS:
                    raise PlanWorkerError(f"no planning job {ticket} to take (submitted {self._sent}, "
                                          f"the last {_KEPT_RESULTS} results are kept)")
                try:
                    got, ok, value = pickle.load(self._process.stdout)
                except EOFError:
                    raise PlanWorkerError(f"the planning worker ended (exit code {self._process.wait()}) "
                                          f"before job {ticket}'s result") from None
                self._results[got] = (ok, value)
                self._received += 1
                self._results.pop(got - _KEPT_RESULTS, None)
            ok, value = self._results[ticket]
        if not ok:
            raise PlanWorkerError(f"planning job {ticket} failed in the worker:\n{value}")
        return value

    def close(self) -> None:
        if self._process.poll() is None:
            try:
                self._process.stdin.close()
            except OSError:
                pass
            self._process.wait(timeout=10)


_shared: PlanWorker | None = None


def shared() -> PlanWorker:
    """This process's planning worker, started on the first call."""
    global _shared
    if _shared is None or _shared._process.poll() is not None:
        _shared = PlanWorker()
        atexit.register(_shared.close)
    return _shared


def _serve(requests, replies) -> None:
    while True:
        try:
            ticket, function, args = pickle.load(requests)
        except EOFError:
            return
        try:
            reply = (ticket, True, function(*args))
        except Exception:  # the job's failure goes back to the simulation, which raises it
            reply = (ticket, False, traceback.format_exc())
        pickle.dump(reply, replies, protocol=pickle.HIGHEST_PROTOCOL)
        replies.flush()


if __name__ == "__main__":
    replies = sys.stdout.buffer
    sys.stdout = sys.stderr  # a stray print must not land in the replies
    import importlib
    import signal

    # Ctrl-C in a terminal reaches the whole process group: the simulation stops, and its end
    # closes this worker's input.
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    for module in sys.argv[1:]:
        importlib.import_module(module)
    _serve(sys.stdin.buffer, replies)
