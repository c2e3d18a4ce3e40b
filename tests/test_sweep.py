"""Monte Carlo sweeps: trial numbering, identical results for any worker count and executor,
kill -9 and resume, failures recorded, one-line errors."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from sweep_helpers import (
    alive,
    kill_coordinator_mid_sweep,
    kill_group,
    kill_mid_sweep,
    run_sweep,
    start_sweep,
    trial_rows,
    wait_rows,
)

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
    r = run_sweep(scen, d / "w1", "--workers", "1")
    assert r.returncode == 0, r.stderr
    return scen, trial_rows(d / "w1"), d / "w1"


def test_200_trials_same_results_with_one_and_two_workers(reference, tmp_path):
    scen, ref, out1 = reference
    assert len(ref) == 200
    r = run_sweep(scen, tmp_path / "w2", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert trial_rows(tmp_path / "w2") == ref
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
    r = run_sweep(scen, tmp_path / "ray", "--executor", "ray", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert trial_rows(tmp_path / "ray") == ref


def test_kill_9_then_resume_runs_every_trial_exactly_once(reference, tmp_path):
    scen, ref, _ = reference
    out = tmp_path / "killed"
    n_before = kill_mid_sweep(scen, out, workers=2, after_rows=30, cwd=ROOT)
    assert 0 < n_before < 200, n_before
    r = run_sweep(scen, out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert trial_rows(out) == ref


def test_trial_rerun_reproduces_its_row_and_writes_its_folder_whole(reference, tmp_path):
    _, ref, out1 = reference
    tid = 37
    cmd = [sys.executable, "-m", "roversim", "-q", "trial", str(out1), "--id", str(tid),
           "--out", str(tmp_path / "t")]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stdout == "" and r.stderr == "", r.stderr
    row = json.loads((tmp_path / "t" / "trial.json").read_text())
    assert repr(row["final_error_m"]) == ref[tid]["final_error_m"]
    assert {p.name for p in (tmp_path / "t").iterdir()} == {".roversim", "trial.json", "trial.png"}
    # a rerun replaces its own earlier output; a folder of other files is left alone
    assert subprocess.run(cmd, capture_output=True, cwd=ROOT).returncode == 0
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    r = subprocess.run(cmd[:-1] + [str(tmp_path / "mine")], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 2 and "holds files roversim did not write" in r.stderr
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["notes.txt"]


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
    r = run_sweep(scen, out, "--workers", "2", "--trials", "6")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"roversim sweep: 6/6 trials in {out}"), r.stdout
    part = trial_rows(out)
    assert len(part) == 6 and all(part[i] == ref[i] for i in part)  # same ids, same results
    assert {(row["shape"], row["method"]) for row in part.values()} == {
        (sh, m) for sh in ("prism3", "cylinder") for m in ("icp", "trimmed_icp")}
    r = run_sweep(scen, out, "--workers", "1", "--trials", "50")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"roversim sweep: 50/50 trials in {out} (44 run now"), r.stdout
    more = trial_rows(out)  # _rows asserts that no trial id is there twice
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
    s = summarize(load_scenario(scen_path), twice, 200)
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
    r = run_sweep(scen, tmp_path / "fail", "--workers", "1")
    assert r.returncode == 0, r.stderr
    rows = trial_rows(tmp_path / "fail")
    assert len(rows) == 40
    failed = [row for row in rows.values() if row["error"]]
    assert failed and all(row["success"] == "0" for row in failed)
    assert "too few points" in failed[0]["error"]


@pytest.fixture(scope="module")
def big(tmp_path_factory):
    """A 1000-trial study (about 10 s on one core): long enough to act on a running sweep."""
    d = tmp_path_factory.mktemp("big")
    scen = _scenario(d, terrains=25)
    r = run_sweep(scen, d / "ref", "--workers", "1")
    assert r.returncode == 0, r.stderr
    return scen, trial_rows(d / "ref")


def test_a_second_sweep_into_a_folder_in_use_is_refused(big, tmp_path):
    scen, ref = big
    out = tmp_path / "shared"
    first = start_sweep(scen, out, workers=1, cwd=ROOT)
    try:
        assert wait_rows(out, 0, proc=first) > 0 and first.poll() is None
        # held mid-sweep (it keeps its lock), so the second meets a live sweep however fast
        # the machine finishes the first; then let go to finish
        os.killpg(first.pid, signal.SIGSTOP)
        try:
            before = {f: (out / f).read_bytes() for f in ("scenario.yaml", "sweep.lock")}
            second = run_sweep(scen, out, "--workers", "1")
            assert first.poll() is None, "the first sweep ended before the second was tried"
        finally:
            os.killpg(first.pid, signal.SIGCONT)
        assert second.returncode == 2, second.stderr
        assert len(second.stderr.strip().splitlines()) == 1 and "Traceback" not in second.stderr
        assert str(out) in second.stderr and f"pid {first.pid}" in second.stderr
        assert second.stdout == ""
        assert {f: (out / f).read_bytes() for f in before} == before
        assert before["sweep.lock"] == f"{first.pid}\n".encode()
        stdout, stderr = first.communicate(timeout=300)
    finally:
        kill_group(first)
    assert first.returncode == 0, stderr
    assert stdout.startswith(f"roversim sweep: 1000/1000 trials in {out}"), stdout
    rows = trial_rows(out)  # asserts every trial id is there once
    assert rows == ref
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials_done"] == summary["trials_total"] == 1000
    assert sum(g["trials"] for g in summary["groups"]) == 1000


def test_kill_9_of_the_coordinator_alone_leaves_no_workers_then_resumes(big, tmp_path):
    scen, ref = big
    out = tmp_path / "orphans"
    n, kids, gone_after = kill_coordinator_mid_sweep(scen, out, workers=3, after_rows=100,
                                                     cwd=ROOT, wait_s=5.0)
    assert 100 < n < 1000, n
    assert len(kids) >= 3, kids  # two pool workers (the coordinator is the third) and the tracker
    still = [k for k, start in kids.items() if alive(k, start)]
    assert gone_after is not None and not still, f"alive 5 s after kill -9: {still}"
    r = run_sweep(scen, out, "--workers", "2")  # the lock went with the killed coordinator
    assert r.returncode == 0, r.stderr
    assert trial_rows(out) == ref


@pytest.mark.heavy
def test_kill_9_of_a_ray_sweep_leaves_no_ray_processes_then_resumes(big, tmp_path, monkeypatch):
    pytest.importorskip("ray")
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")  # a local test cluster (Ray 2.x)
    scen, ref = big
    out = tmp_path / "ray_orphans"
    n, kids, gone_after = kill_coordinator_mid_sweep(
        scen, out, workers=2, after_rows=100, cwd=ROOT, wait_s=5.0,
        args=("--executor", "ray"))
    assert 100 < n < 1000, n
    assert len(kids) >= 6, kids  # GCS, raylet, agents, workers, ...
    still = [k for k, start in kids.items() if alive(k, start)]
    assert gone_after is not None and not still, f"alive 5 s after kill -9: {still}"
    r = run_sweep(scen, out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert trial_rows(out) == ref


def test_ray_reaper_kills_what_a_killed_driver_started(tmp_path):
    """The reaper ends the processes a SIGKILLed driver leaves (and nothing after ``done``)."""
    import os
    import signal
    import time

    from sweep_helpers import proc_stat

    driver = ("import subprocess, sys, time; from roversim.experiments import ray_reaper; "
              "r = ray_reaper.start(); c = subprocess.Popen(['sleep', '60']); "
              "print(c.pid, r.proc.pid, flush=True); "
              "time.sleep(1.5 if sys.argv[1] == 'kill' else 1.0); "
              "r.done() if sys.argv[1] == 'done' else None; print('ok', flush=True); "
              "time.sleep(60)")
    for mode in ("kill", "done"):
        p = subprocess.Popen([sys.executable, "-c", driver, mode], cwd=ROOT,
                             stdout=subprocess.PIPE, text=True, start_new_session=True)
        try:
            child, reaper = (int(v) for v in p.stdout.readline().split())
            starts = {pid: proc_stat(pid)[2] for pid in (child, reaper)}
            assert p.stdout.readline().strip() == "ok"  # the reaper has seen the child
            if mode == "done":  # the driver said done: the reaper leaves, the child stays
                time.sleep(0.3)
                assert not alive(reaper, starts[reaper]) and alive(child, starts[child])
                continue
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
            t0 = time.time()
            while alive(child, starts[child]) and time.time() - t0 < 5.0:
                time.sleep(0.02)
            assert not alive(child, starts[child]) and time.time() - t0 < 1.5
            while alive(reaper, starts[reaper]) and time.time() - t0 < 5.0:
                time.sleep(0.02)
            assert not alive(reaper, starts[reaper])  # and the reaper has gone too
        finally:
            kill_group(p)


def test_folder_lock_is_exclusive_and_released_by_kill_9(tmp_path):
    import os
    import signal

    from roversim.errors import ConfigError
    from roversim.experiments.folder_lock import FolderLock

    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; "
         "from roversim.experiments.folder_lock import FolderLock; "
         f"FolderLock(Path({str(tmp_path)!r})).acquire(); print('held', flush=True); "
         "time.sleep(60)"], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ConfigError) as e:
            FolderLock(tmp_path).acquire()
        assert f"pid {holder.pid}" in str(e.value) and str(tmp_path) in str(e.value)
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    with FolderLock(tmp_path) as lock:  # the kernel dropped the dead holder's lock
        assert (tmp_path / "sweep.lock").read_text() == f"{os.getpid()}\n"
        with pytest.raises(ConfigError):  # exclusive within one process too
            FolderLock(tmp_path).acquire()
    assert lock._fd is None and (tmp_path / "sweep.lock").read_text() == ""


def test_the_watchdog_alone_ends_an_orphan(tmp_path):
    """Without the kernel's death signal (other systems): polling getppid ends the orphan."""
    import os
    import signal
    import time

    from sweep_helpers import proc_stat

    child = ("import os, sys, time; from roversim.experiments import parent_watch as w; "
             "w._set_pdeathsig = lambda sig: False; w.die_with_parent(os.getppid(), 0.1); "
             "print(os.getpid(), flush=True); time.sleep(60)")
    parent = subprocess.Popen(
        [sys.executable, "-c", "import subprocess, sys, time; "
         f"subprocess.Popen([sys.executable, '-c', {child!r}]); time.sleep(60)"],
        cwd=ROOT, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        pid = int(parent.stdout.readline())
        start = proc_stat(pid)[2]
        assert alive(pid, start)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        t0 = time.time()
        while alive(pid, start) and time.time() - t0 < 5.0:
            time.sleep(0.02)
        assert not alive(pid, start), "the orphan outlived its parent by 5 s"
        assert time.time() - t0 < 1.0
    finally:
        kill_group(parent)


@pytest.mark.parametrize("text,needle", [
    ("study:\n  methods: [magic]\n", "study.methods"),
    ("study:\n  terrains: 0\n", "study.terrains"),
    ("terrain:\n  area_m: [20, 20]\n", "has no study section"),
    ("study:\n  terrains: 100000\n  errors_per_station: 100000\n  shapes: [cylinder]\n"
     "  methods: [study]\n", "10,000,000,000 trials"),  # 10^5 x 10^5 x 1 x 1
    ("study:\n  shapes: [cube]\n", "study.shapes"),
    ("study:\n  dims: 2d\n  obstacle_min_height_m: 0.05\n", "study.obstacle_min_height_m"),
])
def test_bad_study_gives_one_line_and_exit_2(tmp_path, text, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    r = run_sweep(f, tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert str(f) in r.stderr  # the file is named, also for checks across keys
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_a_folder_that_is_not_a_study_is_refused(tmp_path):
    """A sweep writes into a new or empty folder, or resumes its own: a folder of someone
    else's files, or another command's output (``roversim terrain`` writes a marker), is
    refused and left as it was. With ``--quiet`` a sweep prints nothing."""
    f = _scenario(tmp_path)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("x")
    terrain = tmp_path / "terrain"
    terrain.mkdir()
    (terrain / ".roversim").write_text('{"command": "terrain"}\n')
    for out, needle in ((foreign, "not a study's"), (terrain, "another roversim command")):
        r = run_sweep(f, out)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "--out" in lines[0], r.stderr
        assert needle in lines[0]
        assert sorted(p.name for p in out.iterdir()) in (["mine.txt"], [".roversim"])
    # and --quiet prints nothing: no summary, no progress bar (into a log or not)
    r = subprocess.run([sys.executable, "-m", "roversim", "--quiet", "sweep", str(f), "--out",
                        str(tmp_path / "quiet"), "--trials", "2", "--workers", "1"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stdout == "" and r.stderr == "", r.stderr
    assert (tmp_path / "quiet" / "trials.csv").is_file()


def test_bad_flags(tmp_path):
    f = _scenario(tmp_path)
    r = run_sweep(f, tmp_path / "o", "--workers", "0")
    assert r.returncode == 2 and "--workers" in r.stderr
    # an address without the Ray executor, and one where no cluster listens (a port just
    # closed): one line, exit 2, before anything is written and without waiting on Ray
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        closed = f"127.0.0.1:{sock.getsockname()[1]}"
    for args, needle in ((("--address", closed), "needs the Ray executor"),
                         (("--executor", "ray", "--address", closed), "cannot reach")):
        r = run_sweep(f, tmp_path / "o", *args)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "--address" in lines[0], r.stderr
        assert needle in lines[0] and not (tmp_path / "o").exists()
    r = subprocess.run([sys.executable, "-m", "roversim", "trial", str(tmp_path / "nowhere"),
                        "--id", "1"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_a_resumed_study_refuses_a_rock_file_that_changed(tmp_path):
    """The scenario names its rocks by a path; a resume checks the file's content too
    (``inputs.json``): rows of two different fields are never pooled into one summary."""
    rocks = tmp_path / "rocks.csv"
    rocks.write_text("x_m,y_m,diameter_m,height_m,shape\n"
                     + "".join(f"{5 + 3 * (i % 10)},{5 + 3 * (i // 10)},0.4,0.2,cylinder\n"
                               for i in range(100)))
    f = tmp_path / "study.yaml"
    f.write_text(STUDY_2D.format(terrains=2, range_m=8.0).replace(
        "  area_m: [40.0, 40.0]\n", "  area_m: [40.0, 40.0]\n  rocks_csv: rocks.csv\n"))
    out = tmp_path / "o"
    r = run_sweep(f, out, "--trials", "2")
    assert r.returncode == 0, r.stderr
    rows = (out / "trials.csv").read_text()
    rocks.write_text("x_m,y_m,diameter_m,height_m,shape\n")  # the same path, no rocks
    r = run_sweep(f, out)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "terrain.rocks_csv: the file changed since this folder's trials were run" in lines[0]
    assert (out / "trials.csv").read_text() == rows
