"""Registration: closed forms against independent solutions, loops against known transforms,
the API's contract, and (heavy) the acceptance rates on real local-map pairs.

Synthetic maps here are random samples of an analytic rocky height field (Gaussian bumps), so the
true pose and the true overlap are known exactly and the sampling patterns of the two maps are
independent (as for two real captures whose pixels fall on different ground).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from roversim.errors import ConfigError
from roversim.geometry import invert, pose, se2, transform_points
from roversim.mapping.metrics import is_success, pose_error, wilson_interval
from roversim.mapping.registration import METHODS, preset, register
from roversim.mapping.registration.correspondences import build_tree, estimate_normals, voxel_sample
from roversim.mapping.registration.global_init import grid_search
from roversim.mapping.registration.point_to_plane import plane_step
from roversim.mapping.registration.point_to_point import best_fit_transform
from roversim.mapping.registration.trimmed_icp import best_overlap


# ------------------------------------------------------------------ synthetic rocky terrain
def bumps(rng: np.random.Generator, area=(12.0, 8.0), density=0.8):
    n = rng.poisson(density * area[0] * area[1])
    cx, cy = rng.uniform(0, area[0], n), rng.uniform(0, area[1], n)
    rad = rng.uniform(0.1, 0.35, n)
    hgt = rng.uniform(0.05, 0.3, n)

    def h(x, y):
        z = np.zeros_like(x)
        for a, b, r, t in zip(cx, cy, rad, hgt):
            z += t * np.exp(-((x - a) ** 2 + (y - b) ** 2) / (2 * r * r))
        return z
    return h


def sample(h, rng, x0, x1, y0, y1, n, noise=0.003):
    x, y = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)
    return np.column_stack([x, y, h(x, y) + rng.normal(0, noise, n)])


def synthetic_pair(seed: int, yaw_deg: float = 5.0, off=(0.15, -0.1), n=6000):
    """Target window [1, 7] x [1, 7], source window shifted 1.8 m in x: 70 % area overlap."""
    rng = np.random.default_rng(seed)
    h = bumps(rng)
    T_wt = se2(1.0, 1.0, 0.0)
    T_ws = se2(2.8, 1.0, 0.0)
    tw = sample(h, rng, 1.0, 7.0, 1.0, 7.0, n)
    sw = sample(h, rng, 2.8, 8.8, 1.0, 7.0, n)
    tgt = transform_points(invert(T_wt), tw)
    src = transform_points(invert(T_ws), sw)
    T_true = invert(T_wt) @ T_ws
    T_init = invert(T_wt) @ se2(2.8 + off[0], 1.0 + off[1], math.radians(yaw_deg))
    overlap = float(np.mean(sw[:, 0] < 7.0))
    return src, tgt, T_true, T_init, overlap


# ------------------------------------------------------------------ closed forms
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_besl_mckay_matches_svd_and_truth(seed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(200, 3))
    R = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(size=3)
    x = p @ R.T + t
    T = best_fit_transform(p, x, dof="6dof")
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], t, atol=1e-9)
    # with noise: same answer as scipy's (Kabsch/SVD) solution of the same problem
    xn = x + rng.normal(0, 0.05, x.shape)
    Tn = best_fit_transform(p, xn, dof="6dof")
    Rs, _ = Rotation.align_vectors(xn - xn.mean(0), p - p.mean(0))
    np.testing.assert_allclose(Tn[:3, :3], Rs.as_matrix(), atol=1e-8)


@pytest.mark.parametrize("dof", ["2d", "3d"])
def test_yaw_only_closed_form(dof):
    rng = np.random.default_rng(4)
    p = rng.normal(size=(100, 3))
    if dof == "2d":
        p[:, 2] = 0.0
    Tt = pose(0.3, -0.2, 0.0 if dof == "2d" else 0.05, 0, 0, 0.4)
    T = best_fit_transform(p, transform_points(Tt, p), dof=dof)
    np.testing.assert_allclose(T, Tt, atol=1e-9)


@pytest.mark.parametrize("dof", ["2d", "3d", "6dof"])
def test_point_to_plane_step_converges_to_known_transform(dof):
    rng = np.random.default_rng(5)
    x = rng.uniform(-3, 3, (400, 3))
    n = rng.normal(size=(400, 3))
    if dof == "2d":
        x[:, 2] = 0.0
        n[:, 2] = 0.0
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    Tt = {"2d": se2(0.1, -0.05, 0.05), "3d": pose(0.1, -0.05, 0.02, 0, 0, 0.05),
          "6dof": pose(0.1, -0.05, 0.02, 0.02, -0.03, 0.05)}[dof]
    p = transform_points(invert(Tt), x)
    T = np.eye(4)
    for _ in range(5):
        T = plane_step(transform_points(T, p), x, n, np.ones(len(x)), dof) @ T
    np.testing.assert_allclose(T, Tt, atol=1e-9)


def test_trimmed_overlap_estimate_finds_the_inlier_fraction():
    # inlier distances uniform on [0, a]: e(xi) ~ xi^2 below the true overlap, so
    # psi = e / xi^3 ~ 1 / xi falls until the first outlier enters: the minimum is at 0.7
    rng = np.random.default_rng(6)
    d = np.concatenate([rng.uniform(0, 0.01, 700), rng.uniform(0.3, 1.0, 300)])
    count, xi = best_overlap(np.sort(d) ** 2, len(d))
    assert count == 700 and abs(xi - 0.7) < 1e-12


def test_voxel_sample_keeps_real_points_one_per_voxel():
    rng = np.random.default_rng(7)
    p = rng.uniform(0, 1, (5000, 3))
    q = voxel_sample(p, 0.25, np.random.default_rng(0))
    assert len(q) == 64  # 4 x 4 x 4 voxels, all occupied
    assert set(map(tuple, q)) <= set(map(tuple, p))
    assert np.array_equal(q, voxel_sample(p, 0.25, np.random.default_rng(0)))


@pytest.mark.parametrize("bound", [np.inf, 0.05])
def test_nearest_neighbours_match_brute_force(bound):
    """The k-d tree (small_gicp backend) against an exhaustive search, with a distance bound."""
    from roversim.mapping.registration.correspondences import NNTree, nearest

    rng = np.random.default_rng(5)
    target = rng.uniform(-2, 2, (700, 3))
    query = rng.uniform(-2.5, 2.5, (300, 3))
    d_all = np.linalg.norm(query[:, None, :] - target[None, :, :], axis=2)
    i_ref = d_all.argmin(axis=1)
    d_ref = d_all[np.arange(len(query)), i_ref]
    tree = NNTree(target)
    assert tree.backend == "small_gicp"
    d, i = nearest(tree, query, bound)
    far = d_ref > bound
    assert np.all(np.isinf(d[far])) and np.all(i[far] == len(target))
    np.testing.assert_allclose(d[~far], d_ref[~far], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(i[~far], i_ref[~far])
    d_s, i_s = NNTree(target, backend="scipy").nearest(query, bound)
    np.testing.assert_array_equal(i_s, i)


def test_normals_of_a_plane():
    rng = np.random.default_rng(8)
    p = np.column_stack([rng.uniform(0, 2, 500), rng.uniform(0, 2, 500), np.zeros(500)])
    p[:, 2] = 0.3 * p[:, 0]  # tilted plane
    n = estimate_normals(p, build_tree(p))
    expected = np.array([-0.3, 0.0, 1.0]) / math.hypot(0.3, 1.0)
    np.testing.assert_allclose(n, np.tile(expected, (500, 1)), atol=1e-6)


# ------------------------------------------------------------------ initialiser and methods
def test_window_ncc_equals_the_direct_sums():
    """The cropped circular correlation gives, at every shift of its window, the NCC computed
    directly over the cells both grids observe (Padfield's definition)."""
    from roversim.mapping.registration.global_init import HeightGrid, _Target, window_ncc

    rng = np.random.default_rng(3)
    tg = HeightGrid(-4, 7, 0.1, rng.normal(size=(30, 40)), rng.random((30, 40)) < 0.8)
    mv = HeightGrid(-1, 12, 0.1, rng.normal(size=(17, 21)), rng.random((17, 21)) < 0.7)
    tg.h[~tg.mask] = 0.0
    mv.h[~mv.mask] = 0.0
    di0, K, dj0, L = -6, 9, -8, 11  # some shifts hang over the target's edges
    ncc, n = window_ncc(_Target(tg), mv, di0, K, dj0, L)
    for k in range(K):
        for l in range(L):
            a, b = [], []
            for r in range(17):
                for c in range(21):
                    i, j = mv.i0 + r + di0 + k - tg.i0, mv.j0 + c + dj0 + l - tg.j0
                    if mv.mask[r, c] and 0 <= i < 30 and 0 <= j < 40 and tg.mask[i, j]:
                        a.append(mv.h[r, c])
                        b.append(tg.h[i, j])
            assert n[k, l] == len(a)
            if len(a) > 2:
                assert ncc[k, l] == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-9)


