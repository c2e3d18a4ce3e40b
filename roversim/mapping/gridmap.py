"""The global 2.5D elevation map: fused from registered local maps, scored against the scene.

Layers over one world-aligned grid of ``resolution`` cells (10 cm by default, as the study's
global maps; ``grid_map`` convention: NaN = unobserved): ``elevation`` (m), ``variance`` (m^2)
and ``count`` (points fused). Cell (row i, column j) covers
``[x0 + j r, x0 + (j+1) r) x [y0 + i r, y0 + (i+1) r)``.

Fusion follows ANYbotics ``elevation_mapping`` (Fankhauser et al. 2014/2018, robot-centric
elevation mapping):
each scan first reduces to one height per cell (the highest point: the top surface, what an
obstacle map needs) with the measurement variance ``point_sigma_m^2``; across scans a cell's
height is updated by a 1-D Kalman filter when the new height lies within ``gate_sigma``
standard deviations of the old one; outside the gate the higher surface wins and the variance
is inflated by the squared mismatch (a disagreement between scans is uncertainty, not noise
to average away).

The error of a map is measured against the true top surface of the scene mesh, rasterised by
vertical rays over the observed cells (the highest hit of ``truth_samples`` x ``truth_samples``
rays per cell, matching the per-cell maximum).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from roversim._open3d import o3d
from roversim.arrays import col_max, col_min
from roversim.geometry import transform_points

if TYPE_CHECKING:
    from roversim.config import GridMapConfig

# the fusion's Mahalanobis gate, in standard deviations: ANYbotics elevation_mapping's 2.5
# (Fankhauser et al.); a new height outside it inflates the cell's variance instead
GATE_SIGMA = 2.5
# measurement standard deviation of one scan's height in a cell: 2 cm, of the order of the
# default stereo pair's depth error in the middle of its footprint (1 cm at 3 m, 4 cm at 6 m)
POINT_SIGMA_M = 0.02
# the true surface of a 10 cm cell is the highest of 3 x 3 vertical rays over it, enough to
# find a rock's top at 3 cm spacing; the scoring's only knob, never set by a scenario or test
TRUTH_SAMPLES = 3
# (the three were the keys gridmap.gate_sigma, point_sigma_m and truth_samples)


@dataclass
class GridMap:
    """A global elevation grid (see the module docstring)."""

    x0: float
    y0: float
    resolution: float
    elevation: np.ndarray
    variance: np.ndarray
    count: np.ndarray
    gate_sigma: float = GATE_SIGMA
    point_sigma_m: float = POINT_SIGMA_M

    @classmethod
    def empty(cls, extent: tuple[float, float, float, float], resolution: float = 0.1,
              gate_sigma: float = GATE_SIGMA, point_sigma_m: float = POINT_SIGMA_M) -> "GridMap":
        """An unobserved map over ``(xmin, xmax, ymin, ymax)`` snapped to the cell lattice."""
        if resolution <= 0:
            raise ValueError("resolution must be positive")
        xmin, xmax, ymin, ymax = extent
        j0, j1 = int(np.floor(xmin / resolution)), int(np.ceil(xmax / resolution))
        i0, i1 = int(np.floor(ymin / resolution)), int(np.ceil(ymax / resolution))
        shape = (max(i1 - i0, 1), max(j1 - j0, 1))
        return cls(j0 * resolution, i0 * resolution, resolution, np.full(shape, np.nan),
                   np.full(shape, np.nan), np.zeros(shape, np.int64), gate_sigma, point_sigma_m)

    @classmethod
    def from_config(cls, cfg: GridMapConfig, extent: tuple[float, float, float, float]) -> "GridMap":
        """From a :class:`roversim.config.GridMapConfig`."""
        return cls.empty(extent, cfg.resolution_m)

    @property
    def shape(self) -> tuple[int, int]:
        return self.elevation.shape

    @property
    def observed(self) -> np.ndarray:
        return self.count > 0

    @property
    def origin_xy_m(self) -> tuple[float, float]:
        return (self.x0, self.y0)

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre x (per column) and y (per row)."""
        ny, nx = self.shape
        r = self.resolution
        return self.x0 + r * (np.arange(nx) + 0.5), self.y0 + r * (np.arange(ny) + 0.5)

    def _scan_cells(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flat cell index, per-cell max height and point count of one scan (inside the map)."""
        # the world lattice's cell less the map's first: the same cell whatever the map's origin
        # (x - x0 rounds differently for each x0, which moved points on a cell edge)
        j = lattice_index(pts[:, 0], self.resolution) - round(self.x0 / self.resolution)
        i = lattice_index(pts[:, 1], self.resolution) - round(self.y0 / self.resolution)
        ny, nx = self.shape
        ok = (i >= 0) & (i < ny) & (j >= 0) & (j < nx) & np.isfinite(pts[:, 2])
        flat = i[ok] * nx + j[ok]
        cells, inv, cnt = np.unique(flat, return_inverse=True, return_counts=True)
        hmax = np.full(len(cells), -np.inf)
        np.maximum.at(hmax, inv, pts[ok, 2])
        return cells, hmax, cnt

    def fuse(self, points_world: np.ndarray) -> int:
        """Fuse one scan of world-frame points; returns the number of cells it touched."""
        pts = np.asarray(points_world, float)
        if len(pts) == 0:
            return 0
        cells, z, cnt = self._scan_cells(pts)
        E, V, C = self.elevation.ravel(), self.variance.ravel(), self.count.ravel()
        r2 = self.point_sigma_m ** 2
        new = C[cells] == 0
        cn = cells[new]
        E[cn], V[cn] = z[new], r2
        co = cells[~new]
        zo = z[~new]
        h, v = E[co], V[co]
        gate = np.abs(zo - h) <= self.gate_sigma * np.sqrt(v + r2)
        k = v / (v + r2)
        kal_h = h + k * (zo - h)
        kal_v = (1.0 - k) * v
        higher = zo > h
        out_h = np.where(higher, zo, h)
        out_v = np.where(higher, r2, v) + (zo - h) ** 2
        E[co] = np.where(gate, kal_h, out_h)
        V[co] = np.where(gate, kal_v, out_v)
        C[cells] += cnt
        return int(len(cells))

    def fuse_maps(self, point_sets: list[np.ndarray], poses: list[np.ndarray]) -> None:
        """Fuse local maps (points in their own frames) placed by ``poses`` (``T_world_map``)."""
        if len(point_sets) != len(poses):
            raise ValueError("one pose per point set")
        for pts, T in zip(point_sets, poses):
            self.fuse(transform_points(np.asarray(T, float), np.asarray(pts, float)))

    def cropped(self, extent: tuple[float, float, float, float]) -> "GridMap":
        """The cells of ``GridMap.empty(extent)``'s lattice, copied (unobserved where this map
        has none): the same map as fusing the same scans onto that extent."""
        out = GridMap.empty(extent, self.resolution, self.gate_sigma, self.point_sigma_m)
        r = self.resolution
        di = int(round((out.y0 - self.y0) / r))
        dj = int(round((out.x0 - self.x0) / r))
        ny, nx = out.shape
        H, W = self.shape
        rs, re_ = max(di, 0), min(di + ny, H)
        cs, ce = max(dj, 0), min(dj + nx, W)
        if rs < re_ and cs < ce:
            dst = (slice(rs - di, re_ - di), slice(cs - dj, ce - dj))
            src = (slice(rs, re_), slice(cs, ce))
            out.elevation[dst] = self.elevation[src]
            out.variance[dst] = self.variance[src]
            out.count[dst] = self.count[src]
        return out

    def to_npz_dict(self) -> dict[str, np.ndarray | float]:
        """Arrays and scalars for ``global_map.npz``."""
        return {"elevation": self.elevation, "variance": self.variance, "count": self.count,
                "resolution_m": float(self.resolution),
                "origin_xy_m": np.array([self.x0, self.y0])}


def lattice_index(v: np.ndarray, resolution: float) -> np.ndarray:
    """The world lattice's cell index of coordinates ``v`` (cell k spans [k r, (k + 1) r))."""
    return np.floor(np.asarray(v, float) / resolution).astype(np.int64)


