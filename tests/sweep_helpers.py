"""Shared by the sweep tests: run a sweep in its own process group and kill -9 it mid-way."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def kill_mid_sweep(scenario: Path, out: Path, *, workers: int, after_rows: int,
                   cwd: Path, timeout_s: float = 120.0) -> int:
    """Start ``roversim sweep``, SIGKILL the coordinator and its workers once ``trials.csv``
    holds more than ``after_rows`` lines; return how many trial rows survived."""
    p = subprocess.Popen([sys.executable, "-m", "roversim", "sweep", str(scenario), "--out",
                          str(out), "--no-progress", "--workers", str(workers)], cwd=cwd,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    trials = out / "trials.csv"
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if trials.exists() and trials.read_text().count("\n") > after_rows:
            break
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    return trials.read_text().count("\n") - 1
