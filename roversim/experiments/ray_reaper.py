"""End a local Ray instance's processes within a second when the sweep that started it dies.

Ray shares the fate of the driver for its core processes (GCS, raylet, monitors: started with
``PR_SET_PDEATHSIG``), and its workers follow the raylet within about two seconds. But the
per-node agents (``DashboardAgent``, ``RuntimeEnvAgent``) notice the raylet's death and then
try to report it to the (dead) GCS with a 60 s timeout: after a ``kill -9`` of the sweep they
hold their memory for a minute (measured with Ray 2.61).

So a sweep that starts its own local Ray also starts this reaper (``python -m
roversim.experiments.ray_reaper DRIVER_PID``) with a pipe on its stdin whose only writer is the
driver. While the driver lives, the reaper records the driver's descendants from ``/proc``
every ``POLL_S``; when the pipe reaches end of file (the driver died, however) it SIGKILLs the
recorded processes that still run (same pid and start time) and exits. A driver that ends
normally writes ``done`` first and the reaper just exits. Linux only (``/proc``); elsewhere
:func:`start` does nothing.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from pathlib import Path

POLL_S = 0.5
DONE = b"done\n"


def process_stat(pid: int) -> tuple[int, int] | None:
    """(ppid, start time in clock ticks) of a live, non-zombie process; None otherwise."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    rest = text[text.rindex(")") + 2:].split()
    return None if rest[0] == "Z" else (int(rest[1]), int(rest[19]))


def descendants(pid: int) -> dict[int, int]:
    """{pid: start time} of the live processes below ``pid``."""
    table = {}
    for d in os.listdir("/proc"):
        if d.isdigit() and (st := process_stat(int(d))) is not None:
            table[int(d)] = st
    out: dict[int, int] = {}
    frontier = [pid]
    while frontier:
        parent = frontier.pop()
        for child, (ppid, start) in table.items():
            if ppid == parent and child not in out:
                out[child] = start
                frontier.append(child)
    return out


def kill_recorded(recorded: dict[int, int]) -> None:
    """SIGKILL the recorded processes ({pid: start time}) that still run as themselves."""
    for pid, start in recorded.items():
        st = process_stat(pid)
        if st is not None and st[1] == start:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def main(driver_pid: int) -> int:
    """Record the driver's descendants until stdin closes; kill them unless told ``done``."""
    me = os.getpid()
    recorded: dict[int, int] = {}
    fd = sys.stdin.fileno()
    got = b""
    while True:
        ready, _, _ = select.select([fd], [], [], POLL_S)
        if ready:
            chunk = os.read(fd, 64)
            if not chunk:
                break
            got += chunk
            if got.endswith(DONE):
                return 0
        recorded.update({p: s for p, s in descendants(driver_pid).items() if p != me})
    kill_recorded(recorded)
    return 0


class Reaper:
    """The driver's end of a running reaper."""

    def __init__(self, proc: subprocess.Popen | None) -> None:
        self.proc = proc

    def done(self) -> None:
        """The driver shut Ray down itself: let the reaper go without killing anything."""
        if self.proc is None:
            return
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(DONE)
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def start() -> Reaper:
    """Start the reaper for this process (a no-op Reaper where there is no ``/proc``)."""
    if not sys.platform.startswith("linux") or not os.path.isdir("/proc/self"):
        return Reaper(None)
    proc = subprocess.Popen([sys.executable, "-m", "roversim.experiments.ray_reaper",
                             str(os.getpid())], stdin=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return Reaper(proc)


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1])))
