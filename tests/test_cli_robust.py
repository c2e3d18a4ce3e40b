"""The commands as a new user meets them: every bad input is one line and exit 2 before any
work, outputs are whole or absent, a failed drive says so, versions are recorded."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from sweep_helpers import stop_with

from roversim.cli import main
from roversim.outputs import MARKER

SMALL = """\
name: small
seed: 3
terrain:
  area_m: [20.0, 20.0]
drive:
  distance_m: {distance}
  speed_mps: 0.3
"""


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "roversim", *args], capture_output=True,
                          text=True, cwd=cwd)


def one_line_exit_2(r: subprocess.CompletedProcess, *words: str) -> str:
    """The CLI's contract for a user's mistake: exit 2, one line on stderr, no traceback."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def nothing_written(parent: Path, name: str) -> None:
    """No folder under the target name and no staging folder beside it."""
    assert not (parent / name).exists()
    assert not [p for p in parent.iterdir() if p.name.startswith(f".{name}.")]


@pytest.fixture()
def small(tmp_path):
    def make(distance: float = 2.0, extra: str = "") -> Path:
        p = tmp_path / f"small_{distance:g}.yaml"
        p.write_text(SMALL.format(distance=distance) + extra)
        return p
    return make


# --- the output folder ------------------------------------------------------------------------

def test_out_under_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    one_line_exit_2(cli("terrain", "--out", str(tmp_path / "f" / "o")), "--out", "is a file")
    one_line_exit_2(cli("terrain", "--out", str(tmp_path / "f")), "--out", "not a folder")


def test_out_under_proc_is_refused():
    one_line_exit_2(cli("run", "--out", "/proc/roversim-test-out"), "--out", "cannot write")


def test_unwritable_out_folder_is_refused(tmp_path):
    """A folder the user may not write into: refused up front, both a new output folder in it
    and an old roversim output folder in it. As a user that is a folder without write
    permission; root writes anywhere, so for root the folder is a read-only bind mount in a
    private mount namespace (``unshare -m``)."""
    import shlex
    import shutil

    ro = tmp_path / "ro"
    (ro / "old").mkdir(parents=True)
    (ro / "old" / MARKER).write_text("{}")
    root = os.geteuid() == 0
    if root and not shutil.which("unshare"):
        pytest.skip("root without unshare(1): no way to make a folder read-only")
    if not root:
        (ro / "old").chmod(0o555)
        ro.chmod(0o555)
    try:
        for target in (ro / "new", ro / "old"):
            cmd = [sys.executable, "-m", "roversim", "run", "--out", str(target)]
            if root:
                q = shlex.quote(str(ro))
                cmd = ["unshare", "-m", "sh", "-c", f"mount --bind {q} {q} && mount -o "
                       f"remount,bind,ro {q} && exec {shlex.join(cmd)}"]
            r = subprocess.run(cmd, capture_output=True, text=True)
            if root and r.returncode != 2 and "mount" in r.stderr:
                pytest.skip(f"cannot make a read-only mount here: {r.stderr.strip()}")
            one_line_exit_2(r, "--out", "cannot write")
        assert sorted(p.name for p in ro.iterdir()) == ["old"]
    finally:
        ro.chmod(0o755)
        (ro / "old").chmod(0o755)


def test_empty_out_and_the_current_folder_are_refused(tmp_path):
    one_line_exit_2(cli("terrain", "--out", ""), "--out", "empty")
    one_line_exit_2(cli("terrain", "--out", ".", cwd=tmp_path), "--out", "current folder")
    assert list(tmp_path.iterdir()) == []


def test_a_folder_of_other_files_is_never_replaced(tmp_path, small):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    one_line_exit_2(cli("terrain", str(small()), "--out", str(mine)), "did not write")
    assert (mine / "thesis.tex").read_text() == "precious"


