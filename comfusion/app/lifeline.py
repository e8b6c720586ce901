"""Worker processes that end with the batch that started them.

When ``comfusion run`` dies without cleaning up (kill -9, a closed terminal, a scheduler's time
limit), its fork server and workers must not go on computing and writing outputs nobody asked
for. Each of them watches its parent: a thread polls ``os.getppid()`` (a process whose parent
dies is re-parented at once, zombie or not) and ends the process when it changes; on Linux the
workers also ask the kernel for SIGKILL when their parent (the fork server) dies
(``PR_SET_PDEATHSIG``). The resource tracker then sees its last pipe closed and exits too.

The fork server imports this module first (``batch._WORKER_MODULES``): when ``$COMFUSION_BATCH_PID``
names its parent, it starts watching. Workers call :func:`worker_started` as the pool's
initializer.
"""

from __future__ import annotations

import os
import sys
import threading

__all__ = ["BATCH_PID_VARIABLE", "set_parent_death_signal", "watch_parent", "worker_started"]

BATCH_PID_VARIABLE = "COMFUSION_BATCH_PID"
POLL_S = 0.25
_PR_SET_PDEATHSIG = 1
_SIGKILL = 9


def set_parent_death_signal() -> bool:
    """Linux: SIGKILL this process when the thread that forked it exits. False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, _SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def watch_parent(parent_pid: int, poll_s: float = POLL_S) -> threading.Thread | None:
    """End this process (exit status 1, no cleanup: it is an orphan) as soon as its parent is no
    longer ``parent_pid``. Returns the watching thread (None on Windows, or when the parent is
    already gone)."""
    if os.name == "nt" or os.getppid() != parent_pid:
        return None

    from .._shared.files import pid_alive

    batch = os.environ.get(BATCH_PID_VARIABLE, "")
    batch_pid = int(batch) if batch.isdigit() else None

    def watch() -> None:
        import time

        while os.getppid() == parent_pid and (batch_pid is None or pid_alive(batch_pid)):
            time.sleep(poll_s)
        os._exit(1)

    thread = threading.Thread(target=watch, name="comfusion-lifeline", daemon=True)
    thread.start()
    return thread


def worker_started() -> None:
    """Pool initializer of a worker: die with the fork server (or the batch) that forked it."""
    set_parent_death_signal()
    watch_parent(os.getppid())


def _watch_batch_from_fork_server() -> None:
    batch = os.environ.get(BATCH_PID_VARIABLE, "")
    if batch.isdigit() and int(batch) != os.getpid() and int(batch) == os.getppid():
        watch_parent(int(batch))


_watch_batch_from_fork_server()
