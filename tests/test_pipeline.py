"""The mapping pipeline: ground filter, chained registration, and the main job's acceptance."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from roversim.mapping.ground_filter import above_ground, ground_shape

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("slope,clean", [(0.0, True), (0.02, True), (0.08, False)])
def test_above_ground_keeps_the_obstacles_of_a_noisy_plane(slope, clean):
    """The level quantile: rocks kept, and on slopes past ~3 deg the ground's upper side too."""
    pts, top = _box_on_slope(slope)
    kept = above_ground(pts, 0.05, method="quantile")
    assert len(kept) >= 0.99 * len(top)
    on_box = (np.abs(kept[:, 0] - 3) <= 0.2) & (np.abs(kept[:, 1] - 3) <= 0.2)
    # level within a 1 m cell: up to ~3 deg no ground point survives; at 4.6 deg many do
    assert (on_box.mean() > 0.99) == clean
    assert len(above_ground(pts, 0.0, method="quantile")) == len(pts)


def _box_on_slope(slope: float, n_ground: int = 60000, n_top: int = 3000):
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 6, (n_ground, 2))
    ground = np.column_stack([xy, slope * xy[:, 0] + rng.normal(0, 0.005, len(xy))])
    # a 20 cm box standing on the slope at (3, 3): its top
    top = np.column_stack([rng.uniform(2.8, 3.2, (n_top, 2)), np.zeros(n_top)])
    top[:, 2] = slope * 3.0 + 0.2
    return np.vstack([ground, top]), top


@pytest.mark.parametrize("slope", [0.0, 0.08, 0.18])
def test_plane_ground_holds_on_slopes(slope):
    """The plane fit: on a 0, 4.6 and 10 deg slope the box is kept and no ground point is
    (an even density, as the 5 cm-thinned reference of a map gives)."""
    pts, top = _box_on_slope(slope, 60000, 270)
    kept = above_ground(pts, 0.05, method="plane")
    on_box = (np.abs(kept[:, 0] - 3) <= 0.2) & (np.abs(kept[:, 1] - 3) <= 0.2)
    assert len(kept) >= 0.97 * len(top)
    assert on_box.mean() > 0.99


def test_plane_ground_in_a_bowl_and_its_tilt():
    """A crater-like bowl z = (r / 4)^2 (walls up to 30 deg): its walls are ground, not rock,
    and the median tilt of its local planes is that of the bowl's surface."""
    rng = np.random.default_rng(2)
    xy = rng.uniform(-3, 3, (40000, 2))
    z = (np.hypot(xy[:, 0], xy[:, 1]) / 4.0) ** 2 * 4.0 + rng.normal(0, 0.003, len(xy))
    pts = np.column_stack([xy, z])
    assert len(above_ground(pts, 0.05, method="plane")) < 0.002 * len(pts)
    assert len(above_ground(pts, 0.05, method="quantile")) > 0.2 * len(pts)
    # slope of z = r^2 / 4 is r / 2: the median over the square's area, r ~ 2.3 m
    r = np.hypot(xy[:, 0], xy[:, 1])
    expected = np.degrees(np.arctan(np.median(r) / 2.0))
    assert abs(ground_shape(pts)[0] - expected) < 2.0
    flat = np.column_stack([xy, rng.normal(0, 0.003, len(xy))])
    assert ground_shape(flat)[0] < 0.5
    # the bowl's planes turn all ways (relief); a uniform 10 deg incline tilts but does not roll
    tilt, relief = ground_shape(pts)
    assert relief > 10.0
    incline = np.column_stack([xy, np.tan(np.radians(10.0)) * xy[:, 0]
                               + rng.normal(0, 0.003, len(xy))])
    tilt, relief = ground_shape(incline)
    assert abs(tilt - 10.0) < 0.3 and relief < 0.5


def test_above_ground_with_a_thinned_reference_keeps_the_same_box():
    """The ground estimated from a 5 % sample filters the dense points: every box point is
    kept and nothing else (the cut is 10 sigma above the plane's noise)."""
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 6, (60000, 2))
    ground = np.column_stack([xy, rng.normal(0, 0.005, len(xy))])
    top = np.column_stack([rng.uniform(2.8, 3.2, (3000, 2)), np.full(3000, 0.2)])
    pts = np.vstack([ground, top])
    ref = pts[rng.permutation(len(pts))[:3000]]
    kept = above_ground(pts, 0.05, reference=ref, method="quantile")
    on_box = (np.abs(kept[:, 0] - 3) <= 0.2) & (np.abs(kept[:, 1] - 3) <= 0.2) & (kept[:, 2] > 0.1)
    assert on_box.sum() == len(top) and on_box.all()
    # a cell the reference never saw keeps nothing
    assert len(above_ground(pts, 0.05, reference=ref[ref[:, 0] < 3.0],
                            method="quantile")) < len(top)


@pytest.mark.heavy
def test_default_run_meets_the_acceptance(tmp_path):
    """Issue 5, lines 2, 3 and 6: >= 90 % of pairs under 5 cm, corrected final error below
    odometry's, map RMSE below the odometry map's, on the default scenario."""
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "roversim", "run", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    pairs = s["pairs"]
    assert len(pairs) >= 20
    assert sum(p["error_after_m"] < 0.05 for p in pairs) >= 0.9 * len(pairs)
    assert s["final_position_error_corrected_m"] < s["final_position_error_odometry_m"]
    assert s["map_rmse_m"] < s["map_rmse_odometry_m"]
    for p in pairs:  # the per-pair errors are relative: odometry's is about slip x spacing
        assert p["error_before_m"] < 0.3 and not math.isnan(p["overlap_true"])
    for f in ("global_map.npz", "global_map.png", "report.md", "trajectory.csv", "drive.json",
              "scene.ply", "localmaps/poses.csv"):
        assert (out / f).is_file(), f
    npz = np.load(out / "global_map.npz")
    assert {"elevation", "variance", "count", "resolution_m", "origin_xy_m"} <= set(npz.files)
    assert float(npz["resolution_m"]) == pytest.approx(0.1)
