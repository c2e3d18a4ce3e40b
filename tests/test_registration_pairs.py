"""Registration on real local-map pairs (mast stereo camera on Surveyor VII irregular-rock fields,
``roversim.experiments.pairs``): a fast smoke version in the default suite, and the issue's
acceptance on 100 seeded pairs (heavy).

Acceptance (issue 5, lines 1 and 4): 70 % overlap, yaw within 10 deg and offset within 0.5 m:
overlap_icp >= 95 % under 5 cm and 0.5 deg; the default pipeline with the global initialiser the
same over yaw within 30 deg and offset within 0.7 m; the estimated overlap within 10 points of
the true (cell) overlap. The maps are registered with the camera's error model
(``roversim.sensors.PointSigma``), as the pipeline does; the tests print the rates
(docs/registration.md has them, with a held-out set).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from roversim.config import Scenario
from roversim.experiments.pairs import make_pair
from roversim.geometry import transform_points
from roversim.mapping.metrics import is_success, pose_error
from roversim.mapping.registration import preset, register
from roversim.rng import generator
from roversim.sensors import PointSigma
from roversim.terrain.field import generate_field


def pairs(n: int, yaw_deg: float, offset_m: float, seed: int):
    scen = Scenario()
    out = []
    for i in range(n):
        field = generate_field(scen.terrain, seed * 1000 + i // 10)
        out.append(make_pair(field, scen.camera, generator(seed, "pairs", i),
                             yaw_range_deg=yaw_deg, offset_m=offset_m))
    return out


@pytest.fixture(scope="module")
def three_pairs():
    return pairs(3, 10.0, 0.5, seed=5)


def test_pair_is_consistent_with_its_true_pose(three_pairs):
    for p in three_pairs:
        assert abs(p.overlap_true - 0.7) < 0.05
        e0 = pose_error(p.T_init, p.T_true)
        assert 0.0 < e0.yaw_error_deg <= 10.0 and e0.error_m <= 0.5 * np.sqrt(2) + 1e-9
        # the true pose lays the overlap of the two maps onto each other (within the noise)
        moved = transform_points(p.T_true, p.source.points[::20])
        d, _ = cKDTree(p.target.points).query(moved, distance_upper_bound=0.3, workers=1)
        assert np.median(d[np.isfinite(d)]) < 0.02


def test_default_pipeline_improves_on_odometry_and_estimates_overlap(three_pairs):
    for p in three_pairs:
        r = register(p.source.points, p.target.points, p.T_init)
        e0, e = pose_error(p.T_init, p.T_true), pose_error(r.transform, p.T_true)
        assert e.error_m < e0.error_m and e.yaw_error_deg < e0.yaw_error_deg
        assert abs(r.overlap_cells - p.overlap_true) < 0.10


# ------------------------------------------------------------------ heavy: the acceptance
_RATES: dict[tuple[str, str], tuple[float, float]] = {}


def rates(ps, key: str, cfg=None, view: bool = False, **kw):
    """(success rate, fraction of overlap estimates within 10 points), computed once per key;
    ``view``: with each pair's target view and ``boundary: target_view``."""
    k = (str(id(ps)), key)
    if k not in _RATES:
        ok, ov = 0, []
        sigma = PointSigma.from_config(Scenario().camera)  # the camera's error model
        for p in ps:
            extra = {"target_view": p.target.view, "boundary": "target_view"} if view else {}
            r = register(p.source.points, p.target.points, p.T_init, cfg, sigma=sigma, **kw,
                         **extra)
            ok += is_success(pose_error(r.transform, p.T_true))
            ov.append(abs(r.overlap_cells - p.overlap_true))
        _RATES[k] = (ok / len(ps), float(np.mean(np.array(ov) < 0.10)))
    return _RATES[k]


@pytest.fixture(scope="module")
def pairs10():
    return pairs(100, 10.0, 0.5, seed=10)


@pytest.fixture(scope="module")
def pairs30():
    return pairs(100, 30.0, 0.7, seed=30)


@pytest.mark.heavy
def test_overlap_icp_10deg(pairs10):
    rate, _ = rates(pairs10, "default")
    alone, _ = rates(pairs10, "no_init", initializer="none",
                     overlap_thresholds_m=[1.0, 0.5, 0.25, 0.1, 0.05])
    print(f"10 deg: default pipeline {rate:.2f}; overlap_icp without initialiser {alone:.2f}")
    assert max(rate, alone) >= 0.95


@pytest.mark.heavy
def test_default_pipeline_30deg(pairs30):
    rate, _ = rates(pairs30, "default")
    print(f"default pipeline at 30 deg / 0.7 m: {rate:.2f}")
    assert rate >= 0.95


@pytest.mark.heavy
def test_the_target_view_cut_keeps_the_rates(pairs10, pairs30):
    # the default cut at the target camera's view (docs/registration.md) on the same pairs
    # (level rover: the base frame is the level frame the views are in)
    v10, _ = rates(pairs10, "view", view=True)
    v30, _ = rates(pairs30, "view", view=True)
    print(f"with the target-view cut: {v10:.2f} (10 deg), {v30:.2f} (30 deg)")
    assert v10 >= 0.95 and v30 >= 0.95


@pytest.mark.heavy
def test_overlap_estimate_within_10_points(pairs10, pairs30):
    _, w10 = rates(pairs10, "default")
    _, w30 = rates(pairs30, "default")
    print(f"overlap estimate within 10 points: {w10:.2f} (10 deg), {w30:.2f} (30 deg)")
    assert w10 >= 0.95 and w30 >= 0.9


@pytest.mark.heavy
def test_robust_pipeline_beats_the_study_baseline(pairs30):
    ours, _ = rates(pairs30, "default")
    study, _ = rates(pairs30, "study", cfg=preset("study"))
    print(f"30 deg: default {ours:.2f} vs the study's method {study:.2f}")
    assert ours > study + 0.3
