"""Monte Carlo sweeps: trial numbering, identical results for any worker count and executor,
kill -9 and resume, failures recorded, one-line errors."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
from sweep_helpers import kill_mid_sweep

from roversim.config import load_scenario
from roversim.experiments.study import build_tasks, trial_count, trial_spec

ROOT = Path(__file__).resolve().parent.parent

STUDY_2D = """
name: sweep-test
seed: 7
terrain:
  site: surveyor_vii
  area_m: [40.0, 40.0]
  burial_max_fraction: 0.0
  height_ratio_min: 0.3
study:
  dims: 2d
  terrains: {terrains}
  errors_per_station: 10
  shapes: [prism3, cylinder]
  methods: [icp, trimmed_icp]
  translation_error_m: 0.3
  yaw_errors_deg: [-10, 0, 10]
  scan_rays: 720
  scan_height_m: 0.05
  scan_max_range_m: {range_m}
"""


def _scenario(tmp_path: Path, terrains: int = 5, range_m: float = 8.0) -> Path:
    f = tmp_path / "study.yaml"
    f.write_text(STUDY_2D.format(terrains=terrains, range_m=range_m))
    return f


def _sweep(scen: Path, out: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "roversim", "sweep", str(scen), "--out", str(out),
                           "--no-progress", *args], capture_output=True, text=True, cwd=ROOT)


def _rows(out: Path) -> dict[int, dict[str, str]]:
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    ids = [int(r["trial_id"]) for r in rows]
    assert len(ids) == len(set(ids)), "a trial was recorded twice"
    return {int(r["trial_id"]): {k: v for k, v in r.items() if k != "seconds"} for r in rows}


def test_trial_ids_decode_the_enumeration(tmp_path):
    scen = load_scenario(_scenario(tmp_path))
    assert trial_count(scen) == 2 * 5 * 1 * 10 * 2 == 200
    tasks = build_tasks(scen)
    assert len(tasks) == 2 * 5
    seen = [t.trial_id for task in tasks for t in task.trials]
    assert seen == list(range(200))
    for tid in (0, 1, 37, 199):
        s = trial_spec(scen, tid)
        assert s.method == ["icp", "trimmed_icp"][tid % 2]
        assert s.shape == ["prism3", "cylinder"][tid // 100]
    # every method sees identical trials: same error and station for consecutive ids
    a, b = trial_spec(scen, 10), trial_spec(scen, 11)
    assert (a.shape, a.terrain_id, a.error_id) == (b.shape, b.terrain_id, b.error_id)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    scen = _scenario(d)
    r = _sweep(scen, d / "w1", "--workers", "1")
    assert r.returncode == 0, r.stderr
    return scen, _rows(d / "w1"), d / "w1"


def test_200_trials_same_results_with_one_and_two_workers(reference, tmp_path):
    scen, ref, out1 = reference
    assert len(ref) == 200
    r = _sweep(scen, tmp_path / "w2", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(tmp_path / "w2") == ref
    for f in ("summary.json", "summary.md", "convergence_rate.png", "basin_yaw.png",
              "basin_translation.png"):
        assert (out1 / f).is_file(), f
    # the success column is the independent threshold test on the recorded errors
    for row in ref.values():
        ok = float(row["final_error_m"]) < 0.05 and float(row["final_yaw_error_deg"]) < 0.5
        assert row["success"] == ("1" if ok else "0")


@pytest.mark.heavy
def test_ray_executor_gives_the_same_results(reference, tmp_path):
    pytest.importorskip("ray")
    scen, ref, _ = reference
    r = _sweep(scen, tmp_path / "ray", "--executor", "ray", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(tmp_path / "ray") == ref


def test_kill_9_then_resume_runs_every_trial_exactly_once(reference, tmp_path):
    scen, ref, _ = reference
    out = tmp_path / "killed"
    n_before = kill_mid_sweep(scen, out, workers=2, after_rows=30, cwd=ROOT)
    assert 0 < n_before < 200, n_before
    r = _sweep(scen, out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(out) == ref


def test_trials_flag_runs_the_first_n_then_the_rest(reference, tmp_path):
    scen, ref, _ = reference
    r = _sweep(scen, tmp_path / "part", "--workers", "1", "--trials", "25")
    assert r.returncode == 0, r.stderr
    part = _rows(tmp_path / "part")
    assert set(part) == set(range(25)) and all(part[i] == ref[i] for i in part)


def test_a_trial_that_raises_is_recorded_and_the_sweep_goes_on(tmp_path):
    scen = _scenario(tmp_path, terrains=1, range_m=0.06)  # scans see (almost) nothing
    r = _sweep(scen, tmp_path / "fail", "--workers", "1")
    assert r.returncode == 0, r.stderr
    rows = _rows(tmp_path / "fail")
    assert len(rows) == 40
    failed = [row for row in rows.values() if row["error"]]
    assert failed and all(row["success"] == "0" for row in failed)
    assert "too few points" in failed[0]["error"]


@pytest.mark.parametrize("text,needle", [
    ("study:\n  methods: [magic]\n", "study.methods"),
    ("study:\n  terrains: 0\n", "study.terrains"),
    ("study:\n  shapes: [cube]\n", "study.shapes"),
    ("study:\n  dims: 2d\n  obstacle_min_height_m: 0.05\n", "study.obstacle_min_height_m"),
])
def test_bad_study_gives_one_line_and_exit_2(tmp_path, text, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    r = _sweep(f, tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert str(f) in r.stderr  # the file is named, also for checks across keys
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_bad_flags(tmp_path):
    f = _scenario(tmp_path)
    r = _sweep(f, tmp_path / "o", "--workers", "0")
    assert r.returncode == 2 and "--workers" in r.stderr
    r = subprocess.run([sys.executable, "-m", "roversim", "trial", str(tmp_path / "nowhere"),
                        "--id", "1"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
