"""Stations along a drive: the spacing that gives a target overlap, and the achieved overlap.

**Overlap**, precisely: let W_k be the set of world-aligned square cells of side ``resolution``
(10 cm by default; cell (i, j) = [i r, (i+1) r) x [j r, (j+1) r)) that hold at least one point
of local map k placed in the world by its **true** pose. The overlap of map k with the previous
map is ``|W_k ∩ W_{k-1}| / |W_k|``: the fraction of what map k observed that map k-1 observed
too. The study's consecutive captures overlap by 70 % on a straight drive (NOTES.md).

**Spacing**: :func:`station_spacing` predicts the overlap of two captures a distance s apart on
a straight drive over flat, rock-free ground (the camera's footprint from the exact pinhole,
range-window and left-right rules of the sensor, noise off), averaged over four placements of
the cell grid, and solves overlap(s) = target by bisection. Rocks hide some ground and add their
tops, so the achieved overlap on a rock field differs a little; it is reported per map.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from roversim.mapping.localmap import LocalMap
    from roversim.sensors.camera import CameraModel

_PHASES = ((0.0, 0.0), (0.5, 0.5), (0.25, 0.75), (0.75, 0.25))


def cell_keys(points: np.ndarray, resolution: float = 0.1) -> np.ndarray:
    """One int64 key per point: its world-aligned ``resolution`` cell (i, j) of x, y, packed
    as ``i << 32`` plus ``j``'s low 32 bits (:func:`cell_corners` unpacks it)."""
    ij = _cell_ij(np.asarray(points, float), resolution)
    return (ij[:, 0] << 32) + (ij[:, 1] & 0xFFFFFFFF)


def cell_corners(keys: np.ndarray, resolution: float = 0.1) -> np.ndarray:
    """The (x, y) lower-left corners of the cells of :func:`cell_keys`' keys."""
    keys = np.asarray(keys, np.int64)
    i, j = keys >> 32, keys & 0xFFFFFFFF
    j = np.where(j >= 2 ** 31, j - 2 ** 32, j)  # the signed low half
    return resolution * np.column_stack([i, j]).astype(float)


def observed_cells(points_world: np.ndarray, resolution: float = 0.1) -> np.ndarray:
    """Sorted unique int64 keys (:func:`cell_keys`) of the cells holding at least one point."""
    pts = np.asarray(points_world, float)
    if len(pts) == 0:
        return np.zeros(0, np.int64)
    return np.unique(cell_keys(pts, resolution))


def cell_overlap(cells_k: np.ndarray, cells_prev: np.ndarray) -> float:
    """``|W_k ∩ W_prev| / |W_k|`` for two outputs of :func:`observed_cells` (NaN if W_k empty)."""
    if len(cells_k) == 0:
        return float("nan")
    return float(len(np.intersect1d(cells_k, cells_prev, assume_unique=True)) / len(cells_k))


def overlap_fraction(map_k: LocalMap, map_prev: LocalMap, resolution: float = 0.1,
                     which: str = "true") -> float:
    """Achieved overlap of local map ``map_k`` with ``map_prev`` (poses ``which``: true/odom)."""
    return cell_overlap(observed_cells(map_k.points_world(which), resolution),
                        observed_cells(map_prev.points_world(which), resolution))


