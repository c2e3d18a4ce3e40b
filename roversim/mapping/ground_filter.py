"""Keep the obstacles, drop the ground: the points that constrain a map-to-map registration.

On lunar plains most of a local map is ground. Ground fixes height, roll and pitch but says
little about x, y and yaw; worse, two captures from one camera share their pixel sampling
pattern, so nearest-neighbour residuals on flat ground are smallest when the footprints
coincide and pull every point-based method towards that wrong pose (docs/registration.md).
Rocks carry the horizontal information. The points more than ``min_height_m`` above the local
ground are kept; the local ground of each ``cell_m`` square of the level frame is estimated in
one of two ways (``method``):

- ``plane`` (default): a plane fitted by least squares to the cell's lowest points and refitted
  on the points near and below it (rocks stand above the ground, so they are one-sided
  outliers: the first fit takes the cell's lowest ``START_QUANTILE``, a strip of ground even on
  a slope or beside a rock filling most of the cell; each refit the points within
  ``TRIM_SIGMA`` residual RMS above the plane). Holds on slopes and crater walls, which a level
  ground would count as rock (a 1 m cell on an 8 deg slope spans 14 cm of height);
- ``quantile``: a low quantile of the heights in each cell, the ground taken as level within the
  cell (on slopes steeper than about ``min_height_m / cell_m``, 3 degrees for 5 cm in 1 m cells,
  the upper side of each cell survives as "obstacle").
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numba import njit

from roversim.arrays import col_max, col_min

# The local ground per GROUND_CELL_M square: former scenario keys (registration.ground_*,
# mapping.ground_*) that no scenario or test set; the quantile is that of the rock-point
# measurements of docs/registration.md, the plane's cell and trimming those of its ground
# separation measurements.
GROUND_CELL_M = 1.0
GROUND_QUANTILE = 0.2
PLANE_CELL_M = 0.5
TRIM_SIGMA = 2.5  # a refit keeps the points within this many residual RMS above the plane
TRIM_FLOOR_M = 0.01  # ... and never fewer than those within 1 cm of it
START_QUANTILE = 0.3  # the first fit: the cell's lowest 30 % of points
PLANE_ITERATIONS = 3
MIN_PLANE_POINTS = 8  # a cell with fewer reference points falls back to its quantile height
LEVEL_TILT_DEG = 1.5  # ``auto``: a map whose ground tilts more than this (median) gets the plane
GroundMethod = Literal["plane", "quantile"]
GROUND_METHODS: tuple[str, ...] = ("plane", "quantile")


def above_ground(points: np.ndarray, min_height_m: float, cell_m: float | None = None,
                 quantile: float = GROUND_QUANTILE, reference: np.ndarray | None = None,
                 method: GroundMethod = "plane") -> np.ndarray:
    """The points (level frame, z up) more than ``min_height_m`` above the local ground.

    The ground of each cell (``cell_m``, default ``PLANE_CELL_M`` for ``plane`` and
    ``GROUND_CELL_M`` for ``quantile``) is estimated from ``reference`` (default: the points
    themselves), e.g. an evenly thinned copy of a dense map: the estimate then rests on an even
    spatial sample rather than on pixels (which crowd near the camera), and filtering 276k raw
    points costs a table look-up. Points in a cell that holds no reference point are not kept.
    """
    pts = np.asarray(points, float)
    if min_height_m <= 0.0 or len(pts) == 0:
        return pts
    ref = pts if reference is None else np.asarray(reference, float)
    if len(ref) == 0:
        return pts[:0]
    if method not in GROUND_METHODS:
        raise ValueError(f"ground method {method!r}; allowed: {', '.join(GROUND_METHODS)}")
    cell_m = (PLANE_CELL_M if method == "plane" else GROUND_CELL_M) if cell_m is None else cell_m
    lo, nx, ny, _, planes = cell_planes(ref, cell_m, quantile, fit=method == "plane")
    # a kept point stands higher than the lowest ground plus the cut (a plane spans at most
    # half a cell times its slope either way): test that first, so the cell look-up runs on
    # the few candidates (most of a map is ground)
    seen = np.isfinite(planes[:, 0])
    reach = 0.5 * cell_m * (np.abs(planes[seen, 1]) + np.abs(planes[seen, 2]))
    floor = float(np.min(planes[seen, 0] - reach)) if seen.any() else np.inf
    cand = pts[pts[:, 2] > floor + min_height_m]
    ij = np.floor(cand[:, :2] / cell_m) - lo
    inside = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
    cand, ij = cand[inside], ij[inside].astype(np.int64)
    k = ij[:, 0] * ny + ij[:, 1]
    pl = planes[k]
    u = cand[:, 0] - (lo[0] + ij[:, 0] + 0.5) * cell_m
    v = cand[:, 1] - (lo[1] + ij[:, 1] + 0.5) * cell_m
    height = cand[:, 2] - (pl[:, 0] + pl[:, 1] * u + pl[:, 2] * v)
    return cand[np.isfinite(pl[:, 0]) & (height > min_height_m)]


def cell_planes(ref: np.ndarray, cell_m: float, quantile: float, fit: bool
                 ) -> tuple[np.ndarray, int, int, np.ndarray, np.ndarray]:
    """The local ground of ``ref`` on the ``cell_m`` lattice from ``lo`` (cell (i, j) is
    ``i * ny + j``): ``(lo, nx, ny, cell of each point, planes)`` with, per cell, the height at
    its centre and the slopes along x and y; the level ``quantile`` height (slopes 0), refined
    by the trimmed plane fit of the module docstring with ``fit``; inf where a cell is empty."""
    lo = np.floor(col_min(ref[:, :2]) / cell_m)
    ij = (np.floor(ref[:, :2] / cell_m) - lo).astype(np.int64)
    nx, ny = (int(v) + 1 for v in col_max(ij))
    cell = ij[:, 0] * ny + ij[:, 1]
    planes = np.zeros((nx * ny, 3))
    planes[:, 0] = _quantile_ground(ref[:, 2], cell, nx * ny, quantile)
    if fit:
        u = ref[:, 0] - (lo[0] + ij[:, 0] + 0.5) * cell_m
        v = ref[:, 1] - (lo[1] + ij[:, 1] + 0.5) * cell_m
        start = ref[:, 2] <= _quantile_ground(ref[:, 2], cell, nx * ny, START_QUANTILE)[cell]
        planes = _plane_ground(u, v, ref[:, 2], cell, nx * ny, planes, start)
    return lo, nx, ny, cell, planes


def _quantile_ground(z: np.ndarray, cell: np.ndarray, n_cells: int, quantile: float
                     ) -> np.ndarray:
    """The ``quantile`` of the heights of each cell (inf where a cell holds no point): the
    height of rank ``floor(quantile * (count - 1))`` among the cell's sorted heights."""
    return _cell_order_statistic(np.ascontiguousarray(z, dtype=np.float64),
                                 np.ascontiguousarray(cell, dtype=np.int64), int(n_cells),
                                 float(quantile))


