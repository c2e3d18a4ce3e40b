"""Progress bars (tqdm on stderr), built in one place for the commands and the executors.

The bar takes its size from the terminal with a fallback, because tqdm hides a bar on a
pseudo-terminal that reports zero rows (as ``script`` and some CI runners do).
"""

from __future__ import annotations

import shutil
import sys

from tqdm import tqdm


def bar(total: float, desc: str, unit: str, enabled: bool, *, fractional: bool = False,
        mininterval: float = 0.5) -> tqdm:
    """A bar with elapsed and remaining time; ``fractional`` shows ``n/total`` with one
    decimal (metres driven) instead of whole counts."""
    size = shutil.get_terminal_size((100, 20))
    fmt = ("{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} {unit} [{elapsed}<{remaining}]"
           if fractional else None)
    return tqdm(total=total, desc=desc, unit=unit, disable=not enabled, mininterval=mininterval,
                ncols=size.columns, nrows=size.lines, file=sys.stderr, bar_format=fmt)


__all__ = ["bar"]
