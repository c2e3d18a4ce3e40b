"""Figures and tables (matplotlib, Agg backend: headless)."""

from typing import Any

import matplotlib

matplotlib.use("Agg")


def subplots(*args: Any, **kwargs: Any) -> Any:
    """``matplotlib.pyplot.subplots``, pyplot imported on first use: a study's workers import
    its report module (for the row columns and verdicts) but never plot, and pyplot costs
    them about half a second of start-up."""
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)
