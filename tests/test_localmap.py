"""Local maps: elevation grid, frames, lying on the scene mesh, station spacing and overlap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from roversim.config import CameraConfig, TerrainConfig
from roversim.geometry import invert, pose, transform_points
from roversim.mapping.localmap import LocalMap, capture_local_map, elevation_grid
from roversim.mapping.stations import overlap_fraction, predicted_overlap, station_distances, station_spacing
from roversim.rng import generator
from roversim.sensors import CameraModel, DepthCamera
from roversim.terrain.field import generate_field
from roversim.world import build_world

BASE_H = 0.3  # base-link origin above flat ground in these tests
CAM = CameraConfig(mast_height_m=1.2)  # camera 1.5 m above the ground


def point_triangle_distance(P: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Exact distance from points P (N, 3) to triangles (A, B, C) (N, 3) each (Ericson 5.1.5)."""
    ab, ac, ap = B - A, C - A, P - A
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = P - B
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = P - C
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        Q = A + ab * v_in[:, None] + ac * w_in[:, None]  # interior
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    cases = [
        ((d1 <= 0) & (d2 <= 0), A),
        ((d3 >= 0) & (d4 <= d3), B),
        ((d6 >= 0) & (d5 <= d6), C),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), A + ab * t_ab[:, None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), A + ac * t_ac[:, None]),
        ((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), B + (C - B) * t_bc[:, None]),
    ]
    done = np.zeros(len(P), bool)
    for mask, val in cases:
        m = mask & ~done
        Q[m] = val[m]
        done |= m
    return np.linalg.norm(P - Q, axis=1)


def distance_to_mesh(P: np.ndarray, V: np.ndarray, F: np.ndarray, k: int = 48) -> np.ndarray:
    """Upper bound of the distance to the mesh: exact over the k faces with the nearest
    centroids, plus every large face (flat ground is two huge triangles)."""
    tri = V[F]
    size = np.linalg.norm(tri - tri.mean(axis=1, keepdims=True), axis=2).max(axis=1)
    big = np.flatnonzero(size > 1.0)
    small = np.flatnonzero(size <= 1.0)
    best = np.full(len(P), np.inf)
    for f in big:
        T = np.broadcast_to(tri[f], (len(P), 3, 3))
        best = np.minimum(best, point_triangle_distance(P, T[:, 0], T[:, 1], T[:, 2]))
    if len(small):
        tree = cKDTree(tri[small].mean(axis=1))
        _, nn = tree.query(P, k=min(k, len(small)))
        for j in range(nn.shape[1]):
            T = tri[small[nn[:, j]]]
            best = np.minimum(best, point_triangle_distance(P, T[:, 0], T[:, 1], T[:, 2]))
    return best


def test_point_triangle_distance_helper_is_right():
    A, B, C = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    P = np.array([[0.2, 0.2, 0.5], [2.0, 0.0, 0.0], [-1.0, -1.0, 0.0], [0.5, 0.5, 1.0]])
    d = point_triangle_distance(P, *(np.repeat(X, 4, 0) for X in (A, B, C)))
    assert d == pytest.approx([0.5, 1.0, math.sqrt(2), 1.0])


def test_elevation_grid_max_and_mean():
    pts = np.array([[0.01, 0.01, 1.0], [0.09, 0.05, 3.0], [0.15, 0.05, 2.0], [0.05, 0.31, -1.0]])
    g = elevation_grid(pts, 0.1, "max")
    assert (g.x0, g.y0, g.shape) == (0.0, 0.0, (4, 2))
    assert g.heights[0, 0] == 3.0 and g.heights[0, 1] == 2.0 and g.heights[3, 0] == -1.0
    assert np.isnan(g.heights[1, 0]) and g.counts[0, 0] == 2
    m = elevation_grid(pts, 0.1, "mean")
    assert m.heights[0, 0] == pytest.approx(2.0)
    neg = elevation_grid(pts - [1.0, 1.0, 0.0], 0.1)
    assert neg.x0 == pytest.approx(-1.0) and neg.y0 == pytest.approx(-1.0)


