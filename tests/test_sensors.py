"""Depth camera: analytic geometry (plane, box, cylinder), backend agreement, occlusion, body.

Expectations are computed here from first principles (ray-plane, ray-slab, ray-cylinder and the
pinhole model written out again), never from the sensor's own earlier output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from roversim.config import CameraConfig, TerrainConfig
from roversim.geometry import pose, transform_points
from roversim.sensors import CameraModel, DepthCamera
from roversim.terrain.field import RockField, generate_field
from roversim.terrain.ground import Ground
from roversim.world import build_world
from roversim.world._pybullet import p


def make_field(rocks: list[tuple[float, float, float, float, float, str]], size: float = 30.0
               ) -> RockField:
    """Flat ground [0, size]^2 (+5 m margin) with rocks (x, y, yaw, diameter, height, shape)."""
    cols = list(zip(*rocks)) if rocks else [[]] * 6
    x, y, yaw, d, h = (np.asarray(c, float) for c in cols[:5])
    shape = np.asarray(cols[5], dtype=object)
    ground = Ground(extent=(-5.0, size + 5.0, -5.0, size + 5.0))
    from roversim.terrain.shapes import IRREGULAR_PARAMS

    # explicit (empty-safe) shape parameters: no irregular rocks are used here
    params = np.zeros((len(x), IRREGULAR_PARAMS))
    return RockField(x, y, np.zeros(len(x)), yaw, d, h, shape, ground, (size, size), None, 0,
                     mesh_params=params)


def camera_rays(cfg: CameraConfig, T_world_base: np.ndarray):
    """Independent pinhole model: left-camera centre, unit world rays, optical axis, f."""
    f = (cfg.width_px / 2) / math.tan(math.radians(cfg.hfov_deg) / 2)
    pch = math.radians(cfg.pitch_deg)
    fwd = np.array([math.cos(pch), 0.0, -math.sin(pch)])  # optical z in the base frame
    right = np.array([0.0, -1.0, 0.0])                     # optical x
    down = np.cross(fwd, right)                            # optical y
    R_bc = np.column_stack([right, down, fwd])
    c_base = np.array([cfg.mast_x_m, cfg.baseline_m / 2, cfg.mast_height_m])
    R = T_world_base[:3, :3] @ R_bc
    C = T_world_base[:3, :3] @ c_base + T_world_base[:3, 3]
    cols, rows = np.meshgrid(np.arange(cfg.width_px) + 0.5, np.arange(cfg.height_px) + 0.5)
    d_cam = np.stack([(cols - cfg.width_px / 2) / f, (rows - cfg.height_px / 2) / f,
                      np.ones_like(cols)], -1).reshape(-1, 3)
    d = d_cam @ R.T
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    return C, unit, R, f


def exact_cfg(**kw) -> CameraConfig:
    """Noise off, camera fixed to the body (the stabilized head has its own test)."""
    return CameraConfig(noise=False, stabilized=False, **kw)


@pytest.fixture(scope="module")
def flat_world():
    w = build_world(make_field([]))
    yield w
    w.close()


@pytest.mark.parametrize("backend", ["embree", "bullet"])
@pytest.mark.parametrize("height,pitch_deg,roll", [(1.5, 30.0, 0.0), (2.2, 50.0, 0.05), (1.0, 15.0, -0.1)])
def test_flat_plane_depth_is_the_ray_plane_distance(flat_world, backend, height, pitch_deg, roll):
    cfg = exact_cfg(mast_height_m=height, pitch_deg=pitch_deg, width_px=160, height_px=120)
    T = pose(15.0, 14.0, 0.25, roll, 0.03, 0.7)
    frame = DepthCamera.from_config(cfg, flat_world, backend=backend).render(T)
    C, unit, R, f = camera_rays(cfg, T)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(unit[:, 2] < 0, -C[2] / unit[:, 2], np.nan)  # ray-plane distance
    z = t * (unit @ R[:, 2])
    # range along the ray, every pixel the camera reports
    rng_m = frame.range_m().ravel()
    ok = np.isfinite(rng_m)
    assert ok.mean() > 0.5
    assert np.max(np.abs(rng_m[ok] - t[ok])) < 1e-3
    # the set of valid pixels is exactly those in range that the right camera also sees
    P = C + unit * t[:, None]
    p_r = (P - (C + R[:, 0] * cfg.baseline_m)) @ R
    u_right = f * p_r[:, 0] / p_r[:, 2] + cfg.width_px / 2
    expect = (z >= cfg.min_range_m) & (z <= cfg.max_range_m) & (u_right >= 0)
    assert np.mean(expect == ok) > 0.999
    # the exact depth of every hit within the cast, including out-of-window ones
    td = frame.true_depth.ravel()
    both = np.isfinite(td) & np.isfinite(z)
    assert np.max(np.abs(td[both] - z[both])) < 1e-3


def test_box_appears_at_its_analytic_depth():
    # prism4 with yaw pi/4 = axis-aligned box of half-side (D/2)/sqrt(2)
    D, H, bx, by = 1.6, 0.9, 18.0, 15.3
    field = make_field([(bx, by, math.pi / 4, D, H, "prism4")])
    cfg = exact_cfg()
    T = pose(15.0, 15.0, 0.3, 0.0, 0.0, 0.05)
    with build_world(field) as w:
        frame = DepthCamera.from_config(cfg, w).render(T)
    C, unit, R, _ = camera_rays(cfg, T)
    a = D / 2 / math.sqrt(2)
    lo = np.array([bx - a, by - a, 0.0])
    hi = np.array([bx + a, by + a, H])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - C) / unit
        t2 = (hi - C) / unit
    tn = np.nanmax(np.minimum(t1, t2), axis=1)
    tf = np.nanmin(np.maximum(t1, t2), axis=1)
    box_hit = (tn <= tf) & (tn > 0)
    t_ground = np.where(unit[:, 2] < 0, -C[2] / unit[:, 2], np.inf)
    t = np.where(box_hit, np.minimum(tn, t_ground), t_ground)
    z = t * (unit @ R[:, 2])
    td = frame.true_depth.ravel()
    on_box = box_hit & (tn < t_ground)
    assert on_box.mean() > 0.03  # the box fills a good part of the image
    both = np.isfinite(td) & np.isfinite(z) & (z < 12.0)
    err = np.abs(td[both] - z[both])
    # a ray grazing an edge may fall on either side of it in float32: a handful at most
    assert np.mean(err < 1e-3) > 0.9995
    assert np.mean(err[on_box[both]] < 1e-3) > 0.999


def test_cylinder_appears_at_its_analytic_depth():
    r, H, cx, cy = 0.6, 0.7, 18.5, 14.6
    field = make_field([(cx, cy, 0.3, 2 * r, H, "cylinder")])
    cfg = exact_cfg(pitch_deg=20.0)
    T = pose(15.0, 15.0, 0.3)
    with build_world(field) as w:
        frame = DepthCamera.from_config(cfg, w).render(T)
    C, unit, R, _ = camera_rays(cfg, T)
    # side wall: |(C + t u)_xy - c|^2 = r^2, 0 <= z <= H
    ox, oy = C[0] - cx, C[1] - cy
    A = unit[:, 0] ** 2 + unit[:, 1] ** 2
    B = 2 * (ox * unit[:, 0] + oy * unit[:, 1])
    disc = B ** 2 - 4 * A * (ox ** 2 + oy ** 2 - r * r)
    with np.errstate(invalid="ignore"):
        t_side = (-B - np.sqrt(disc)) / (2 * A)
    z_side = C[2] + t_side * unit[:, 2]
    side = (disc > 0) & (t_side > 0) & (z_side >= 0) & (z_side <= H)
    # top cap: z = H inside the circle
    t_top = (H - C[2]) / unit[:, 2]
    top_xy = C[:2] + t_top[:, None] * unit[:, :2]
    top = (t_top > 0) & (np.hypot(top_xy[:, 0] - cx, top_xy[:, 1] - cy) < r - 0.01)
    depth = frame.true_depth.ravel() / (unit @ R[:, 2])  # range along the ray
    assert top.sum() > 500 and side.sum() > 500
    assert np.max(np.abs(depth[top] - t_top[top])) < 1e-3
    # the mesh is the inscribed polygon (sagitta < 2 mm): hits lie at or just behind the circle
    n_out = np.stack([C[0] + t_side * unit[:, 0] - cx, C[1] + t_side * unit[:, 1] - cy], 1) / r
    cos_inc = np.abs(np.sum(n_out * unit[:, :2], axis=1))
    wall = side & ~top & (cos_inc > 0.5) & (z_side > 0.01) & (z_side < H - 0.01)
    assert wall.sum() > 500
    diff = depth[wall] - t_side[wall]
    assert diff.min() > -1e-3
    assert diff.max() < 2e-3 / 0.5 + 1e-3


@pytest.fixture(scope="module")
def surveyor_world():
    tc = TerrainConfig(site="surveyor_vii", area_m=(24.0, 24.0), shapes=["irregular", "prism3", "cylinder"])
    field = generate_field(tc, 5)
    assert len(field) > 300
    w = build_world(field)
    yield w
    w.close()


def test_backends_agree_on_a_surveyor7_field(surveyor_world):
    cfg = exact_cfg()
    for T in (pose(12.0, 12.0, 0.3, 0.0, 0.0, 0.4), pose(9.0, 14.0, 0.35, 0.02, -0.04, -2.0)):
        fe = DepthCamera.from_config(cfg, surveyor_world, backend="embree").render(T)
        fb = DepthCamera.from_config(cfg, surveyor_world, backend="bullet").render(T)
        he, hb = np.isfinite(fe.true_depth), np.isfinite(fb.true_depth)
        assert np.mean(he == hb) >= 0.995
        both = he & hb
        assert both.mean() > 0.5
        diff = np.abs(fe.true_depth - fb.true_depth)
        bad = both & (diff > 1e-3)
        # only silhouette pixels (a ray grazing a rock's edge) may see different surfaces
        own = np.pad(fe.owner, 1, mode="edge")
        nb = np.stack([own[1 + dr:own.shape[0] - 1 + dr, 1 + dc:own.shape[1] - 1 + dc]
                       for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
        silhouette = np.any(nb != fe.owner[None], axis=0)
        assert bad.sum() <= 1e-4 * both.sum()
        assert np.all(silhouette[bad])
        assert np.median(diff[both]) < 1e-5
        assert np.mean(fe.valid == fb.valid) >= 0.995
        rocks = fe.owner[both] >= 0
        assert rocks.mean() > 0.02  # the view holds rocks, not only ground


def test_rover_body_never_occludes(flat_world):
    """A body in front of the camera (the rover's own deck or mast) is ignored by both backends."""
    cfg = exact_cfg(width_px=160, height_px=120)
    T = pose(10.0, 10.0, 0.3)
    before = DepthCamera.from_config(cfg, flat_world, backend="bullet").render(T).true_depth
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.4, 0.6, 0.05],
                                 physicsClientId=flat_world.client)
    body = p.createMultiBody(0.0, box, basePosition=[11.4, 10.0, 1.2], physicsClientId=flat_world.client)
    try:
        blocked = DepthCamera.from_config(cfg, flat_world, backend="bullet").render(T).true_depth
        assert np.mean(np.abs(np.nan_to_num(blocked - before)) > 0.01) > 0.05  # it is in view
        ignored = DepthCamera.from_config(cfg, flat_world, backend="bullet",
                                          ignore_bodies=[body]).render(T).true_depth
        assert np.nanmax(np.abs(ignored - before)) < 1e-6
        embree = DepthCamera.from_config(cfg, flat_world, backend="embree").render(T).true_depth
        assert np.nanmax(np.abs(embree - before)) < 1e-3
    finally:
        p.removeBody(body, physicsClientId=flat_world.client)


