"""Rows of a study's ``trials.csv`` as the reports read them: one per trial id."""

from __future__ import annotations

from collections.abc import Iterable


def unique_trials(rows: Iterable[dict[str, str]], key: str = "trial_id") -> list[dict[str, str]]:
    """One row per trial id (the first written, as :meth:`TrialStore.open` keeps), dropping
    rows without an integer id or with missing cells (a torn line): a summary must never count
    a trial twice, whatever wrote the file."""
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
        out.append(r)
    return out
