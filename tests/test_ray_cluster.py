"""A sweep on a two-node Ray cluster (``ray start --head`` plus one ``ray start --address``
node on this machine, 1 CPU each) writes the same rows as the local process pool."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from sweep_helpers import run_sweep, trial_rows

from roversim.experiments.ray_reaper import process_stat

STUDY = """
name: ray-cluster-test
seed: 11
terrain:
  site: surveyor_vii
  area_m: [40.0, 40.0]
  burial_max_fraction: 0.0
  height_ratio_min: 0.3
study:
  dims: 2d
  terrains: 3
  errors_per_station: 5
  shapes: [prism3, cylinder]
  methods: [icp, trimmed_icp]
  translation_error_m: 0.1
  yaw_errors_deg: [-4, 0, 4]
  scan_rays: 720
  scan_height_m: 0.05
  scan_max_range_m: 8.0
"""


@pytest.mark.heavy
def test_60_trials_on_a_two_node_ray_cluster_match_the_local_pool(tmp_path):
    pytest.importorskip("ray")
    from roversim.experiments.ray_cluster import LocalRayCluster
    from roversim.experiments.ray_reaper import descendants

    scen = tmp_path / "study.yaml"
    scen.write_text(STUDY)
    local = run_sweep(scen, tmp_path / "local", "--workers", "2")
    assert local.returncode == 0, local.stderr
    ref = trial_rows(tmp_path / "local")
    assert len(ref) == 60
    succ = sum(r["success"] == "1" for r in ref.values())
    assert 0 < succ < 60, succ  # the comparison covers successes and failures alike

    cluster = LocalRayCluster(nodes=2, cpus_per_node=1).start()
    try:
        env = {**os.environ, "RAY_AUTH_MODE": "disabled"}
        probe = subprocess.run(
            [sys.executable, "-c", "import ray; ray.init(address=%r, logging_level='ERROR'); "
             "print(sum(n['Alive'] for n in ray.nodes()), int(ray.cluster_resources()['CPU']))"
             % cluster.address], capture_output=True, text=True, env=env)
        assert probe.stdout.split() == ["2", "2"], probe.stderr  # two live nodes, 1 CPU each
        r = run_sweep(scen, tmp_path / "ray", "--executor", "ray", "--address", cluster.address,
                      env=env)
        assert r.returncode == 0, r.stderr
        assert trial_rows(tmp_path / "ray") == ref
        started = {pid: st for p in cluster.procs for pid, st in descendants(p.pid).items()}
        assert len(started) >= 6, started  # GCS, two raylets, agents, workers, ...
    finally:
        cluster.stop()
    still = [pid for pid, st in started.items()
             if (s := process_stat(pid)) is not None and s[1] == st]
    assert not still, f"cluster processes alive after stop: {still}"
