"""One entry point for every registration method: :func:`register`.

Frames: ``source`` and ``target`` are point arrays, each in its own frame (for local maps: the
base frame at capture, levelled); ``init`` is the initial guess of ``T_target_source`` (for
local maps: odometry's relative pose). The result's ``transform`` maps source points into the
target frame. Preprocessing thins both maps to one random point per ``voxel_m`` voxel (seeded:
the same inputs give the same numbers), builds one k-d tree per map and the target normals once.

Every method reports the same fields (:class:`RegistrationResult`). ``overlap_ratio`` is the
method's own estimate where it has one (overlap_icp: the kept fraction; trimmed_icp: ``xi``),
otherwise the fraction of source points with a target point within ``overlap_radius_m`` at the
final pose; ``overlap_cells`` is the same estimate counted in 10 cm cells, the unit of the true
overlap of ``roversim.mapping.stations``. ``rmse_m`` is the RMS nearest-neighbour distance of
the overlapping source points at the final pose. ``converged`` is the method's own stopping test
(it says the optimiser settled, not that the answer is right).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from pydantic import ValidationError

from roversim.config import RegistrationConfig
from roversim.errors import ConfigError
from roversim.mapping.ground_filter import above_ground
from roversim.mapping.registration.correspondences import (as_points, build_tree,
                                                           estimate_normals, nearest,
                                                           voxel_sample)
from roversim.mapping.registration.gicp import gicp_schedule, project_dof
from roversim.mapping.registration.global_init import fpfh_fgr, grid_search
from roversim.mapping.registration.icp import iterate
from roversim.mapping.registration.open3d_icp import open3d_icp
from roversim.mapping.registration.overlap_icp import overlap_icp
from roversim.mapping.registration.trimmed_icp import trimmed_icp

METHODS = ("icp", "overlap_icp", "trimmed_icp", "open3d_icp", "gicp")


@dataclass
class RegistrationResult:
    """What every method returns (see the module docstring)."""

    transform: np.ndarray  # 4x4 T_target_source
    overlap_ratio: float
    overlap_cells: float
    iterations: int
    rmse_m: float
    converged: bool
    method: str
    initializer: str
    T_initial: np.ndarray  # the pose after the global initialiser (== init without one)
    time_s: float
    info: dict[str, Any] = field(default_factory=dict)


def study_preset(**overrides: Any) -> RegistrationConfig:
    """The study's own method exactly as described: overlap estimation around point-to-point
    Besl-McKay ICP, full maps registered first, no initialiser, no robust kernel."""
    base = dict(method="overlap_icp", inner="point_to_point", initializer="none", kernel="none",
                register_full_first=True, overlap_thresholds_m=[1.0, 0.5, 0.25, 0.1],
                refine_on="all", init_candidates=1, weighting="none")
    base.update(overrides)
    return RegistrationConfig(**base)


def resolve_config(cfg: RegistrationConfig | None, overrides: dict[str, Any]) -> RegistrationConfig:
    """``cfg`` (default: the pipeline default) with keyword overrides, validated."""
    data = (cfg or RegistrationConfig()).model_dump()
    data.update(overrides)
    try:
        return RegistrationConfig.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        key = "registration." + ".".join(str(p) for p in err.get("loc", ()))
        raise ConfigError(err.get("msg", "invalid value").removeprefix("Value error, "),
                          key=key, value=err.get("input")) from None


def _cells(points: np.ndarray, res: float = 0.1) -> np.ndarray:
    ij = np.floor(points[:, :2] / res).astype(np.int64)
    return np.unique((ij[:, 0] << 32) + (ij[:, 1] & 0xFFFFFFFF))


def register(source: np.ndarray, target: np.ndarray, init: np.ndarray | None = None,
             cfg: RegistrationConfig | None = None, *, seed: int = 0,
             sigma: Callable[[np.ndarray], np.ndarray] | None = None,
             **overrides: Any) -> RegistrationResult:
    """Register ``source`` onto ``target`` starting from ``init`` (default identity).

    ``cfg`` is a :class:`roversim.config.RegistrationConfig` (default: the pipeline default);
    keyword ``overrides`` change single fields, e.g. ``method="icp"``. ``seed`` drives the
    random per-voxel thinning. ``sigma`` is the maps' error model, points of a map in its own
    frame -> per-point standard deviations (m), e.g. ``roversim.sensors.PointSigma`` of the
    camera; with ``weighting: stereo`` the icp / overlap_icp steps weight each pair by it
    (3D only). Bad option values raise ConfigError.
    """
    c = resolve_config(cfg, overrides)
    t_start = time.perf_counter()
    dims = 2 if c.dof == "2d" else 3
    rng = np.random.Generator(np.random.PCG64(seed))
    raw_src, raw_tgt = as_points(source, dims), as_points(target, dims)
    src = voxel_sample(raw_src, c.voxel_m, rng)
    tgt = voxel_sample(raw_tgt, c.voxel_m, rng)
    if len(src) < 10 or len(tgt) < 10:
        raise ValueError(f"too few points to register (source {len(src)}, target {len(tgt)})")
    T0 = project_dof(np.eye(4) if init is None else np.asarray(init, float), c.dof)
    info: dict[str, Any] = {"points_source": len(src), "points_target": len(tgt),
                            "time_thin_s": time.perf_counter() - t_start}

    T_init, starts = T0, [T0]
    if c.initializer == "grid":
        g = grid_search(src, tgt, T0, resolution=c.grid_resolution_m,
                        yaw_range_deg=c.grid_yaw_range_deg, yaw_step_deg=c.grid_yaw_step_deg,
                        max_offset_m=c.grid_max_offset_m, min_overlap=c.grid_min_overlap,
                        coarse_resolution=c.grid_coarse_resolution_m,
                        coarse_step_deg=c.grid_coarse_step_deg, dof=c.dof,
                        candidates=c.init_candidates, levels=c.grid_levels)
        T_init, starts = g.T, [g.T, *g.alternatives]
        info["init_score"] = g.score
    elif c.initializer == "fpfh_fgr":
        g = fpfh_fgr(src, tgt, T0, dof=c.dof)
        T_init, starts = g.T, [g.T]
        info["init_score"] = g.score
    info["time_init_s"] = time.perf_counter() - t_start

    t_mark = time.perf_counter()
    tree = build_tree(tgt)
    src_r, tgt_r, tree_r = src, tgt, tree
    info["refine_set"] = "all"
    if c.refine_on == "obstacles" and dims == 3:
        # rocks from the raw maps, the ground from the thinned ones
        kw = dict(cell_m=c.ground_cell_m, quantile=c.ground_quantile)
        h = c.obstacle_min_height_m
        s_o = voxel_sample(above_ground(raw_src, h, reference=src, **kw), c.obstacle_voxel_m, rng)
        t_o = voxel_sample(above_ground(raw_tgt, h, reference=tgt, **kw), c.obstacle_voxel_m, rng)
        if min(len(s_o), len(t_o)) >= MIN_OBSTACLE_POINTS:
            src_r, tgt_r, tree_r = s_o, t_o, build_tree(t_o)
            info["refine_set"] = "obstacles"
    info["refine_points"] = (len(src_r), len(tgt_r))
    sigmas = None
    if sigma is not None and c.weighting == "stereo" and dims == 3:
        sigmas = (np.asarray(sigma(src_r), float), np.asarray(sigma(tgt_r), float),
                  c.weight_floor_m)
    refined = [_refine(src_r, tgt_r, tree_r, T_s, c, dims, sigmas) for T_s in starts]
    k = 0
    if len(refined) > 1:  # tell the candidates apart by their inliers after refinement
        inliers = [int(np.isfinite(nearest(tree_r, src_r @ r[0][:3, :3].T + r[0][:3, 3],
                                           c.candidate_radius_m)[0]).sum()) for r in refined]
        k = int(np.argmax(inliers))
        info.update(candidate=k, inliers=inliers[k])
    T, iters, conv, own_overlap, extra = refined[k]
    info.update(extra)
    if src_r is not src:  # the kept fraction of rock points is not the maps' overlap
        own_overlap = None
    info["time_refine_s"] = time.perf_counter() - t_mark
    moved = src @ T[:3, :3].T + T[:3, 3]
    d, _ = nearest(tree, moved, c.overlap_radius_m)
    ok = np.isfinite(d)
    rmse = float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else float("inf")
    overlap = float(ok.mean()) if own_overlap is None else float(own_overlap)
    all_cells = _cells(moved)
    kept_cells = _cells(moved[ok]) if ok.any() else np.zeros(0, np.int64)
    info["overlap_points"] = float(ok.mean())
    return RegistrationResult(T, overlap, len(kept_cells) / max(len(all_cells), 1), int(iters),
                              rmse, bool(conv), c.method, c.initializer, T_init,
                              time.perf_counter() - t_start, info)


MIN_OBSTACLE_POINTS = 30  # fewer obstacle points than this: refine on the whole maps


def _refine(src: np.ndarray, tgt: np.ndarray, tree, T_init: np.ndarray,  # noqa: ANN001
            c: RegistrationConfig, dims: int,
            sigmas: tuple[np.ndarray, np.ndarray, float] | None = None
            ) -> tuple[np.ndarray, int, bool, float | None, dict]:
    """The chosen method from ``T_init``: (pose, iterations, converged, own overlap, info);
    ``sigmas`` (per-point errors of ``src`` and ``tgt``, a floor) weight icp / overlap_icp."""
    info: dict[str, Any] = {}
    t_mark = time.perf_counter()
    needs_normals = ((c.method == "overlap_icp" and c.inner == "point_to_plane")
                     or (c.method == "open3d_icp" and c.estimation == "point_to_plane"))
    normals, quality = None, None
    if needs_normals:
        normals, t_var = estimate_normals(tgt, tree, c.normals_k, dims, with_variation=True)
        if c.normals_choice == "cleaner" and c.method == "overlap_icp":
            s_n, s_var = estimate_normals(src, build_tree(src), c.normals_k, dims,
                                          with_variation=True)
            quality = {"source_normals": s_n, "source_variation": s_var,
                       "target_variation": t_var}
    info["time_normals_s"] = time.perf_counter() - t_mark
    cap = np.inf if c.max_correspondence_m is None else c.max_correspondence_m
    own_overlap = None
    if c.method == "icp":
        w = {} if sigmas is None else dict(source_sigma=sigmas[0], target_sigma=sigmas[1],
                                           sigma_floor_m=sigmas[2])
        r = iterate(src, tgt, tree, T_init, step="point_to_point", max_distance=cap,
                    dof=c.dof, max_iterations=c.max_iterations, tol_m=c.tolerance_m, **w)
        T, iters, conv = r.T, r.iterations, r.converged
    elif c.method == "overlap_icp":
        o = overlap_icp(src, tgt, T_init, thresholds=tuple(c.overlap_thresholds_m),
                        inner=c.inner, kernel=c.kernel, dof=c.dof,
                        max_iterations=c.max_iterations, max_rounds=c.max_rounds,
                        tol_m=c.tolerance_m, register_full_first=c.register_full_first,
                        target_tree=tree, normals=normals,
                        estimate_radius=c.overlap_radius_m, quality=quality, sigmas=sigmas)
        T, iters, conv, own_overlap = o.T, o.iterations, o.converged, o.overlap
        info.update(rounds=o.rounds, overlap_target=o.overlap_target, history=o.history)
    elif c.method == "trimmed_icp":
        r, xi = trimmed_icp(src, tgt, T_init, tree=tree, xi_min=c.trimmed_min_overlap,
                            lam=c.trimmed_lambda, dof=c.dof, max_iterations=c.max_iterations,
                            tol_m=c.tolerance_m, max_distance=cap)
        T, iters, conv, own_overlap = r.T, r.iterations, r.converged, xi
    elif c.method == "open3d_icp":
        r3 = open3d_icp(src, tgt, T_init, schedule=tuple(c.schedule_m), estimation=c.estimation,
                        kernel=c.kernel, dof=c.dof, max_iterations=c.max_iterations,
                        normals=normals)
        T, iters, conv = r3.T, r3.iterations, True
    elif c.method == "gicp":
        rg = gicp_schedule(src, tgt, T_init, tuple(c.schedule_m),
                           max_iterations=c.max_iterations, dof=c.dof, voxel_m=c.voxel_m,
                           tol_m=c.tolerance_m)
        T, iters, conv = rg.T, rg.iterations, rg.converged
    else:  # unreachable: the config validates the name
        raise ConfigError("unknown method", key="registration.method", value=c.method,
                          allowed=", ".join(METHODS))
    return T, int(iters), bool(conv), own_overlap, info
