"""The main job's figure: the global elevation map (hillshade) with the true, odometry and
corrected trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roversim.io import save_figure
from roversim.report import subplots  # pyplot on first use, Agg backend
from roversim.rover.log import COLUMNS


def hillshade(z: np.ndarray, res: float, azimuth_deg: float = 315.0, altitude_deg: float = 35.0
              ) -> np.ndarray:
    """Lambertian hillshade in [0, 1] of a height grid (NaN stays NaN)."""
    zz = np.where(np.isfinite(z), z, np.nanmean(z) if np.isfinite(z).any() else 0.0)
    gy, gx = np.gradient(zz, res)
    slope = np.arctan(np.hypot(gx, gy))
    aspect = np.arctan2(-gx, gy)
    az, alt = np.radians(azimuth_deg), np.radians(altitude_deg)
    shade = np.sin(alt) * np.cos(slope) + np.cos(alt) * np.sin(slope) * np.cos(az - aspect)
    return np.where(np.isfinite(z), np.clip(shade, 0, 1), np.nan)


def plot_global_map(grid, log, poses: dict[str, list[np.ndarray]], path: Path,  # noqa: ANN001
                    title: str = "") -> None:
    """``poses``: station base poses by name (``true``, ``odom``, ``corrected``)."""

    fig, ax = subplots(figsize=(9, 9))
    ny, nx = grid.shape
    ext = (grid.x0, grid.x0 + nx * grid.resolution, grid.y0, grid.y0 + ny * grid.resolution)
    ax.imshow(hillshade(grid.elevation, grid.resolution), origin="lower", extent=ext, cmap="gray",
              interpolation="nearest")
    z = np.ma.masked_invalid(grid.elevation)
    im = ax.imshow(z, origin="lower", extent=ext, cmap="terrain", alpha=0.35, interpolation="nearest")
    fig.colorbar(im, ax=ax, shrink=0.7, label="elevation [m]")
    a = log.array()
    c = {n: i for i, n in enumerate(COLUMNS)}
    ax.plot(a[:, c["x_m"]], a[:, c["y_m"]], "-", color="C0", lw=1.5, label="truth")
    ax.plot(a[:, c["odom_x_m"]], a[:, c["odom_y_m"]], "--", color="C1", lw=1.5, label="odometry")
    style = {"true": ("C0", "o"), "odom": ("C1", "v"), "corrected": ("C3", "s")}
    for name, Ts in poses.items():
        xy = np.array([[T[0, 3], T[1, 3]] for T in Ts])
        col, mk = style.get(name, ("k", "x"))
        ls = "-" if name == "corrected" else "none"
        ax.plot(xy[:, 0], xy[:, 1], ls=ls, marker=mk, color=col, ms=4, lw=1.2,
                label=f"stations ({'corrected' if name == 'corrected' else name})")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="best")
    save_figure(fig, path)


def plot_seed_metrics(rows: list[dict], metrics: list[tuple[str, str, str, float]], path: Path,
                      title: str = "") -> None:
    """One panel per headline figure: its value per seed (dots), the median (line) and the
    range (band), so a reader sees the spread behind the median."""
    ncols = min(len(metrics), 4)
    nrows = -(-len(metrics) // ncols)
    fig, axes = subplots(nrows, ncols, figsize=(3.0 * ncols, 3.0 * nrows), squeeze=False)
    for ax in axes.ravel()[len(metrics):]:
        ax.set_visible(False)
    for ax, (key, label, unit, scale) in zip(axes.ravel(), metrics):
        seeds = [r["seed"] for r in rows if r[key] is not None]
        vals = np.array([scale * r[key] for r in rows if r[key] is not None], float)
        if len(vals):
            ax.axhspan(vals.min(), vals.max(), color="0.9")
            ax.axhline(np.median(vals), color="C1", lw=1.5, label="median")
            ax.plot(seeds, vals, "o", color="C0", ms=4)
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("seed")
        ax.set_ylabel(unit)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def plot_rock_map(grid, flag: np.ndarray, truth_rock: np.ndarray, area: np.ndarray,  # noqa: ANN001
                  path: Path, title: str = "") -> None:
    """The detected rock cells against the true ones over the map's hillshade: true positives,
    false positives and misses (true rock cells not flagged, observed or not) within the scored
    ``area``."""
    fig, ax = subplots(figsize=(9, 9))
    ny, nx = grid.shape
    ext = (grid.x0, grid.x0 + nx * grid.resolution, grid.y0, grid.y0 + ny * grid.resolution)
    ax.imshow(hillshade(grid.elevation, grid.resolution), origin="lower", extent=ext, cmap="gray",
              interpolation="nearest")
    flag = flag & area
    truth = truth_rock & area
    layers = [(flag & truth, (0.1, 0.75, 0.2), "true positive"),
              (flag & ~truth, (0.9, 0.15, 0.1), "false positive"),
              (~flag & truth, (0.15, 0.35, 0.95), "missed")]
    for cells, colour, label in layers:
        rgba = np.zeros((ny, nx, 4))
        rgba[cells] = (*colour, 0.9)
        ax.imshow(rgba, origin="lower", extent=ext, interpolation="nearest")
        ax.plot([], [], "s", color=colour, label=f"{label} ({int(cells.sum())} cells)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="upper right")
    ax.set_title(title)
    save_figure(fig, path)
