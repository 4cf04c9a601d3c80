"""A sweep's run process: `python -m youbot_drake.sweep.child ARGS` is `youbot-drake ARGS`
that dies with the Ray worker that started it.

It asks the kernel for SIGTERM when its parent dies (prctl PR_SET_PDEATHSIG; the CLI cleans
up on SIGTERM), then runs the CLI in this process. Set here, after the fork, not in a
`preexec_fn`: a Ray worker has threads, and Python warns that preexec_fn may deadlock then.
"""

import contextlib
import ctypes
import os
import runpy
import signal
import sys

PR_SET_PDEATHSIG = 1


def main() -> None:
    parent = os.getppid()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the worker died before the request took hold
        sys.exit(128 + signal.SIGTERM)
    sys.argv = ["youbot-drake", *sys.argv[1:]]
    runpy.run_module("youbot_drake", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
