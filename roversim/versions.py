"""The software a result was produced with, recorded beside the result.

Numbers from a simulator depend on the versions of its numerical dependencies (a different
numpy, scipy or PyBullet moves a drive by millimetres and a registration by more), so every
summary that roversim writes (``summary.json``, ``drive.json``, ``terrain.json``, a sweep's
``summary.json``) carries :func:`versions` under the key ``versions``. The versions are read
from the installed distributions' metadata, so recording them imports none of the packages.
"""

from __future__ import annotations

import importlib.metadata
import platform
import sys
from functools import lru_cache

#: distributions whose versions decide the numbers (``small_gicp``'s metadata name is
#: ``small_gicp``; ``open3d`` is also published as ``open3d-cpu``)
DISTRIBUTIONS = ("roversim", "numpy", "scipy", "pybullet", "open3d", "small_gicp", "pydantic",
                 "gymnasium", "numba", "llvmlite")


def _dist_version(name: str) -> str | None:
    for candidate in (name, name.replace("_", "-"), f"{name}-cpu"):
        try:
            return importlib.metadata.version(candidate)
        except importlib.metadata.PackageNotFoundError:
            continue
    return None


@lru_cache(maxsize=1)
def versions() -> dict[str, str | None]:
    """``{"roversim": ..., "python": ..., "numpy": ..., ..., "platform": ...}``; None = not
    installed."""
    out: dict[str, str | None] = {name: _dist_version(name) for name in DISTRIBUTIONS}
    out["python"] = platform.python_version()
    out["platform"] = f"{platform.system()}-{platform.release()}-{platform.machine()}"
    out["implementation"] = sys.implementation.name
    return dict(out)


__all__ = ["versions", "DISTRIBUTIONS"]
