"""The helper thread (`roversim.threads.beside`) and the core count roversim's own work may use."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from roversim.threads import THREADS_ENV, TWO_THREADS_MIN, beside, two_threads, usable_cores


def test_beside_runs_on_another_thread_in_order_and_returns_or_raises():
    here = threading.get_ident()
    seen: list[int] = []
    pending = [beside(seen.append, i) for i in range(50)]
    assert [p.result() for p in pending] == [None] * 50
    assert seen == list(range(50))                          # one helper: calls in order
    assert beside(threading.get_ident).result() != here
    with pytest.raises(ZeroDivisionError):
        beside(lambda: 1 / 0).result()
    assert beside(sum, [1, 2, 3]).result() == 6             # the helper survives a raise
    # NumPy's draws on the helper are the draws the caller would make
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    assert np.array_equal(beside(a.standard_normal, 1000).result(), b.standard_normal(1000))


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_gets_a_helper_of_its_own():
    beside(int).result()                                     # the parent's helper exists
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: the parent's helper thread did not survive the fork
        ok = beside(os.getpid).result() == os.getpid()
        os.write(w, b"1" if ok else b"0")
        os._exit(0)
    os.close(w)
    got = os.read(r, 1)
    os.waitpid(pid, 0)
    assert got == b"1"


def test_usable_cores_and_when_images_split(monkeypatch):
    every = len(os.sched_getaffinity(0))
    assert usable_cores(0) == every and usable_cores(3) == 3
    monkeypatch.setenv(THREADS_ENV, "1")
    assert usable_cores() == 1
    assert not two_threads(10**7)                           # a sweep worker's one thread
    monkeypatch.delenv(THREADS_ENV)
    assert usable_cores() == every
    assert two_threads(TWO_THREADS_MIN) == (every > 1) and not two_threads(TWO_THREADS_MIN - 1)
    assert not two_threads(10**7, nthreads=1)