@njit(cache=True)
def _cell_order_statistic(z: np.ndarray, cell: np.ndarray, n_cells: int, quantile: float
                          ) -> np.ndarray:
    """Per cell, the height of rank ``floor(quantile * (count - 1))``: the points grouped by a
    counting sort, each cell's rank found by selection (a map's 276,000 raw points in a few ms, where a
    NumPy lexsort of (cell, height) took 23)."""
    start = np.zeros(n_cells + 1, np.int64)
    for c in cell:
        start[c + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    grouped = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        c = cell[i]
        grouped[fill[c]] = z[i]
        fill[c] += 1
    out = np.full(n_cells, np.inf)
    for c in range(n_cells):
        a, b = start[c], start[c + 1]
        if b > a:
            k = int(np.floor(quantile * (b - a - 1)))
            out[c] = np.partition(grouped[a:b], k)[k]
    return out


def _plane_ground(u: np.ndarray, v: np.ndarray, z: np.ndarray, cell: np.ndarray, n_cells: int,
                  planes: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Per-cell planes ``z = a + b u + c v`` (u, v from the cell centre) by trimmed least
    squares from the points ``start`` (module docstring); cells with too few points keep
    ``planes``' level quantile."""
    keep = start
    out = planes.copy()
    for it in range(PLANE_ITERATIONS + 1):
        w = keep.astype(float)

        def s(x: np.ndarray, w: np.ndarray = w) -> np.ndarray:
            return np.bincount(cell, weights=x * w, minlength=n_cells)

        n, su, sv, sz = s(np.ones_like(z)), s(u), s(v), s(z)
        A = np.empty((n_cells, 3, 3))
        A[:, 0] = np.stack([n, su, sv], axis=1)
        A[:, 1] = np.stack([su, s(u * u), s(u * v)], axis=1)
        A[:, 2] = np.stack([sv, s(u * v), s(v * v)], axis=1)
        rhs = np.stack([sz, s(u * z), s(v * z)], axis=1)
        good = (n >= MIN_PLANE_POINTS) & (np.abs(np.linalg.det(A)) > 1e-18 * np.maximum(n, 1) ** 3)
        sol = out.copy()
        if good.any():
            sol[good] = np.linalg.solve(A[good], rhs[good][..., None])[..., 0]
        out = np.where(good[:, None], sol, out)
        if it == PLANE_ITERATIONS:
            break
        pl = out[cell]
        r = z - (pl[:, 0] + pl[:, 1] * u + pl[:, 2] * v)
        rms = np.sqrt(np.bincount(cell, weights=r * r * keep, minlength=n_cells)
                      / np.maximum(np.bincount(cell, weights=keep.astype(float),
                                               minlength=n_cells), 1.0))
        keep = r <= np.maximum(TRIM_SIGMA * rms[cell], TRIM_FLOOR_M)
    return out


def ground_shape(points: np.ndarray, cell_m: float = PLANE_CELL_M) -> tuple[float, float]:
    """(tilt, relief) in degrees of a map's ground (level frame), from its local ground planes:
    the median tilt of the planes (a slope or an incline shows here) and the median angle of
    each plane from the planes' median normal (rolling ground shows here, a uniform incline not).
    About 0.2-0.3 deg each on a flat plain (the stereo noise); the medians, so the cells a rock
    fills do not count. The relief says how much the ground itself can tell a registration
    about x, y and yaw."""
    ref = np.asarray(points, float)
    if len(ref) < MIN_PLANE_POINTS:
        return 0.0, 0.0
    _, nx, ny, cell, planes = cell_planes(ref, cell_m, GROUND_QUANTILE, fit=True)
    fitted = np.bincount(cell, minlength=nx * ny) >= MIN_PLANE_POINTS
    if not fitted.any():
        return 0.0, 0.0
    b, c = planes[fitted, 1], planes[fitted, 2]
    tilt = float(np.degrees(np.arctan(np.median(np.hypot(b, c)))))
    normals = np.column_stack([-b, -c, np.ones_like(b)])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mean = np.median(normals, axis=0)
    mean /= np.linalg.norm(mean)
    relief = float(np.degrees(np.median(np.arccos(np.clip(normals @ mean, -1.0, 1.0)))))
    return tilt, relief