@pytest.mark.parametrize("levels", [None, [(0.2, 2.0), (0.1, 0.5), (0.05, 0.25)]])
def test_grid_search_recovers_large_yaw_and_offset(levels):
    src, tgt, Tt, _, _ = synthetic_pair(10)
    T0 = invert(se2(1.0, 1.0, 0)) @ se2(2.8 + 0.5, 1.0 - 0.4, math.radians(25.0))
    T0 = T0  # 25 deg and 0.64 m away
    r = grid_search(src, tgt, T0, resolution=0.1, min_overlap=0.5, levels=levels,
                    candidates=3)
    e = pose_error(r.T, Tt)
    assert e.error_m < 0.1 and e.yaw_error_deg < 1.5
    # the runners-up are other yaw peaks: none of them is the answer again
    for T_alt in r.alternatives:
        assert pose_error(T_alt, r.T).yaw_error_deg > 1.5


def test_default_pipeline_registers_synthetic_pair_and_estimates_overlap():
    src, tgt, Tt, _, ov = synthetic_pair(11)
    T0 = invert(se2(1.0, 1.0, 0)) @ se2(2.8 - 0.5, 1.0 + 0.5, math.radians(-20.0))
    r = register(src, tgt, T0)
    e = pose_error(r.transform, Tt)
    assert is_success(e), e
    assert abs(r.overlap_ratio - ov) < 0.1
    assert r.transform.shape == (4, 4) and r.iterations > 0 and np.isfinite(r.rmse_m)