def test_a_rerun_replaces_the_old_output_whole(tmp_path, small):
    """A longer then a shorter capture drive into one folder: the second leaves exactly its
    own local maps (one PLY per row of poses.csv), no file of the first."""
    out = tmp_path / "o"
    long_, short = small(4.0), small(1.0)
    assert main(["--quiet", "drive", str(long_), "--capture", "--out", str(out)]) == 0
    n_long = len(list((out / "localmaps").glob("*.ply")))
    (out / "note_from_first_run.txt").write_text("stale")
    assert main(["--quiet", "drive", str(short), "--capture", "--out", str(out)]) == 0
    plys = sorted((out / "localmaps").glob("[0-9]*.ply"))
    rows = (out / "localmaps" / "poses.csv").read_text().strip().splitlines()[1:]
    assert len(plys) == len(rows) < n_long
    assert not (out / "note_from_first_run.txt").exists()
    assert (out / MARKER).is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".o.")]


def test_a_run_that_fails_midway_leaves_nothing(tmp_path, small):
    """A rock list with a bad row fails inside the job (after the checks): no output folder,
    no staging folder."""
    csvf = tmp_path / "rocks.csv"
    csvf.write_text("x_m,y_m,diameter_m,height_m,shape\n5,5,0.5,0.2,irregular\n6,6,0.5,-1,cylinder\n")
    scen = small()
    scen.write_text(scen.read_text().replace("terrain:\n", f"terrain:\n  rocks_csv: {csvf}\n"))
    one_line_exit_2(cli("terrain", str(scen), "--out", str(tmp_path / "o")), "line 3",
                    "height_m")
    nothing_written(tmp_path, "o")


@pytest.mark.parametrize("sig, code, word", [("SIGTERM", 143, "terminated"),
                                             ("SIGINT", 130, "interrupted")])
