"""Lines of sight proven clear without casting them: the rocks' boxes seen from the right camera.

A depth frame's left-right check asks, for every pixel the right camera can see, whether its
line of sight to the surface point is clear (``roversim.sensors.depth``). On a level plain
almost all of them are: in the default Surveyor VII frames 88-98 % of them miss every rock's
bounding box. Such a segment is clear whatever the rock's triangles are, so it needs no cast.

The proof, per frame, on a scene whose ground is one horizontal plane and whose other
triangles belong to rocks (``owner >= 0``):

- a segment both of whose ends lie above the plane (by ``PLANE_MARGIN_M``) cannot cross it;
- a segment from the right camera ``C`` to a point whose right-image pixel is ``(u, v)`` can
  cross a rock's box only at a point ``X`` of the box that projects to ``(u, v)`` and lies at
  least the box's distance ``D`` from ``C``. Each box is projected into a coarse grid of the
  right image, each cell keeping the nearest such ``D``: a segment shorter than its cell's ``D``
  misses every box. ``X`` is in the camera's field of view, where ``|X| <= kappa z`` (``kappa``
  the norm of ``(x_n, y_n, 1)`` at the image corners), so only the part of the box with
  ``z >= D / kappa`` is projected: boxes beside or behind the camera stay bounded.

The boxes are the rocks' vertex bounds widened by ``BOX_MARGIN_M`` (1 mm, against Embree's
float32 coordinates at about 1e-6 m), the distances shortened by the same margin. The test is
one-sided: a segment it cannot prove clear is cast, as before; a frame is bit for bit the frame
that casts them all (``tests/test_sensors.py``). Culling occlusion queries by bounding volumes
is the standard device of ray tracing (Akenine-Moller, Haines and Hoffman, *Real-Time
Rendering*, 4th ed., 2018, ch. 19 and 22).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

BOX_MARGIN_M = 1e-3     # rock boxes widened, distances shortened, by this much
PLANE_MARGIN_M = 1e-4   # a segment's ends must be this far above the ground plane
PX_MARGIN = 0.01        # boxes' projections widened by this many pixels
GRID_COLUMNS = 80       # cells across the right image (square cells of W // 80 pixels, >= 2)


@dataclass(frozen=True)
class RockBoxes:
    """The rocks' bounding boxes (world frame, widened by ``BOX_MARGIN_M``) over a ground plane
    ``z = plane_z``: everything :func:`nearest_boxes` needs about a scene."""

    lo: np.ndarray  # (n, 3)
    hi: np.ndarray  # (n, 3)
    plane_z: float

    @classmethod
    def of_scene(cls, V: np.ndarray, F: np.ndarray, owner: np.ndarray | None) -> "RockBoxes | None":
        """The boxes of a scene ``(V, F, owner)`` (owner: rock index per face, -1 ground), or
        None where the proof does not apply: no owners, or a ground that is not one
        horizontal plane (relief, craters)."""
        if owner is None or len(F) == 0:
            return None
        V, F, owner = np.asarray(V, float), np.asarray(F, np.int64), np.asarray(owner, np.int64)
        ground = F[owner < 0].ravel()
        if len(ground) == 0:
            return None
        z = V[ground, 2]
        if z.min() != z.max():
            return None
        n = int(owner.max()) + 1 if owner.max() >= 0 else 0
        lo, hi = _face_bounds(V, F, owner, n)
        used = np.isfinite(lo[:, 0])
        return cls(lo[used] - BOX_MARGIN_M, hi[used] + BOX_MARGIN_M, float(z[0]))


@njit(cache=True)
def _face_bounds(V: np.ndarray, F: np.ndarray, owner: np.ndarray, n: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per rock index 0..n-1 the bounds (lo, hi) of its faces' vertices (inf where none)."""
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    for f in range(len(F)):
        r = owner[f]
        if r < 0:
            continue
        for a in range(3):
            v = F[f, a]
            for j in range(3):
                x = V[v, j]
                if x < lo[r, j]:
                    lo[r, j] = x
                if x > hi[r, j]:
                    hi[r, j] = x
    return lo, hi


