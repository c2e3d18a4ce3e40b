"""Import Open3D safely: every module that needs it imports it from here
(``from roversim._open3d import o3d``), after libusb is preloaded (:mod:`roversim._libusb`;
``import roversim`` has already done that, this keeps the order explicit)."""

from __future__ import annotations

from roversim._libusb import preload_libusb

preload_libusb()

import open3d as o3d  # noqa: E402

__all__ = ["o3d"]