class GrowingGridMap:
    """A :class:`GridMap` fused scan by scan that grows with the area the scans cover (in
    ``GROW_CHUNK_M`` steps), not with their number; :meth:`result` is the map
    ``GridMap.empty(extent_of(scans, margin))`` + ``fuse_maps`` would give, cell for cell."""

    GROW_CHUNK_M = 8.0

    def __init__(self, resolution: float) -> None:
        self.resolution = resolution
        self.grid: GridMap | None = None
        self.lo = np.array([np.inf, np.inf])  # the scans' xy box
        self.hi = -self.lo

    def fuse(self, points_world: np.ndarray) -> None:
        pts = np.asarray(points_world, float)
        if len(pts) == 0:
            return
        lo, hi = col_min(pts[:, :2]), col_max(pts[:, :2])
        self.lo, self.hi = np.minimum(self.lo, lo), np.maximum(self.hi, hi)
        g = self.grid
        inside = False
        if g is not None:   # in the map's cells, binned as GridMap.fuse bins them
            r = g.resolution
            j0, i0 = round(g.x0 / r), round(g.y0 / r)
            (jl, il), (jh, ih) = lattice_index(lo, r), lattice_index(hi, r)
            inside = jl >= j0 and il >= i0 and jh < j0 + g.shape[1] and ih < i0 + g.shape[0]
        if not inside:
            c = self.GROW_CHUNK_M
            box = (np.floor(self.lo / c) * c, (np.floor(self.hi / c) + 1) * c)
            ext = (float(box[0][0]), float(box[1][0]), float(box[0][1]), float(box[1][1]))
            self.grid = GridMap.empty(ext, self.resolution) if g is None else g.cropped(ext)
        self.grid.fuse(pts)

    def result(self, margin: float = 0.5) -> GridMap:
        """The map over the scans' box plus ``margin`` (``extent_of``'s)."""
        if self.grid is None:
            raise ValueError("nothing fused")
        return self.grid.cropped((self.lo[0] - margin, self.hi[0] + margin,
                                  self.lo[1] - margin, self.hi[1] + margin))


