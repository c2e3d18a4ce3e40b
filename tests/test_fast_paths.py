"""The fast paths give what their plain NumPy forms give, bit for bit: column-wise extremes and
row updates and image rays, zero-copy ray buffers, the dense-grid cell count of the station
spacing, the remembered verdict normals and the k-d tree's array answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from roversim.arrays import col_max, col_min, scale_rows, subtract_from_rows
from roversim.config import CameraConfig
from roversim.geometry import rot_rpy
from roversim.mapping.registration import api
from roversim.mapping.registration.correspondences import NNTree, estimate_normals
from roversim.mapping.stations import (
    _PHASES,
    cell_overlap,
    flat_ground_points,
    observed_cells,
    predicted_overlap,
)
from roversim.sensors.camera import CameraModel
from roversim.sensors.embree import EmbreeCaster
from roversim.sensors.frame_compiled import fill_rows, grid_ray_rows, grid_rays

RNG = np.random.default_rng(3)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_row_updates_equal_broadcasting(dtype):
    a = RNG.normal(size=(1001, 3)).astype(dtype)
    s = RNG.normal(size=1001).astype(dtype)
    v = RNG.normal(size=3).astype(dtype)
    assert np.array_equal(scale_rows(a.copy(), s), a * s[:, None])
    assert np.array_equal(subtract_from_rows(a.copy(), v), a - v)


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64])
def test_column_extremes_equal_the_axis_reductions(dtype):
    a = (RNG.normal(size=(2001, 3)) * 50).astype(dtype)
    for view in (a, a[:, :2], a[::3, 1:]):
        assert col_min(view).dtype == dtype
        assert np.array_equal(col_min(view), view.min(axis=0))
        assert np.array_equal(col_max(view), view.max(axis=0))
    if dtype != np.int64:
        a[17, 1] = np.nan  # a NaN wins a column's min and max, as in NumPy
        assert np.array_equal(col_min(a), a.min(axis=0), equal_nan=True)
        assert np.isnan(col_max(a)[1]) and not np.isnan(col_max(a)[[0, 2]]).any()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_grid_rays_equal_the_per_pixel_sum(dtype):
    model = CameraModel.from_config(CameraConfig(width_px=64, height_px=48))
    d = model.pixel_dirs().astype(dtype)
    R = (rot_rpy(0.1, -0.4, 2.0) @ model.T_base_cam[:3, :3]).astype(dtype)
    per_pixel = d[:, 0:1] * R[:, 0]
    per_pixel += d[:, 1:2] * R[:, 1]
    per_pixel += R[:, 2]
    out = grid_rays(d[:64, 0], d[::64, 1], R, np.empty((64 * 48, 3), dtype))
    assert out.dtype == dtype and np.array_equal(out, per_pixel)
    np.testing.assert_allclose(out, d @ R.T, rtol=0, atol=1e-6 if dtype == np.float32 else 1e-14)
    # into a strided view, as the depth camera writes into the caster's ray buffer
    buf = np.zeros((64 * 48, 6), dtype)
    grid_rays(d[:64, 0], d[::64, 1], R, buf[:, 3:])
    assert np.array_equal(buf[:, 3:], per_pixel) and not buf[:, :3].any()
    # the ray origins beside them, converted as a NumPy assignment converts
    o = np.array([50.123456789, -3.2, 0.7])
    fill_rows(buf[:, :3], o.astype(dtype))
    ref = np.empty((64 * 48, 3), dtype)
    ref[:] = o
    assert np.array_equal(buf[:, :3], ref) and np.array_equal(buf[:, 3:], per_pixel)
    # both in one pass
    both = grid_ray_rows(d[:64, 0], d[::64, 1], R, o.astype(dtype), np.zeros((64 * 48, 6), dtype),
                         0, 48)
    assert np.array_equal(both, buf)
    # in two row ranges, as two threads write them
    halves = np.zeros((64 * 48, 6), dtype)
    for r0, r1 in ((30, 48), (0, 30)):
        grid_ray_rows(d[:64, 0], d[::64, 1], R, o.astype(dtype), halves, r0, r1)
    assert np.array_equal(halves, buf)


@pytest.mark.parametrize("split", [False, True])
def test_frame_points_equal_the_rays_scaled_and_moved(split, monkeypatch):
    """A frame's base-frame points: NumPy's three passes (gather the rotated rays of the valid
    pixels, scale by depth, add the mount's position) bit for bit, and the matrix product."""
    model = CameraModel.from_config(CameraConfig(width_px=64, height_px=48))
    T = model.T_base_cam.copy()
    T[:3, :3] = rot_rpy(0.05, 0.3, -0.2) @ T[:3, :3]
    depth = RNG.uniform(0.3, 12.0, (48, 64))
    depth[RNG.random((48, 64)) < 0.3] = np.nan
    depth[:5] = np.nan  # a sky band
    d = model.pixel_dirs()
    idx = np.flatnonzero(np.isfinite(depth.ravel()))
    rays = d[:, 0:1] * T[:3, 0]
    rays += d[:, 1:2] * T[:3, 1]
    rays += T[:3, 2]
    ref = np.take(rays, idx, axis=0)
    scale_rows(ref, depth.ravel()[idx])
    for j in range(3):
        ref[:, j] += T[j, 3]
    pts = model.points_in(depth, T)
    assert pts.shape == (len(idx), 3) and np.array_equal(pts, ref)
    np.testing.assert_allclose(pts, (d[idx] * depth.ravel()[idx, None]) @ T[:3, :3].T + T[:3, 3],
                               rtol=0, atol=1e-12)
    assert model.points_in(np.full((48, 64), np.nan), T).shape == (0, 3)
    if split:  # the lower rows filled on the helper thread, as large images do it
        import roversim.sensors.camera as camera_module
        import roversim.threads as threads_module

        monkeypatch.setattr(camera_module, "two_threads", lambda pixels: True)
        calls = []
        monkeypatch.setattr(camera_module, "beside",
                            lambda *a: (calls.append(a[0]), threads_module.beside(*a))[1])
        assert np.array_equal(model.points_in(depth, T), ref) and len(calls) == 1
        assert model.points_in(np.full((48, 64), np.nan), T).shape == (0, 3)


def test_rays_from_the_buffer_and_from_a_copy_hit_the_same():
    # a ground square and a box on it
    V = np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    caster = EmbreeCaster(V, F)
    dirs = RNG.normal(size=(500, 3)).astype(np.float32)
    dirs[:, 2] = -np.abs(dirs[:, 2]) - 0.1
    origin = np.array([0.3, -0.2, 1.5])
    t_copy, f_copy = caster.cast(origin, dirs, 100.0)
    view = caster.direction_buffer(len(dirs))
    view[:] = dirs
    t_buf, f_buf = caster.cast(origin, view, 100.0)
    assert np.array_equal(t_copy, t_buf, equal_nan=True) and np.array_equal(f_copy, f_buf)
    # rays written with their origin into a buffer and cast in place: the same answer
    rays = caster.ray_buffer(len(dirs), slot=3)
    rays[:, :3], rays[:, 3:] = caster.local(origin), dirs
    t_in, f_in = caster.cast_buffer(len(dirs), 100.0, slot=3)
    assert np.array_equal(t_copy, t_in, equal_nan=True) and np.array_equal(f_copy, f_in)
    seg = dirs * np.where(np.isfinite(t_copy), t_copy, 1.0)[:, None]
    rays[:, 3:] = seg
    blocked = caster.occluded_buffer(len(dirs), 0.999, slot=3)
    assert np.array_equal(blocked, caster.occluded_dirs(origin, seg, 0.999))
    assert not blocked.any() and caster.occluded_buffer(len(dirs), 1.001, slot=3)[np.isfinite(t_copy)].all()
    # the analytic answer: the plane z = 0 at t = -z0 / dz (where it lands on the square)
    t_exact = -origin[2] / dirs[:, 2].astype(float)
    hit = np.all(np.abs(origin[:2] + t_exact[:, None] * dirs[:, :2]) < 5.0, axis=1)
    np.testing.assert_allclose(t_buf[hit], t_exact[hit], rtol=1e-5)
    assert np.isnan(t_buf[~hit]).all()
    # a shorter reach drops the hits beyond it (compared in float32), faces with them
    t_max = float(np.median(t_buf[hit]))
    t_near, f_near = caster.cast(origin, dirs, t_max)
    keep = hit & (t_buf <= np.float32(t_max))
    assert 0 < keep.sum() < hit.sum()
    assert np.array_equal(t_near[keep], t_buf[keep]) and np.isnan(t_near[~keep]).all()
    assert np.isin(f_near[keep], [0, 1]).all() and (f_near[~keep] == -1).all()


def test_station_overlap_on_the_dense_grid_equals_the_unique_keys():
    model = CameraModel.from_config(CameraConfig())
    pts = flat_ground_points(model, 0.4)
    res = 0.1
    for spacing in (0.0, 0.37, 1.0, 2.9, 50.0):
        vals = []
        for fx, fy in _PHASES:
            shift = np.array([fx * res, fy * res, 0.0])
            vals.append(cell_overlap(observed_cells(pts + shift + [spacing, 0.0, 0.0], res),
                                     observed_cells(pts + shift, res)))
        assert predicted_overlap(model, 0.4, spacing, res) == float(np.mean(vals))


def test_verdict_normals_are_remembered_by_content_only():
    target = RNG.uniform(0, 2, (400, 3))
    tree = NNTree(target)
    first = api._verdict_normals(target, tree, 3)
    assert np.array_equal(first, estimate_normals(target, tree, api.NORMALS_K, 3))
    again = api._verdict_normals(target.copy(), NNTree(target), 3)  # same content, new array
    assert again is first
    moved = target.copy()
    moved[:, 2] += 0.3 * moved[:, 0]  # another surface: new normals
    other = api._verdict_normals(moved, NNTree(moved), 3)
    assert other is not first and not np.array_equal(other, first)
    with pytest.raises(ValueError):
        first[0, 0] = 1.0  # handed out read-only


def test_tree_answers_equal_scipy():
    target = RNG.uniform(0, 5, (3000, 3))
    query = RNG.uniform(-1, 6, (2000, 3))
    d, idx = NNTree(target).nearest(query, max_distance=0.3)
    d_ref, idx_ref = cKDTree(target).query(query, k=1, distance_upper_bound=0.3)
    ok = np.isfinite(d_ref)
    assert np.array_equal(np.isfinite(d), ok) and np.array_equal(idx[ok], idx_ref[ok])
    np.testing.assert_allclose(d[ok], d_ref[ok], rtol=0, atol=1e-12)
    assert (idx[~ok] == len(target)).all() and idx.dtype == np.int64
    d_nan, idx_nan = NNTree(target).nearest(np.full((2, 3), np.nan))
    assert np.isinf(d_nan).all() and (idx_nan == len(target)).all()  # a NaN query: no neighbour
