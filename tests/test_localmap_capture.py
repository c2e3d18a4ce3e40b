"""Station capture: planning, files in DIR/localmaps/ and what they contain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roversim.config import CameraConfig, LocalMapConfig, TerrainConfig
from roversim.geometry import pose, rot_rpy
from roversim.io import read_ply
from roversim.mapping.capture import POSE_COLUMNS, StationCapture, plan_stations, read_poses_csv
from roversim.rng import generator
from roversim.sensors import DepthCamera
from roversim.terrain.field import generate_field
from roversim.world import build_world

CAM = CameraConfig(width_px=160, height_px=120)


def test_plan_stations_uses_the_override_or_the_target():
    s, st = plan_stations(CAM, LocalMapConfig(station_spacing_m=2.5), 10.0, 0.4)
    assert s == 2.5 and st == [0.0, 2.5, 5.0, 7.5, 10.0]
    s7, st7 = plan_stations(CAM, LocalMapConfig(), 10.0, 0.4)
    s5, _ = plan_stations(CAM, LocalMapConfig(target_overlap=0.5), 10.0, 0.4)
    assert 0.3 < s7 < s5 and st7[0] == 0.0 and st7[-1] <= 10.0


def test_station_capture_writes_plys_depth_pngs_and_poses(tmp_path):
    from matplotlib.image import imread

    tc = TerrainConfig(site="surveyor_vii", area_m=(20.0, 12.0))
    with build_world(generate_field(tc, 4)) as w:
        cap = StationCapture(DepthCamera.from_config(CAM, w), generator(1, "camera"))
        for i in range(3):
            Tt = pose(4.0 + 1.2 * i, 6.0, 0.4, 0.01 * i, -0.02, 0.05)
            To = pose(4.0 + 1.25 * i, 6.05, 0.4, 0.0, 0.0, 0.06)
            cap(i, Tt, To)
        out = cap.write(tmp_path)
    rows = read_poses_csv(out / "poses.csv")
    header = (out / "poses.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == POSE_COLUMNS
    assert [r["index"] for r in rows] == [0, 1, 2]
    assert math.isnan(rows[0]["overlap_prev"]) and 0.3 < rows[1]["overlap_prev"] < 1.0
    for r, lm in zip(rows, cap.maps):
        R = rot_rpy(r["roll_rad"], r["pitch_rad"], r["yaw_rad"])
        assert np.allclose(R, lm.T_world_base_true[:3, :3], atol=1e-5)
        assert (r["x_m"], r["odom_x_m"]) == pytest.approx(
            (lm.T_world_base_true[0, 3], lm.T_world_base_odom[0, 3]), abs=1e-6)
        V, F = read_ply(out / f"{r['index']:03d}.ply")
        assert F is None and len(V) == r["n_points"] == len(lm) > 1000
        assert np.allclose(V, lm.points, atol=1e-4)  # float32 on disk
        img = imread(out / f"{r['index']:03d}_depth.png")
        assert img.shape[:2] == (120, 160)
        black = np.all(img[..., :3] == 0, axis=2)
        assert np.array_equal(black, ~np.isfinite(lm.depth))  # no-data pixels, and only they
    s = cap.summary()
    assert s["local_maps"] == 3 and s["backend"] == "embree" and s["noise"] is True
