"""Linearised point-to-plane step (Chen & Medioni 1992) with robust kernels, 2D / 4-DoF / 6-DoF.

Residual ``r_i = n_i . (p_i - x_i)`` for a moving point ``p_i``, its matched target point ``x_i``
and the target normal ``n_i``. One Gauss-Newton step about the (centred) current points, with the
weights of an iteratively reweighted robust kernel (Tukey, Huber, Cauchy; Open3D offers the same
family). The unknowns are ``(yaw, tx, ty)`` in 2D, ``(yaw, tx, ty, tz)`` in 4-DoF (roll and pitch
from gravity) and ``(wx, wy, wz, tx, ty, tz)`` in 6-DoF. A tiny damping keeps the step finite
where the geometry leaves a direction unobserved (flat ground says nothing about x and y).

Why this and not point-to-point: on a 70 % overlap, non-overlap points match the other map's
border; a plane residual lets points slide along the ground instead of dragging the footprint
(in the synthetic test of the package docstring: point-to-point 0/90, robust point-to-plane
80/90 at +/-30 deg).
"""

from __future__ import annotations

import numpy as np

KERNELS = ("none", "tukey", "huber", "cauchy")


def robust_weights(r: np.ndarray, kernel: str, scale: float) -> np.ndarray:
    """IRLS weights of residuals ``r`` for a kernel with scale ``scale`` (metres)."""
    if kernel == "none" or not np.isfinite(scale):
        return np.ones_like(r)
    a = np.abs(r) / scale
    if kernel == "tukey":
        return np.where(a < 1.0, (1.0 - a * a) ** 2, 0.0)
    if kernel == "huber":
        return np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
    if kernel == "cauchy":
        return 1.0 / (1.0 + a * a)
    raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")


def _rodrigues(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    if th < 1e-15:
        return np.eye(3)
    k = w / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(th) * K + (1.0 - np.cos(th)) * (K @ K)


def plane_step(p: np.ndarray, x: np.ndarray, n: np.ndarray, weights: np.ndarray,
               dof: str = "3d") -> np.ndarray:
    """The 4x4 increment ``dT`` (applied as ``dT @ T``) of one weighted point-to-plane step."""
    T = np.eye(4)
    ws = weights.sum()
    if len(p) < 3 or ws <= 0:
        return T
    c = (weights @ p) / ws
    pc = p - c
    r = np.einsum("ij,ij->i", n, p - x)
    cross = np.cross(pc, n)  # d r / d omega for a small rotation about c
    if dof == "6dof":
        J = np.column_stack([cross, n])
    elif dof == "3d":
        J = np.column_stack([cross[:, 2], n])
    elif dof == "2d":
        J = np.column_stack([cross[:, 2], n[:, :2]])
    else:
        raise ValueError(f"dof must be 2d, 3d or 6dof, got {dof!r}")
    Jw = J * weights[:, None]
    H = J.T @ Jw
    g = Jw.T @ r
    H[np.diag_indices_from(H)] += 1e-9 * max(np.trace(H), 1e-12)
    dx = -np.linalg.solve(H, g)
    if dof == "6dof":
        R = _rodrigues(dx[:3])
        t = np.asarray(dx[3:])
    else:
        yaw = dx[0]
        cy, sy = np.cos(yaw), np.sin(yaw)
        R = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        t = np.zeros(3)
        t[: len(dx) - 1] = dx[1:]
    T[:3, :3] = R
    T[:3, 3] = c + t - R @ c  # rotate about the centroid c, then translate
    return T