def flat_ground_points(model: CameraModel, base_height_m: float) -> np.ndarray:
    """Base-frame points the camera measures on flat ground ``base_height_m`` below the base.

    Exact pinhole rays, the matcher's depth window and the left-right image-border rule of
    :class:`roversim.sensors.DepthCamera` (no occluders on flat ground), noise off; one frame
    per pan angle of the mast (``CameraModel.pans_rad``), joined.
    """
    u_left = model.pixel_dirs()[:, 0] * model.f_px + model.cx
    parts = []
    for pan in model.pans_rad:
        T = model.mount(None, pan)
        dirs = model.pixel_dirs() @ T[:3, :3].T  # ray parameter = depth z
        C = T[:3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(dirs[:, 2] < 0, (-base_height_m - C[2]) / dirs[:, 2], np.nan)
            ok = ((z >= model.min_range_m) & (z <= model.max_range_m)
                  & (u_left - model.f_px * model.baseline_m / z >= 0.0))
        parts.append(C + dirs[ok] * z[ok, None])
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def predicted_overlap(model: CameraModel, base_height_m: float, spacing_m: float, resolution: float = 0.1,
                      _pts: np.ndarray | None = None) -> float:
    """Overlap of two flat-ground captures ``spacing_m`` apart along the heading."""
    pts = flat_ground_points(model, base_height_m) if _pts is None else _pts
    return _ShiftedOverlap(pts, resolution)(spacing_m)


class _ShiftedOverlap:
    """:func:`cell_overlap` of a flat-ground capture shifted by ``s`` along x with itself, per
    grid phase, averaged. The cells are counted on a dense grid over both captures: the same
    counts as sorted unique keys, a fraction of the time (the bisection of
    :func:`station_spacing` asks ~11 spacings). What does not depend on ``s`` is kept: each
    phase's x coordinates, and the rows j (a shift along x leaves them alone)."""

    def __init__(self, pts: np.ndarray, resolution: float) -> None:
        self.res = resolution
        self.phases = []
        for fx, fy in _PHASES:
            x = pts[:, 0] + fx * resolution  # the x of ``pts + [fx res, fy res, 0]``
            before = _cell_ij(pts + [fx * resolution, fy * resolution, 0.0], resolution)
            j = before[:, 1] - int(before[:, 1].min())
            nj = int(j.max()) + 1
            i = before[:, 0]
            self.phases.append((x, j, nj, i * nj + j, int(i.min()), int(i.max())))

    def __call__(self, s: float) -> float:
        vals = []
        for x, j, nj, key_before, i_min, i_max in self.phases:
            i_cur = np.floor((x + s) / self.res).astype(np.int64)
            lo = min(i_min, int(i_cur.min()))
            ni = max(i_max, int(i_cur.max())) - lo + 1
            grid = np.zeros(ni * nj, np.uint8)
            grid[key_before - lo * nj] = 1
            mine = np.zeros_like(grid)
            mine[i_cur * nj + j - lo * nj] = 1
            n_cur = int(np.count_nonzero(mine))
            vals.append(float("nan") if n_cur == 0 else
                        float(np.count_nonzero(mine & grid)) / n_cur)
        return float(np.mean(vals))


def _cell_ij(points: np.ndarray, resolution: float) -> np.ndarray:
    """(N, 2) int64 cell indices (i, j) of x, y: what :func:`cell_keys` packs."""
    return np.floor(points[:, :2] / resolution).astype(np.int64)


def station_spacing(model: CameraModel, target_overlap: float = 0.7, base_height_m: float = 0.0,
                    resolution: float = 0.1, tol_m: float = 0.005) -> float:
    """Distance between stations for ``target_overlap`` on a straight drive over flat ground.

    ``base_height_m`` is the height of the base-link origin above the ground when the rover
    stands on it. Raises ValueError when the camera sees no ground.
    """
    if not 0.0 < target_overlap < 1.0:
        raise ValueError("target_overlap must lie in (0, 1)")
    pts = flat_ground_points(model, base_height_m)
    if len(pts) == 0:
        raise ValueError("the camera sees no ground within its range window")
    lo, hi = 0.0, float(np.ptp(pts[:, 0])) + 2 * resolution  # overlap(hi) = 0
    overlap = _ShiftedOverlap(pts, resolution)
    while hi - lo > tol_m:
        mid = 0.5 * (lo + hi)
        if overlap(mid) > target_overlap:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def station_distances(total_m: float, spacing_m: float) -> np.ndarray:
    """Distances along the drive where the rover stops: 0, s, 2s, ... up to ``total_m``."""
    if spacing_m <= 0:
        raise ValueError("spacing must be positive")
    n = int(math.floor(total_m / spacing_m + 1e-9))
    return spacing_m * np.arange(n + 1)


def footprint_extent(model: CameraModel, base_height_m: float) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the flat-ground footprint in the base frame."""
    pts = flat_ground_points(model, base_height_m)
    return (float(pts[:, 0].min()), float(pts[:, 0].max()), float(pts[:, 1].min()),
            float(pts[:, 1].max()))


__all__ = ["cell_keys", "cell_corners", "observed_cells", "cell_overlap", "overlap_fraction",
           "flat_ground_points", "predicted_overlap", "station_spacing", "station_distances",
           "footprint_extent"]
