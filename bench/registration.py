"""Register two default local maps (Surveyor VII field, default mast camera, 70 % overlap,
odometry error within 10 deg and 0.5 m), against one Open3D point-to-point run on the same pair;
then the same on rough ground (fBm 8 deg RMS, the rover tilted by the ground under its wheels).

Metrics (medians over 3 pairs x 3 repeats, all single-threaded where we control it):

- ``ms``: one call of ``register()`` with the pipeline defaults (per-voxel thinning, grid-search
  initialiser, overlap-estimation ICP point-to-point on the raw maps' rock points, pairs weighted
  by the camera's error model ``PointSigma``, the source's rocks cut at the target camera's
  view), raw local maps and the target's view in, as the pipeline calls it;
- ``ms_study``: the study's own method (``preset("study")``: overlap estimation around
  point-to-point ICP) on the same pairs;
- ``ms_open3d_icp``: one Open3D ``registration_icp`` point-to-point run on the same thinned
  clouds from the same initial pose, to the same tolerance (relative fitness and RMSE 1e-6,
  at most ``stopping.max_iterations`` (20) iterations, correspondence distance 1.0 m);
- ``ratio_vs_open3d_icp`` = ``ms / ms_open3d_icp`` (acceptance: 3 or less);
- ``points``: median points per thinned map;
- ``ms_thin``, ``ms_init``, ``ms_normals``, ``ms_refine``: where ``ms`` goes (thinning, grid
  search, k-d tree and normals, overlap-estimation refinement);
- ``ms_rough``, ``ms_open3d_icp_rough``, ``ratio_rough_vs_open3d_icp``: the same comparison on
  the rough-ground pairs (acceptance: 3 or less);
- ``ms_study_numpy``: the same study's method in its NumPy loop (``overlap_icp(...,
  backend="numpy")``, the reference the compiled loop is tested against), side by side;
  ``study_speedup_vs_numpy`` = ``ms_study_numpy / ms_study``;
- ``study_tree_passes``: k-d tree passes (``NNTree.nearest`` calls, each over one map's points)
  the NumPy loop makes on a default pair, and ``ms_study_floor``: those passes times one pass of
  the source through the target's small_gicp tree - what any loop that searches every point on
  every iteration must spend (the compiled loop searches only the points whose remembered
  candidates no longer prove their nearest neighbour).
"""

from __future__ import annotations

import functools
import statistics
import time
from unittest import mock

import numpy as np

from roversim.config import GroundConfig, Scenario
from roversim.experiments.pairs import make_pair
from roversim.mapping.registration import api, correspondences, preset, register
from roversim.mapping.registration.correspondences import as_points, voxel_sample
from roversim.mapping.registration.open3d_icp import open3d_point_to_point_once
from roversim.mapping.registration.overlap_icp import overlap_icp
from roversim.rng import generator
from roversim.sensors import PointSigma
from roversim.terrain.field import generate_field

PAIRS, REPEATS = 3, 3


def _rough(scen: Scenario) -> tuple[float, float]:
    """Median ms of ours and of one Open3D point-to-point ICP on rough-ground pairs."""
    terrain = scen.terrain.model_copy(update={
        "area_m": (30.0, 30.0), "ground": GroundConfig(type="fbm", rms_slope_deg=8.0)})
    field = generate_field(terrain, 8)
    cfg, sigma = scen.registration, PointSigma.from_config(scen.camera)
    ours, o3d_ms = [], []
    for k in range(PAIRS):
        pair = make_pair(field, scen.camera, generator(8, "bench_registration_rough", k),
                         attitude="terrain", margin_m=8.0)
        src, tgt = pair.source_points, pair.target_points
        rng = np.random.Generator(np.random.PCG64(0))
        s_thin = voxel_sample(as_points(src, 3), cfg.voxel_m, rng)
        t_thin = voxel_sample(as_points(tgt, 3), cfg.voxel_m, rng)
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            register(src, tgt, pair.T_init, cfg, sigma=sigma, target_view=pair.target.view)
            ours.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            open3d_point_to_point_once(s_thin, t_thin, pair.T_init, 1.0,
                                       cfg.stopping.max_iterations)
            o3d_ms.append(time.perf_counter() - t0)
    return 1000 * statistics.median(ours), 1000 * statistics.median(o3d_ms)


