"""Open3D's Generalized ICP (Segal, Haehnel & Thrun 2009) as a roversim registration plugin.

A worked example of "Bring your own method" (docs/registration.md). With this folder on the
import path (``PYTHONPATH=examples``, or installed in a package of your own)::

    roversim run --method open3d_gicp_plugin:gicp --out out/gicp            # the main job
    registration: {method: "open3d_gicp_plugin:gicp"}                       # a scenario
    study: {methods: [default, "open3d_gicp_plugin:gicp+grid"]}            # a study
    traversal_study: {methods: [none, default, "open3d_gicp_plugin:gicp"]}  # a sweep

roversim hands the plugin the thinned maps (one point per ``registration.voxel_m`` voxel; the
rock points, one per ``registration.obstacles.voxel_m`` voxel, when
``registration.obstacles.min_height_m`` > 0 and both maps hold 30 or more) and the start pose (odometry's
guess, or the grid initialiser's pose with ``initializer: grid``); it returns the pose, its
own verdict and nothing else. roversim projects the pose onto ``registration.dof`` and scores
it like any built-in method.
"""

from __future__ import annotations

import numpy as np

from roversim._open3d import o3d  # preloads libusb before Open3D (roversim._libusb)
from roversim.mapping.registration.plugins import PluginOptions

#: correspondence distances, coarse to fine (m): the start is within a few decimetres of the
#: answer (odometry over one station spacing, or the grid initialiser's pose)
SCHEDULE_M = (0.5, 0.2, 0.1)
#: least fitness (fraction of source points with a partner within the last distance) for "ok"
MIN_FITNESS = 0.3


def _cloud(points: np.ndarray) -> o3d.geometry.PointCloud:
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points)))


def gicp(source: np.ndarray, target: np.ndarray, init: np.ndarray,
         options: PluginOptions) -> dict:
    """Register ``source`` onto ``target`` from ``init`` by GICP over :data:`SCHEDULE_M`, each
    level at most ``registration.stopping.max_iterations`` iterations. Open3D estimates each
    point's covariance from its 20 nearest neighbours. The verdict is ``ok`` when the fitness
    at the finest distance reaches :data:`MIN_FITNESS`, else ``failed``."""
    reg = o3d.pipelines.registration
    src, tgt = _cloud(source), _cloud(target)
    criteria = reg.ICPConvergenceCriteria(max_iteration=options.config.stopping.max_iterations)
    T = np.array(init, dtype=np.float64)
    fitness = 0.0
    for distance in SCHEDULE_M:
        r = reg.registration_generalized_icp(
            src, tgt, distance, T, reg.TransformationEstimationForGeneralizedICP(), criteria)
        T, fitness = np.asarray(r.transformation), float(r.fitness)
    status = "ok" if fitness >= MIN_FITNESS else "failed"
    return {"transform": T,
            "verdict": {"status": status, "inlier_fraction": fitness,
                        "reason": f"Open3D GICP fitness {fitness:.2f} at {SCHEDULE_M[-1]} m"}}