def test_points_seen_by_one_camera_only_have_no_depth():
    """A tall post hides a strip of ground from the right camera but not from the left."""
    px, py, a, H = 17.0, 15.1, 0.15, 3.0
    field = make_field([(px, py, math.pi / 4, 2 * a * math.sqrt(2), H, "prism4")])
    cfg = exact_cfg()
    T = pose(15.0, 15.0, 0.3)
    with build_world(field) as w:
        frame = DepthCamera.from_config(cfg, w).render(T)
    C, unit, R, f = camera_rays(cfg, T)
    Cr = C + R[:, 0] * cfg.baseline_m
    t = frame.true_depth.ravel() / (unit @ R[:, 2])
    P = C + unit * t[:, None]
    seg = P - Cr
    lo, hi = np.array([px - a, py - a, 0.0]), np.array([px + a, py + a, H])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - Cr) / seg, (hi - Cr) / seg
    tn = np.nanmax(np.minimum(t1, t2), axis=1)
    tf = np.nanmin(np.maximum(t1, t2), axis=1)
    hidden = (tn <= tf) & (tn > 0) & (tn < 1 - 1e-3)  # segment enters the post before P
    p_r = seg @ R
    outside = f * p_r[:, 0] / p_r[:, 2] + cfg.width_px / 2 < 0
    zt = frame.true_depth.ravel()
    in_range = np.isfinite(zt) & (zt >= cfg.min_range_m) & (zt <= cfg.max_range_m)
    one_cam = in_range & (hidden | outside)
    assert (in_range & hidden & ~outside).sum() > 1000  # a real occlusion shadow
    depth = frame.depth.ravel()
    assert np.mean(np.isnan(depth[one_cam])) > 0.999
    assert np.mean(np.isfinite(depth[in_range & ~one_cam])) > 0.999
    assert np.mean(frame.left_only.ravel() == one_cam) > 0.999


