"""Registration plugins for tests/test_registration_plugins.py: one that works (point-to-point
ICP on a scipy k-d tree, independent of roversim's own ICP) and the ways a plugin can go wrong.
Put this folder on PYTHONPATH (or sys.path) and name them ``roversim_test_plugin:icp`` etc."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from roversim.mapping.registration.plugins import PluginOptions

NOT_CALLABLE = 42
CALLS: list[dict] = []  # what record() was given, for the tests that look


def _fit(p: np.ndarray, q: np.ndarray, full: bool) -> np.ndarray:
    """The least-squares rigid transform taking p onto q (Kabsch): full rotation, or yaw only
    (rotation about z from the x, y columns, translation from the means)."""
    cp, cq = p.mean(0), q.mean(0)
    T = np.eye(4)
    if full:
        U, _, Vt = np.linalg.svd((p - cp).T @ (q - cq))
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
        R = Vt.T @ D @ U.T
    else:
        a, b = p[:, :2] - cp[:2], q[:, :2] - cq[:2]
        yaw = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a * b))
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, :3] = R
    T[:3, 3] = cq - R @ cp
    return T


def icp(source: np.ndarray, target: np.ndarray, init: np.ndarray, options: PluginOptions) -> dict:
    """Point-to-point ICP from ``init``: pairs within 0.3 m, stop when a step moves the pose
    less than the config's tolerance. Verdict ``ok`` when most source points found a partner."""
    tree = cKDTree(target)
    T = np.array(init, float)
    full = options.dof == "6dof"
    n = 0
    for n in range(1, options.config.stopping.max_iterations + 1):  # n: the iterations reported
        moved = source @ T[:3, :3].T + T[:3, 3]
        d, j = tree.query(moved, distance_upper_bound=0.3)
        ok = np.isfinite(d)
        if ok.sum() < 3:
            return {"transform": T, "verdict": "failed", "iterations": n}
        step = _fit(moved[ok], target[j[ok]], full)
        T = step @ T
        if np.linalg.norm(step[:3, 3]) < options.config.stopping.tolerance_m:
            break
    inliers = float(ok.mean())
    status = "ok" if inliers > 0.3 else "failed"
    return {"transform": T, "iterations": n,
            "verdict": {"status": status, "inlier_fraction": inliers, "reason": "test plugin"}}


def identity(source: np.ndarray, target: np.ndarray, init: np.ndarray,
             options: PluginOptions) -> np.ndarray:
    """The start pose as it is (the bare-array return form)."""
    return init


def record(source: np.ndarray, target: np.ndarray, init: np.ndarray,
           options: PluginOptions) -> dict:
    """Remember what it was given, return the start pose with a degenerate verdict."""
    CALLS.append({"source": source, "target": target, "init": init, "options": options})
    return {"transform": init, "verdict": {"status": "degenerate", "axes": ["x"]}}


def raises(source: np.ndarray, target: np.ndarray, init: np.ndarray,
           options: PluginOptions) -> np.ndarray:
    raise RuntimeError("the test plugin gives up")


def wrong_shape(source: np.ndarray, target: np.ndarray, init: np.ndarray,
                options: PluginOptions) -> np.ndarray:
    return np.eye(3)


def not_finite(source: np.ndarray, target: np.ndarray, init: np.ndarray,
               options: PluginOptions) -> np.ndarray:
    T = np.array(init, float)
    T[0, 3] = np.nan
    return T


def bad_verdict(source: np.ndarray, target: np.ndarray, init: np.ndarray,
                options: PluginOptions) -> dict:
    return {"transform": init, "verdict": "great"}


def a_tuple(source: np.ndarray, target: np.ndarray, init: np.ndarray,
            options: PluginOptions) -> tuple:
    return init, "ok"
