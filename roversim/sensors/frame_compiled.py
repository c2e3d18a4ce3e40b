"""A depth frame's per-pixel work between and after the ray casts, compiled (Numba).

The same operations as the NumPy formulation of :meth:`roversim.sensors.depth.DepthCamera.render`
(``compiled=False``), in the same precision, pixel by pixel: the left-right check's image test
``u z >= f B`` and the right camera's lines of sight ``z d - B R[:, 0]`` in float32, the stereo
error model of :func:`roversim.sensors.stereo.measure_depth` in float64 on the normal deviates
NumPy drew, and the matcher's window (compared, as NumPy compares a float32 array with a
Python float, in float32 on the true depth and float64 on the measured one). The frames are
bit-identical (``tests/test_sensors.py``). NumPy's error model: a division by zero gives inf,
as it does in NumPy, not an exception.

The rays themselves are built here too, with their origins, straight into a caster's ray
buffer (:func:`grid_ray_rows`, :func:`grid_rays`, :func:`fill_rows`), a cast's answer read
(:func:`first_hits`), and a frame's points in the base frame (:func:`points_from_depth`), in
the operations and order of the NumPy formulation they replace (``tests/test_fast_paths.py``).
Between the casts the caches hold the casts' data, not the frame's, so the passes read as
little as they can: the lines of sight recompute each pixel's ray (two multiplies and two adds
per axis) instead of reading the left rays back, and the occluded ones are taken out in pixel
order without an index array.

Why: a frame makes about forty NumPy passes over its pixels around the two casts; on the
environments' 160 x 120 frames each pass costs more in calls than in arithmetic, and on 640 x
480 frames the gathers, masks and strided row updates cost about a cast (``docs/benchmarks.md``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", nogil=True)
def sight_lines(z_true: np.ndarray, col: np.ndarray, row: np.ndarray, R: np.ndarray,
                u_col: np.ndarray, fb: np.float32, offset: np.ndarray, origin: np.ndarray,
                seen: np.ndarray, rays: np.ndarray, split: int, near: np.ndarray, cell: int,
                plane: float, s_max: float) -> tuple[int, int, int, int]:
    """Per pixel of a row-major image: ``seen`` = inside the right image (``u z >= f B``, NaN
    false; ``u`` per column ``u_col``) and, for those, the right camera's line of sight
    ``z d - offset`` from ``origin``, with ``d`` the pixel's ray of :func:`grid_rays`
    recomputed from ``col``, ``row`` and ``R`` (the same float32 operations, so the same
    values: cheaper than reading the left rays back after the cast has pushed them out of the
    caches). A line of sight proven clear (:mod:`roversim.sensors.clear_sight`: its end
    ``origin + s_max * segment`` above ``plane`` and the segment, ``s_max`` of it, shorter
    than ``near`` of its right-image pixel's ``cell`` x ``cell`` cell) marks ``seen`` 2;
    the others mark 1 and go in order into ``rays`` ((N, 6) float32, a caster's ray buffer:
    origin, segment), to be cast. All float32 but the proof's comparisons (float64).
    Returns (lines of sight to cast, finite depths, and both counted over the pixels before
    ``split``: where :func:`measure` of the pixels from ``split`` on starts)."""
    W = len(col)
    gw = near.shape[1]
    k = 0
    hits = 0
    k_split = hits_split = 0
    seg = np.empty(3, np.float32)
    for r in range(len(row)):
        y = row[r]
        cr = r // cell
        for c in range(W):
            i = r * W + c
            if i == split:
                k_split, hits_split = k, hits
            z = z_true[i]
            if np.isfinite(z):
                hits += 1
            if not u_col[c] * z >= fb:
                seen[i] = 0
                continue
            x = col[c]
            for j in range(3):
                g = x * R[j, 0] + y * R[j, 1]
                g = g + R[j, 2]
                seg[j] = g * z - offset[j]
            if np.float64(origin[2]) + s_max * np.float64(seg[2]) > plane:
                cc = min(int(u_col[c] - fb / z) // cell, gw - 1)
                lim = np.float64(near[cr, cc])
                length2 = (np.float64(seg[0]) ** 2 + np.float64(seg[1]) ** 2
                           + np.float64(seg[2]) ** 2)
                if s_max * s_max * length2 < lim * lim:
                    seen[i] = 2
                    continue
            seen[i] = 1
            for j in range(3):
                rays[k, j] = origin[j]
                rays[k, 3 + j] = seg[j]
            k += 1
    if split >= len(z_true):
        k_split, hits_split = k, hits
    return k, hits, k_split, hits_split


@njit(cache=True)
def count_finite(a: np.ndarray) -> int:
    """How many entries of ``a`` are finite."""
    n = 0
    for i in range(len(a)):
        n += np.isfinite(a[i])
    return n


@njit(cache=True, error_model="numpy", nogil=True)
def measure(z_true: np.ndarray, seen: np.ndarray, blocked: np.ndarray,
            deviates: np.ndarray, noisy: bool, fb: float, sigma_px: float, step_px: float,
            lo32: np.float32, hi32: np.float32, lo: float, hi: float,
            z_meas: np.ndarray, left_only: np.ndarray, start: int, stop: int,
            k: int, h: int) -> None:
    """The seen pixels (``seen`` 1 or 2, :func:`sight_lines`) less those whose line of sight is
    ``blocked`` (one entry per pixel marked 1, in order); the measured depth of each seen
    pixel inside the window into ``z_meas`` (NaN elsewhere) and ``left_only``: a finite true
    depth inside the window that the right camera does not see. ``deviates``: one standard
    normal per finite true depth.
    Pixels ``start`` to ``stop``, before which ``k`` lines of sight were cast and ``h`` pixels
    had a finite true depth (:func:`sight_lines`): two ranges can run at once."""
    for i in range(start, stop):
        s = seen[i] == 2
        if seen[i] == 1:
            s = not blocked[k]
            k += 1
        z32 = z_true[i]
        zm = np.nan
        if np.isfinite(z32):
            z = np.float64(z32)
            if noisy:
                d = deviates[h] * sigma_px
                d += fb / z
                if step_px > 0:
                    d /= step_px
                    d = np.rint(d)
                    d *= step_px
                zm = fb / d if d > 0 else np.nan
            else:
                zm = z
            h += 1
        if not (s and zm >= lo and zm <= hi):
            zm = np.nan
        z_meas[i] = zm
        left_only[i] = np.isfinite(z32) and not s and z32 >= lo32 and z32 <= hi32


@njit(cache=True)
def grid_rays(col: np.ndarray, row: np.ndarray, R: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Rotated pixel rays ``(x_n R[:, 0] + y_n R[:, 1]) + R[:, 2]`` of an image into ``out``
    ((H*W, 3), row-major, any row stride, e.g. a caster's ray buffer): ``x_n`` per column
    ``col`` (W,), ``y_n`` per row ``row`` (H,), in the arrays' dtype (all one dtype)."""
    W = len(col)
    for r in range(len(row)):
        y = row[r]
        for c in range(W):
            x = col[c]
            i = r * W + c
            for j in range(3):
                g = x * R[j, 0] + y * R[j, 1]
                out[i, j] = g + R[j, 2]
    return out


@njit(cache=True, nogil=True)
def grid_ray_rows(col: np.ndarray, row: np.ndarray, R: np.ndarray, origin: np.ndarray,
                  out: np.ndarray, r0: int, r1: int) -> np.ndarray:
    """:func:`grid_rays` with their origin, in one pass, for image rows ``r0`` to ``r1``:
    ``out`` ((H*W, 6), a caster's ray buffer) gets ``origin`` (3,) in columns 0-2 and the
    rotated pixel ray in columns 3-5 (two row ranges can be written at once)."""
    W = len(col)
    for r in range(r0, r1):
        y = row[r]
        for c in range(W):
            x = col[c]
            i = r * W + c
            for j in range(3):
                out[i, j] = origin[j]
            for j in range(3):
                g = x * R[j, 0] + y * R[j, 1]
                out[i, 3 + j] = g + R[j, 2]
    return out


@njit(cache=True)
def fill_rows(a: np.ndarray, v: np.ndarray) -> None:
    """``a[:] = v``: every row of the (N, k) ``a`` (any row stride) set to ``v`` (k,)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            a[i, j] = v[j]


@njit(cache=True)
def first_hits(t: np.ndarray, prim: np.ndarray, t_max: np.float32, face_index: np.ndarray,
               face: np.ndarray) -> None:
    """A cast's answer in place: ``t`` (float32) NaN where it is not ``<= t_max`` (float32,
    so misses' inf and NaN too), ``face`` the hit primitive ``prim`` through ``face_index``
    (when it is not empty) and -1 on the misses."""
    mapped = len(face_index) > 0
    for i in range(len(t)):
        if t[i] <= t_max:
            face[i] = face_index[prim[i]] if mapped else prim[i]
        else:
            t[i] = np.nan
            face[i] = -1


@njit(cache=True, nogil=True)
def fill_points(depth: np.ndarray, col: np.ndarray, row: np.ndarray, R: np.ndarray,
                t: np.ndarray, out: np.ndarray, r0: int, r1: int, k: int) -> int:
    """:func:`points_from_depth`'s points of image rows ``r0`` to ``r1`` into ``out`` from row
    ``k`` on (the finite depths before row ``r0``: two row ranges can be filled at once);
    returns the next free row."""
    W = len(col)
    for r in range(r0, r1):
        y = row[r]
        for c in range(W):
            z = depth[r * W + c]
            if np.isfinite(z):
                x = col[c]
                for j in range(3):
                    g = x * R[j, 0] + y * R[j, 1]
                    g = g + R[j, 2]
                    out[k, j] = g * z + t[j]
                k += 1
    return k


@njit(cache=True)
def points_from_depth(depth: np.ndarray, col: np.ndarray, row: np.ndarray, R: np.ndarray,
                      t: np.ndarray) -> np.ndarray:
    """(N, 3) float64 points ``((x_n R[:, 0] + y_n R[:, 1]) + R[:, 2]) z + t`` of the finite
    depths z of a row-major image (``depth`` (H*W,)), in pixel order: the rays of
    :func:`grid_rays` scaled by the depth and moved by ``t``, as the NumPy formulation does
    it in three passes."""
    out = np.empty((count_finite(depth), 3))
    fill_points(depth, col, row, R, t, out, 0, len(row), 0)
    return out


__all__ = ["sight_lines", "count_finite", "measure", "grid_rays", "grid_ray_rows", "fill_rows",
           "first_hits", "fill_points", "points_from_depth"]