def extent_of(point_sets: list[np.ndarray], poses: list[np.ndarray],
              margin: float = 0.5) -> tuple[float, float, float, float]:
    """The xy box of local maps placed by ``poses``, plus ``margin``."""
    lo = np.array([np.inf, np.inf])
    hi = -lo
    for pts, T in zip(point_sets, poses):
        w = transform_points(np.asarray(T, float), np.asarray(pts, float))[:, :2]
        if len(w):
            lo = np.minimum(lo, col_min(w))
            hi = np.maximum(hi, col_max(w))
    return (lo[0] - margin, hi[0] + margin, lo[1] - margin, hi[1] + margin)


def true_heights(scene: tuple[np.ndarray, np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray],
                 grid: GridMap, mask: np.ndarray | None = None, samples: int = 3) -> np.ndarray:
    """True top-surface height of the scene mesh per cell (NaN outside ``mask`` or no hit).

    ``samples`` x ``samples`` vertical rays per cell, cast down from above the mesh with
    Open3D's ray casting; the highest hit per cell is kept.
    """

    V, F = np.asarray(scene[0]), np.asarray(scene[1])
    mask = grid.observed if mask is None else mask
    out = np.full(grid.shape, np.nan)
    ii, jj = np.nonzero(mask)
    if len(ii) == 0:
        return out
    sc = o3d.t.geometry.RaycastingScene()
    sc.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    r = grid.resolution
    off = (np.arange(samples) + 0.5) / samples
    ox, oy = np.meshgrid(off, off)
    x = grid.x0 + r * (jj[:, None] + ox.ravel()[None, :])
    y = grid.y0 + r * (ii[:, None] + oy.ravel()[None, :])
    z_top = float(V[:, 2].max()) + 1.0
    n = x.size
    rays = np.zeros((n, 6), np.float32)
    rays[:, 0], rays[:, 1], rays[:, 2] = x.ravel(), y.ravel(), z_top
    rays[:, 5] = -1.0
    t = sc.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().reshape(len(ii), -1)
    z = np.where(np.isfinite(t), z_top - t, -np.inf).max(axis=1)
    out[ii, jj] = np.where(np.isfinite(z), z, np.nan)
    return out


def map_error(grid: GridMap,
              scene: tuple[np.ndarray, np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray],
              samples: int = TRUTH_SAMPLES) -> dict[str, float]:
    """RMSE, mean and 95th-percentile absolute error of the elevation over observed cells."""
    truth = true_heights(scene, grid, samples=samples)
    ok = grid.observed & np.isfinite(truth)
    if not ok.any():
        return {"rmse_m": float("nan"), "mean_m": float("nan"), "p95_abs_m": float("nan"),
                "cells": 0}
    e = grid.elevation[ok] - truth[ok]
    return {"rmse_m": float(np.sqrt(np.mean(e ** 2))), "mean_m": float(np.mean(e)),
            "p95_abs_m": float(np.percentile(np.abs(e), 95)), "cells": int(ok.sum())}


__all__ = ["GridMap", "GrowingGridMap", "extent_of", "true_heights", "map_error"]