def test_camera_model_matches_the_pinhole_convention():
    cfg = CameraConfig(mast_x_m=0.0, mast_height_m=1.5)
    m = CameraModel.from_config(cfg)
    assert m.f_px == pytest.approx(320 / math.tan(math.radians(22.5)))
    assert math.degrees(m.hfov_rad) == pytest.approx(45.0)
    # left camera B/2 to the left (+y) of the mast head, optical z pitched down by pitch_deg
    assert m.T_base_cam[:3, 3] == pytest.approx([0.0, 0.1, 1.5])
    assert m.T_base_right[:3, 3] == pytest.approx([0.0, -0.1, 1.5])
    z_axis = m.T_base_cam[:3, 2]
    assert z_axis == pytest.approx([math.cos(math.radians(30)), 0.0, -math.sin(math.radians(30))])
    # a point straight ahead on the optical axis projects to the principal point
    P = transform_points(np.linalg.inv(m.T_base_cam), (m.T_base_cam[:3, 3] + 3 * z_axis)[None])
    u, v, z = m.project(P)
    assert (u[0], v[0], z[0]) == pytest.approx((320.0, 240.0, 3.0))


def test_unknown_backend_is_a_config_error(flat_world):
    from roversim.errors import ConfigError

    with pytest.raises(ConfigError):
        DepthCamera.from_config(CameraConfig(), flat_world, backend="optix")


