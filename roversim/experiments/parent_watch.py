"""Pool workers that end when their coordinator dies, however it dies.

A ``ProcessPoolExecutor`` worker waits on its call queue, whose write end every worker also
holds, so when the coordinator is killed (``kill -9``, OOM killer) nothing ever tells the worker
to stop: it lives on as an orphan of init, holding its memory. :func:`die_with_parent`, run in
the worker's initializer, prevents that two ways:

- on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the worker the moment the
  thread that started it ends. The pool starts its workers from the thread that submits
  (without ``max_tasks_per_child`` it never starts one from its manager thread), and that
  thread stays in ``executors.run_local`` until every result is in, so this fires only when
  the coordinator dies (or has all it asked for), even while the worker is deep in C code that holds the GIL;
- everywhere, a daemon thread that polls ``os.getppid()`` every ``POLL_S`` and calls
  ``os._exit`` when the parent is no longer the coordinator (an orphan is re-parented).

The multiprocessing resource tracker needs neither: it exits once every process holding its
pipe (the coordinator and the workers) is gone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

POLL_S = 0.25
PR_SET_PDEATHSIG = 1
EXIT_ORPHANED = 70


def _set_pdeathsig(sig: int) -> bool:
    """Ask the kernel to send ``sig`` when our parent (thread) dies; False if unavailable."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent_pid: int, poll_s: float) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(EXIT_ORPHANED)
        time.sleep(poll_s)


def die_with_parent(parent_pid: int, poll_s: float = POLL_S) -> None:
    """Make this process end within ``poll_s`` (at once on Linux) once ``parent_pid`` dies."""
    _set_pdeathsig(signal.SIGKILL)
    if os.getppid() != parent_pid:  # died before the death signal was armed
        os._exit(EXIT_ORPHANED)
    threading.Thread(target=_watch, args=(parent_pid, poll_s), name="roversim-parent-watch",
                     daemon=True).start()
