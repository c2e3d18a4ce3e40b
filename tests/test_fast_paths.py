"""The fast paths give what their plain NumPy forms give, bit for bit: column-wise row updates
and image rays, zero-copy ray buffers, the dense-grid cell count of the station spacing, the
remembered verdict normals and the k-d tree's array answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from roversim.arrays import add_to_rows, grid_rays, scale_rows, subtract_from_rows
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

RNG = np.random.default_rng(3)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_row_updates_equal_broadcasting(dtype):
    a = RNG.normal(size=(1001, 3)).astype(dtype)
    s = RNG.normal(size=1001).astype(dtype)
    v = RNG.normal(size=3).astype(dtype)
    assert np.array_equal(scale_rows(a.copy(), s), a * s[:, None])
    assert np.array_equal(add_to_rows(a.copy(), v), a + v)
    assert np.array_equal(subtract_from_rows(a.copy(), v), a - v)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_grid_rays_equal_the_per_pixel_sum(dtype):
    model = CameraModel.from_config(CameraConfig(width_px=64, height_px=48))
    d = model.pixel_dirs().astype(dtype)
    R = (rot_rpy(0.1, -0.4, 2.0) @ model.T_base_cam[:3, :3]).astype(dtype)
    per_pixel = d[:, 0:1] * R[:, 0]
    per_pixel += d[:, 1:2] * R[:, 1]
    per_pixel += R[:, 2]
    out = grid_rays(d[:64, 0], d[::64, 1], R, np.empty((64 * 48, 3), dtype))
    assert np.array_equal(out, per_pixel)
    # into a strided view, as the depth camera writes into the caster's ray buffer
    buf = np.zeros((64 * 48, 6), dtype)
    grid_rays(d[:64, 0], d[::64, 1], R, buf[:, 3:])
    assert np.array_equal(buf[:, 3:], per_pixel) and not buf[:, :3].any()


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
    # the analytic answer: the plane z = 0 at t = -z0 / dz (where it lands on the square)
    t_exact = -origin[2] / dirs[:, 2].astype(float)
    hit = np.all(np.abs(origin[:2] + t_exact[:, None] * dirs[:, :2]) < 5.0, axis=1)
    np.testing.assert_allclose(t_buf[hit], t_exact[hit], rtol=1e-5)
    assert np.isnan(t_buf[~hit]).all()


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