def grid_cell_px(width: int) -> int:
    """Pixels per side of a cell of the right image's grid."""
    return max(2, width // GRID_COLUMNS)


def corner_norm(f_px: float, cx: float, cy: float, width: int, height: int) -> float:
    """``kappa``: the largest ``|(x_n, y_n, 1)|`` over the image (at its corners)."""
    x = max(abs(cx), abs(width - cx)) / f_px
    y = max(abs(cy), abs(height - cy)) / f_px
    return math.sqrt(1.0 + x * x + y * y)


@njit(cache=True)
def nearest_boxes(lo: np.ndarray, hi: np.ndarray, C: np.ndarray, Rt: np.ndarray, f: float,
                  cx: float, cy: float, width: int, height: int, kappa: float, reach: float,
                  cell: int, grid: np.ndarray) -> None:
    """Fill ``grid`` ((ceil(H / cell), ceil(W / cell)) float32) with, per cell of the right
    image, the nearest distance from the right camera ``C`` (world) to a box whose part in the
    field of view projects into the cell, less ``BOX_MARGIN_M`` (inf: no box). ``Rt`` turns
    world offsets into the right camera's optical frame; boxes farther than ``reach`` are
    left out (no segment is that long). A camera inside (or within 2 mm of) a box: 0
    everywhere, nothing proven."""
    grid[:, :] = np.inf
    gh, gw = grid.shape
    q = np.empty((8, 3))
    for b in range(len(lo)):
        d2 = 0.0
        for j in range(3):
            t = max(lo[b, j] - C[j], 0.0, C[j] - hi[b, j])
            d2 += t * t
        D = math.sqrt(d2)
        if D > reach:
            continue
        if D <= 2.0 * BOX_MARGIN_M:
            grid[:, :] = 0.0
            return
        for c in range(8):
            p0 = (hi[b, 0] if c & 1 else lo[b, 0]) - C[0]
            p1 = (hi[b, 1] if c & 2 else lo[b, 1]) - C[1]
            p2 = (hi[b, 2] if c & 4 else lo[b, 2]) - C[2]
            for j in range(3):
                q[c, j] = Rt[j, 0] * p0 + Rt[j, 1] * p1 + Rt[j, 2] * p2
        zlo = D / kappa
        umin = vmin = np.inf
        umax = vmax = -np.inf
        for c in range(8):          # corners in the part z >= zlo
            if q[c, 2] >= zlo:
                x, y = q[c, 0] / q[c, 2], q[c, 1] / q[c, 2]
                umin, umax, vmin, vmax = min(umin, x), max(umax, x), min(vmin, y), max(vmax, y)
        for c in range(8):          # edges through the plane z = zlo
            for bit in (1, 2, 4):
                if c & bit:
                    continue
                e = c | bit
                za, zb = q[c, 2] - zlo, q[e, 2] - zlo
                if (za < 0.0) != (zb < 0.0):
                    s = za / (za - zb)
                    x = (q[c, 0] + s * (q[e, 0] - q[c, 0])) / zlo
                    y = (q[c, 1] + s * (q[e, 1] - q[c, 1])) / zlo
                    umin, umax, vmin, vmax = min(umin, x), max(umax, x), min(vmin, y), max(vmax, y)
        if umin > umax:
            continue                # no part of the box in front of the camera at z >= zlo
        u0, u1 = f * umin + cx - PX_MARGIN, f * umax + cx + PX_MARGIN
        v0, v1 = f * vmin + cy - PX_MARGIN, f * vmax + cy + PX_MARGIN
        if u1 < 0.0 or v1 < 0.0 or u0 > width or v0 > height:
            continue
        c0, c1 = max(0, int(math.floor(u0 / cell))), min(gw - 1, int(math.floor(u1 / cell)))
        r0, r1 = max(0, int(math.floor(v0 / cell))), min(gh - 1, int(math.floor(v1 / cell)))
        near = np.float32(D - BOX_MARGIN_M)
        for r in range(r0, r1 + 1):
            for c in range(c0, c1 + 1):
                if near < grid[r, c]:
                    grid[r, c] = near


__all__ = ["RockBoxes", "nearest_boxes", "grid_cell_px", "corner_norm", "BOX_MARGIN_M",
           "PLANE_MARGIN_M"]
