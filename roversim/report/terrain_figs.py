"""Terrain figures: the rock field from above (the study's Fig. 2) and the size-frequency
plot of sampled cumulative counts against the model law (the study's Fig. 1)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PatchCollection
from matplotlib.patches import Polygon
from scipy.spatial import ConvexHull

import roversim.report  # noqa: F401  (Agg backend)
from roversim.io import save_figure
from roversim.terrain.field import RockField


def rock_patches(field: RockField, meshes: list[tuple[np.ndarray, np.ndarray]] | None = None,
                 ax=None, color: str = "0.35") -> PatchCollection:  # noqa: ANN001
    """Footprint polygons of all rocks (convex hull of each mesh's vertices, top view)."""

    meshes = field.rock_meshes() if meshes is None else meshes
    polys = []
    for V, _ in meshes:
        xy = V[:, :2]
        hull = ConvexHull(xy)
        polys.append(Polygon(xy[hull.vertices], closed=True))
    pc = PatchCollection(polys, facecolor=color, edgecolor="none")
    if ax is not None:
        ax.add_collection(pc)
    return pc


def ground_image(field: RockField, ax) -> None:  # noqa: ANN001
    """Shade the ground height grid behind the rocks (nothing for flat ground)."""
    g = field.ground
    if g.heights is None:
        return
    xmin, xmax, ymin, ymax = g.extent
    ax.imshow(g.heights, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap="YlOrBr_r",
              alpha=0.6)


def plot_rocks_top(field: RockField, path: Path,
                   meshes: list[tuple[np.ndarray, np.ndarray]] | None = None) -> None:
    fig, ax = plt.subplots(figsize=(8, 8))
    ground_image(field, ax)
    rock_patches(field, meshes, ax)
    ax.set_xlim(0, field.area_m[0])
    ax.set_ylim(0, field.area_m[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    name = field.law.name if field.law else "rocks.csv"
    ax.set_title(f"{name}: {len(field)} rocks, {field.area_m[0]:g} m x {field.area_m[1]:g} m")
    save_figure(fig, path)


def plot_size_frequency(field: RockField, path: Path, d_min: float, d_max: float,
                        density_scale: float = 1.0) -> None:
    """Sampled N(>=D) per m^2 against the law the field was drawn from (times
    ``terrain.density_scale``, as drawn)."""
    area = field.area_m[0] * field.area_m[1]
    fig, ax = plt.subplots(figsize=(6, 5))
    d = np.sort(field.diameter)[::-1]
    if len(d):
        ax.step(d, np.arange(1, len(d) + 1) / area, where="post", label="sampled", color="C0")
    if field.law is not None:
        grid = np.geomspace(d_min, d_max, 200)
        model = density_scale * (field.law.cumulative(grid) - field.law.cumulative(d_max))
        scaled = "" if density_scale == 1.0 else f" x {density_scale:g}"
        ax.plot(grid, model, "k--", label=f"model {field.law.name}{scaled} (truncated at {d_max:g} m)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("rock diameter D [m]")
    ax.set_ylabel("cumulative number N(>=D) [per m^2]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure(fig, path)
