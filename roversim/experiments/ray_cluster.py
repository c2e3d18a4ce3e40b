"""A Ray cluster of several nodes on this machine, started and ended by us: for tests, the
scale benchmark and trying ``--executor ray --address`` before pointing it at a real cluster.

Each node is a ``ray start --block`` process (the head with ``--head``, the others with
``--address``) in a session of its own, so that everything a node starts (GCS, raylet, agents,
workers) stays below that one process; :meth:`LocalRayCluster.stop` records those descendants,
sends the ``ray start`` processes SIGTERM (Ray's own orderly shutdown) and SIGKILLs whatever of
the recorded processes still runs after ``grace_s``. Nothing else on the machine is touched
(``ray stop`` would end every Ray process of the user).

The cluster runs without token authentication (``RAY_AUTH_MODE=disabled``, Ray 2.60's switch
for a local test cluster); the driver that connects to it needs the same setting in its
environment. Linux only (``/proc``).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from roversim.experiments.ray_reaper import descendants, kill_recorded

STARTED = "Ray runtime started"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ray_cli() -> list[str]:
    exe = Path(sys.executable).with_name("ray")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "ray.scripts.scripts"]


class LocalRayCluster:
    """``nodes`` Ray nodes on this machine with ``cpus_per_node`` CPUs each; ``address`` is the
    head's ``host:port`` (what ``roversim sweep --executor ray --address`` takes)."""

    def __init__(self, nodes: int = 2, cpus_per_node: int = 1, start_timeout_s: float = 90.0,
                 grace_s: float = 10.0) -> None:
        if nodes < 1 or cpus_per_node < 1:
            raise ValueError("a cluster needs at least one node with at least one CPU")
        self.nodes, self.cpus, self.timeout_s, self.grace_s = nodes, cpus_per_node, start_timeout_s, grace_s
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.procs: list[subprocess.Popen] = []
        self.logs: list[Path] = []
        # a short folder: Ray's Unix sockets live below it (107-character path limit)
        self.temp_dir = Path(tempfile.mkdtemp(prefix="rsray", dir="/tmp"))
        self.env = {**os.environ, "RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0"}

    def _start_node(self, head: bool) -> None:
        log = self.temp_dir / f"node{len(self.procs)}.log"
        where = (["--head", "--port", str(self.port), "--temp-dir", str(self.temp_dir),
                  "--include-dashboard", "false"] if head else ["--address", self.address])
        cmd = [*_ray_cli(), "start", *where, "--num-cpus", str(self.cpus),
               "--disable-usage-stats", "--block"]
        with open(log, "wb") as out:
            self.procs.append(subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                               env=self.env, start_new_session=True))
        self.logs.append(log)
        t0 = time.monotonic()
        while STARTED not in log.read_text(errors="replace"):
            if self.procs[-1].poll() is not None or time.monotonic() - t0 > self.timeout_s:
                tail = log.read_text(errors="replace")[-2000:]
                self.stop()
                raise RuntimeError(f"ray start failed ({' '.join(cmd)}):\n{tail}")
            time.sleep(0.2)

    def start(self) -> "LocalRayCluster":
        """Start the head, then the other nodes, each once Ray reports it started."""
        self._start_node(head=True)
        for _ in range(self.nodes - 1):
            self._start_node(head=False)
        return self

    def stop(self) -> None:
        """End every process the nodes started (and only those), then remove the temp folder."""
        recorded: dict[int, int] = {}
        for p in self.procs:
            if p.poll() is None:
                recorded.update(descendants(p.pid))
        for p in reversed(self.procs):  # workers first, then the head
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, self.grace_s - (time.monotonic() - t0)))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        kill_recorded(recorded)
        self.procs = []
        shutil.rmtree(self.temp_dir, ignore_errors=True)

    def __enter__(self) -> "LocalRayCluster":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

