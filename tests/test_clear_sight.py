"""Lines of sight proven clear without a cast (``roversim.sensors.clear_sight``).

The proof is checked against independent expectations: segment-box intersection by the slab
test written out here (every segment the grid calls clear misses every box), the distance from
a point to a box in closed form, and Embree's own occlusion test of every line of sight of
real frames (no line of sight proven clear is occluded), on poses beside tall rocks, tilted,
and among boxes behind and beside the camera.
"""

from __future__ import annotations

import numpy as np
import pytest

from roversim.config import CameraConfig, TerrainConfig
from roversim.geometry import pose
from roversim.sensors import DepthCamera
from roversim.sensors.clear_sight import BOX_MARGIN_M, RockBoxes, corner_norm, grid_cell_px, nearest_boxes
from roversim.sensors.depth import CAST_MARGIN, OCCLUSION_REL_EPS
from roversim.sensors.frame_compiled import sight_lines
from roversim.terrain.field import generate_field
from roversim.world import build_world

W, H, F_PX = 160, 120, 100.0
CX, CY = W / 2, H / 2


def segment_hits_box(C: np.ndarray, D: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(M, N): does segment C + s D, 0 <= s <= 1, meet box n (slab test, float64)?"""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / D[:, None, :]
        t0 = (lo[None] - C) * inv
        t1 = (hi[None] - C) * inv
    tmin = np.minimum(t0, t1)
    tmax = np.maximum(t0, t1)
    parallel = D[:, None, :] == 0.0          # inside the slab or never
    inside = (C >= lo[None]) & (C <= hi[None])
    tmin = np.where(parallel, np.where(inside, -np.inf, np.inf), tmin)
    tmax = np.where(parallel, np.where(inside, np.inf, -np.inf), tmax)
    enter = np.maximum(tmin.max(axis=2), 0.0)
    leave = np.minimum(tmax.min(axis=2), 1.0)
    return enter <= leave


def camera_rotation(yaw: float, pitch: float) -> np.ndarray:
    """World-from-optical rotation of a camera looking along ``yaw``, ``pitch`` below the
    horizon (optical x right, y down, z forward)."""
    fwd = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)])
    right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
    down = np.cross(fwd, right)
    return np.column_stack([right, down, fwd])


def grid_for(lo, hi, C, R, reach=30.0):
    cell = grid_cell_px(W)
    grid = np.empty((-(-H // cell), -(-W // cell)), np.float32)
    nearest_boxes(lo, hi, C, np.ascontiguousarray(R.T), F_PX, CX, CY, W, H,
                  corner_norm(F_PX, CX, CY, W, H), reach, cell, grid)
    return grid, cell


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("close", [False, True])
def test_segments_called_clear_miss_every_box(seed, close):
    """Random boxes all around a camera (in front, beside, behind, across its image plane),
    random segments from it through random pixels: every segment shorter than its cell's
    distance misses every box, and many are called clear."""
    rng = np.random.default_rng(seed)
    C = np.array([0.0, 0.0, 1.5])
    R = camera_rotation(rng.uniform(-np.pi, np.pi), np.radians(rng.uniform(10, 50)))
    centre = C + rng.uniform([-7, -7, -1.6], [7, 7, 0.5], (80, 3))
    half = rng.uniform(0.03, 0.8, (80, 3))
    if close:   # long boxes close by, from behind the camera's image plane to in front of it
        centre[:6] = C + rng.uniform([-1.5, -1.5, -1.5], [1.5, 1.5, 0.5], (6, 3))
        half[:6] = rng.uniform(0.1, 2.0, (6, 3))
    far = np.linalg.norm(np.maximum(np.abs(centre - C) - half, 0.0), axis=1) > 0.05
    lo, hi = (centre - half)[far], (centre + half)[far]
    grid, cell = grid_for(lo, hi, C, R)
    m = 40_000
    u, v = rng.uniform(0, W, m), rng.uniform(0, H, m)
    d = np.column_stack([(u - CX) / F_PX, (v - CY) / F_PX, np.ones(m)]) @ R.T
    d /= np.linalg.norm(d, axis=1)[:, None]
    length = rng.uniform(0.0, 12.0, m)
    limit = grid[(v // cell).astype(int), np.minimum((u // cell).astype(int), grid.shape[1] - 1)]
    clear = length < limit
    hits = segment_hits_box(C, d * length[:, None], lo, hi).any(axis=1)
    assert not (clear & hits).any()
    assert clear.mean() > (0.002 if close else 0.2) and hits.sum() > 1000
    # the distances are the boxes' own: a cell's value is some box's distance less the margin
    dist = np.linalg.norm(np.maximum(np.maximum(lo - C, C - hi), 0.0), axis=1)
    finite = grid[np.isfinite(grid)]
    assert np.isin(finite, (dist - BOX_MARGIN_M).astype(np.float32)).all()


def test_one_box_ahead_and_the_camera_inside_a_box():
    """A box straight ahead fills the cells around the image centre with its distance and
    leaves the corners open; a box behind the camera fills nothing; a camera inside a box
    proves nothing (zeros everywhere)."""
    C = np.zeros(3)
    R = camera_rotation(0.0, 0.0)                      # looking along +x, level
    lo, hi = np.array([[4.0, -0.5, -0.5]]), np.array([[5.0, 0.5, 0.5]])
    grid, cell = grid_for(lo, hi, C, R)
    assert grid[H // 2 // cell, W // 2 // cell] == np.float32(4.0 - BOX_MARGIN_M)
    assert np.isinf(grid[0, 0]) and np.isinf(grid[-1, -1])
    # the box spans +-0.5 m at 4 m: +-12.5 px around the centre, so at most 2 cells beyond
    covered = np.argwhere(np.isfinite(grid))
    assert covered[:, 1].min() * cell >= CX - 12.5 - cell
    assert (covered[:, 1].max() + 1) * cell <= CX + 12.5 + cell
    behind, _ = grid_for(-hi, -lo, C, R)
    assert np.isinf(behind).all()
    inside, _ = grid_for(np.array([[-1.0, -1.0, -1.0]]), np.array([[1.0, 1.0, 1.0]]), C, R)
    assert (inside == 0).all()
    far, _ = grid_for(lo, hi, C, R, reach=3.0)        # beyond the reach: left out
    assert np.isinf(far).all()


def test_rock_boxes_of_a_scene():
    """Each rock's box is its faces' vertex bounds widened by the margin; a ground that is not
    one level plane, or a scene without owners, proves nothing."""
    V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [1, 1, 0.2], [2, 1, 0.5], [1, 3, -0.1],
                  [5, 5, 1.0], [6, 5, 1.2], [5, 7, 0.8]], float)
    F = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    boxes = RockBoxes.of_scene(V, F, np.array([-1, 0, 1]))
    assert boxes.plane_z == 0.0
    np.testing.assert_allclose(boxes.lo, np.array([[1, 1, -0.1], [5, 5, 0.8]]) - 1e-3)
    np.testing.assert_allclose(boxes.hi, np.array([[2, 3, 0.5], [6, 7, 1.2]]) + 1e-3)
    tilted = V.copy()
    tilted[2, 2] = 0.01
    assert RockBoxes.of_scene(tilted, F, np.array([-1, 0, 1])) is None
    assert RockBoxes.of_scene(V, F, None) is None


@pytest.fixture(scope="module")
def rocky_world():
    tc = TerrainConfig(site="surveyor_vii", area_m=(16.0, 16.0), max_diameter_m=1.5,
                       shapes=["irregular", "prism3", "cylinder"])
    field = generate_field(tc, 11)
    w = build_world(field)
    yield field, w
    w.close()


def test_no_line_of_sight_proven_clear_is_occluded(rocky_world):
    """On real frames (a Surveyor VII field), every line of sight of the right camera is cast
    with Embree: none of those the grid proved clear is occluded; most of them are proven
    clear. Poses: beside the largest rock facing it, turned away and across; among rocks,
    tilted."""
    field, w = rocky_world
    big = int(np.argmax(field.diameter))
    bx, by, r = field.x[big], field.y[big], 0.5 * field.diameter[big]
    poses = [pose(bx - r - 0.4, by, 0.3, 0.0, 0.0, h) for h in (0.0, np.pi, np.pi / 2, 2.5)]
    poses += [pose(8.0, 8.0, 0.35, 0.06, -0.09, 1.0), pose(5.0, 11.0, 0.3, -0.05, 0.04, -2.2)]
    cfg = CameraConfig(noise=False, width_px=W, height_px=H, min_range_m=0.5, max_range_m=6.0)
    cam = DepthCamera.from_config(cfg, w, backend="embree")
    assert cam.rock_boxes is not None
    m, fb = cam.model, np.float32(cam.model.f_px * cam.model.baseline_m)
    n, proven_total, blocked_total = W * H, 0, 0
    for T in poses:
        T_wc = T @ m.mount(T[:3, :3])
        R, C = T_wc[:3, :3], T_wc[:3, 3]
        dirs = m.dirs_in32(R)
        z, _ = cam.caster.cast(C, dirs, CAST_MARGIN * m.max_range_m)
        seen = m.u_left32() * z >= fb
        offset = (R[:, 0] * m.baseline_m).astype(np.float32)
        los = dirs[seen] * z[seen, None] - offset
        C_right = C + R[:, 0] * m.baseline_m
        occluded = cam.caster.occluded_dirs(C_right, los, 1.0 - OCCLUSION_REL_EPS)
        origin = cam.caster.local(C_right)
        near, cell, plane = cam._clear_sight(R, C_right, float(origin[2]))
        d = m.pixel_dirs32()
        code, rays = np.empty(n, np.uint8), np.empty((n, 6), np.float32)
        k = sight_lines(z, d[:W, 0], d[::W, 1], np.asarray(R, np.float32), m.u_left32()[:W], fb,
                        offset, origin, code, rays, n, near, cell, plane, 1.0 - OCCLUSION_REL_EPS)[0]
        proven = code[seen] == 2
        assert np.array_equal(code > 0, seen) and k == (code == 1).sum()
        assert rays[:k, 3:].tobytes() == los[~proven].tobytes()   # the others, cast as before
        assert not (proven & occluded).any()
        proven_total += proven.sum()
        blocked_total += occluded.sum()
    assert proven_total > 0.5 * n and blocked_total > 100


def test_rough_ground_casts_every_line_of_sight():
    """On rolling ground (fBm relief) nothing is proven: the camera has no rock boxes, casts as
    many lines of sight as the NumPy formulation and gives the same frame."""
    from roversim.config import GroundConfig
    from roversim.rng import generator

    tc = TerrainConfig(site="surveyor_vii", area_m=(12.0, 12.0), max_diameter_m=1.0,
                       ground=GroundConfig(type="fbm", rms_slope_deg=5.0))
    w = build_world(generate_field(tc, 3))
    try:
        cfg = CameraConfig(noise=True, width_px=W, height_px=H, max_range_m=5.0)
        cam = DepthCamera.from_config(cfg, w, backend="embree")
        assert cam.rock_boxes is None
        occluded, cast = cam.caster._occluded, []
        cam.caster._occluded = lambda rays, s: (cast.append(len(rays)), occluded(rays, s))[1]
        T = pose(6.0, 6.0, 0.4 + float(w.field.ground.height_at(6.0, 6.0)), 0.0, 0.0, 0.7)
        frames = []
        for compiled in (False, True):
            cam.compiled = compiled
            frames.append(cam.render(T, generator(5, "rough")))
        assert cast[0] == cast[1] > 0
        assert frames[0].depth.tobytes() == frames[1].depth.tobytes()
    finally:
        w.close()
