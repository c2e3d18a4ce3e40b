"""Shared by the sweep tests: run a sweep (to its end, or in its own process group and kill -9
it mid-way: the whole group, or the coordinator alone), read its rows, and read the process
table from ``/proc``."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run_sweep(scenario: Path, out: Path, *args: str, env: dict | None = None
              ) -> subprocess.CompletedProcess:
    """``roversim sweep SCENARIO --out OUT --no-progress ARGS`` from the repository, to its end."""
    return subprocess.run([sys.executable, "-m", "roversim", "sweep", str(scenario), "--out",
                           str(out), "--no-progress", *args], capture_output=True, text=True,
                          cwd=ROOT, env=env)


def trial_rows(out: Path, drop: tuple[str, ...] | frozenset = ("seconds",)
               ) -> dict[int, dict[str, str]]:
    """``OUT/trials.csv`` by trial id, without the ``drop`` (timing) columns; each id once."""
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    ids = [int(r["trial_id"]) for r in rows]
    assert len(ids) == len(set(ids)), "a trial was recorded twice"
    return {int(r["trial_id"]): {k: v for k, v in r.items() if k not in drop} for r in rows}


def start_sweep(scenario: Path, out: Path, *, workers: int, cwd: Path,
                args: tuple[str, ...] = ()) -> subprocess.Popen:
    """``roversim sweep`` in a new session (so a test can always clean up its whole group)."""
    return subprocess.Popen([sys.executable, "-m", "roversim", "sweep", str(scenario), "--out",
                             str(out), "--no-progress", "--workers", str(workers), *args],
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def wait_rows(out: Path, rows: int, timeout_s: float = 120.0,
              proc: subprocess.Popen | None = None) -> int:
    """Wait until ``trials.csv`` holds more than ``rows`` trial rows; return the count."""
    trials = out / "trials.csv"
    deadline = time.time() + timeout_s
    n = 0
    while time.time() < deadline:
        n = trials.read_text().count("\n") - 1 if trials.exists() else 0
        if n > rows or (proc is not None and proc.poll() is not None):
            return n
        time.sleep(0.02)
    return n


def kill_group(p: subprocess.Popen) -> None:
    """SIGKILL every process of the sweep's group (a no-op once they are gone)."""
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait()


def kill_mid_sweep(scenario: Path, out: Path, *, workers: int, after_rows: int,
                   cwd: Path, timeout_s: float = 120.0) -> int:
    """Start ``roversim sweep``, SIGKILL the coordinator and its workers once ``trials.csv``
    holds more than ``after_rows`` lines; return how many trial rows survived."""
    p = start_sweep(scenario, out, workers=workers, cwd=cwd)
    wait_rows(out, after_rows - 1, timeout_s)
    kill_group(p)
    return (out / "trials.csv").read_text().count("\n") - 1


def proc_stat(pid: int) -> tuple[str, int, int] | None:
    """(state, ppid, start time in clock ticks) of a process from ``/proc/PID/stat``; None if
    there is no such process."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    rest = text[text.rindex(")") + 2:].split()  # the name in (...) may hold spaces
    return rest[0], int(rest[1]), int(rest[19])


def descendants(pid: int) -> dict[int, int]:
    """{pid: start time} of every live process below ``pid`` (children, grandchildren, ...)."""
    table = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            st = proc_stat(int(d))
            if st is not None:
                table[int(d)] = st
    out: dict[int, int] = {}
    frontier = [pid]
    while frontier:
        parent = frontier.pop()
        for child, (_, ppid, start) in table.items():
            if ppid == parent and child not in out:
                out[child] = start
                frontier.append(child)
    return out


def alive(pid: int, start: int) -> bool:
    """Whether that process (same pid and start time) still runs; a zombie counts as dead."""
    st = proc_stat(pid)
    return st is not None and st[2] == start and st[0] != "Z"


def kill_coordinator_mid_sweep(scenario: Path, out: Path, *, workers: int, after_rows: int,
                               cwd: Path, wait_s: float = 5.0, timeout_s: float = 120.0,
                               args: tuple[str, ...] = ()
                               ) -> tuple[int, dict[int, int], float | None]:
    """Start a sweep, SIGKILL its coordinator alone (not its group) once ``trials.csv`` holds
    more than ``after_rows`` rows. Returns (rows that survived, the coordinator's descendants
    just before the kill, seconds until the last of them was gone or None if some still live
    after ``wait_s``). The group and every recorded descendant are killed at the end in any
    case: a failing test leaves no orphans behind."""
    p = start_sweep(scenario, out, workers=workers, cwd=cwd, args=args)
    kids: dict[int, int] = {}
    try:
        wait_rows(out, after_rows, timeout_s, proc=p)
        kids = descendants(p.pid)
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        t0 = time.time()
        gone_after = None
        while time.time() - t0 < wait_s:
            if not any(alive(k, s) for k, s in kids.items()):
                gone_after = time.time() - t0
                break
            time.sleep(0.05)
        return (out / "trials.csv").read_text().count("\n") - 1, kids, gone_after
    finally:
        kill_group(p)
        for k, start in kids.items():  # also any that left the group (a new session)
            if alive(k, start):
                os.kill(k, signal.SIGKILL)


def task_with_pid(k: int) -> tuple[int, int, str]:
    """A pool task for the executor tests: its input, the process that ran it and the thread
    setting it ran under (module-level, so spawned workers can import it)."""
    import os
    import time

    time.sleep(0.01 * (k % 3))  # uneven tasks, as a sweep's
    return k, os.getpid(), os.environ.get("ROVERSIM_THREADS", "")


def stop_with(p: subprocess.Popen, sig: int, wait_s: float) -> tuple[str, str]:
    """Send ``sig`` until ``p`` ends (at most three times, ``wait_s`` apart: Python drops a
    signal that lands inside a finalizer, and a user would press Ctrl-C again); its output."""
    for _ in range(3):
        p.send_signal(sig)
        try:
            return p.communicate(timeout=wait_s)
        except subprocess.TimeoutExpired:
            continue
    raise AssertionError("the process did not stop")
