"""The map score of NASA's Lunar Autonomy Challenge (LAC, JHU APL 2024-2025): elevation and rock
flags per cell, scored against the scene.

The challenge's leaderboard scores a 180 x 180 grid of 15 cm cells around the lander: the
*geometric* score is 300 x the fraction of cells whose elevation is within 5 cm of the truth,
cells the agent never filled counting as wrong; the *rock* score is 300 x the F1 of the per-cell
rock flags, F1 = 2 TP / (2 TP + FP + FN), unfilled cells counting as "no rock"; both reported as
mean and standard deviation over held-out seeds. Here the scored cells and the resolution are
parameters (``roversim.config.MapScoreConfig``: a box, or by default the cells the sensor saw
from the true poses), and beside the challenge's figures over all scored cells
(``cells_within_tolerance``, ``rock_recall``) the same over the cells the map observed
(``cells_within_tolerance_observed``, ``rock_recall_observed``) say how good the cells are that
the map has.

Truth per cell, from 3 x 3 vertical rays on the scene mesh: the elevation is the highest hit
(as ``roversim.mapping.gridmap.map_error``, and as the fused map keeps each cell's highest
point); the cell is a rock cell when one of its rays hits a rock of at least
``rock_min_diameter_m`` (the face owner of the scene mesh) at least ``rock_min_height_m`` above
the bare ground: a rock a detector with that threshold could see, covering part of the cell.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from roversim._open3d import o3d
from roversim.mapping.gridmap import TRUTH_SAMPLES, GridMap

# the challenge's points per sub-score (of its 1000: the rest reward mapping speed and not
# using the lander's fiducials)
LAC_POINTS = 300.0


@dataclass(frozen=True)
class TrueMap:
    """The scene on a map's lattice: top elevation (m) and the rock-cell flag."""

    elevation: np.ndarray
    rock: np.ndarray


@dataclass(frozen=True)
class MapScore:
    """One map's score (module docstring); fractions in [0, 1], points out of 300."""

    resolution_m: float
    area_m: tuple[float, float, float, float]
    cells: int
    observed_cells: int
    cells_within_tolerance: float
    cells_within_tolerance_observed: float
    rock_cells_true: int
    rock_cells_true_observed: int
    rock_tp: int
    rock_fp: int
    rock_fn: int
    rock_precision: float
    rock_recall: float
    rock_recall_observed: float
    rock_f1: float
    geometric_points: float
    rock_points: float

    def to_dict(self) -> dict:
        return asdict(self)


def true_map(scene: tuple[np.ndarray, ...], rock_diameters: np.ndarray,
             ground_height: Callable[[np.ndarray, np.ndarray], np.ndarray], grid: GridMap,
             rock_min_diameter_m: float, rock_min_height_m: float,
             samples: int = TRUTH_SAMPLES) -> TrueMap:
    """The truth on ``grid``'s lattice (module docstring). ``scene`` is ``(V, F, owner)`` with
    ``owner`` the rock index of each face (-1: ground), ``rock_diameters`` per rock,
    ``ground_height(x, y)`` the bare ground's height (the field's ground without rocks)."""
    V, F, owner = (np.asarray(a) for a in scene[:3])
    sc = o3d.t.geometry.RaycastingScene()
    sc.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    ny, nx = grid.shape
    r = grid.resolution
    off = (np.arange(samples) + 0.5) / samples
    ox, oy = (a.ravel() for a in np.meshgrid(off, off))
    jj, ii = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny)))
    x = (grid.x0 + r * (jj[:, None] + ox[None, :])).ravel()
    y = (grid.y0 + r * (ii[:, None] + oy[None, :])).ravel()
    z_top = float(V[:, 2].max()) + 1.0
    rays = np.zeros((len(x), 6), np.float32)
    rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = x, y, z_top, -1.0
    hit = sc.cast_rays(o3d.core.Tensor(rays))
    t = hit["t_hit"].numpy().astype(float)
    z = np.where(np.isfinite(t), z_top - t, -np.inf)
    zmax = z.reshape(ny * nx, -1).max(axis=1)
    elevation = np.where(np.isfinite(zmax), zmax, np.nan).reshape(ny, nx)
    prim = hit["primitive_ids"].numpy().astype(np.int64)
    valid = np.isfinite(t) & (prim >= 0) & (prim < len(F))
    who = np.where(valid, owner[np.clip(prim, 0, max(len(F) - 1, 0))], -1)
    diam = np.asarray(rock_diameters, float)
    big = np.zeros(len(who), bool)
    if len(diam):
        big = (who >= 0) & (diam[np.clip(who, 0, len(diam) - 1)] >= rock_min_diameter_m)
    with np.errstate(invalid="ignore"):
        tall = big & (z - np.asarray(ground_height(x, y), float) >= rock_min_height_m)
    return TrueMap(elevation, tall.reshape(ny * nx, -1).any(axis=1).reshape(ny, nx))


def score_map(grid: GridMap, rock_flag: np.ndarray, truth: TrueMap,
              tolerance_m: float = 0.05, area: np.ndarray | None = None) -> MapScore:
    """The LAC-style score of ``grid`` and its ``rock_flag`` layer against ``truth`` over the
    cells of ``area`` (a boolean mask; default the whole grid), see the module docstring."""
    area = np.ones(grid.shape, bool) if area is None else np.asarray(area, bool)
    obs = grid.observed & area
    good = obs & np.isfinite(truth.elevation)
    with np.errstate(invalid="ignore"):
        within = good & (np.abs(grid.elevation - truth.elevation) <= tolerance_m)
    cells = int(area.sum())
    flag = np.asarray(rock_flag, bool) & obs
    rock = truth.rock & area
    tp = int((flag & rock).sum())
    fp = int((flag & ~rock).sum())
    fn = int((~flag & rock).sum())
    seen = int((rock & obs).sum())

    def ratio(a: int, b: int) -> float:
        return a / b if b else float("nan")

    f1 = ratio(2 * tp, 2 * tp + fp + fn)
    frac = within.sum() / max(cells, 1)
    ny, nx = grid.shape
    r = grid.resolution
    return MapScore(r, (grid.x0, grid.x0 + nx * r, grid.y0, grid.y0 + ny * r), cells,
                    int(obs.sum()), float(frac), ratio(int(within.sum()), int(good.sum())),
                    int(rock.sum()), seen, tp, fp, fn, ratio(tp, tp + fp), ratio(tp, tp + fn),
                    ratio(tp, seen), f1, float(LAC_POINTS * frac),
                    float(LAC_POINTS * f1) if np.isfinite(f1) else 0.0)


__all__ = ["LAC_POINTS", "MapScore", "TrueMap", "score_map", "true_map"]
