"""The local executor: every task run exactly once whatever the worker count, the calling
process working beside the pool on one thread, and its own thread setting given back."""

from __future__ import annotations

import os

import pytest
from sweep_helpers import task_with_pid

from roversim.experiments.executors import run_local
from roversim.threads import THREADS_ENV


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_each_task_once_and_the_caller_works_too(workers: int, monkeypatch: pytest.MonkeyPatch
                                                 ) -> None:
    monkeypatch.delenv(THREADS_ENV, raising=False)
    got: list[tuple[int, int, str]] = []
    run_local(task_with_pid, list(range(60)), got.append, workers, progress=False)
    assert sorted(k for k, _, _ in got) == list(range(60))
    pids = {pid for _, pid, _ in got}
    here = {threads for _, pid, threads in got if pid == os.getpid()}
    assert os.getpid() in pids  # the calling process ran tasks itself
    if workers == 1:
        assert pids == {os.getpid()} and here == {""}  # alone: every core (no setting)
    else:
        assert 1 < len(pids) <= workers  # and the pool's workers did too
        assert {t for _, _, t in got} == {"1"}  # everyone on one thread beside the others
    assert THREADS_ENV not in os.environ  # the caller's own setting given back


def test_a_task_that_raises_stops_the_run(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(TypeError):
        run_local(task_with_pid, [1, 2, "three", 4], lambda r: None, 2, progress=False)
    assert THREADS_ENV not in os.environ
