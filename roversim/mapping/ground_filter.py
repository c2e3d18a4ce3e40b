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

from roversim.arrays import col_min


def above_ground(points: np.ndarray, min_height_m: float, cell_m: float = 1.0,
                 quantile: float = 0.2) -> np.ndarray:
    """The points (level frame, z up) more than ``min_height_m`` above the local ground."""
    pts = np.asarray(points, float)
    if min_height_m <= 0.0 or len(pts) == 0:
        return pts
    ij = np.floor(pts[:, :2] / cell_m).astype(np.int64)
    ij -= col_min(ij)
    cell = ij[:, 0] * (int(ij[:, 1].max()) + 1) + ij[:, 1]
    order = np.lexsort((pts[:, 2], cell))
    c = cell[order]
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    counts = np.diff(np.r_[starts, len(c)])
    ground = pts[order[starts + np.floor(quantile * (counts - 1)).astype(np.int64)], 2]
    g = np.empty(len(pts))
    g[order] = np.repeat(ground, counts)
    return pts[pts[:, 2] > g + min_height_m]
