"""The compiled k-d tree and the compiled study's method against independent answers: brute force
and scipy's tree for the neighbours, the NumPy loop (the reference implementation, a second
backend) and the known transform for the registration."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from roversim.geometry import invert, pose, yaw_of
from roversim.mapping.ground_filter import _quantile_ground
from roversim.mapping.registration import kdtree as kd
from roversim.mapping.registration import overlap_compiled as oc
from roversim.mapping.registration.correspondences import build_tree
from roversim.mapping.registration.overlap_icp import Stopping, overlap_icp
from roversim.threads import THREADS_ENV


def _rocks(rng: np.random.Generator, n_rocks: int = 40, size: float = 6.0) -> np.ndarray:
    """A 2.5D obstacle map: points on the upper halves of random spheres (rocks) on a plane."""
    out = []
    for _ in range(n_rocks):
        c = np.r_[rng.uniform(0, size, 2), 0.0]
        r = rng.uniform(0.08, 0.4)
        k = int(600 * r * r) + 8
        d = rng.normal(size=(k, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        d[:, 2] = np.abs(d[:, 2])
        out.append(c + r * d)
    return np.concatenate(out)


def test_nearest_matches_scipy_exactly() -> None:
    rng = np.random.default_rng(3)
    pts = _rocks(rng)
    tree = kd.build(pts)
    queries = np.concatenate([pts[rng.integers(0, len(pts), 500)] + rng.normal(0, 0.05, (500, 3)),
                              rng.uniform(-5, 11, (200, 3))])  # near and far from every rock
    d, i = kd.nearest_all(tree, queries)
    d_ref, i_ref = cKDTree(pts).query(queries)
    np.testing.assert_array_equal(i, i_ref)
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-12)


def test_within_and_k_nearest_match_brute_force() -> None:
    rng = np.random.default_rng(4)
    pts = _rocks(rng, n_rocks=15)
    tree = kd.build(pts)
    q = pts[rng.integers(0, len(pts), 200)] + rng.normal(0, 0.2, (200, 3))
    dist = np.linalg.norm(q[:, None, :] - pts[None, :, :], axis=2)
    for r in (0.02, 0.1, 0.5):
        np.testing.assert_array_equal(kd.within_all(tree, q, r), dist.min(axis=1) <= r)
    active = rng.random(len(pts)) < 0.4  # a trimmed map: the mask in tree order
    act_tree = active[tree.rows]
    counts = kd.active_counts(tree, act_tree)
    assert counts[0] == active.sum()
    stack, stack_d2 = np.empty(kd.STACK, np.int64), np.empty(kd.STACK)
    out_i, out_d2 = np.empty(5, np.int64), np.empty(5)
    for k in range(len(q)):
        n = kd.nearest_k(tree, *q[k], act_tree, counts, True, stack, stack_d2, out_i, out_d2)
        want = np.sort(dist[k][active])[:5]
        assert n == 5
        np.testing.assert_allclose(np.sqrt(out_d2), want, rtol=0, atol=1e-12)
        assert act_tree[out_i].all()
        j, d2 = kd.nearest_one(tree, *q[k], -1, np.inf, act_tree, counts, True, stack, stack_d2)
        assert tree.rows[j] == np.flatnonzero(active)[np.argmin(dist[k][active])]


def test_tree_of_one_point_and_of_repeated_points() -> None:
    one = kd.build(np.array([[1.0, 2.0, 3.0]]))
    d, i = kd.nearest_all(one, np.array([[1.0, 2.0, 4.0]]))
    assert i[0] == 0 and d[0] == pytest.approx(1.0)
    same = kd.build(np.ones((50, 3)))
    d, _ = kd.nearest_all(same, np.zeros((1, 3)))
    assert d[0] == pytest.approx(np.sqrt(3.0))
    with pytest.raises(ValueError, match="k-d tree"):
        kd.build(np.zeros((0, 3)))


def _pair(seed: int, yaw_deg: float, shift: tuple[float, float], n_rocks: int = 60
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Two overlapping windows of one rock map with noise: (source, target, T_true, T0)."""
    rng = np.random.default_rng(seed)
    world = _rocks(rng, n_rocks=n_rocks, size=8.0)
    tgt = world[world[:, 0] < 7.5] + rng.normal(0, 0.004, (np.count_nonzero(world[:, 0] < 7.5), 3))
    T_true = pose(1.2, 0.3, 0.0, 0.0, 0.0, np.radians(4.0))  # source frame -> target frame
    src_w = world[world[:, 0] > 0.5]
    src = (src_w - T_true[:3, 3]) @ T_true[:3, :3]  # the same rocks in the source frame
    src = src + rng.normal(0, 0.004, src.shape)
    err = pose(shift[0], shift[1], 0.0, 0.0, 0.0, np.radians(yaw_deg))
    return src, tgt, T_true, err @ T_true


