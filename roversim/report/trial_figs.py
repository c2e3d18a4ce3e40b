"""One registration trial from above: the target map, the source map at the initial guess and
at the registration's result, and where the truth puts it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roversim.geometry import transform_points
from roversim.io import save_figure
from roversim.report import subplots  # pyplot on first use, Agg backend


def _thin(pts: np.ndarray, n: int = 20000) -> np.ndarray:
    if len(pts) <= n:
        return pts
    idx = np.linspace(0, len(pts) - 1, n).astype(int)
    return pts[idx]


def plot_trial(pair: dict, T_init: np.ndarray, T_est: np.ndarray, path: Path, title: str) -> None:
    tgt = _thin(np.asarray(pair["target"]))
    src = _thin(np.asarray(pair["source"]))
    fig, axes = subplots(1, 2, figsize=(13, 6), sharex=True, sharey=True)
    for ax, T, name in ((axes[0], T_init, "initial guess"), (axes[1], T_est, "after registration")):
        ax.scatter(tgt[:, 0], tgt[:, 1], s=0.3, c="0.5", label="target (map k-1)")
        m = transform_points(T, src)
        ax.scatter(m[:, 0], m[:, 1], s=0.3, c="C3", alpha=0.5, label=f"source, {name}")
        o_true = pair["T_true"][:2, 3]
        ax.plot(*o_true, "k+", ms=14, mew=2, label="source origin (truth)")
        ax.plot(*T[:2, 3], "x", color="C3", ms=12, mew=2, label=f"source origin ({name})")
        ax.set_aspect("equal")
        ax.set_title(name)
        leg = ax.legend(fontsize=7, loc="upper right")
        for h in leg.legend_handles:
            if hasattr(h, "set_sizes"):
                h.set_sizes([20.0])
        ax.set_xlabel("x [m] (target frame)")
    axes[0].set_ylabel("y [m]")
    fig.suptitle(title)
    save_figure(fig, path)
