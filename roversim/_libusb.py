"""Preload ``libusb-1.0.so.0`` so that Open3D can be imported on machines without it.

Open3D 0.20's wheel links ``libusb-1.0.so.0`` at import, which minimal machines lack. The PyPI
package ``libusb-package`` ships that library; loading it with ``RTLD_GLOBAL`` before Open3D is
imported satisfies the dynamic linker. ``import roversim`` calls :func:`preload_libusb`, so a
user's own ``import open3d`` after ``import roversim`` works too; this module imports neither
Open3D nor anything heavy.
"""

from __future__ import annotations

import ctypes
import os

_loaded: str | None = None


def preload_libusb() -> str | None:
    """Load libusb-package's copy of libusb globally (once); its path, or None when the package
    or its library is missing (a system libusb, e.g. Debian's libusb-1.0-0, may serve instead)."""
    global _loaded
    if _loaded is not None:
        return _loaded
    try:
        import libusb_package
    except ImportError:
        return None
    path = libusb_package.get_library_path()
    if path is None or not os.path.exists(str(path)):
        return None
    ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    _loaded = str(path)
    return _loaded


__all__ = ["preload_libusb"]
