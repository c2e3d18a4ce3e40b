"""Generalized ICP (Segal, Haehnel & Thrun 2009) through small_gicp (Koide 2024, MIT).

small_gicp estimates per-point covariances from neighbours and minimises the plane-to-plane
distribution distance; it was the fastest robust method in the synthetic test of the package
docstring (85/90 at +/-30 deg and +/-0.7 m, 73 ms at 13k points). It solves all six
degrees of freedom; for the ``3d`` (x, y, z, yaw) and ``2d`` variants the result is projected
onto that subspace (roll and pitch dropped, and z too in 2D), which for levelled maps only removes
the small tilt the solver picked up. ``downsampling_resolution`` is never 0 (small_gicp prints a
warning per point then).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import small_gicp

from roversim.geometry import rot_z, yaw_of


@dataclass
class GicpResult:
    T: np.ndarray
    iterations: int
    converged: bool
    error: float


def project_dof(T: np.ndarray, dof: str) -> np.ndarray:
    """Keep only the parameters of ``dof``: 6dof as is; 3d = x, y, z, yaw; 2d = x, y, yaw."""
    if dof == "6dof":
        return T
    P = np.eye(4)
    P[:3, :3] = rot_z(yaw_of(T))
    P[:3, 3] = T[:3, 3]
    if dof == "2d":
        P[2, 3] = 0.0
    return P


def _prep(points: np.ndarray, voxel_m: float, num_neighbors: int
          ) -> tuple[small_gicp.PointCloud, small_gicp.KdTree]:
    return small_gicp.preprocess_points(np.ascontiguousarray(points, np.float64),
                                        downsampling_resolution=max(float(voxel_m), 1e-3),
                                        num_neighbors=num_neighbors, num_threads=1)


def gicp_schedule(source: np.ndarray, target: np.ndarray, T0: np.ndarray,
                  schedule: tuple[float, ...], *, max_iterations: int = 50, dof: str = "3d",
                  voxel_m: float = 0.05, num_neighbors: int = 20, tol_m: float = 1e-4,
                  registration_type: str = "GICP") -> GicpResult:
    """small_gicp over a shrinking correspondence-distance schedule, each stage from the last
    pose; both clouds are preprocessed (voxels, covariances, k-d tree) once. Single-threaded."""
    tgt, tree = _prep(target, voxel_m, num_neighbors)
    src, _ = _prep(source, voxel_m, num_neighbors)
    T, iters = np.array(T0, np.float64), 0
    converged, error = False, float("inf")
    for d in schedule:
        r = small_gicp.align(tgt, src, tree, init_T_target_source=T,
                             registration_type=registration_type,
                             max_correspondence_distance=float(d), num_threads=1,
                             max_iterations=int(max_iterations), translation_epsilon=float(tol_m))
        T = project_dof(np.asarray(r.T_target_source), dof)
        iters += int(r.iterations)
        converged, error = bool(r.converged), float(r.error)
    return GicpResult(T, iters, converged, error)


def gicp_align(source: np.ndarray, target: np.ndarray, T0: np.ndarray, *,
               max_distance: float = 1.0, **kw: Any) -> GicpResult:
    """One small_gicp alignment of ``source`` onto ``target`` from ``T0``."""
    return gicp_schedule(source, target, T0, (max_distance,), **kw)
