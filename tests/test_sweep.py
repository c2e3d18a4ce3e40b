"""Monte Carlo sweeps: trial numbering, identical results for any worker count and executor,
kill -9 and resume, failures recorded, one-line errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from sweep_helpers import kill_mid_sweep

from roversim.config import load_scenario
from roversim.experiments.study import build_tasks, run_order, trial_count, trial_spec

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
    assert sorted(seen) == list(range(200))
    for task in tasks:  # a task is the trials of one (shape, terrain, station)
        assert {(t.shape, t.terrain_id, t.station_id) for t in task.trials} == \
            {(task.shape, task.terrain_id, task.station_id)}
        assert len(task.trials) == 10 * 2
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


def test_run_order_spans_every_shape_and_method_and_keeps_tasks_together(tmp_path):
    scen = load_scenario(_scenario(tmp_path))
    order = run_order(scen)
    assert sorted(order) == list(range(200))  # every trial exactly once
    combos = {("prism3", "icp"), ("prism3", "trimmed_icp"), ("cylinder", "icp"),
              ("cylinder", "trimmed_icp")}
    specs = [trial_spec(scen, i) for i in order]
    assert {(s.shape, s.method) for s in specs[:4]} == combos  # shapes x methods trials
    for n in (4, 7, 25, 40):  # within the first (terrain, station): one task per shape
        tasks = build_tasks(scen, n)
        assert sum(len(t.trials) for t in tasks) == n
        assert sorted((t.shape, t.terrain_id, t.station_id) for t in tasks) == \
            [("cylinder", 0, 0), ("prism3", 0, 0)]
    # every method of an initial error runs on the same pair, before the next error
    for a, b in zip(specs[:-1:2], specs[1::2]):
        assert (a.shape, a.terrain_id, a.station_id, a.error_id) == (
            b.shape, b.terrain_id, b.station_id, b.error_id)
        assert (a.method, b.method) == ("icp", "trimmed_icp")
    # a resumed larger N skips the finished trials and runs only the new ones
    first = {s.trial_id for t in build_tasks(scen, 25) for s in t.trials}
    more = {s.trial_id for t in build_tasks(scen, 60, skip=first) for s in t.trials}
    assert not first & more and len(more) == 35


def test_trials_flag_spans_the_study_then_a_larger_n_continues(reference, tmp_path):
    scen, ref, _ = reference
    out = tmp_path / "part"
    r = _sweep(scen, out, "--workers", "2", "--trials", "6")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"roversim sweep: 6/6 trials in {out}"), r.stdout
    part = _rows(out)
    assert len(part) == 6 and all(part[i] == ref[i] for i in part)  # same ids, same results
    assert {(row["shape"], row["method"]) for row in part.values()} == {
        (sh, m) for sh in ("prism3", "cylinder") for m in ("icp", "trimmed_icp")}
    r = _sweep(scen, out, "--workers", "1", "--trials", "50")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"roversim sweep: 50/50 trials in {out} (44 run now"), r.stdout
    more = _rows(out)  # _rows asserts that no trial id is there twice
    assert len(more) == 50 and set(part) < set(more) and all(more[i] == ref[i] for i in more)
    assert json.loads((out / "summary.json").read_text())["trials_done"] == 50


def test_summary_counts_each_trial_once(reference, tmp_path):
    """Even from a trials.csv holding every row twice (two writers), one row per trial id."""
    scen_path, ref, out = reference
    from roversim.experiments.store import read_trials
    from roversim.report.registration_study import summarize

    lines = (out / "trials.csv").read_text().splitlines(keepends=True)
    doubled = tmp_path / "trials.csv"
    doubled.write_text("".join(lines + lines[1:]))
    rows = read_trials(doubled)
    assert len(rows) == 200 == len({r["trial_id"] for r in rows})
    twice = list(csv.DictReader(open(doubled, newline="")))
    assert len(twice) == 400
    s = summarize(load_scenario(scen_path), twice)
    assert s["trials_done"] == 200
    assert sum(g["trials"] for g in s["groups"]) == 200
    for g in s["groups"]:  # each group's count is its share of the study, not twice that
        assert g["trials"] == 50
        assert g["successes"] == sum(1 for r in ref.values() if r["shape"] == g["shape"]
                                     and r["method"] == g["method"] and r["success"] == "1")


def test_summary_records_the_versions(reference):
    import platform

    import numpy
    import scipy

    _, _, out = reference
    v = json.loads((out / "summary.json").read_text())["versions"]
    # the sweep ran in this interpreter (sys.executable): the same packages
    assert v["numpy"] == numpy.__version__ and v["scipy"] == scipy.__version__
    assert v["python"] == platform.python_version()
    md = (out / "summary.md").read_text()
    assert f"numpy {numpy.__version__}" in md and f"python {platform.python_version()}" in md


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
