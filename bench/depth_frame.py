"""One 640 x 480 depth frame on the default Surveyor VII field: Embree against rayTestBatch.

The default scenario's field (about 10,500 irregular rocks on 100 m x 100 m, 1.1 M triangles)
is built once; the default camera (noise on) looks from a rover base at the field centre,
resting 0.4 m above the ground (the URDF's rest height), at five headings. A frame is the whole
sensor pipeline: left-camera rays, the right camera's line-of-sight test, stereo noise and
quantization, and conversion to base-frame points.

Metrics: ``ms`` (median time of one frame with the Embree backend, the Open3D scene already
built; 20 frames), ``raw_cast_ms`` (median time of one bare Open3D ``cast_rays`` of the same
frames' 307,200 left-camera rays, already built as one tensor; each cast just before its frame,
so that both see the machine at the same speed, which drifts by tens of per cent within
seconds on a shared virtual machine), ``ratio_vs_raw_cast`` = ``ms / raw_cast_ms``
(target: 2.2 or less), ``ms_numpy`` (the same frames with the per-pixel passes in NumPy,
``DepthCamera(compiled=False)``: the same frames bit for bit), ``speedup_vs_bullet`` (median
time of the same frames with the PyBullet ``rayTestBatch`` backend, in the same run, divided by
ours just before and after), ``occlusion_ms`` (the frames' own line-of-sight tests alone, the
Embree calls on rays already built, as timed inside the frames: only the lines of sight the
rocks' boxes cannot prove clear, ``roversim.sensors.clear_sight``), ``noise_draw_ms`` (drawing the
stereo noise's standard normal deviates for a frame's hits, which the noise model cannot do
without), ``floor_ratio`` = ``(raw_cast_ms + occlusion_ms + noise_draw_ms) / raw_cast_ms``
(what the frame cannot go below, in casts, the same run), ``scene_build_s`` (building the
Open3D scene once: Embree builds its BVH at the first query), and ``points`` (median number of
points per frame).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from roversim._open3d import o3d
from roversim.config import load_scenario
from roversim.geometry import pose
from roversim.rng import generator
from roversim.sensors import DepthCamera
from roversim.sensors.embree import EmbreeCaster
from roversim.sim import build_field, build_world_for

BASE_HEIGHT_M = 0.4
HEADINGS = (0.0, 1.3, 2.6, 3.9, 5.2)


def _frame_times(cam: DepthCamera, poses: list[np.ndarray], rng: np.random.Generator
                 ) -> tuple[list[float], list[int]]:
    times, counts = [], []
    for T in poses:
        t0 = time.perf_counter()
        pts = cam.render(T, rng).points_base()
        times.append(time.perf_counter() - t0)
        counts.append(len(pts))
    return times, counts


def _raw_cast(cam: DepthCamera, T: np.ndarray) -> float:
    """Time of one bare ``cast_rays`` of the frame's left rays at pose ``T`` (the rays built
    beforehand and cast once to warm up, both untimed)."""
    m, caster = cam.model, cam.caster
    T_wc = T @ m.mount(T[:3, :3])
    rays = np.empty((m.width * m.height, 6), np.float32)
    rays[:, :3] = T_wc[:3, 3] - caster.offset
    rays[:, 3:] = m.dirs_in32(T_wc[:3, :3])
    t = o3d.core.Tensor(rays)
    caster.scene.cast_rays(t, nthreads=caster.nthreads)  # warm
    t0 = time.perf_counter()
    caster.scene.cast_rays(t, nthreads=caster.nthreads)
    return time.perf_counter() - t0


def _side_by_side(cam: DepthCamera, poses: list[np.ndarray], rng: np.random.Generator,
                  rounds: int) -> tuple[list[float], list[float], list[int]]:
    """Frames and raw casts of the same rays alternating, pose by pose (so that the machine's
    speed, which drifts by tens of per cent over seconds here, is the same for both): their
    times and the frames' point counts."""
    frames, raw, counts = [], [], []
    for _ in range(rounds):
        for T in poses:
            raw.append(_raw_cast(cam, T))
            t, n = _frame_times(cam, [T], rng)
            frames += t
            counts += n
    return frames, raw, counts


def _noise_draw_s(n: int) -> float:
    """Median time of drawing ``n`` standard normal deviates (five draws)."""
    rng, times = generator(0, "bench", "noise"), []
    for _ in range(5):
        t0 = time.perf_counter()
        rng.standard_normal(n)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


class _TimedOcclusion:
    """Wraps a caster's line-of-sight test (its Embree call, the rays already built) to time
    it inside the frames."""

    def __init__(self, caster: EmbreeCaster) -> None:
        self.caster, self.times = caster, []
        self._inner = caster._occluded

    def __call__(self, *args: object, **kwargs: object) -> np.ndarray:
        t0 = time.perf_counter()
        out = self._inner(*args, **kwargs)
        self.times.append(time.perf_counter() - t0)
        return out


def run() -> dict[str, float]:
    scen = load_scenario(None)
    field, meshes = build_field(scen)
    cx, cy = 0.5 * scen.terrain.area_m[0], 0.5 * scen.terrain.area_m[1]
    poses = [pose(cx, cy, float(field.ground.height_at(cx, cy)) + BASE_HEIGHT_M, 0.0, 0.0, h)
             for h in HEADINGS]
    with build_world_for(field, scen.world, meshes=meshes) as w:
        V, F, owner = w.scene
        t0 = time.perf_counter()
        caster = EmbreeCaster(V, F)
        caster.cast(np.array([50.0, 50.0, 5.0]), np.array([[0.0, 0.0, -1.0]], np.float32), 10.0)
        build_s = time.perf_counter() - t0
        ours = DepthCamera.from_config(scen.camera, w, backend="embree")
        ours.caster, ours.face_owner = caster, owner
        ref = DepthCamera.from_config(scen.camera, w, backend="bullet")
        ours.render(poses[0], generator(0, "bench", "warm"))  # warm-up (thread pool, caches)
        t_ours, t_raw, n_pts = _side_by_side(ours, poses, generator(0, "bench", "embree"), 4)
        t_ref, _ = _frame_times(ref, poses, generator(0, "bench", "bullet"))
        t_ours2, _ = _frame_times(ours, poses, generator(0, "bench", "embree"))
        ours.compiled = False
        t_numpy = _frame_times(ours, poses, generator(0, "bench", "embree"))[0] + \
            _frame_times(ours, poses, generator(0, "bench", "embree"))[0]
        ours.compiled = True
        occl = _TimedOcclusion(caster)
        caster._occluded = occl
        _frame_times(ours, poses, generator(0, "bench", "embree"))
        del caster._occluded
    ms, raw = statistics.median(t_ours), statistics.median(t_raw)
    occlusion, noise = statistics.median(occl.times), _noise_draw_s(int(statistics.median(n_pts)))
    # PyBullet's frames beside the frames taken just before and after them
    near = statistics.median(t_ours[-len(poses):] + t_ours2)
    return {"ms": 1e3 * ms, "ms_numpy": 1e3 * statistics.median(t_numpy),
            "speedup_vs_bullet": statistics.median(t_ref) / near,
            "raw_cast_ms": 1e3 * raw, "ratio_vs_raw_cast": ms / raw,
            "occlusion_ms": 1e3 * occlusion, "noise_draw_ms": 1e3 * noise,
            "floor_ratio": (raw + occlusion + noise) / raw,
            "scene_build_s": build_s, "points": float(statistics.median(n_pts))}
