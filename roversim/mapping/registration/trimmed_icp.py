"""Trimmed ICP with automatic overlap (Chetverikov, Svirko, Stepanov & Krsek, ICPR 2002;
Chetverikov, Stepanov & Krsek, Image and Vision Computing 23(3):299-309, 2005).

Each iteration sorts the nearest-neighbour distances of all source points and keeps the
``xi * N`` smallest, where the overlap ratio ``xi`` in ``[xi_min, 1]`` minimises the objective
``psi(xi) = e(xi) / xi^(1 + lambda)`` with ``e(xi)`` the trimmed mean squared distance
(``lambda = 2`` as in the papers). All candidate ``xi`` are scored at once from one sorted,
cumulatively summed distance array. The closed-form point-to-point step then uses the kept pairs.
In the synthetic test of the package docstring the estimated overlap was 0.70 at a true 0.70,
but it converged only from 0-5 deg of yaw; it needs a rough initial alignment.
"""

from __future__ import annotations

import numpy as np

from roversim.mapping.registration.correspondences import NNTree
from roversim.mapping.registration.icp import LoopResult, iterate


def best_overlap(sorted_sq: np.ndarray, n_total: int, xi_min: float = 0.4,
                 lam: float = 2.0) -> tuple[int, float]:
    """``(count, xi)`` minimising ``e(xi) / xi^(1+lam)`` over the sorted squared distances."""
    n_fin = len(sorted_sq)
    lo = max(int(np.ceil(xi_min * n_total)), 3)
    if n_fin < lo:
        return n_fin, n_fin / max(n_total, 1)
    counts = np.arange(lo, n_fin + 1)
    csum = np.cumsum(sorted_sq)[counts - 1]
    xi = counts / n_total
    psi = (csum / counts) / xi ** (1.0 + lam)
    k = int(np.argmin(psi))
    return int(counts[k]), float(xi[k])


class _Trim:
    """The ``select`` hook of the ICP loop: keep the best ``xi`` fraction, remember ``xi``."""

    def __init__(self, xi_min: float, lam: float) -> None:
        self.xi_min, self.lam, self.xi = xi_min, lam, 1.0

    def __call__(self, d: np.ndarray, ok: np.ndarray) -> np.ndarray:
        fin = np.flatnonzero(ok)
        order = fin[np.argsort(d[fin], kind="stable")]
        count, self.xi = best_overlap(d[order] ** 2, len(d), self.xi_min, self.lam)
        keep = np.zeros(len(d), bool)
        keep[order[:count]] = True
        return keep


def trimmed_icp(source: np.ndarray, target: np.ndarray, T0: np.ndarray, *,
                tree: NNTree, xi_min: float = 0.4, lam: float = 2.0, dof: str = "3d",
                max_iterations: int = 100, tol_m: float = 1e-4,
                max_distance: float = np.inf) -> tuple[LoopResult, float]:
    """Run FTrICP from ``T0``; returns the loop result and the estimated overlap ``xi``."""
    trim = _Trim(xi_min, lam)
    res = iterate(source, target, tree, T0, step="point_to_point", max_distance=max_distance,
                  dof=dof, max_iterations=max_iterations, tol_m=tol_m, select=trim)
    return res, trim.xi
