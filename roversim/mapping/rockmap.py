"""Rocks detected in a fused elevation map: a per-cell rock flag and a list of rocks.

A cell is a **rock cell** when it is observed and its elevation stands more than
``min_height_m`` above the local ground (a per-cell threshold, not a blob test). The local
ground is a height at the centre of each ``ground_block_m`` square, interpolated bilinearly
between block centres and extrapolated beyond the outer ones, so the ground follows slopes:
on level ground the median elevation of the block's observed cells (a rock covering less than
half a block does not raise it); where the map's ground tilts by more than
``ground_filter.LEVEL_TILT_DEG`` a plane fitted to the block's observed cells, trimmed of the
cells standing above it, evaluated at the centre. On a slope the median is the height at the
middle of the observed part, not at the block's centre: a block a map's edge cuts in half is
off by slope x 0.5 m (9 cm on 10 deg), which flagged the bare uphill edge of every map. The
rocks are the 8-connected blobs of rock cells (``rocks_detected.csv``): the centroid of their
cells, the diameter of the circle of their area, the highest cell's height above the ground.

A 5 cm threshold is 2.5 times the fused map's per-cell height error (``POINT_SIGMA_M``, 2 cm),
the fusion's own gate; it was set by that argument, not by measuring detection scores.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.interpolate import RegularGridInterpolator

from roversim.io import atomic_writer
from roversim.mapping.gridmap import GridMap
from roversim.mapping.ground_filter import LEVEL_TILT_DEG, cell_planes, ground_shape

ROCK_COLUMNS = ("id", "x_m", "y_m", "diameter_m", "height_m", "cells")


@dataclass(frozen=True)
class DetectedRock:
    """One blob of rock cells: centroid (world, m), equivalent diameter, height above ground."""

    x_m: float
    y_m: float
    diameter_m: float
    height_m: float
    cells: int


@dataclass
class RockMap:
    """The rock layer of a :class:`GridMap`: ground (m, NaN where unknown), height above it,
    the per-cell flag and the detected rocks."""

    ground: np.ndarray
    height: np.ndarray
    flag: np.ndarray
    rocks: list[DetectedRock] = field(default_factory=list)


def local_ground(grid: GridMap, block_m: float) -> np.ndarray:
    """The local ground of every cell (module docstring); NaN everywhere when nothing is
    observed. Blocks with no observed cell between observed ones take the nearest observed
    block's median."""
    E = np.where(grid.observed, grid.elevation, np.nan)
    ny, nx = E.shape
    b = max(int(round(block_m / grid.resolution)), 1)
    # blocks on the world lattice (multiples of b cells from the origin), not on the grid's
    # corner: the same cells make the same blocks whatever box a map is fused on
    r0 = int(round(grid.y0 / grid.resolution)) % b
    c0 = int(round(grid.x0 / grid.resolution)) % b
    by, bx = -(-(ny + r0) // b), -(-(nx + c0) // b)
    pad = np.full((by * b, bx * b), np.nan)
    pad[r0:r0 + ny, c0:c0 + nx] = E
    blocks = pad.reshape(by, b, bx, b).transpose(0, 2, 1, 3).reshape(by, bx, b * b)
    seen = np.isfinite(blocks).any(axis=2)
    if not seen.any():
        return np.full(E.shape, np.nan)
    # only the blocks between the outermost observed ones: the ground beyond them is
    # extrapolated from the observed blocks, whatever empty margin the box has
    rs, cs = np.flatnonzero(seen.any(axis=1)), np.flatnonzero(seen.any(axis=0))
    q0, p0 = int(rs[0]), int(cs[0])
    seen = seen[q0:rs[-1] + 1, p0:cs[-1] + 1]
    blocks = blocks[q0:rs[-1] + 1, p0:cs[-1] + 1]
    med = np.full(seen.shape, np.nan)
    med[seen] = np.nanmedian(blocks[seen], axis=1)
    xc, yc = grid.centers()
    ok = np.isfinite(E)
    pts = np.column_stack([np.broadcast_to(xc[None, :], E.shape)[ok],
                           np.broadcast_to(yc[:, None], E.shape)[ok], E[ok]])
    if ground_shape(pts)[0] > LEVEL_TILT_DEG:
        # the ground filter's trimmed plane per block (its cells on the same world lattice),
        # its median where a block holds too few cells to fit
        lo, _, n_rows, _, planes = cell_planes(pts, b * grid.resolution, 0.5, fit=True)
        qq, pp = np.nonzero(seen)
        bx0 = (int(round(grid.x0 / grid.resolution)) - c0) // b + p0 - int(lo[0])
        by0 = (int(round(grid.y0 / grid.resolution)) - r0) // b + q0 - int(lo[1])
        med[qq, pp] = planes[(bx0 + pp) * n_rows + by0 + qq, 0]
    if not seen.all():  # fill empty blocks inside from the nearest observed one
        _, (ii, jj) = ndimage.distance_transform_edt(~seen, return_indices=True)
        med = med[ii, jj]
    # bilinear between block centres (cell k of block q sits at (k + 0.5) / b - 0.5 block
    # units), extrapolated linearly beyond the outer centres, so the edges follow a slope too
    axes = [np.arange(n_, dtype=float) if n_ > 1 else np.array([0.0, 1.0]) for n_ in med.shape]
    vals = med
    for ax in (0, 1):
        if med.shape[ax] == 1:
            vals = np.repeat(vals, 2, axis=ax)
    f = RegularGridInterpolator(axes, vals, method="linear", bounds_error=False, fill_value=None)
    rows = (np.arange(ny) + r0 + 0.5) / b - 0.5 - q0
    cols = (np.arange(nx) + c0 + 0.5) / b - 0.5 - p0
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    return f(np.stack([rr.ravel(), cc.ravel()], axis=1)).reshape(ny, nx)


def detect_rocks(grid: GridMap, min_height_m: float = 0.05, ground_block_m: float = 2.0
                 ) -> RockMap:
    """The rock layer of ``grid`` (module docstring)."""
    ground = local_ground(grid, ground_block_m)
    height = np.where(grid.observed, grid.elevation - ground, np.nan)
    with np.errstate(invalid="ignore"):
        flag = grid.observed & (height > min_height_m)
    labels, n = ndimage.label(flag, structure=np.ones((3, 3), bool))
    rocks: list[DetectedRock] = []
    if n:
        idx = np.arange(1, n + 1)
        xc, yc = grid.centers()
        ii, jj = np.nonzero(labels)
        lab = labels[ii, jj]
        cnt = np.bincount(lab, minlength=n + 1)[1:]
        sx = np.bincount(lab, weights=xc[jj], minlength=n + 1)[1:]
        sy = np.bincount(lab, weights=yc[ii], minlength=n + 1)[1:]
        top = ndimage.maximum(np.nan_to_num(height, nan=-np.inf), labels, idx)
        area = cnt * grid.resolution ** 2
        rocks = [DetectedRock(float(sx[k] / cnt[k]), float(sy[k] / cnt[k]),
                              float(2.0 * np.sqrt(area[k] / np.pi)), float(top[k]), int(cnt[k]))
                 for k in range(n)]
    return RockMap(ground, height, flag, rocks)


def write_rocks_csv(rocks: list[DetectedRock], path: Path) -> None:
    """``rocks_detected.csv``: one row per detected rock (SI units)."""
    with atomic_writer(path) as f:
        w = csv.writer(f)
        w.writerow(ROCK_COLUMNS)
        for k, r in enumerate(rocks):
            w.writerow([k, f"{r.x_m:.4f}", f"{r.y_m:.4f}", f"{r.diameter_m:.4f}",
                        f"{r.height_m:.4f}", r.cells])


__all__ = ["DetectedRock", "RockMap", "detect_rocks", "local_ground", "write_rocks_csv"]
