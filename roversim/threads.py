"""How many threads roversim's own parallel work uses: ray casts, the compiled registration and
a depth frame's per-pixel passes.

``$ROVERSIM_THREADS`` when set (0 or unset: every core). Sweep workers set it to 1: the pool
provides the parallelism, and two workers each running on every core only contend. None of
this work depends on the thread count for its results. :func:`beside` runs a call on a helper
thread (one per process) while the caller goes on: a large frame splits its passes with it.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

THREADS_ENV = "ROVERSIM_THREADS"
# images of at least this many pixels split their per-pixel passes with the helper thread
# (:func:`beside`; handing work over costs about 0.1 ms, a 640 x 480 frame's passes 1-3 ms each)
TWO_THREADS_MIN = 100_000


def default_threads() -> int:
    """``$ROVERSIM_THREADS`` as a number (0 = every core; unset or not a number: 0)."""
    v = os.environ.get(THREADS_ENV, "")
    return int(v) if v.isdigit() else 0


def compiled_threads() -> int:
    """Threads for the compiled (Numba) loops: ``$ROVERSIM_THREADS``, or every thread Numba has."""
    import numba

    return default_threads() or numba.get_num_threads()


def usable_cores(nthreads: int | None = None) -> int:
    """The cores work set to ``nthreads`` threads may use (0: every core this process may run
    on; None: ``$ROVERSIM_THREADS``, as :func:`default_threads` reads it)."""
    n = default_threads() if nthreads is None else int(nthreads)
    return n if n > 0 else len(os.sched_getaffinity(0))


def two_threads(pixels: int, nthreads: int | None = None) -> bool:
    """Whether an image's per-pixel passes split with the helper thread (:func:`beside`): at
    least ``TWO_THREADS_MIN`` pixels and two usable cores (:func:`usable_cores`)."""
    return pixels >= TWO_THREADS_MIN and usable_cores(nthreads) > 1


@contextmanager
def one_thread() -> Iterator[None]:
    """This process's casts, compiled loops and BLAS on one thread (``$ROVERSIM_THREADS`` set
    to 1 and ``threadpoolctl``), as a sweep worker's; the earlier setting back afterwards."""
    from threadpoolctl import threadpool_limits

    before = os.environ.get(THREADS_ENV)
    os.environ[THREADS_ENV] = "1"
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        if before is None:
            os.environ.pop(THREADS_ENV, None)
        else:
            os.environ[THREADS_ENV] = before


class Pending:
    """The result of a call :func:`beside` runs on the helper thread."""

    def __init__(self) -> None:
        self._done = threading.Event()
        self._value: Any = None
        self._error: BaseException | None = None

    def result(self) -> Any:
        """Wait for the call; its value, or its exception raised here."""
        self._done.wait()
        if self._error is not None:
            raise self._error
        return self._value


class _Helper:
    """One daemon thread per process that runs calls in order (a forked child starts its own:
    threads do not survive a fork)."""

    def __init__(self) -> None:
        self.pid = os.getpid()
        self.tasks: queue.SimpleQueue = queue.SimpleQueue()
        threading.Thread(target=self._loop, name="roversim-helper", daemon=True).start()

    def _loop(self) -> None:
        while True:
            fn, args, pending = self.tasks.get()
            try:
                pending._value = fn(*args)
            except BaseException as e:  # noqa: BLE001 - handed to the caller, who raises it
                pending._error = e
            pending._done.set()
            del fn, args, pending  # hold nothing of a finished call (arrays, other libraries' memory)


_HELPER: _Helper | None = None
_HELPER_LOCK = threading.Lock()


def beside(fn: Callable[..., Any], *args: Any) -> Pending:
    """Run ``fn(*args)`` on this process's helper thread, beside the caller (which goes on):
    for work that releases the GIL (NumPy's random draws, ``nogil`` compiled loops) while the
    caller does other such work. Starting a thread costs about 0.15 ms; waking this one, a few
    microseconds."""
    global _HELPER
    with _HELPER_LOCK:
        if _HELPER is None or _HELPER.pid != os.getpid():
            _HELPER = _Helper()
        helper = _HELPER
    pending = Pending()
    helper.tasks.put((fn, args, pending))
    return pending
