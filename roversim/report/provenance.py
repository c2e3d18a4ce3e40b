"""The software versions of a result, as one Markdown line for a report (``roversim.versions``)."""

from __future__ import annotations

from collections.abc import Mapping


def versions_line(versions: Mapping[str, str | None] | None) -> str:
    """``Versions: roversim 0.4.0, numpy 1.26.4, ..., python 3.11.7 (Linux-...)``; packages
    that are not installed are left out, so the line names exactly what produced the numbers."""
    if not versions:
        return "Versions: not recorded."
    v = dict(versions)
    plat = v.pop("platform", None)
    v.pop("implementation", None)
    parts = [f"{k} {val}" for k, val in v.items() if val]
    return "Versions: " + ", ".join(parts) + (f" ({plat})" if plat else "") + "."
