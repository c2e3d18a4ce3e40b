"""Least-squares matching of elevation models: the refinement for rolling ground.

On rolling ground the relief fixes x, y and the heading; point-based refinement on the raw maps
still feels each camera's sampling pattern (two captures from one camera lay their points on the
same image rows, and nearest-neighbour residuals reward making those rows coincide). Heights on a
grid do not: a slope is the same slope however it was sampled. This refines the pose by
Gauss-Newton on height differences between the source's cells and the target's elevation model,
the 2.5D case of least-squares surface matching (Rosenholm & Torlegard 1988, "Three-dimensional
absolute orientation of stereo models using digital elevation models", PE&RS 54(10); Gruen &
Akca 2005, "Least squares 3D surface and curve matching", ISPRS J. 59(3)).

Residual of source cell i (mean position p_i of its points, mean height): ``r_i = h_t(q_i) - q_z``
with ``q = R(yaw) p + t`` and ``h_t`` the target's mean-height grid interpolated bilinearly;
unknowns x, y, z and yaw (maps levelled by gravity). Cells where the target has no data in the
four neighbours, and residuals beyond ``OUTLIER_SIGMA`` robust standard deviations (a rock seen
from two sides, an occluded slope), are left out; directions the relief does not constrain (a
plane's x, y and yaw, a trough's length) are not moved (:func:`_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roversim.geometry import rot_z
from roversim.mapping.registration.global_init import HeightGrid, rasterise

RESOLUTIONS_M = (0.1, 0.05)  # coarse to fine grid cells
MAX_ITERATIONS = 15  # Gauss-Newton steps per level
OUTLIER_SIGMA = 3.0  # residuals beyond this many robust (MAD) standard deviations are dropped
MAX_RESIDUAL_M = 0.1  # ... and beyond this height difference always
TOL_M = 1e-4  # a step moving no cell by more than this ends a level
MIN_CELLS = 50  # fewer usable cells at a level: the pose of the level before stands
MIN_SLOPE = math.tan(math.radians(1.0))  # relief gentler than 1 deg RMS moves no axis


@dataclass(frozen=True)
class SurfaceMatch:
    """The refined pose, Gauss-Newton steps taken, cells used in the last step, and whether the
    last level converged (its step fell under ``TOL_M``)."""

    T: np.ndarray
    iterations: int
    cells: int
    converged: bool


def _cells(points: np.ndarray, res: float) -> np.ndarray:
    """Mean (x, y, z) of the points in each ``res`` cell (the source's samples)."""
    ij = np.floor(points[:, :2] / res).astype(np.int64)
    _, inv, cnt = np.unique(ij, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    out = np.stack([np.bincount(inv, weights=points[:, k]) for k in range(3)], axis=1)
    return out / cnt[:, None]


def _sample(g: HeightGrid, x: np.ndarray, y: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bilinear height and its x / y derivatives of grid ``g`` at (x, y) (cell centres are the
    samples), and where all four neighbours hold data."""
    u = x / g.res - 0.5 - g.j0  # column coordinate
    v = y / g.res - 0.5 - g.i0  # row coordinate
    j, i = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    fu, fv = u - j, v - i
    H, W = g.h.shape
    inside = (i >= 0) & (j >= 0) & (i < H - 1) & (j < W - 1)
    i, j = np.where(inside, i, 0), np.where(inside, j, 0)
    m = g.mask
    valid = inside & m[i, j] & m[i, j + 1] & m[i + 1, j] & m[i + 1, j + 1]
    h00, h01, h10, h11 = g.h[i, j], g.h[i, j + 1], g.h[i + 1, j], g.h[i + 1, j + 1]
    h = (1 - fv) * ((1 - fu) * h00 + fu * h01) + fv * ((1 - fu) * h10 + fu * h11)
    dx = ((1 - fv) * (h01 - h00) + fv * (h11 - h10)) / g.res
    dy = ((1 - fu) * (h10 - h00) + fu * (h11 - h01)) / g.res
    return h, dx, dy, valid


def _step(J: np.ndarray, r: np.ndarray, radius_m: float) -> np.ndarray:
    """The Gauss-Newton step, only along the directions the relief constrains: the normal
    matrix (yaw scaled by the cells' RMS ``radius_m`` to metres) is split into eigen-directions
    and those whose information per cell is under ``MIN_SLOPE``^2 (relief gentler than that
    is noise) are not moved (degeneracy-aware solution remapping, Zhang, Kaess & Singh 2016)."""
    scale = np.array([1.0, 1.0, 1.0, max(radius_m, 1e-6)])
    Js = J / scale
    w, V = np.linalg.eigh(Js.T @ Js)
    g = V.T @ (Js.T @ r)
    keep = w >= len(r) * MIN_SLOPE ** 2
    step = -(V[:, keep] @ (g[keep] / w[keep]))
    return step / scale


def surface_match(source: np.ndarray, target: np.ndarray, T0: np.ndarray,
                  resolutions: tuple[float, ...] = RESOLUTIONS_M,
                  max_iterations: int = MAX_ITERATIONS) -> SurfaceMatch:
    """Refine ``T0`` (4x4 ``T_target_source``, levelled maps) over x, y, z and yaw by
    least-squares matching of the source's cell heights to the target's elevation model."""
    T = np.array(T0, float)
    steps, used, converged = 0, 0, False
    for res in resolutions:
        g = rasterise(target, res)
        cells = _cells(np.asarray(source, float), res)
        converged = False
        for _ in range(max_iterations):
            q = cells @ T[:3, :3].T + T[:3, 3]
            h, gx, gy, valid = _sample(g, q[:, 0], q[:, 1])
            r = h - q[:, 2]
            ok = valid.copy()
            if ok.sum() < MIN_CELLS:  # too sparse for this level: keep the coarser answer
                return SurfaceMatch(T, steps, used, False)
            med = np.median(r[ok])
            mad = 1.4826 * np.median(np.abs(r[ok] - med)) + 1e-6
            ok &= (np.abs(r - med) < OUTLIER_SIGMA * mad) & (np.abs(r - med) < MAX_RESIDUAL_M)
            if ok.sum() < MIN_CELLS:
                return SurfaceMatch(T, steps, used, False)
            c = q[ok, :2].mean(axis=0)  # rotate about the used cells' centroid (conditioning)
            px, py = q[ok, 0] - c[0], q[ok, 1] - c[1]
            # d r / d (tx, ty, tz, yaw): moving q by (dx, dy, dz) changes h_t(q) - q_z by
            # gx dx + gy dy - dz; a yaw about c moves q by (-py, px) dyaw
            J = np.stack([gx[ok], gy[ok], -np.ones(ok.sum()), -gx[ok] * py + gy[ok] * px], 1)
            delta = _step(J, r[ok], float(np.sqrt(np.mean(px * px + py * py))))
            C = np.eye(4)
            C[:3, :3] = rot_z(float(delta[3]))
            C[:2, 3] = c - C[:2, :2] @ c + delta[:2]
            C[2, 3] = delta[2]
            T = C @ T
            steps += 1
            used = int(ok.sum())
            move = np.hypot(*delta[:2]) + abs(delta[2]) + abs(delta[3]) * np.abs(
                np.concatenate([px, py])).max(initial=0.0)
            if move < TOL_M:
                converged = True
                break
    return SurfaceMatch(T, steps, used, converged)
