"""How many threads roversim's own parallel work uses: ray casts and the compiled registration.

``$ROVERSIM_THREADS`` when set (0 or unset: every core). Sweep workers set it to 1: the pool
provides the parallelism, and two workers each running on every core only contend. Neither the
ray casts nor the compiled registration depend on the thread count for their results.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

THREADS_ENV = "ROVERSIM_THREADS"


def default_threads() -> int:
    """``$ROVERSIM_THREADS`` as a number (0 = every core; unset or not a number: 0)."""
    v = os.environ.get(THREADS_ENV, "")
    return int(v) if v.isdigit() else 0


def compiled_threads() -> int:
    """Threads for the compiled (Numba) loops: ``$ROVERSIM_THREADS``, or every thread Numba has."""
    import numba

    return default_threads() or numba.get_num_threads()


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
