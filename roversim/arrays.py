"""Column-wise reductions and row updates of skinny ``(N, k)`` arrays.

NumPy reduces ``a.min(axis=0)`` on an ``(N, 3)`` array with a slow strided inner loop: measured
here 5.4 ms for 276k x 3 int64 against 0.8 ms for three 1-D column reductions (and 0.24 ms
against 0.02 ms on 12k x 2). These run on every raw local map and every grid-search yaw.
Broadcasting has the same inner loop of length 3: ``a *= s[:, None]`` on 307k x 3 float32 rays
took 4-5 times as long as three column passes, which do the same float operations on the same
elements (bit-identical results).
"""

from __future__ import annotations

import numpy as np


def col_min(a: np.ndarray) -> np.ndarray:
    """``a.min(axis=0)`` for a 2-D array, one column at a time."""
    return np.array([a[:, j].min() for j in range(a.shape[1])], dtype=a.dtype)


def col_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=0)`` for a 2-D array, one column at a time."""
    return np.array([a[:, j].max() for j in range(a.shape[1])], dtype=a.dtype)


def finite_rows(a: np.ndarray) -> np.ndarray:
    """``np.isfinite(a).all(axis=1)`` for a 2-D array, one column at a time."""
    ok = np.isfinite(a[:, 0])
    for j in range(1, a.shape[1]):
        ok &= np.isfinite(a[:, j])
    return ok


def scale_rows(a: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``a *= s[:, None]`` in place (row i scaled by s[i]), one column at a time."""
    for j in range(a.shape[1]):
        a[:, j] *= s
    return a


def subtract_from_rows(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a -= v`` in place (the same vector subtracted from every row), one column at a time."""
    for j in range(a.shape[1]):
        a[:, j] -= v[j]
    return a