@pytest.mark.parametrize("method", ["icp", "overlap_icp", "trimmed_icp", "open3d_icp", "gicp"])
def test_every_method_returns_the_contract_and_improves_a_small_offset(method):
    src, tgt, Tt, Ti, _ = synthetic_pair(12, yaw_deg=2.0, off=(0.05, 0.04))
    r = register(src, tgt, Ti, method=method, initializer="none")
    e0, e = pose_error(Ti, Tt), pose_error(r.transform, Tt)
    assert r.method == method and 0.0 <= r.overlap_ratio <= 1.0
    assert isinstance(r.converged, bool) and r.iterations >= 1
    if method != "icp":  # plain ICP may slide: the study's baseline
        assert e.yaw_error_deg < e0.yaw_error_deg


def test_the_kernel_recorded_is_the_kernel_that_ran():
    """The default (point-to-point overlap ICP) takes no kernel: every kernel gives the same
    pose to the last bit, so its record says ``none``; point-to-plane steps use it."""
    from roversim.config import RegistrationConfig
    from roversim.mapping.registration.api import applied_kernel

    src, tgt, _, Ti, _ = synthetic_pair(12, yaw_deg=2.0, off=(0.05, 0.04))
    poses = [register(src, tgt, Ti, initializer="none", kernel=k).transform
             for k in ("none", "tukey", "cauchy")]
    assert all(np.array_equal(poses[0], T) for T in poses[1:])
    assert applied_kernel(RegistrationConfig()) == "none"
    plane = RegistrationConfig(inner="point_to_plane", kernel="cauchy", rough_ground_deg=None)
    assert applied_kernel(plane) == "cauchy"  # on the rock points (relief matching takes none)
    tukey = register(src, tgt, Ti, plane.model_copy(update={"kernel": "tukey"}), initializer="none")
    none = register(src, tgt, Ti, plane.model_copy(update={"kernel": "none"}), initializer="none")
    assert not np.array_equal(tukey.transform, none.transform)


def test_2d_variant_on_planar_scans():
    rng = np.random.default_rng(13)
    # a 2D "scan": points on circles (rock sections), two windows
    centres = rng.uniform(0, 10, (40, 2))
    ang = rng.uniform(0, 2 * np.pi, (40, 60))
    pts = (centres[:, None, :] + 0.2 * np.stack([np.cos(ang), np.sin(ang)], -1)).reshape(-1, 2)
    Tt = se2(0.8, 0.3, 0.1)
    tgt = pts[pts[:, 0] < 7]
    src_w = pts[pts[:, 0] > 2]
    src = transform_points(invert(Tt), np.column_stack([src_w, np.zeros(len(src_w))]))[:, :2]
    r = register(src, tgt, se2(0.85, 0.27, 0.12), method="overlap_icp", initializer="none",
                 dof="2d", inner="point_to_point", voxel_m=0.0, overlap_thresholds_m=[0.2, 0.05])
    e = pose_error(r.transform, Tt)
    assert e.error_m < 0.01 and e.yaw_error_deg < 0.1
    assert r.transform[2, 3] == 0.0
    # from 12 deg and 0.4 m the occupancy-grid initialiser brings it into reach
    r = register(src, tgt, se2(1.1, 0.0, 0.1 + math.radians(12.0)), dof="2d", voxel_m=0.0,
                 inner="point_to_point", kernel="none", overlap_thresholds_m=[0.2, 0.05])
    e = pose_error(r.transform, Tt)
    assert e.error_m < 0.01 and e.yaw_error_deg < 0.1