def test_a_run_stopped_by_a_signal_leaves_nothing(tmp_path, small, sig, code, word):
    """SIGTERM (a batch system's or ``timeout``'s stop) unwinds as Ctrl-C does: once the job
    has its staging folder, the signal ends it with its own status and one line, and neither
    the output folder nor the staging folder is left (SIGTERM used to leave the staging one)."""
    import signal
    import time

    # a shell starts a background job with SIGINT ignored, and the child would inherit that
    # (Python then never raises KeyboardInterrupt): the run gets the terminal's default, as a
    # user at a terminal has it
    p = subprocess.Popen([sys.executable, "-m", "roversim", "run", str(small(2.5)), "--out",
                          str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while not [q for q in tmp_path.iterdir() if q.name.startswith(".o.partial-")]:
            assert p.poll() is None and time.monotonic() < deadline, p.communicate()
            time.sleep(0.05)
        time.sleep(1.0)  # into the job's work
        out, err = stop_with(p, getattr(signal, sig), 5.0)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == code, (p.returncode, out, err)
    assert err.strip().splitlines()[-1] == f"roversim: {word}", err
    assert "Traceback" not in err, err
    nothing_written(tmp_path, "o")


def test_main_in_process_gives_back_the_caller_s_sigterm_handler(capsys):
    """``main()`` turns SIGTERM into an interrupt while it runs, and only then."""
    import signal

    from roversim.cli import main

    def mine(signum, frame):
        raise AssertionError("not called")

    before = signal.signal(signal.SIGTERM, mine)
    try:
        assert main(["scenarios", "list"]) == 0
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, before)


# --- values out of range, before any work -----------------------------------------------------

def test_slip_of_one_is_refused_for_the_main_job(tmp_path):
    one_line_exit_2(cli("run", "--slip", "1", "--out", str(tmp_path / "o")), "--slip",
                    "no progress")
    nothing_written(tmp_path, "o")


def test_nan_is_reported_as_not_a_number(tmp_path):
    f = tmp_path / "nan.yaml"
    f.write_text("terrain:\n  area_m: [.nan, 100]\n")
    line = one_line_exit_2(cli("terrain", str(f), "--out", str(tmp_path / "o")), "nan.yaml",
                           "terrain.area_m", "finite")
    assert "10000" not in line


def test_rocks_outside_the_field_are_refused(tmp_path):
    csvf = tmp_path / "rocks.csv"
    csvf.write_text("x_m,y_m,diameter_m,height_m,shape\n5,5,0.5,0.2,irregular\n25,5,0.5,0.2,prism3\n")
    f = tmp_path / "s.yaml"
    f.write_text(f"terrain:\n  area_m: [20.0, 20.0]\n  rocks_csv: {csvf}\n")
    one_line_exit_2(cli("terrain", str(f), "--out", str(tmp_path / "o")), "rocks.csv",
                    "line 3", "x_m", "outside the field", "[0, 20]")
    nothing_written(tmp_path, "o")


@pytest.mark.parametrize("yaml_text,command", [
    ("terrain:\n  area_m: [10000, 10000]\n", "terrain"),
    ("terrain:\n  area_m: [1000, 1000]\n", "run"),
    ("camera:\n  width_px: 8192\n  height_px: 8192\n", "run"),
    ("terrain:\n  area_m: [20, 20]\ngridmap:\n  resolution_m: 1.0e-6\n", "run"),
    ("terrain:\n  area_m: [20, 20]\nmap_score:\n  resolution_m: 1.0e-5\n", "run"),
])
def test_work_too_large_for_the_machine_is_refused_with_its_needs(tmp_path, yaml_text, command):
    """A 10 km or 1 km field (10^8 or 10^6 rocks), an 8192^2 camera and micrometre map cells
    (10^13 and more) need far more than this machine's memory: refused at once, saying how
    much, and --force is named."""
    f = tmp_path / "big.yaml"
    f.write_text(yaml_text)
    line = one_line_exit_2(cli(command, str(f), "--out", str(tmp_path / "o")), "GB of memory",
                           "--force")
    needed = float(line.split("need about ")[1].split(" GB")[0])
    from roversim.experiments.job_size import GB, available_memory

    assert needed > available_memory() / GB
    nothing_written(tmp_path, "o")


def test_the_estimate_predicts_the_default_run(tmp_path):
    """The estimate's inputs agree with what the default run really does: its expected rock
    count is the law's (10,533 for Surveyor VII on 100 m x 100 m, 0.1-2 m) and its station
    count the planned one (27 for 30 m at 70 % overlap and 10 % slip)."""
    from roversim.config import load_scenario
    from roversim.experiments.job_size import estimate
    from roversim.terrain.sfd import law_for

    scen = load_scenario(None)
    est = estimate(scen, "run")
    law = law_for("surveyor_vii")
    assert est.rocks == pytest.approx(law.expected_count(1e4, 0.1, 2.0), rel=1e-9)
    assert est.stations == 27
    assert 0.5e9 < est.memory_bytes < 4e9


@pytest.mark.parametrize("extra", ["world:\n  timestep_s: 1.0e-7\n",
                                   "drive:\n  distance_m: 2.0\n  speed_mps: 1.0e-6\n"])
def test_work_of_more_than_a_day_is_refused_with_its_time(tmp_path, extra):
    """A 2 m drive at a 0.1 us physics step (83,000 times the default's steps) or at 1 um/s
    (2 million simulated seconds) would run for days: refused at once, --force named."""
    f = tmp_path / "slow.yaml"
    f.write_text("terrain:\n  area_m: [10.0, 10.0]\n" + extra
                 + ("drive:\n  distance_m: 2.0\n" if "drive" not in extra else ""))
    line = one_line_exit_2(cli("drive", str(f), "--out", str(tmp_path / "o")),
                           "more than a day", "--force", str(f))
    assert float(line.split(" GB of memory and ")[1].split(" h ")[0]) > 24.0
    nothing_written(tmp_path, "o")


@pytest.mark.parametrize("seeds, words", [("1000000000", ("--seeds", "1 to 100,000")),
                                          ("100000", ("100,000 seeds", "more than a day"))])
def test_too_many_seeds_are_refused_before_anything_is_written(tmp_path, small, seeds, words):
    """``run --seeds 10^9`` built a billion-entry task list (0.7 GB a second) before saying a
    word; 100,000 seeds of a 7 s run are 8 days, which a single run of that length would be
    refused for: both one line and exit 2 at once, no output folder."""
    one_line_exit_2(cli("run", str(small(2.5)), "--seeds", seeds, "--workers", "1", "--out",
                        str(tmp_path / "o")), *words)
    nothing_written(tmp_path, "o")


def test_the_map_cells_are_those_of_the_drive_and_the_cameras_reach():
    """The run's maps cover the drive and the camera's reach on every side: (30 + 2 x 6) m by
    2 x 6 m for the default 30 m drive and 6 m camera, at 10 cm (grid) and 15 cm (score)
    cells; a set ``map_score.area_m`` is scored as it is."""
    from roversim.config import load_scenario
    from roversim.experiments.job_size import map_cells

    scen = load_scenario(None)
    grid, score = map_cells(scen)
    assert grid == pytest.approx(42.0 * 12.0 / 0.1 ** 2)
    assert score == pytest.approx(42.0 * 12.0 / 0.15 ** 2)
    boxed = scen.model_copy(update={"map_score": scen.map_score.model_copy(
        update={"area_m": (0.0, 27.0, 0.0, 27.0)})})
    assert map_cells(boxed)[1] == pytest.approx(180 * 180)


def test_a_drive_longer_than_the_field_names_the_file_and_the_key(tmp_path, small):
    """A check across keys (the drive against the field) names the scenario file too."""
    f = small(distance=50.0)
    one_line_exit_2(cli("drive", str(f), "--out", str(tmp_path / "o")), str(f),
                    "drive.distance_m", "does not fit")
    nothing_written(tmp_path, "o")


def test_seeds_past_the_largest_are_refused_before_any_run(tmp_path, small):
    """Seeds are below 2^63: ``--seed 2^63 - 1 --seeds 2`` would need seed 2^63."""
    one_line_exit_2(cli("run", str(small()), "--seed", str(2**63 - 1), "--seeds", "2", "--out",
                        str(tmp_path / "o")), "--seeds", "at most 1")
    nothing_written(tmp_path, "o")


# --- a drive that fails, versions, flags ------------------------------------------------------

def test_a_stuck_drive_exits_3_and_its_report_says_so(tmp_path, small):
    """At 95 % slip the base makes 5 % of the wheels' travel, under the 10 % stuck threshold:
    the drive ends stuck, the command exits 3, and the report says where the errors are."""
    out = tmp_path / "o"
    r = cli("run", str(small(3.0)), "--slip", "0.95", "--out", str(out))
    assert r.returncode == 3, r.stderr
    assert "ended stuck" in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["drive"]["end_reason"] == "stuck" and not s["drive"]["completed"]
    report = (out / "report.md").read_text()
    assert "did not complete" in report and "stuck" in report
    drive = json.loads((out / "drive.json").read_text())
    assert s["drive"]["odometry_error_at_end_m"] == drive["final_odometry_error"]["horizontal_m"]
    assert f"{drive['final_odometry_error']['horizontal_m']:.3f} m off" in report
    import numpy

    assert s["versions"]["numpy"] == drive["versions"]["numpy"] == numpy.__version__


def test_versions_are_recorded_and_printed(tmp_path, small):
    import numpy
    import pybullet  # noqa: F401
    import scipy

    from roversim import __version__

    r = cli("--version")
    assert r.returncode == 0 and r.stdout.startswith(f"roversim {__version__} (")
    assert f"numpy {numpy.__version__}" in r.stdout and f"scipy {scipy.__version__}" in r.stdout
    assert main(["--quiet", "terrain", str(small()), "--out", str(tmp_path / "t")]) == 0
    v = json.loads((tmp_path / "t" / "terrain.json").read_text())["versions"]
    assert v["numpy"] == numpy.__version__ and v["python"] == sys.version.split()[0]
    assert {"roversim", "scipy", "pybullet", "open3d", "small_gicp", "platform"} <= set(v)


def test_quiet_prints_nothing_on_success(tmp_path, small):
    r = cli("--quiet", "terrain", str(small()), "--out", str(tmp_path / "t"))
    assert r.returncode == 0 and r.stdout == "" and r.stderr == ""
    r = cli("terrain", str(small()), "--out", str(tmp_path / "t"))
    assert r.returncode == 0 and "roversim terrain:" in r.stdout


# --- the main job over seeds ------------------------------------------------------------------

def _headline(s: dict) -> dict:
    keys = ("final_position_error_corrected_m", "final_position_error_odometry_m", "map_rmse_m",
            "map_rmse_odometry_m", "pairs_success_fraction")
    return {k: s[k] for k in keys}


def test_run_over_seeds_gives_each_seeds_run_and_their_median(tmp_path, small):
    """``run --seeds 3`` on 2 workers: each seed's folder holds exactly what ``run --seed S``
    writes alone (same numbers), seeds.json's median and range are those of the three runs,
    and after losing one seed folder the same command reruns only that seed."""
    import statistics

    scen = small(2.5)
    out = tmp_path / "seeds"
    r = cli("run", str(scen), "--seeds", "3", "--workers", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "3 of 3 seeds to run" in r.stdout
    summary = json.loads((out / "seeds.json").read_text())
    assert summary["seeds"] == [3, 4, 5]
    per_seed = {s: json.loads((out / f"seed_{s}" / "summary.json").read_text()) for s in (3, 4, 5)}
    assert {s: p["seed"] for s, p in per_seed.items()} == {3: 3, 4: 4, 5: 5}
    for s, p in per_seed.items():
        # the drift rate: the last map's errors over odometry's distance to that map, read off
        # trajectory.csv's row of the last station (the drive goes on up to a spacing further)

        rows = list(csv.DictReader((out / f"seed_{s}" / "trajectory.csv").open()))
        last = max((r for r in rows if int(r["station"]) >= 0), key=lambda r: int(r["station"]))
        odom_err = math.hypot(float(last["x_m"]) - float(last["odom_x_m"]),
                              float(last["y_m"]) - float(last["odom_y_m"]))
        d = float(last["odom_distance_m"])
        assert d < float(rows[-1]["odom_distance_m"])
        assert p["final_position_error_odometry_m"] == pytest.approx(odom_err, abs=2e-6)
        assert p["final_position_error_per_100m_odometry_m"] == pytest.approx(100 * odom_err / d,
                                                                            rel=1e-4)
        # the registered final error, from the corrected poses written beside the true ones
        true_last = list(csv.DictReader((out / f"seed_{s}" / "localmaps" / "poses.csv").open()))[-1]
        corr = list(csv.DictReader((out / f"seed_{s}" / "localmaps" / "poses_corrected.csv").open()))
        assert len(corr) == p["local_maps"] and corr[-1]["index"] == true_last["index"]
        dyaw = math.degrees(float(corr[-1]["yaw_rad"]) - float(true_last["yaw_rad"]))
        assert p["final_position_error_corrected_m"] == pytest.approx(math.hypot(
            float(corr[-1]["x_m"]) - float(true_last["x_m"]),
            float(corr[-1]["y_m"]) - float(true_last["y_m"])), abs=2e-6)
        assert p["final_heading_error_corrected_deg"] == pytest.approx(
            abs((dyaw + 180) % 360 - 180), abs=1e-4)
    for key, m in summary["metrics"].items():
        vals = []
        for s in (3, 4, 5):
            v = per_seed[s]
            for part in key.split("."):  # the map score's figures are nested
                v = v[part]
            if v == v:  # a rock F1 with no rock cell at all is NaN: not a figure
                vals.append(v)
        assert m["n"] == len(vals)
        if vals:
            assert m["median"] == statistics.median(vals)
            assert (m["min"], m["max"]) == (min(vals), max(vals))
            assert m["mean"] == pytest.approx(statistics.fmean(vals))
    assert summary["versions"]["numpy"]
    assert (out / "seeds.png").stat().st_size > 1000 and (out / "seeds.md").is_file()
    alone = tmp_path / "alone"
    assert main(["--quiet", "run", str(scen), "--seed", "4", "--out", str(alone)]) == 0
    assert _headline(json.loads((alone / "summary.json").read_text())) == _headline(per_seed[4])
    import shutil

    shutil.rmtree(out / "seed_5")
    r = cli("run", str(scen), "--seeds", "3", "--workers", "2", "--out", str(out))
    assert r.returncode == 0 and "1 of 3 seeds to run" in r.stdout, r.stdout + r.stderr
    again = json.loads((out / "seeds.json").read_text())
    assert again["metrics"] == summary["metrics"]


def test_progress_bar_on_a_terminal_and_none_in_a_log(tmp_path, small):
    """On a pseudo-terminal the drive shows a bar with elapsed<remaining time; piped to a log
    the same command prints its result line only."""
    import shlex
    import shutil

    if not shutil.which("script"):
        pytest.skip("script(1) is needed for a pseudo-terminal")
    cmd = shlex.join([sys.executable, "-m", "roversim", "drive", str(small(1.0)), "--out",
                      str(tmp_path / "tty")])
    log = tmp_path / "tty.log"
    subprocess.run(["script", "-qc", cmd, str(log)], check=True, capture_output=True)
    text = log.read_text(errors="replace")
    assert "drive: 100%|" in text and "1.0/1.0 m [" in text and "<00:00]" in text
    r = cli("drive", str(small(1.0)), "--out", str(tmp_path / "log"))
    assert r.returncode == 0 and "%|" not in r.stderr + r.stdout


def test_planar_registration_of_the_pipelines_3d_maps_is_refused_at_once(tmp_path, small):
    """``registration.dof: 2d`` registers planar scans; a run's local maps are 3-D."""
    f = small(extra="registration:\n  dof: 2d\n")
    one_line_exit_2(cli("run", str(f), "--out", str(tmp_path / "o")), str(f),
                    "registration.dof", "planar scans")
    nothing_written(tmp_path, "o")


def test_a_station_past_the_drives_end_is_refused_not_dropped(tmp_path, small):
    """A scenario's station beyond its distance (or beyond a ``--distance`` that shortens the
    drive) is refused at once, naming the key; it used to vanish, leaving fewer maps."""
    f = small(extra="  stations_m: [0.0, 1.0, 10.0]\n")
    one_line_exit_2(cli("drive", str(f), "--capture", "--out", str(tmp_path / "o")), str(f),
                    "drive.stations_m", "station 10 m lies past the drive's end (2 m")
    g = small(distance=3.0, extra="  stations_m: [1.0, 2.5]\n")
    one_line_exit_2(cli("drive", str(g), "--distance", "2", "--out", str(tmp_path / "o")),
                    "drive.stations_m", "from the command line")
    nothing_written(tmp_path, "o")


def test_workers_that_would_be_ignored_are_refused(tmp_path, small):
    """``run --workers`` without ``--seeds`` (one run is one process) and ``sweep --workers``
    with a cluster ``--address`` (the cluster's CPUs decide) were taken and ignored."""
    one_line_exit_2(cli("run", str(small()), "--workers", "2", "--out", str(tmp_path / "o")),
                    "--workers", "with --seeds")
    one_line_exit_2(cli("sweep", "study_table1", "--executor", "ray", "--address",
                        "127.0.0.1:1", "--workers", "2", "--out", str(tmp_path / "o")),
                    "--workers", "no --workers with --address")
    nothing_written(tmp_path, "o")


def test_the_true_pose_map_shows_the_sensors_floor(tmp_path, small):
    """``map_rmse_true_poses_m``: the map fused from the true poses. Each cell keeps its highest
    stereo point, and the maximum of noisy samples lies above the surface: with stereo noise
    the floor's mean error is positive and larger than without it, where the map is the mesh's
    own sampling (under 1 cm)."""
    quiet = "camera:\n  sigma_disparity_px: 0.0\n  disparity_step_px: 0.0\n"
    got = {}
    for name, extra in (("noisy", ""), ("exact", quiet)):
        assert main(["--quiet", "run", str(small(2.5, extra)), "--out", str(tmp_path / name)]) == 0
        s = json.loads((tmp_path / name / "summary.json").read_text())
        assert s["map_rmse_true_poses_m"] == s["map_error_true_poses"]["rmse_m"]
        got[name] = s["map_error_true_poses"]
    assert got["exact"]["rmse_m"] < 0.01
    assert got["noisy"]["mean_m"] > got["exact"]["mean_m"] + 0.005
    assert "The map fused from the true poses" in (tmp_path / "noisy" / "report.md").read_text()