def test_local_map_frames_and_level_grid():
    pts = np.array([[2.0, 0.0, -BASE_H], [3.0, 1.0, -BASE_H]])
    T_true = pose(10.0, 5.0, BASE_H, 0.0, 0.0, 0.5)
    T_odom = pose(10.2, 4.9, BASE_H, 0.0, 0.1, 0.45)  # odometry believes it is pitched
    lm = LocalMap(pts, T_true, T_odom)
    assert lm.points_world("true")[0] == pytest.approx([10 + 2 * math.cos(0.5), 5 + 2 * math.sin(0.5), 0.0])
    assert np.allclose(lm.points_world(), transform_points(T_odom, pts))
    # level frame: base origin, heading kept, the odometry's pitch removed
    L = lm.T_level_base
    assert np.allclose(L[:3, :3], pose(0, 0, 0, 0.0, 0.1, 0.0)[:3, :3])
    assert lm.grid.resolution == 0.1 and lm.grid.counts.sum() == 2
    other = LocalMap(pts, pose(11.0, 5.0, BASE_H), pose(11.0, 5.0, BASE_H))
    assert np.allclose(lm.relative_true_pose(other), invert(other.T_world_base_true) @ T_true)


@pytest.fixture(scope="module")
def rocky_world():
    tc = TerrainConfig(site="surveyor_vii", area_m=(40.0, 16.0), shapes=["irregular", "prism3", "cylinder"])
    w = build_world(generate_field(tc, 2))
    yield w
    w.close()


@pytest.mark.parametrize("backend", ["embree", "bullet"])
def test_local_map_moved_by_its_true_pose_lies_on_the_scene_mesh(rocky_world, backend):
    cfg = CAM.model_copy(update={"noise": False, "width_px": 320, "height_px": 240})
    cam = DepthCamera.from_config(cfg, rocky_world, backend=backend)
    V, F, owner = rocky_world.scene
    T_true = pose(12.0, 8.0, BASE_H, 0.03, -0.05, 0.3)
    T_odom = pose(12.4, 7.7, BASE_H, 0.0, 0.0, 0.25)  # wrong on purpose: truth must not use it
    lm = capture_local_map(cam, T_true, T_odom)
    P = lm.points_world("true")
    assert len(P) > 0.5 * 320 * 240
    sub = P[generator(0, "mesh-dist").choice(len(P), 3000, replace=False)]
    d = distance_to_mesh(sub, V, F)
    assert np.median(d) < 0.01
    assert np.percentile(d, 90) < 0.01
    # and the odometry placement is visibly off the mesh, so the check can fail
    d_odom = distance_to_mesh(lm.points_world("odom")[:3000:7], V, F)
    assert np.median(d_odom) > 0.02


def test_capture_needs_a_generator_with_noise_and_is_deterministic(rocky_world):
    cam = DepthCamera.from_config(CAM.model_copy(update={"width_px": 96, "height_px": 72}), rocky_world)
    T = pose(10.0, 8.0, BASE_H)
    with pytest.raises(ValueError):
        capture_local_map(cam, T, T)
    a = capture_local_map(cam, T, T, generator(5, "capture"), index=3)
    b = capture_local_map(cam, T, T, generator(5, "capture"), index=3)
    assert a.index == 3 and np.array_equal(a.points, b.points)
    assert np.array_equal(a.T_world_base_odom, T)


def test_station_spacing_gives_the_target_overlap_on_flat_ground():
    """The planner's analytic footprint agrees with what the ray-cast sensor really sees."""
    model = CameraModel.from_config(CAM)
    s = station_spacing(model, 0.7, BASE_H)
    assert 0.5 < s < 2.5
    assert predicted_overlap(model, BASE_H, s) == pytest.approx(0.7, abs=0.01)
    assert station_spacing(model, 0.5, BASE_H) > s  # less overlap, farther apart
    plane = (np.array([[-50.0, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]]),
             np.array([[0, 1, 2], [0, 2, 3]]), np.array([-1, -1]))
    cam = DepthCamera.from_config(CAM, scene=plane, noise=False)
    maps = [capture_local_map(cam, pose(x + 0.013, 0.37, BASE_H)) for x in (0.0, s, 2 * s)]
    for k in (1, 2):
        assert overlap_fraction(maps[k], maps[k - 1]) == pytest.approx(0.7, abs=0.02)


def test_achieved_overlap_on_a_straight_drive_is_within_5_points(rocky_world):
    """Stations along a straight line on a Surveyor VII field, default noise."""
    model = CameraModel.from_config(CAM)
    s = station_spacing(model, 0.7, BASE_H)
    cam = DepthCamera.from_config(CAM, rocky_world)
    rng = generator(9, "drive-test")
    yaw = 0.1
    maps = []
    for i, d in enumerate(station_distances(8.0, s)):
        T = pose(5.0 + d * math.cos(yaw), 6.0 + d * math.sin(yaw), BASE_H, 0.0, 0.0, yaw)
        maps.append(capture_local_map(cam, T, T, rng, index=i))
    assert len(maps) >= 5
    ov = [overlap_fraction(maps[k], maps[k - 1]) for k in range(1, len(maps))]
    assert all(abs(o - 0.7) <= 0.05 for o in ov), ov
