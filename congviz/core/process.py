"""A child process that ends with its parent: the batch's pool workers and ``--denoise``'s worker.

No NumPy here: a batch's pool worker calls this before it sets its thread counts and loads NumPy.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time

#: Seconds between the checks of a child's watch thread that its parent is alive.
PARENT_POLL = 1.0


def exit_with_parent(parent_pid: int, interval: float = PARENT_POLL) -> None:
    """End this process when ``parent_pid`` dies (``kill -9`` of a batch must not leave its workers
    analysing, writing and then blocking forever on a result pipe nobody reads): on Linux the
    kernel's parent-death signal, and everywhere a daemon thread that sees the process re-parented."""

    try:  # Linux: SIGKILL as soon as the parent thread group exits

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError, TypeError):
        pass

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(interval)

    if os.getppid() != parent_pid:  # died before we were watching
        os._exit(1)
    threading.Thread(target=watch, name="congviz-parent-watch", daemon=True).start()
