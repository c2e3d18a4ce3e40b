"""The ICP loop shared by every numpy method here: correspond -> weight -> solve -> repeat.

Plain ICP (method ``icp``) is this loop with point-to-point steps, nearest neighbours from one
k-d tree on the target and no distance cap: the study's Besl-McKay form (the study, section 4).
The same loop runs the point-to-plane robust steps, the inner step of overlap estimation and the
trimmed selection of Trimmed ICP (a ``select`` hook).

Convergence: the increment of an iteration moves no source point by more than ``tol_m`` (checked
exactly on the corners of the source's bounding box, carried by the current pose: the
displacement is affine in the point, so its maximum over the box is at a corner) - a geometric
tolerance in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from roversim.arrays import col_max, col_min
from roversim.mapping.registration.correspondences import NNTree, nearest
from roversim.mapping.registration.point_to_plane import plane_step, robust_weights
from roversim.mapping.registration.point_to_point import best_fit_transform

STEPS = ("point_to_point", "point_to_plane")
MIN_PAIRS = 6

# select(distances, finite_mask) -> mask of the pairs to use (Trimmed ICP's hook)
Select = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PairWeights:
    """Per-point standard deviations (m) of the source and target points and a floor: each pair
    is weighted by ``1 / (sigma_s^2 + sigma_t^2 + floor_m^2)`` (stereo error grows with range)."""

    source_sigma: np.ndarray
    target_sigma: np.ndarray
    floor_m: float

    def source_rows(self, rows: np.ndarray | slice) -> "PairWeights":
        """The same weights for the source subset ``rows`` (the target stays whole)."""
        return PairWeights(self.source_sigma[rows], self.target_sigma, self.floor_m)


@dataclass(frozen=True)
class CleanerNormals:
    """What the per-pair cleaner-normal choice needs: the source's normals and both maps'
    surface variation (the smaller, the flatter the neighbourhood)."""

    source_normals: np.ndarray
    source_variation: np.ndarray
    target_variation: np.ndarray

    def source_rows(self, rows: np.ndarray | slice) -> "CleanerNormals":
        """The same choice for the source subset ``rows``."""
        return CleanerNormals(self.source_normals[rows], self.source_variation[rows],
                              self.target_variation)


@dataclass
class LoopResult:
    """Outcome of one ICP loop: pose, iterations run, convergence, RMSE of the last pairs."""

    T: np.ndarray
    iterations: int
    converged: bool
    rmse_m: float
    pairs: int


def bbox_corners(points: np.ndarray) -> np.ndarray:
    """The 8 corners of the axis-aligned box around ``points``."""
    lo, hi = col_min(points), col_max(points)
    return np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                     for c in (lo[2], hi[2])])


def increment_size(dT: np.ndarray, corners: np.ndarray) -> float:
    """Largest displacement an increment causes over a box (its corners bound it: it is affine)."""
    moved = corners @ dT[:3, :3].T + dT[:3, 3]
    return float(np.sqrt(((moved - corners) ** 2).sum(axis=1).max()))


def iterate(source: np.ndarray, target: np.ndarray, tree: NNTree, T0: np.ndarray, *,
            step: str = "point_to_point", normals: np.ndarray | None = None,
            max_distance: float = np.inf, kernel: str = "none", kernel_scale: float = np.inf,
            dof: str = "3d", max_iterations: int = 50, tol_m: float = 1e-4,
            select: Select | None = None, target_index: np.ndarray | None = None,
            cleaner: CleanerNormals | None = None,
            weights: PairWeights | None = None) -> LoopResult:
    """Run ICP from ``T0`` (maps ``source`` into the target frame) and return the final pose.

    ``tree`` is built over ``target`` (rows ``target_index`` of the full target, when the target
    is a trimmed subset, so that ``normals`` of the full target can be reused).

    Point-to-plane with ``cleaner`` (the source's normals and both maps' surface variation) uses,
    for each pair, the normal of the map whose neighbourhood is the cleaner plane (rotated into
    the target frame for the source). Stereo depth noise grows with range squared, so in a forward-drive
    pair one map sees the overlap near (clean normals) and the other far (normals tilted by the
    along-ray smear); a tilted ground normal couples x into the residual and biased the pose by
    about 2.5 cm along the drive here, which the cleaner normal removes.

    ``weights`` (per-point errors of the source and of the target, the target's indexed like
    ``normals``) weight each pair by ``1 / (sigma_s^2 + sigma_t^2 + floor_m^2)``, times the
    robust weight: the maximum-likelihood point-to-point step for isotropic point errors.
    """
    if step not in STEPS:
        raise ValueError(f"step must be one of {STEPS}, got {step!r}")
    if step == "point_to_plane" and normals is None:
        raise ValueError("point_to_plane needs target normals")
    T = np.array(T0, dtype=np.float64)
    if len(source) < MIN_PAIRS or len(target) < MIN_PAIRS:
        return LoopResult(T, 0, False, float("inf"), 0)
    converged = False
    pairs, it = 0, 0
    d_last = np.zeros(0)
    corners = bbox_corners(source)  # the increment bound holds for every source point
    every = select is None and not np.isfinite(max_distance)  # all points pair: skip masking
    query = tree.nearest if isinstance(tree, NNTree) else (
        lambda q, r: nearest(tree, q, r))
    for it in range(1, max_iterations + 1):  # noqa: B007 -- `it` is read after the loop (iterations run)
        moved = np.dot(source, T[:3, :3].T)
        moved += T[:3, 3]
        d, idx = query(moved, max_distance)
        if every:
            p, ti, dk = moved, idx, d
        else:
            ok = np.isfinite(d)
            if select is not None:
                ok = select(d, ok)
            keep = np.flatnonzero(ok)
            p, ti, dk = moved.take(keep, axis=0), idx.take(keep), d.take(keep)
        pairs = len(dk)
        if pairs < MIN_PAIRS:
            break
        d_last = dk
        x = target.take(ti, axis=0)
        w_err = None
        if weights is not None:
            ss = weights.source_sigma if every else weights.source_sigma.take(keep)
            st = weights.target_sigma.take(target_index.take(ti) if target_index is not None
                                           else ti)
            w_err = 1.0 / (ss * ss + st * st + weights.floor_m * weights.floor_m)
        if step == "point_to_point":
            w = None if kernel == "none" else robust_weights(dk, kernel, kernel_scale)
            w = w_err if w is None else (w if w_err is None else w * w_err)
            dT = best_fit_transform(p, x, w, dof)
        else:
            tfull = target_index.take(ti) if target_index is not None else ti
            n = normals.take(tfull, axis=0)
            if cleaner is not None:
                rows = slice(None) if every else keep
                ns = cleaner.source_normals[rows] @ T[:3, :3].T
                use_src = cleaner.source_variation[rows] < cleaner.target_variation.take(tfull)
                n = np.where(use_src[:, None], ns, n)
            r = np.einsum("ij,ij->i", n, p - x)
            w = robust_weights(r, kernel, kernel_scale)
            dT = plane_step(p, x, n, w if w_err is None else w * w_err, dof)
        moved_corners = corners @ T[:3, :3].T + T[:3, 3]
        T = dT @ T
        if increment_size(dT, moved_corners) < tol_m:
            converged = True
            break
    rmse = float(np.sqrt(np.mean(d_last ** 2))) if len(d_last) else float("inf")
    return LoopResult(T, it, converged, rmse, pairs)
