"""Rows of a study's ``trials.csv`` as the reports read them: one per trial id."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


def unique_trials(rows: Iterable[dict[str, str]], key: str = "trial_id") -> list[dict[str, str]]:
    """One row per trial id (the first written, as :meth:`TrialStore.open` keeps), dropping
    rows without an integer id or with missing cells (a torn line): a summary must never count
    a trial twice, whatever wrote the file. In trial-id order: the file holds the trials in the
    order the workers finished them, and a summary's sums must not depend on that (floating-point
    sums in another order differ in the last digits)."""
    seen: set[int] = set()
    out = []
    for r in rows:
        try:
            tid = int(r.get(key) or "")
        except ValueError:
            continue
        if tid in seen or None in r.values() or None in r:
            continue
        seen.add(tid)
        out.append((tid, r))
    return [r for _, r in sorted(out, key=lambda t: t[0])]


def cell_float(row: dict[str, str], key: str | None) -> float:
    """A numeric cell of a row (NaN when missing, empty or not a number)."""
    v = row.get(key, "") if key else ""
    try:
        return float(v) if v not in ("", None) else math.nan
    except ValueError:
        return math.nan


def format_interval(d: dict[str, Any] | None, scale: float = 1.0, digits: int = 3) -> str:
    """``mean [low, high]`` of an interval dict (``mean``, ``ci95_low``, ``ci95_high``) for a
    table: ``-`` without a mean, the mean alone without bounds (None or NaN are missing)."""
    def ok(x: Any) -> bool:
        return x is not None and math.isfinite(x)
    if not d or not ok(d.get("mean")):
        return "-"
    if not ok(d.get("ci95_low")):
        return f"{scale * d['mean']:.{digits}f}"
    return (f"{scale * d['mean']:.{digits}f} [{scale * d['ci95_low']:.{digits}f}, "
            f"{scale * d['ci95_high']:.{digits}f}]")