@pytest.mark.parametrize("roll,pitch,yaw", [(0.0, 0.0, 0.3), (0.08, -0.06, 1.2), (-0.05, 0.1, -2.5)])
def test_stabilized_head_looks_pitch_below_the_horizon_along_the_heading(flat_world, roll, pitch, yaw):
    cfg = CameraConfig(noise=False, width_px=160, height_px=120, pitch_deg=30.0)
    T = pose(15.0, 14.0, 0.4, roll, pitch, yaw)
    frame = DepthCamera.from_config(cfg, flat_world).render(T)
    T_wc = frame.T_world_cam
    e = math.radians(30.0)
    assert T_wc[:3, 2] == pytest.approx([math.cos(e) * math.cos(yaw), math.cos(e) * math.sin(yaw),
                                         -math.sin(e)], abs=1e-9)
    # the mast head stays where the body carries it: B/2 right of the left camera
    head = T[:3, :3] @ np.array([cfg.mast_x_m, 0.0, cfg.mast_height_m]) + T[:3, 3]
    assert T_wc[:3, 3] + T_wc[:3, 0] * cfg.baseline_m / 2 == pytest.approx(head, abs=1e-9)
    # and the depth is still the analytic ray-plane distance for that camera pose
    d_cam = frame.model.pixel_dirs()
    d = d_cam @ T_wc[:3, :3].T
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(d[:, 2] < 0, -T_wc[2, 3] / d[:, 2], np.nan)
    ok = frame.valid.ravel()
    assert ok.mean() > 0.5
    assert np.max(np.abs(frame.depth.ravel()[ok] - z[ok])) < 1e-3
    # the points in the base frame land on the ground (z = 0) when moved by the true pose
    P = transform_points(T, frame.points_base())
    assert np.max(np.abs(P[:, 2])) < 1e-3
    # pointing uses the believed attitude: a level belief gives the body-fixed mount
    level = DepthCamera.from_config(cfg, flat_world).render(T, None, pose(15.0, 14.0, 0.4, 0, 0, yaw))
    assert np.allclose(level.T_base_cam, frame.model.T_base_cam)