@pytest.mark.parametrize("seed, yaw, shift", [(0, 5.0, (0.1, -0.1)), (1, -10.0, (0.3, 0.2)),
                                              (2, 20.0, (-0.5, 0.4))])
def test_compiled_study_method_equals_numpy_loop(seed: int, yaw: float,
                                                 shift: tuple[float, float]) -> None:
    src, tgt, T_true, T0 = _pair(seed, yaw, shift)
    runs = {}
    for backend in ("numpy", "compiled"):
        runs[backend] = overlap_icp(src, tgt, T0, target_tree=build_tree(tgt),
                                    source_tree=build_tree(src), estimate_radius=0.05,
                                    backend=backend)
    a, b = runs["numpy"], runs["compiled"]
    np.testing.assert_allclose(b.T, a.T, rtol=0, atol=1e-9)
    assert (b.iterations, b.rounds, b.converged) == (a.iterations, a.rounds, a.converged)
    assert b.overlap == a.overlap and b.overlap_target == a.overlap_target
    assert [(r.round, r.threshold_m, r.iterations) for r in b.history] == [
        (r.round, r.threshold_m, r.iterations) for r in a.history]
    if seed == 0:  # a small error: the known transform comes back
        d = invert(T_true) @ b.T
        assert np.linalg.norm(d[:3, 3]) < 0.01 and abs(np.degrees(yaw_of(d))) < 0.1


def test_compiled_planar_and_stopping_variants_equal_numpy() -> None:
    src, tgt, _, T0 = _pair(5, 8.0, (0.2, 0.0))
    src2, tgt2 = src.copy(), tgt.copy()
    src2[:, 2] = 0.0
    tgt2[:, 2] = 0.0
    for kw in (dict(dof="2d"), dict(stopping=Stopping(max_iterations=3, max_rounds=2)),
               dict(register_full_first=False, thresholds=(0.5, 0.2))):
        s, t = (src2, tgt2) if kw.get("dof") == "2d" else (src, tgt)
        a = overlap_icp(s, t, T0, backend="numpy", **kw)
        b = overlap_icp(s, t, T0, backend="compiled", **kw)
        np.testing.assert_allclose(b.T, a.T, rtol=0, atol=1e-9)
        assert (b.iterations, b.rounds) == (a.iterations, a.rounds)


def test_compiled_on_several_threads_equals_numpy_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """Maps above ``PARALLEL_MIN`` pair and mask in contiguous ranges on several threads: the
    same pose, iterations and overlap as the NumPy loop, and bit-identical for any count."""
    src, tgt, _, T0 = _pair(7, 12.0, (0.3, -0.2), n_rocks=160)
    assert min(len(src), len(tgt)) >= oc.PARALLEL_MIN
    ref = overlap_icp(src, tgt, T0, estimate_radius=0.05, backend="numpy")
    poses = []
    for threads in ("1", "2", "3"):
        monkeypatch.setenv(THREADS_ENV, threads)
        b = overlap_icp(src, tgt, T0, estimate_radius=0.05, backend="compiled")
        np.testing.assert_allclose(b.T, ref.T, rtol=0, atol=1e-9)
        assert (b.iterations, b.rounds, b.overlap, b.overlap_target) == (
            ref.iterations, ref.rounds, ref.overlap, ref.overlap_target)
        poses.append(b.T)
    assert all(np.array_equal(poses[0], T) for T in poses[1:])


def test_backend_choice_is_checked() -> None:
    src, tgt, _, T0 = _pair(0, 0.0, (0.0, 0.0))
    with pytest.raises(ValueError, match="backend"):
        overlap_icp(src, tgt, T0, backend="fortran")
    with pytest.raises(ValueError, match="compiled loop"):
        overlap_icp(src, tgt, T0, dof="6dof", backend="compiled")


def test_cell_quantile_equals_sorting_per_cell() -> None:
    rng = np.random.default_rng(7)
    z = np.round(rng.normal(size=20_000), 2)  # with ties
    cell = rng.integers(0, 300, len(z))
    for q in (0.0, 0.2, 0.3, 1.0):
        got = _quantile_ground(z, cell, 320, q)
        for c in range(320):
            zc = np.sort(z[cell == c])
            want = zc[int(np.floor(q * (len(zc) - 1)))] if len(zc) else np.inf
            assert got[c] == want
