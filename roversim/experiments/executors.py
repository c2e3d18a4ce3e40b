"""Run independent tasks on all cores (local process pool) or on a Ray cluster.

A task is a picklable object handed to a module-level function ``fn(task) -> result``; results
come back in completion order through ``on_result``, so the caller can store each as soon as it
exists. Results never depend on the executor or the worker count: every task carries its own
seeds (``roversim.rng.derive_seed``) and workers hold no random state between tasks.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import socket
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from tqdm import tqdm

from roversim.errors import ConfigError
from roversim.experiments.parent_watch import die_with_parent
from roversim.progress import bar
from roversim.threads import one_thread

# one thread per worker for BLAS and OpenMP: read when a process imports numpy, so set before
# the workers start (they inherit it)
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
# and for roversim's ray casts and compiled loops (roversim.threads.THREADS_ENV): read when
# used, so set in the workers (the coordinator sets it while it works beside them)
WORKER_VARS = (*THREAD_VARS, "ROVERSIM_THREADS")


_END = object()  # no task left


def _single_threaded_env(names: tuple[str, ...] = THREAD_VARS) -> None:
    """One thread per worker process: the pool provides the parallelism."""
    for v in names:
        os.environ.setdefault(v, "1")


def _worker_init(parent_pid: int) -> None:
    """A pool worker's initializer: one thread, and end with the coordinator (no orphans)."""

    _single_threaded_env(WORKER_VARS)
    die_with_parent(parent_pid)


def _progress(total: int, desc: str, enabled: bool) -> tqdm:
    return bar(total, desc, "task", enabled, mininterval=1.0)


def run_local(fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: Callable[[Any], None],
              workers: int, *, desc: str = "trials", progress: bool = True,
              weight: Callable[[Any], int] = lambda t: 1) -> None:
    """Run tasks on ``workers`` cores: the calling process, plus ``workers - 1`` processes of a
    spawn-started pool whose workers end within a fraction of a second if this process dies
    (``parent_watch``).

    The calling process works too: it has imported everything already, so it runs tasks from
    the first second while the pool's workers start (about 2 s each), and it keeps the pool's
    queue topped up between its own tasks; at the end it takes back the queued tasks no worker
    has started, so no core idles while another works through a queue. Alone (``workers ==
    1``) it casts and runs compiled loops on every core; beside a pool, on one
    (:func:`roversim.threads.one_thread`)."""
    bar = _progress(sum(weight(t) for t in tasks), desc, progress)

    def done(t: Any, result: Any) -> None:
        on_result(result)
        bar.update(weight(t))

    try:
        if workers <= 1 or len(tasks) <= 1:
            for t in tasks:
                done(t, fn(t))
            return
        _single_threaded_env()
        pool = ProcessPoolExecutor(max_workers=workers - 1, mp_context=mp.get_context("spawn"),
                                   initializer=_worker_init, initargs=(os.getpid(),))
        try:
            with one_thread():
                _beside_pool(pool, fn, tasks, done, limit=4 * (workers - 1))
        except BaseException:
            _stop_now(pool)
            raise
        pool.shutdown(wait=False)  # every result is in: the workers exit while the caller reports
    finally:
        bar.close()