@pytest.mark.parametrize("noise,background", [(True, False), (True, True), (False, False),
                                              (False, True)])
def test_compiled_frame_equals_the_numpy_frame(surveyor_world, noise, background, monkeypatch):
    """The compiled per-pixel passes against the NumPy formulation of the same frame (a second
    backend of the same operations): depth, true depth, left-only mask and faces bit for bit,
    and the same draws from the generator, on poses with rocks in view, a tilted base and a
    range window that cuts (points beyond it and nearer than its start); the passes split with
    the helper thread and the noise drawn there (as large frames do it) or all in line; the
    compiled frames cast only the lines of sight not proven clear, the NumPy ones all."""
    import roversim.sensors.depth as depth_module
    import roversim.threads as threads_module
    from roversim.rng import generator

    monkeypatch.setattr(depth_module, "two_threads", lambda pixels, nthreads=None:
                        background and threads_module.usable_cores(nthreads) > 1)
    started = []
    monkeypatch.setattr(depth_module, "beside",
                        lambda *a, inner=depth_module.beside: (started.append(a[0]), inner(*a))[1])

    cfg = CameraConfig(noise=noise, width_px=160, height_px=120, min_range_m=0.9,
                       max_range_m=4.0)
    cam = DepthCamera.from_config(cfg, surveyor_world, backend="embree")
    passes, blocked, cast = [0], [0], {False: 0, True: 0}
    compiled_frame, occluded = cam._frame_in_buffers, cam.caster._occluded

    def counted(*args):
        passes[0] += 1
        return compiled_frame(*args)

    def counted_blocks(*args):
        out = occluded(*args)
        blocked[0] += int(out.sum())
        cast[cam.compiled] += len(out)
        return out

    monkeypatch.setattr(cam, "_frame_in_buffers", counted)
    monkeypatch.setattr(cam.caster, "_occluded", counted_blocks)   # the world's caster
    for T in (pose(12.0, 12.0, 0.3, 0.0, 0.0, 0.4), pose(9.0, 14.0, 0.35, 0.05, -0.08, -2.0)):
        frames = []
        for compiled in (False, True):
            cam.compiled = compiled
            rng = generator(3, "frame")
            frames.append((cam.render(T, rng), rng.standard_normal()))
        (a, after_a), (b, after_b) = frames
        for name in ("depth", "true_depth", "left_only", "face"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
        assert after_a == after_b               # the same number of deviates drawn
        assert a.left_only.any() and np.isfinite(a.depth).mean() > 0.2
        near_far = np.isfinite(a.true_depth) & ~np.isfinite(a.depth) & ~a.left_only
        assert near_far.any()                   # the window cut some pixels
    assert passes[0] == 2                       # the compiled passes made the second frames
    if background and threads_module.usable_cores(cam.caster.nthreads) > 1:
        assert len(started) == 2 * 3 if noise else 2 * 2   # ... half on the helper thread
    elif not background:
        assert not started
    assert blocked[0] > 0                       # rocks hid some points from the right camera
    assert 0 < cast[True] < 0.5 * cast[False]   # most lines of sight proven clear uncast


def test_compiled_frame_passes_on_edge_values():
    """The compiled passes on made-up pixels at the edges of their tests, against the same
    operations in NumPy written out here: depths exactly at the window's float32 bounds (NumPy
    compares a float32 array with a Python float in float32, so float32(0.9) < 0.9 is inside),
    seen and not, NaN, deviates that push the disparity to zero or below, blocked lines of
    sight anywhere in the list, noise on and off."""
    from roversim.sensors.frame_compiled import measure, sight_lines
    from roversim.sensors.stereo import StereoNoise, in_window, measure_depth

    lo, hi, fb = 0.9, 4.0, 500.0 * 0.12
    rng = np.random.default_rng(4)
    W, H = 8, 8
    n = W * H
    z = rng.uniform(0.5, 5.0, n).astype(np.float32)
    edges = [np.float32(lo), np.float32(hi), np.nan, np.nextafter(np.float32(hi), np.float32(9))]
    z[:4] = edges          # not seen by the right camera (u = 0)
    z[4:6] = edges[:2]     # seen
    col, row = rng.normal(size=W).astype(np.float32), rng.normal(size=H).astype(np.float32)
    R = rng.normal(size=(3, 3)).astype(np.float32)
    u_col = rng.uniform(0.0, 640.0, W).astype(np.float32)
    u_col[:4], u_col[4:6] = 0.0, 640.0
    offset = np.array([0.12, 0.0, 0.01], np.float32)
    origin = np.array([3.5, -1.25, 0.75], np.float32)
    seen, rays = np.empty(n, np.uint8), np.empty((n, 6), np.float32)
    nothing = (np.zeros((1, 1), np.float32), W + H, np.inf, 1.0)   # no line of sight proven clear
    k, hits, k_split, h_split = sight_lines(z, col, row, R, u_col, np.float32(fb), offset, origin,
                                            seen, rays, 27, *nothing)
    dirs = col[np.arange(n) % W, None] * R[:, 0]       # the pixels' rays as grid_rays builds them
    dirs += row[np.arange(n) // W, None] * R[:, 1]
    dirs += R[:, 2]
    u = u_col[np.arange(n) % W]
    want_seen = u * z >= np.float32(fb)
    want_idx = np.flatnonzero(want_seen)
    want_los = dirs[want_idx] * z[want_idx, None] - offset
    assert np.array_equal(seen, want_seen.astype(np.uint8)) and k == len(want_idx)
    assert rays[:k, 3:].tobytes() == want_los.tobytes() and hits == int(np.isfinite(z).sum())
    assert (rays[:k, :3] == origin).all()
    assert k_split == want_seen[:27].sum() and h_split == np.isfinite(z[:27]).sum()
    assert sight_lines(z, col, row, R, u_col, np.float32(fb), offset, origin, seen, rays, n,
                       *nothing) == (k, hits, k, hits)
    blocked = np.zeros(k, bool)
    blocked[[2, 3, k - 1]] = True
    hit = np.isfinite(z)
    for noise in (StereoNoise(1.5, 0.5), None):
        deviates = rng.normal(0.0, 1.0, hits)
        deviates[7] = -1e3                   # disparities below zero and rounded to zero: NaN
        p8 = np.flatnonzero(hit)[8]
        deviates[8] = -(fb / float(z[p8])) / 1.5
        z_meas, left_only = np.empty(n), np.empty(n, bool)
        args = (z, seen, blocked, deviates, noise is not None, fb, noise.sigma_px if noise else 0.0,
                noise.step_px if noise else 0.0, np.float32(lo), np.float32(hi), lo, hi)
        measure(*args, z_meas, left_only, 0, n, 0, 0)
        # the same in two ranges, each started where sight_lines counted
        parts, part_only = np.full(n, -1.0), np.zeros(n, bool)
        measure(*args, parts, part_only, 27, n, k_split, h_split)
        measure(*args, parts, part_only, 0, 27, 0, 0)
        assert parts.tobytes() == z_meas.tobytes() and np.array_equal(part_only, left_only)
        vis = want_seen.copy()
        vis[want_idx[blocked]] = False
        want = np.full(n, np.nan)
        gen = type("Draws", (), {"standard_normal": lambda self, shape, d=deviates: d.copy()})()
        want[hit] = measure_depth(z[hit], fb, 1.0, noise, gen)
        want[~(vis & in_window(want, lo, hi))] = np.nan
        assert z_meas.tobytes() == want.tobytes()
        assert np.array_equal(left_only, hit & ~vis & in_window(z, lo, hi))
        assert left_only[0] and left_only[1] and not left_only[3]
        if noise is None:
            assert np.isnan(z_meas[4]) and z_meas[5] == np.float32(hi)  # float64 window
