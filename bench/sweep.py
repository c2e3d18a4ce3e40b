"""Monte Carlo throughput: the Table 1 study (``scenarios/study_table1.yaml``) on this machine.

The study is cut to its first ``TERRAINS`` terrains (every shape, every initial error: the same
mix of trials as the full study, ``TERRAINS x shapes x 50`` trials) and run twice through the
real sweep (``roversim.experiments.study.run_study``: capture, registration, trials.csv,
summary) into fresh folders: once with 1 worker, once with 2 (spawned processes, start-up
included). Metrics:

- ``trials_per_s``: throughput with 2 workers (all cores of this machine);
- ``trials_per_s_1``: throughput with 1 worker;
- ``scaling_2_vs_1`` = ``trials_per_s / trials_per_s_1`` (acceptance: at least 1.6);
- ``trials_per_s_1_thread``: 1 worker on one thread (``ROVERSIM_THREADS=1``, BLAS on one
  thread), and ``scaling_2_vs_1_thread`` = ``trials_per_s / trials_per_s_1_thread``: what a
  second core adds (a single worker alone casts on every core, so ``scaling_2_vs_1`` compares
  with a worker that may use more than one);
- ``table1_minutes``: the full study's trial count over ``trials_per_s`` (a projection; the
  README gives the measured time of a full run);
- ``identical``: 1 if both runs wrote the same results (timing columns aside), else 0;
- ``trials_per_s_ray_cluster``: the same study through ``--executor ray`` on a Ray cluster of
  two 1-CPU nodes on this machine (``ray start --head`` plus one ``ray start --address``:
  ``roversim.experiments.ray_cluster``; cluster start-up excluded, the driver's connection
  included), when Ray is installed; ``identical_ray_cluster``: 1 if its rows equal the local
  runs'.
"""

from __future__ import annotations

import contextlib
import csv
import os
import tempfile
import time
from pathlib import Path

from roversim.config import load_scenario
from roversim.experiments.study import run_study, trial_count
from roversim.threads import one_thread

ROOT = Path(__file__).resolve().parents[1]
TERRAINS = 8


def _rows(path: Path) -> list[tuple]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)]
    return sorted(tuple(r.items()) for r in rows)


def run() -> dict[str, float]:
    full = load_scenario(ROOT / "scenarios" / "study_table1.yaml", {})
    scen = full.model_copy(update={"study": full.study.model_copy(update={"terrains": TERRAINS})})
    n = trial_count(scen)
    times, results = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for key, workers in (("1", 1), ("2", 2), ("1_thread", 1)):
            out = Path(tmp) / f"w{key}"
            t0 = time.perf_counter()
            with one_thread() if key == "1_thread" else contextlib.nullcontext():
                run_study(scen, out, workers=workers, progress=False)
            times[key] = time.perf_counter() - t0
            results[key] = _rows(out / "trials.csv")
        ray = _ray_cluster(scen, Path(tmp) / "ray")
    tps1, tps2, tps1t = n / times["1"], n / times["2"], n / times["1_thread"]
    out = {"trials": float(n), "trials_per_s": tps2, "trials_per_s_1": tps1,
           "scaling_2_vs_1": tps2 / tps1, "trials_per_s_1_thread": tps1t,
           "scaling_2_vs_1_thread": tps2 / tps1t,
           "table1_minutes": trial_count(full) / tps2 / 60.0,
           "identical": float(results["1"] == results["2"] == results["1_thread"])}
    if ray is not None:
        out["trials_per_s_ray_cluster"] = n / ray[0]
        out["identical_ray_cluster"] = float(ray[1] == results["1"])
    return out


def _ray_cluster(scen, out: Path) -> tuple[float, list[tuple]] | None:
    """(seconds, rows) of the study on a local two-node Ray cluster; None without Ray."""
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")  # the local test cluster (read at import)
    try:
        import ray
    except ImportError:
        return None
    from roversim.experiments.ray_cluster import LocalRayCluster

    with LocalRayCluster(nodes=2, cpus_per_node=1) as cluster:
        t0 = time.perf_counter()
        run_study(scen, out, workers=None, progress=False, executor="ray",
                  address=cluster.address)
        seconds = time.perf_counter() - t0
        if ray.is_initialized():
            ray.shutdown()
    return seconds, _rows(out / "trials.csv")
