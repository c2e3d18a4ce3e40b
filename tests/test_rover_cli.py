"""``roversim drive``: its files, determinism (acceptance 5) and one-line errors."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from roversim.cli import main
from roversim.io import read_ply

SMALL = """\
name: small_drive
seed: 5
terrain:
  area_m: [20.0, 20.0]
drive:
  distance_m: 3.0
  speed_mps: 0.3
  stations_m: [1.5]
slip:
  model: stochastic
  segment_m: 0.5
odometry:
  gyro_noise_rad_s_rthz: 1.0e-3
"""


@pytest.fixture()
def scenario(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    return path


def test_drive_writes_its_files(scenario, tmp_path, capsys):
    out = tmp_path / "a"
    assert main(["drive", str(scenario), "--seed", "5", "--out", str(out)]) == 0
    assert "roversim drive: completed" in capsys.readouterr().out
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    need = "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,odom_x_m,odom_y_m,odom_yaw_rad,slip".split(",")
    assert list(rows[0])[:7] == need[:7] and set(need) <= set(rows[0])
    t = np.array([float(r["t_s"]) for r in rows])
    assert np.all(np.diff(t) > 0) and t[0] == 0.0
    # the true path length in the CSV is the sum of the logged position steps
    xyz = np.array([[float(r[k]) for k in ("x_m", "y_m", "z_m")] for r in rows])
    path_len = float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())
    assert float(rows[-1]["true_distance_m"]) == pytest.approx(path_len, abs=1e-3)
    info = json.loads((out / "drive.json").read_text())
    assert info["completed"] and info["distance_m"]["odometry"] == pytest.approx(3.0, abs=0.005)
    assert info["slip"]["measured"] == pytest.approx(
        1 - info["distance_m"]["true_path"] / info["distance_m"]["odometry"])
    assert len(info["stations"]) == 1 and info["events"] == []
    fe = info["final_odometry_error"]
    last = rows[-1]
    dx = float(last["odom_x_m"]) - float(last["x_m"])
    dy = float(last["odom_y_m"]) - float(last["y_m"])
    assert fe["horizontal_m"] == pytest.approx(math.hypot(dx, dy), abs=2e-6)
    V, F = read_ply(out / "scene.ply")
    assert F is not None and len(F) > 1000
    assert (out / "trajectory.png").stat().st_size > 10_000
    # the start lies inside the field, at least the margin from its edges
    T0 = np.array(info["start_pose"])
    assert 2.0 <= T0[0, 3] <= 18.0 and 2.0 <= T0[1, 3] <= 18.0


def test_same_seed_same_trajectory_other_seed_other(scenario, tmp_path):
    """Acceptance 5: byte-identical trajectory.csv for the same seed, in another process too."""
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert main(["drive", str(scenario), "--seed", "5", "--out", str(a)]) == 0
    subprocess.run([sys.executable, "-m", "roversim", "drive", str(scenario), "--seed", "5",
                    "--out", str(b)], check=True, capture_output=True)
    assert main(["drive", str(scenario), "--seed", "6", "--out", str(c)]) == 0
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()
    assert (a / "trajectory.csv").read_bytes() != (c / "trajectory.csv").read_bytes()


@pytest.mark.parametrize("argv,needle", [
    (["--slip", "1.5"], "--slip"),
    (["--distance", "-3"], "drive.distance_m"),
])
def test_bad_flags_are_one_line_errors(scenario, tmp_path, capsys, argv, needle):
    code = main(["drive", str(scenario), "--out", str(tmp_path / "x"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_bad_scenario_values_are_one_line_errors(tmp_path, capsys):
    for body, needle in [("rover:\n  urdf: nowhere/rover.urdf\n", "rover.urdf"),
                         ("drive:\n  speed_mps: 1.0\n", "drive.speed_mps"),
                         ("slip:\n  model: sticky\n", "slip.model"),
                         ("odometry:\n  heading_source: compass\n", "odometry.heading_source")]:
        path = tmp_path / "bad.yaml"
        path.write_text("terrain:\n  area_m: [20.0, 20.0]\n" + body)
        code = main(["drive", str(path), "--out", str(tmp_path / "x")])
        err = capsys.readouterr().err
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, (body, err)


@pytest.mark.heavy
def test_default_drive_on_the_surveyor_vii_field(tmp_path):
    """The full default: 30 m on 100 m x 100 m Surveyor VII, penetration checked every step."""
    from roversim.config import load_scenario
    from roversim.sim import run_drive

    scen = load_scenario()
    res = run_drive(scen, track_penetration=True)
    s = res.log.summary()
    assert s["completed"], s["events"]
    assert s["slip"]["measured"] == pytest.approx(0.1, abs=0.05)
    assert res.log.max_penetration_m < 0.01
