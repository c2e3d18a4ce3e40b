"""Keep the obstacles, drop the flat ground: the points that constrain a map-to-map registration.

On lunar plains most of a local map is nearly flat ground. Flat ground fixes height, roll and
pitch but says nothing about x, y and yaw; worse, two captures from one camera share their pixel
sampling pattern, so nearest-neighbour residuals on the ground are smallest when the footprints
coincide and pull every point-based method towards that wrong pose (docs/registration.md).
Rocks carry the horizontal information. The local ground is estimated as a low quantile of the
heights in each ``cell_m`` square of the level frame (robust to the rocks standing in it), and
the points more than ``min_height_m`` above it are kept. The ground is taken as level within a
cell: on slopes steeper than about ``min_height_m / cell_m`` (3 degrees for 5 cm in 1 m cells)
the upper side of each cell survives as "obstacle" (a limitation, tested).
"""

from __future__ import annotations

import numpy as np

from roversim.arrays import col_max, col_min

# The local ground: the GROUND_QUANTILE of the heights in each GROUND_CELL_M square. Former
# scenario keys (registration.ground_*, mapping.ground_*) that no scenario or test set; the
# values are those of the rock-point measurements of docs/registration.md.
GROUND_CELL_M = 1.0
GROUND_QUANTILE = 0.2


def above_ground(points: np.ndarray, min_height_m: float, cell_m: float = GROUND_CELL_M,
                 quantile: float = GROUND_QUANTILE,
                 reference: np.ndarray | None = None) -> np.ndarray:
    """The points (level frame, z up) more than ``min_height_m`` above the local ground.

    The ground of each cell is estimated from ``reference`` (default: the points themselves),
    e.g. an evenly thinned copy of a dense map: the quantile is then taken over an even spatial
    sample rather than over pixels (which crowd near the camera), and filtering 276k raw points
    costs a table look-up instead of a sort (about 40 ms per map here). Points in a cell that
    holds no reference point are not kept.
    """
    pts = np.asarray(points, float)
    if min_height_m <= 0.0 or len(pts) == 0:
        return pts
    ref = pts if reference is None else np.asarray(reference, float)
    if len(ref) == 0:
        return pts[:0]
    lo = np.floor(col_min(ref[:, :2]) / cell_m)
    ij_r = (np.floor(ref[:, :2] / cell_m) - lo).astype(np.int64)
    nx, ny = (int(v) + 1 for v in col_max(ij_r))
    cell = ij_r[:, 0] * ny + ij_r[:, 1]
    order = np.lexsort((ref[:, 2], cell))
    c = cell[order]
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    counts = np.diff(np.r_[starts, len(c)])
    ground = ref[order[starts + np.floor(quantile * (counts - 1)).astype(np.int64)], 2]
    # a kept point stands higher than the lowest ground plus the cut: test that first, on one
    # column, so the cell look-up runs on the few candidates (most of a map is ground)
    cand = pts[pts[:, 2] > ground.min() + min_height_m]
    ij = np.floor(cand[:, :2] / cell_m) - lo
    inside = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
    cand, ij = cand[inside], ij[inside].astype(np.int64)
    table = np.full(nx * ny, np.inf)
    table[c[starts]] = ground
    return cand[cand[:, 2] > table[ij[:, 0] * ny + ij[:, 1]] + min_height_m]
