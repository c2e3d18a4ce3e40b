"""roversim: headless planetary-rover traversal and map-registration simulator."""

__version__ = "0.1.0"

from roversim._libusb import preload_libusb as _preload_libusb

# Open3D links libusb at import; preloading the libusb-package copy here makes a user's own
# `import open3d` work after `import roversim` (Open3D itself is not imported: import stays light)
_preload_libusb()

from roversim.envs import register_envs as _register_envs  # noqa: E402

_register_envs()  # Gymnasium ids (lazy string entry points: no PyBullet or Open3D imported)
