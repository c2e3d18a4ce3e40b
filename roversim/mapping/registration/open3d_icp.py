"""Open3D's ``registration_icp``: point-to-point, or point-to-plane with a robust kernel.

A shrinking schedule of correspondence distances (1.0 / 0.5 / 0.2 / 0.1 m by default), each stage
from the last pose, with the Tukey kernel scaled to the stage's distance for point-to-plane
(80/90 at +/-30 deg with this recipe in the synthetic test of the package docstring).
Open3D solves all six degrees of freedom; ``3d`` / ``2d`` results are projected onto
(x, y, z, yaw) / (x, y, yaw). Also the fair yardstick of the benchmark: one point-to-point run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from roversim._open3d import o3d
from roversim.mapping.registration.gicp import project_dof

ESTIMATIONS = ("point_to_point", "point_to_plane")


@dataclass
class Open3dResult:
    T: np.ndarray
    iterations: int
    fitness: float
    rmse_m: float


def _cloud(points: np.ndarray) -> Any:  # an open3d.geometry.PointCloud

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points)))


def _kernel(name: str, scale: float) -> Any:  # an open3d RobustKernel

    reg = o3d.pipelines.registration
    return {"tukey": reg.TukeyLoss, "huber": reg.HuberLoss, "cauchy": reg.CauchyLoss}[name](k=scale)


def open3d_icp(source: np.ndarray, target: np.ndarray, T0: np.ndarray, *,
               schedule: tuple[float, ...] = (1.0, 0.5, 0.2, 0.1),
               estimation: str = "point_to_plane", kernel: str = "tukey", dof: str = "3d",
               max_iterations: int = 30, relative_rmse: float = 1e-6,
               normals: np.ndarray | None = None) -> Open3dResult:
    """Open3D ICP over ``schedule``; ``normals`` of the target (for point-to-plane) are reused."""

    reg = o3d.pipelines.registration
    if estimation not in ESTIMATIONS:
        raise ValueError(f"estimation must be one of {ESTIMATIONS}, got {estimation!r}")
    src, tgt = _cloud(source), _cloud(target)
    if estimation == "point_to_plane":
        if normals is not None:
            tgt.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals))
        else:
            tgt.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(12))
    crit = reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=relative_rmse,
                                      max_iteration=int(max_iterations))
    T = np.array(T0, float)
    r = None
    iters = 0
    for d in schedule:
        if estimation == "point_to_plane":
            est = (reg.TransformationEstimationPointToPlane(_kernel(kernel, d))
                   if kernel != "none" else reg.TransformationEstimationPointToPlane())
        else:
            est = reg.TransformationEstimationPointToPoint()
        r = reg.registration_icp(src, tgt, float(d), T, est, crit)
        T = project_dof(np.asarray(r.transformation), dof)
        iters += max_iterations  # Open3D 0.20 does not report the count it ran
    assert r is not None
    return Open3dResult(T, iters, float(r.fitness), float(r.inlier_rmse))


def open3d_point_to_point_once(source: np.ndarray, target: np.ndarray, T0: np.ndarray,
                               max_distance: float, max_iterations: int = 30,
                               relative_rmse: float = 1e-6) -> np.ndarray:
    """One plain Open3D point-to-point run (the benchmark's yardstick)."""

    reg = o3d.pipelines.registration
    crit = reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=relative_rmse,
                                      max_iteration=int(max_iterations))
    r = reg.registration_icp(_cloud(source), _cloud(target), float(max_distance),
                             np.asarray(T0, float), reg.TransformationEstimationPointToPoint(),
                             crit)
    return np.asarray(r.transformation)
