"""One 640 x 480 depth frame on the default Surveyor VII field: Embree against rayTestBatch.

The default scenario's field (about 10,500 irregular rocks on 100 m x 100 m, 1.1 M triangles)
is built once; the default camera (noise on) looks from a rover base at the field centre,
resting 0.4 m above the ground (the URDF's rest height), at five headings. A frame is the whole
sensor pipeline: left-camera rays, the right camera's line-of-sight test, stereo noise and
quantization, and conversion to base-frame points.

Metrics: ``ms`` (median time of one frame with the Embree backend, the Open3D scene already
built), ``speedup_vs_bullet`` (median time of the same frames with the PyBullet
``rayTestBatch`` backend, in the same run, divided by ours), ``scene_build_s`` (building the
Open3D scene once: Embree builds its BVH at the first query), and ``points`` (median number of
points per frame).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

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
        t_ours, n_pts = _frame_times(ours, poses, generator(0, "bench", "embree"))
        t_ref, _ = _frame_times(ref, poses, generator(0, "bench", "bullet"))
        t_ours2, _ = _frame_times(ours, poses, generator(0, "bench", "embree"))
    ms = statistics.median(t_ours + t_ours2)
    return {"ms": 1e3 * ms, "speedup_vs_bullet": statistics.median(t_ref) / ms,
            "scene_build_s": build_s, "points": float(statistics.median(n_pts))}
