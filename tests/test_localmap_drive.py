"""``roversim drive --capture`` end to end: files, maps on scene.ply, overlap on a straight drive."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_localmap import distance_to_mesh

from roversim.cli import main
from roversim.geometry import pose, transform_points
from roversim.io import read_ply
from roversim.mapping.capture import POSE_COLUMNS, read_poses_csv

SCENARIO = """
name: capture-test
seed: 3
terrain:
  site: surveyor_vii
  area_m: [24.0, 24.0]
drive:
  distance_m: 6.0
camera:
  noise: {noise}
"""


def run_capture(tmp_path, noise: bool):
    scen = tmp_path / "scen.yaml"
    scen.write_text(SCENARIO.format(noise=str(noise).lower()))
    out = tmp_path / ("noisy" if noise else "exact")
    assert main(["drive", str(scen), "--out", str(out), "--capture"]) == 0
    return out


def test_drive_capture_maps_lie_on_scene_ply_and_overlap_the_target(tmp_path, capsys):
    out = run_capture(tmp_path, noise=False)
    lm_dir = out / "localmaps"
    assert (lm_dir / "poses.csv").read_text().splitlines()[0].split(",") == list(POSE_COLUMNS)
    rows = read_poses_csv(lm_dir / "poses.csv")
    assert len(rows) >= 5
    V, F = read_ply(out / "scene.ply")
    summary = json.loads((out / "drive.json").read_text())["local_maps"]
    assert summary["local_maps"] == len(rows) and summary["noise"] is False
    rng = np.random.default_rng(0)
    for r in rows:
        pts, _ = read_ply(lm_dir / f"{r['index']:03d}.ply")
        assert (lm_dir / f"{r['index']:03d}_depth.png").is_file()
        T = pose(r["x_m"], r["y_m"], r["z_m"], r["roll_rad"], r["pitch_rad"], r["yaw_rad"])
        sub = transform_points(T, pts[rng.choice(len(pts), 1500, replace=False)])
        assert np.median(distance_to_mesh(sub, V, F)) < 0.01
    ov = [r["overlap_prev"] for r in rows[1:]]
    assert all(abs(o - 0.7) <= 0.05 for o in ov), ov
    assert "local maps, overlap with the previous" in capsys.readouterr().out


@pytest.mark.heavy
def test_drive_capture_with_noise_keeps_the_overlap(tmp_path):
    rows = read_poses_csv(run_capture(tmp_path, noise=True) / "localmaps" / "poses.csv")
    ov = [r["overlap_prev"] for r in rows[1:]]
    assert len(ov) >= 4 and all(abs(o - 0.7) <= 0.05 for o in ov), ov