def test_bad_option_is_a_config_error():
    src, tgt, _, Ti, _ = synthetic_pair(14)
    with pytest.raises(ConfigError, match="registration.method"):
        register(src, tgt, Ti, method="magic")
    assert preset("study").inner == "point_to_point" and set(METHODS) >= {"icp", "gicp"}


def test_metrics_against_hand_values():
    Tt = se2(1.0, 0.0, 0.0)
    e = pose_error(se2(1.03, 0.04, math.radians(0.3)), Tt)
    assert abs(e.error_m - 0.05) < 1e-12 and abs(e.yaw_error_deg - 0.3) < 1e-9
    assert not is_success(e) and is_success(e, 0.06)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and abs(hi - 0.2775) < 1e-3


def test_fpfh_fgr_initialiser_and_6dof_path_run_and_help():
    src, tgt, Tt, _, _ = synthetic_pair(15)
    T0 = invert(se2(1.0, 1.0, 0)) @ se2(2.8 + 0.3, 1.0 - 0.2, math.radians(12.0))
    r = register(src, tgt, T0, initializer="fpfh_fgr", dof="6dof")
    e0, e = pose_error(T0, Tt), pose_error(r.transform, Tt)
    assert r.initializer == "fpfh_fgr" and e.error_m < e0.error_m and e.yaw_error_deg < 1.0
    R = r.transform[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)


# ------------------------------------------------------------------ stereo-weighted pairs
def test_point_sigma_matches_the_sampled_stereo_noise():
    """PointSigma's along-ray error equals the spread of points measured by the stereo noise
    model itself (disparity noise and sub-pixel rounding, ``measure_depth``), on and off axis."""
    from roversim.config import CameraConfig
    from roversim.sensors import CameraModel, PointSigma, StereoNoise, measure_depth

    cfg = CameraConfig()
    ps, m = PointSigma.from_config(cfg), CameraModel.from_config(cfg)
    rng = np.random.default_rng(4)
    for p in ([4.5, 0.0, -0.4], [3.0, 1.2, -0.3], [1.5, -0.5, -0.4]):
        v = np.array(p) - ps.origin
        z = float(v @ ps.axis)
        zs = measure_depth(np.full(200_000, z), m.f_px, m.baseline_m,
                           StereoNoise(cfg.sigma_disparity_px, cfg.disparity_step_px), rng)
        spread = np.std(zs) * np.linalg.norm(v) / z  # the point slides along its ray
        assert ps(np.array([p]))[0] == pytest.approx(spread, rel=0.03)


def test_weights_discount_the_uncertain_pairs():
    """A fifth of the target is shifted 5 cm along x and flagged 1 m uncertain: unweighted ICP
    splits the difference (about 1 cm off), weighted ICP recovers the true pose."""
    from roversim.mapping.registration.icp import PairWeights, iterate

    rng = np.random.default_rng(6)
    tgt = rng.uniform(-3, 3, (3000, 3)) * [1, 1, 0.1]
    T_true = pose(0.02, -0.01, 0.0, 0.0, 0.0, math.radians(0.3))
    src = transform_points(invert(T_true), tgt)
    bad = np.zeros(len(tgt), bool)
    bad[:600] = True
    tgt_seen = tgt + np.where(bad[:, None], [0.05, 0.0, 0.0], 0.0)
    s_sig, t_sig = np.full(len(src), 0.01), np.where(bad, 1.0, 0.01)
    kw = dict(step="point_to_point", dof="3d", max_iterations=60, tol_m=1e-7)
    plain = iterate(src, tgt_seen, build_tree(tgt_seen), T_true, **kw)
    weighted = iterate(src, tgt_seen, build_tree(tgt_seen), T_true,
                       weights=PairWeights(s_sig, t_sig, 0.0), **kw)
    assert pose_error(plain.T, T_true).error_m > 0.005
    assert pose_error(weighted.T, T_true).error_m < 0.001