def _study_floor(src: np.ndarray, tgt: np.ndarray, T_init: np.ndarray, s_thin: np.ndarray,
                 t_thin: np.ndarray) -> tuple[int, float]:
    """(k-d tree passes of the study's method, their time at one pass's cost in ms): one pass
    is the thinned source (as ``register`` thins it) through the thinned target's tree."""
    cfg, calls = preset("study"), {"points": 0, "n": 0}
    inner = correspondences.NNTree.nearest

    def counting(self, points, max_distance=np.inf):
        calls["n"] += 1
        calls["points"] += len(points)
        return inner(self, points, max_distance)
    with mock.patch.object(correspondences.NNTree, "nearest", counting), _numpy_loop():
        register(src, tgt, T_init, cfg)
    s = s_thin
    tree = correspondences.build_tree(t_thin)
    one = []
    for _ in range(10):
        t0 = time.perf_counter()
        tree.nearest(s)
        one.append(time.perf_counter() - t0)
    return calls["n"], 1000 * statistics.median(one) * calls["points"] / len(s)


def _numpy_loop() -> mock._patch:
    """Within it, ``register()`` runs overlap estimation in its NumPy loop."""
    return mock.patch.object(api, "overlap_icp", functools.partial(overlap_icp, backend="numpy"))


def run() -> dict[str, float]:
    scen = Scenario()
    field = generate_field(scen.terrain, 7)
    cfg = scen.registration
    sigma = PointSigma.from_config(scen.camera)
    ours, study, study_np, o3d_ms, npts, floors = [], [], [], [], [], []
    stages: dict[str, list[float]] = {"thin": [], "init": [], "normals": [], "refine": []}
    for k in range(PAIRS):
        pair = make_pair(field, scen.camera, generator(7, "bench_registration", k))
        src, tgt = pair.source.points, pair.target.points
        rng = np.random.Generator(np.random.PCG64(0))
        s_thin = voxel_sample(as_points(src, 3), cfg.voxel_m, rng)
        t_thin = voxel_sample(as_points(tgt, 3), cfg.voxel_m, rng)
        npts.append(len(s_thin))
        floors.append(_study_floor(src, tgt, pair.T_init, s_thin, t_thin))
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            r = register(src, tgt, pair.T_init, cfg, sigma=sigma, target_view=pair.target.view)
            ours.append(time.perf_counter() - t0)
            for k in stages:
                stages[k].append(getattr(r.timings, f"{k}_s"))
            t0 = time.perf_counter()
            register(src, tgt, pair.T_init, preset("study"))
            study.append(time.perf_counter() - t0)
            with _numpy_loop():
                t0 = time.perf_counter()
                register(src, tgt, pair.T_init, preset("study"))
                study_np.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            open3d_point_to_point_once(s_thin, t_thin, pair.T_init, 1.0,
                                       cfg.stopping.max_iterations)
            o3d_ms.append(time.perf_counter() - t0)
    ms = 1000 * statistics.median(ours)
    ms_o3d = 1000 * statistics.median(o3d_ms)
    ms_r, ms_o3d_r = _rough(scen)
    ms_study, ms_study_np = (1000 * statistics.median(v) for v in (study, study_np))
    return {"ms": ms, "ms_study": ms_study, "ms_study_numpy": ms_study_np,
            "study_speedup_vs_numpy": ms_study_np / ms_study, "ms_open3d_icp": ms_o3d,
            "ratio_vs_open3d_icp": ms / ms_o3d, "points": float(statistics.median(npts)),
            **{f"ms_{k}": 1000 * statistics.median(v) for k, v in stages.items()},
            "ms_rough": ms_r, "ms_open3d_icp_rough": ms_o3d_r,
            "ratio_rough_vs_open3d_icp": ms_r / ms_o3d_r,
            "study_tree_passes": float(statistics.median(f[0] for f in floors)),
            "ms_study_floor": statistics.median(f[1] for f in floors)}