def _stop_now(pool: ProcessPoolExecutor) -> None:
    """An interrupted run's pool, stopped at once: the queued tasks dropped and the running
    ones ended (their results were never stored, so a resumed sweep runs them), instead of
    waiting for a worker to finish a drive first (6-7 s after a SIGTERM)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def _beside_pool(pool: ProcessPoolExecutor, fn: Callable[[Any], Any], tasks: Sequence[Any],
                 done: Callable[[Any, Any], None], limit: int) -> None:
    """Every task run once, here or in ``pool``, each ``done(task, result)``: up to ``limit``
    queued in the pool (it stays busy while this process runs a task), the rest run here; at
    the end, the queued tasks no worker has started are taken back (``Future.cancel``)."""
    pending: dict[Future, Any] = {}
    it = iter(tasks)

    def collect(timeout: float | None) -> None:
        finished, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
        for fut in finished:
            done(pending.pop(fut), fut.result())

    def steal() -> Any:
        for fut in reversed(list(pending)):
            if fut.cancel():
                return pending.pop(fut)
        return _END

    while True:
        for t in it if len(pending) < limit else ():
            pending[pool.submit(fn, t)] = t
            if len(pending) >= limit:
                break
        collect(0)
        t = next(it, _END)
        if t is _END:  # near the end: take back what the pool has not started
            t = steal()
        if t is not _END:
            done(t, fn(t))
        elif pending:
            collect(None)
        else:
            return


ADDRESS_TIMEOUT_S = 5.0


def check_ray_address(executor: str, address: str | None) -> None:
    """Refuse, before any work, an ``--address`` without the Ray executor or a ``HOST:PORT``
    where nothing listens (Ray itself retries such an address for minutes). Other forms Ray
    accepts (``auto``, ``ray://...``) are left to Ray."""
    if address is None:
        return
    if executor != "ray":
        raise ConfigError("an address needs the Ray executor", key="--address", value=address,
                          allowed="--executor ray --address HOST:PORT")
    host, sep, port = address.rpartition(":")
    if not sep or not host or "/" in address or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=ADDRESS_TIMEOUT_S).close()
    except OSError as e:
        raise ConfigError(f"cannot reach a Ray cluster there ({e.strerror or e})", key="--address",
                          value=address, allowed="HOST:PORT of a running head (ray start --head)"
                          ) from None


def run_ray(fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: Callable[[Any], None],
            workers: int | None, address: str | None, *, desc: str = "trials",
            progress: bool = True, weight: Callable[[Any], int] = lambda t: 1) -> None:
    """Run tasks as Ray remote functions: a local Ray instance, or a cluster at ``address``.

    A local instance started here is watched by ``ray_reaper``: if this process is killed,
    every Ray process it started ends within a second."""
    try:
        import ray
    except ImportError:
        raise ConfigError("the Ray executor needs Ray", key="--executor", value="ray",
                          allowed="pip install 'roversim[ray]', or --executor local") from None
    _single_threaded_env()
    owns = not ray.is_initialized()
    if owns:
        check_ray_address("ray", address)
    reaper = None
    if owns and not address:  # our own local Ray: it must not outlive a killed sweep
        from roversim.experiments import ray_reaper  # with the optional Ray extra only

        reaper = ray_reaper.start()
    if owns:
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "configure_logging": True, "logging_level": "ERROR"}
        if address:
            kw["address"] = address
        elif workers:
            kw["num_cpus"] = workers
        env = {v: "1" for v in WORKER_VARS}
        kw["runtime_env"] = {"env_vars": env}
        try:
            ray.init(**kw)
        except ConnectionError as e:
            if reaper is not None:
                reaper.done()
            raise ConfigError(f"cannot reach the Ray cluster: {e}", key="--address",
                              value=address) from None
    bar = _progress(sum(weight(t) for t in tasks), desc, progress)
    try:
        remote = ray.remote(num_cpus=1)(fn)
        limit = 4 * int(ray.cluster_resources().get("CPU", 1))
        it = iter(tasks)
        pending: dict[Any, Any] = {}
        for t in it:
            pending[remote.remote(t)] = t
            if len(pending) >= limit:
                break
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                t = pending.pop(ref)
                on_result(ray.get(ref))
                bar.update(weight(t))
            for t in it:
                pending[remote.remote(t)] = t
                if len(pending) >= limit:
                    break
    finally:
        bar.close()
        if owns:
            ray.shutdown()
        if reaper is not None:
            reaper.done()


def execute(fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: Callable[[Any], None], *,
            executor: str = "local", workers: int | None = None, address: str | None = None,
            desc: str = "trials", progress: bool = True,
            weight: Callable[[Any], int] = lambda t: 1) -> None:
    """Dispatch to the chosen executor (``local`` or ``ray``)."""
    if executor == "local":
        run_local(fn, tasks, on_result, workers or os.cpu_count() or 1, desc=desc,
                  progress=progress, weight=weight)
    elif executor == "ray":
        run_ray(fn, tasks, on_result, workers, address, desc=desc, progress=progress, weight=weight)
    else:
        raise ConfigError("unknown executor", key="--executor", value=executor,
                          allowed="local, ray")
