"""Iterative overlap estimation around ICP: the study's registration method.

Hasegawa & Kunii, "Accuracy evaluation and improvement of an environment-map registration method
using iterative overlap estimation", Robotics and Mechatronics Conference 2006 (the study's
ref. [3]), as the study's section 4 describes it:

1. register the two maps by shape alone, ignoring that they cover different areas;
2. the parts that really overlap end up close together, so delete from each map the points that
   have no counterpart in the other within a threshold (the non-overlap);
3. register again with the trimmed maps;
4. repeat 2-3, with a shrinking threshold, until the overlap set and the pose stop changing.

Each deletion is re-estimated from the *full* maps at the current pose, so a point deleted by a
poor early estimate comes back once the pose improves. The inner registration is the study's
point-to-point ICP (no distance cap: the trimming is the outlier rejection) by default; the options
are point-to-plane with a robust kernel (cap and kernel scale = the current threshold) and GICP.
The estimated overlap ratio is the fraction of source points kept by a last deletion at the final
pose (radius ``estimate_radius``: it must exceed the point spacing, or sparse maps read low).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roversim.geometry import invert
from roversim.mapping.registration.correspondences import NNTree, build_tree, overlap_mask
from roversim.mapping.registration.gicp import gicp_align
from roversim.mapping.registration.icp import (
    CleanerNormals,
    PairWeights,
    bbox_corners,
    increment_size,
    iterate,
)

INNER_STEPS = ("point_to_point", "point_to_plane", "gicp")
BACKENDS = ("auto", "compiled", "numpy")


@dataclass(frozen=True)
class Stopping:
    """When overlap estimation stops: ``max_iterations`` per inner registration, at most
    ``max_rounds`` deletion rounds, a step moving no point more than ``tol_m``, a round changing
    the kept sets by at most ``set_tol`` (fraction of points)."""

    max_iterations: int = 50
    max_rounds: int = 12
    tol_m: float = 1e-4
    set_tol: float = 1e-3


@dataclass(frozen=True)
class Round:
    """One round: its deletion threshold (None: the full maps), the kept source fraction, the
    inner iterations and how far the round moved the pose (m)."""

    round: int
    threshold_m: float | None
    overlap: float
    iterations: int
    pose_change_m: float = 0.0


@dataclass
class OverlapResult:
    """The pose, the kept fractions of source and target at it, iterations, rounds."""

    T: np.ndarray
    overlap: float
    overlap_target: float
    iterations: int
    rounds: int
    converged: bool
    history: list[Round] = field(default_factory=list)


def _inner(source: np.ndarray, target: np.ndarray, target_index: np.ndarray, T: np.ndarray, *,
           inner: str, threshold: float, normals: np.ndarray | None, kernel: str, dof: str,
           max_iterations: int, tol_m: float, full_tree: NNTree | None,
           cleaner: CleanerNormals | None = None, source_rows: np.ndarray | None = None,
           weights: PairWeights | None = None) -> tuple[np.ndarray, int]:
    """One registration of (trimmed) maps; returns the pose and the iterations it took."""
    if inner == "gicp":
        cap = threshold if np.isfinite(threshold) else 2.0
        r = gicp_align(source, target, T, max_distance=cap, max_iterations=max_iterations,
                       dof=dof, tol_m=tol_m)
        return r.T, r.iterations
    tree = full_tree if full_tree is not None else build_tree(target)
    step = "point_to_point" if inner == "point_to_point" else "point_to_plane"
    if step == "point_to_point":
        cap, k_scale, kern = np.inf, np.inf, "none"
    else:
        cap, k_scale, kern = threshold, threshold, kernel
    rows = slice(None) if source_rows is None else source_rows
    use_cleaner = cleaner is not None and step == "point_to_plane"
    res = iterate(source, target, tree, T, step=step, normals=normals, max_distance=cap,
                  kernel=kern, kernel_scale=k_scale, dof=dof, max_iterations=max_iterations,
                  tol_m=tol_m, target_index=target_index,
                  cleaner=cleaner.source_rows(rows) if use_cleaner else None,
                  weights=None if weights is None else weights.source_rows(rows))
    return res.T, res.iterations


def overlap_icp(source: np.ndarray, target: np.ndarray, T0: np.ndarray, *,
                thresholds: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1),
                inner: str = "point_to_point", kernel: str = "tukey", dof: str = "3d",
                stopping: Stopping = Stopping(), register_full_first: bool = True,
                target_tree: NNTree | None = None, source_tree: NNTree | None = None,
                normals: np.ndarray | None = None,
                estimate_radius: float | None = None,
                cleaner: CleanerNormals | None = None,
                weights: PairWeights | None = None, backend: str = "auto") -> OverlapResult:
    """Register ``source`` to ``target`` from ``T0`` by iterative overlap estimation.

    ``thresholds`` shrink round by round; the last one is repeated until the kept sets change by
    less than ``stopping.set_tol`` (fraction of points) and the pose by less than
    ``stopping.tol_m``, or for at most ``stopping.max_rounds`` deletion rounds in all. The
    reported overlap is the final deletion with ``estimate_radius`` (default: the last
    threshold), which should exceed the point spacing.
    ``cleaner`` lets the point-to-plane step take each pair's cleaner normal, ``weights``
    weight the pairs by the points' errors (both indexed like the full maps; see
    ``icp.iterate``).
    ``backend``: the study's case (point-to-point, unweighted, ``2d`` or ``3d``) runs compiled
    (``overlap_compiled``) under ``auto`` and ``compiled``; ``numpy`` keeps this loop, the
    reference the compiled one is tested against.
    """
    if inner not in INNER_STEPS:
        raise ValueError(f"inner must be one of {INNER_STEPS}, got {inner!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if inner == "point_to_plane" and normals is None:
        raise ValueError("point_to_plane needs target normals")
    thresholds = tuple(float(t) for t in thresholds)
    target_tree = build_tree(target) if target_tree is None else target_tree
    source_tree = build_tree(source) if source_tree is None else source_tree
    compiled = (inner == "point_to_point" and weights is None and dof in ("2d", "3d")
                and len(source) > 0 and len(target) > 0
                and isinstance(target_tree, NNTree) and isinstance(source_tree, NNTree))
    if compiled and backend != "numpy":
        return _compiled(source, target, T0, thresholds, dof, stopping, register_full_first,
                         target_tree, source_tree, estimate_radius)
    if backend == "compiled":
        raise ValueError("the compiled loop runs point-to-point, unweighted, 2d or 3d only")
    all_t = np.arange(len(target))
    T = np.array(T0, dtype=np.float64)
    iters = 0
    history: list[Round] = []
    tol_m, set_tol = stopping.tol_m, stopping.set_tol
    kw = dict(inner=inner, normals=normals, kernel=kernel, dof=dof,
              max_iterations=stopping.max_iterations, tol_m=tol_m, cleaner=cleaner,
              weights=weights)
    if register_full_first:
        cap = np.inf if inner == "point_to_point" else thresholds[0]
        T, n = _inner(source, target, all_t, T, threshold=cap, full_tree=target_tree, **kw)
        iters += n
        history.append(Round(0, None, 1.0, n))
    prev_s = prev_t = None
    converged = False
    rounds = 0
    sm = np.ones(len(source), bool)
    tm = np.ones(len(target), bool)
    for rnd in range(1, stopping.max_rounds + 1):
        rounds = rnd
        thr = thresholds[min(rnd - 1, len(thresholds) - 1)]
        sm = overlap_mask(source @ T[:3, :3].T + T[:3, 3], target_tree, thr)
        Ti = invert(T)
        tm = overlap_mask(target @ Ti[:3, :3].T + Ti[:3, 3], source_tree, thr)
        if sm.sum() < 10 or tm.sum() < 10:
            break
        t_idx = np.flatnonzero(tm)
        T_new, n = _inner(source[sm], target[tm], t_idx, T, threshold=thr, full_tree=None,
                          source_rows=sm, **kw)
        iters += n
        moved = increment_size(T_new @ invert(T), bbox_corners(target[tm]))
        T = T_new
        history.append(Round(rnd, thr, float(sm.mean()), n, moved))
        last = rnd >= len(thresholds)
        if last and prev_s is not None:
            changed = (np.count_nonzero(sm != prev_s) / len(sm)
                       + np.count_nonzero(tm != prev_t) / len(tm))
            if changed <= set_tol and moved < 10.0 * tol_m:  # a round is looser than a step
                converged = True
                break
        if last:
            prev_s, prev_t = sm, tm
    thr = thresholds[-1] if estimate_radius is None else float(estimate_radius)
    sm = overlap_mask(source @ T[:3, :3].T + T[:3, 3], target_tree, thr)
    Ti = invert(T)
    tm = overlap_mask(target @ Ti[:3, :3].T + Ti[:3, 3], source_tree, thr)
    return OverlapResult(T, float(sm.mean()), float(tm.mean()), iters, rounds, converged, history)


def _compiled(source: np.ndarray, target: np.ndarray, T0: np.ndarray,
              thresholds: tuple[float, ...], dof: str, stopping: Stopping,
              register_full_first: bool, target_tree: NNTree, source_tree: NNTree,
              estimate_radius: float | None) -> OverlapResult:
    """:func:`overlap_icp` in compiled code (``overlap_compiled``), the same result."""
    from roversim.mapping.registration.overlap_compiled import DOF_CODES, overlap_p2p
    from roversim.threads import compiled_threads

    radius = thresholds[-1] if estimate_radius is None else float(estimate_radius)
    out = overlap_p2p(source_tree.compiled, target_tree.compiled,
                      np.ascontiguousarray(T0, dtype=np.float64),
                      np.asarray(thresholds, dtype=np.float64), DOF_CODES[dof],
                      int(stopping.max_iterations), int(stopping.max_rounds),
                      float(stopping.tol_m), float(stopping.set_tol), bool(register_full_first),
                      float(radius), compiled_threads())
    T, ov, ov_t, iters, rounds, converged, h_r, h_thr, h_kept, h_it, h_mv = out
    history = [Round(int(r), None if np.isnan(th) else float(th), float(k), int(n), float(m))
               for r, th, k, n, m in zip(h_r, h_thr, h_kept, h_it, h_mv)]
    return OverlapResult(T, float(ov), float(ov_t), int(iters), int(rounds), bool(converged),
                         history)
