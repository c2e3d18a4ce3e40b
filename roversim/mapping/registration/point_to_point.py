"""Closed-form point-to-point alignment (Besl & McKay 1992) in 2D, 4-DoF and 6-DoF.

Given paired points ``p_i`` (moving) and ``x_i`` (fixed) with weights ``w_i``, find the rigid
transform minimising ``f(q) = (1/N) sum_i w_i ||x_i - R(q_R) p_i - q_T||^2`` - the study's ICP
objective (the study, section 4). Degrees of freedom (``dof``):

- ``"6dof"``: Besl-McKay's unit-quaternion solution: the optimal ``q_R`` is the eigenvector of the
  largest eigenvalue of the symmetric 4x4 matrix built from the cross-covariance ``Sigma_px``;
- ``"3d"``: x, y, z and yaw (roll and pitch are known from gravity, so the maps are levelled);
  the optimal yaw is ``atan2(sum w (p_x x_y - p_y x_x), sum w (p_x x_x + p_y x_y))`` over
  centred points - the quaternion solution restricted to rotations about z;
- ``"2d"``: x, y and yaw for planar scans (z is ignored and stays 0).

In every case ``q_T = mean(x) - R mean(p)`` (weighted means).
"""

from __future__ import annotations

import numpy as np

DOFS = ("2d", "3d", "6dof")


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(q0, q1, q2, q3)`` (scalar first)."""
    q0, q1, q2, q3 = q / np.linalg.norm(q)
    return np.array([
        [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), q0 * q0 + q2 * q2 - q1 * q1 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 + q3 * q3 - q1 * q1 - q2 * q2],
    ])


def besl_mckay_rotation(sigma_px: np.ndarray) -> np.ndarray:
    """Optimal rotation from the cross-covariance ``Sigma_px`` (Besl & McKay 1992, section III.C)."""
    A = sigma_px - sigma_px.T
    delta = np.array([A[1, 2], A[2, 0], A[0, 1]])
    tr = np.trace(sigma_px)
    Q = np.empty((4, 4))
    Q[0, 0] = tr
    Q[0, 1:] = delta
    Q[1:, 0] = delta
    Q[1:, 1:] = sigma_px + sigma_px.T - tr * np.eye(3)
    vals, vecs = np.linalg.eigh(Q)
    return quaternion_to_matrix(vecs[:, np.argmax(vals)])


_ONES: dict[int, np.ndarray] = {}


def _ones(n: int) -> np.ndarray:
    """A read-only vector of ``n`` ones (the uniform weights' BLAS sums), kept per length."""
    v = _ONES.get(n)
    if v is None:
        if len(_ONES) > 64:
            _ONES.clear()
        v = _ONES[n] = np.ones(n)
        v.setflags(write=False)
    return v


def best_fit_transform(p: np.ndarray, x: np.ndarray, weights: np.ndarray | None = None,
                       dof: str = "3d") -> np.ndarray:
    """The 4x4 transform ``T`` minimising ``sum w ||x - T p||^2`` for paired ``(N, 3)`` points."""
    if dof not in DOFS:
        raise ValueError(f"dof must be one of {DOFS}, got {dof!r}")
    T = np.eye(4)
    if len(p) == 0:
        return T
    if weights is None:  # uniform weights: BLAS sums, no weight arrays
        ws = float(len(p))
        one = _ones(len(p))
        mp = one @ p / ws
        mx = one @ x / ws
        w = None
    else:
        w = np.asarray(weights, float)
        ws = w.sum()
        if ws <= 0:
            return T
        mp = (w @ p) / ws
        mx = (w @ x) / ws
    if dof == "6dof":
        pc = p - mp
        xc = x - mx
        wpc = pc if w is None else pc * w[:, None]
        sigma = wpc.T @ xc / ws  # Sigma_px = E[(p - mp)(x - mx)^T]
        R = besl_mckay_rotation(sigma)
    else:  # only x and y enter the yaw: centre those two columns alone
        pc = p[:, :2] - mp[:2]
        xc = x[:, :2] - mx[:2]
        cov = (pc.T @ xc) if w is None else ((pc * w[:, None]).T @ xc)
        s = cov[0, 1] - cov[1, 0]  # sum w (p_x x_y - p_y x_x)
        c = cov[0, 0] + cov[1, 1]  # sum w (p_x x_x + p_y x_y)
        yaw = np.arctan2(s, c)
        cy, sy = np.cos(yaw), np.sin(yaw)
        R = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    t = mx - R @ mp
    if dof == "2d":
        t[2] = 0.0
    T[:3, :3] = R
    T[:3, 3] = t
    return T
