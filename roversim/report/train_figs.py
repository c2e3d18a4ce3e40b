"""Figures of PPO training runs: learning curves (success rate and return against steps)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

import roversim.report  # noqa: F401  (Agg backend)
from roversim.io import save_figure


def plot_learning_curves(curves: dict[str, list[dict]], path: Path, title: str = "",
                         references: dict[str, float] | None = None) -> None:
    """One line per run (label -> rows of ``steps``, ``success_rate``, ``return_mean``): the
    success rate (left) and mean return (right) of the last training episodes against
    environment steps; ``references`` draws horizontal lines (e.g. the heuristic's success)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
    for label, rows in curves.items():
        x = [r["steps"] for r in rows]
        a.plot(x, [100.0 * r["success_rate"] for r in rows], label=label)
        b.plot(x, [r["return_mean"] for r in rows], label=label)
    for name, value in (references or {}).items():
        a.axhline(100.0 * value, ls="--", lw=1, color="gray")
        a.text(0, 100.0 * value + (-4 if value > 0.9 else 1), name, color="gray", fontsize=8)
    a.set_xlabel("environment steps")
    a.set_ylabel("success rate of the last 50 training episodes (%)")
    a.set_ylim(-2, 102)
    b.set_xlabel("environment steps")
    b.set_ylabel("mean return of the last 50 training episodes")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
