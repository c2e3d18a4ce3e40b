"""Registration presets by name: the one list the studies, the traversal sweeps, the mapped
environment, the benchmark and the pipeline's callers pick a method from.

- ``study``: the study's own method exactly as described (overlap estimation around
  point-to-point Besl-McKay ICP, full maps registered first, the study's four shrinking
  thresholds, no initialiser, no robust kernel, unweighted, on the whole maps it is given, none left out
  at the view's boundary);
  Table 1 runs this;
- ``default``: the caller's base configuration as it is (a scenario's ``registration``
  section; without one, ``RegistrationConfig()``);
- a method of :data:`roversim.mapping.registration.METHODS` on the base configuration,
  started from odometry, optionally after a global initialiser: ``gicp``, ``overlap_icp+grid``,
  ``open3d_icp+fpfh_fgr``;
- a user's plugin, ``package.module:function`` or an entry point's name (group
  ``roversim.registration``), the same way: ``mypkg.reg:align``, ``mypkg.reg:align+grid``
  (``roversim.mapping.registration.plugins``).

``dims="2d"`` makes any of them planar (``dof: 2d``), for planar range scans.
"""

from __future__ import annotations

from typing import Any, Literal

from roversim import plugins
from roversim.config import RegistrationConfig
from roversim.errors import ConfigError
from roversim.mapping.registration.api import METHODS, resolve_config
from roversim.mapping.registration.global_init import INITIALIZERS

NAMED = ("study", "default")

# the study's method (the study's section 4; Hasegawa & Kunii 2006): the keys it fixes
STUDY: dict[str, Any] = dict(
    method="overlap_icp", inner="point_to_point", initializer="none", kernel="none",
    register_full_first=True, overlap_thresholds_m=[1.0, 0.5, 0.25, 0.1], weighting="none",
    boundary="none", grid={"candidates": 1}, obstacles={"min_height_m": 0.0})


def names() -> str:
    """The allowed names, for error messages."""
    return (", ".join(NAMED) + ", " + ", ".join(METHODS) + ", " + plugins.allowed_entry_points()
            + " or " + plugins.SPEC_FORM + " (a method optionally +grid or +fpfh_fgr)")


def preset(name: str, base: RegistrationConfig | None = None,
           dims: Literal["2d", "3d"] = "3d", **overrides: Any) -> RegistrationConfig:
    """The registration configuration ``name`` stands for (see the module), on ``base`` (default
    ``RegistrationConfig()``; ``study`` ignores it), planar for ``dims="2d"``, then keyword
    ``overrides`` (e.g. ``obstacles={"min_height_m": 0.03}``). An unknown name raises
    ConfigError (key ``registration.preset``; callers re-key it to their own setting), and so
    does a plugin that cannot be loaded (with the loader's message)."""
    if dims not in ("2d", "3d"):
        raise ConfigError("unknown dims", key="dims", value=dims, allowed="2d, 3d")
    dof: dict[str, Any] = {"dof": "2d"} if dims == "2d" else {}
    if name == "study":
        return resolve_config(None, {**STUDY, **dof, **overrides})
    if name == "default":
        return resolve_config(base, {**dof, **overrides})
    method, _, init = name.partition("+")
    if init and init not in INITIALIZERS:
        raise ConfigError("unknown method", key="registration.preset", value=name,
                          allowed=names())
    if method not in METHODS:  # a plugin, or no method at all
        try:
            plugins.load(method)
        except ConfigError as e:
            unknown = e.message == "unknown method"
            raise ConfigError(e.message, key="registration.preset", value=name,
                              allowed=names() if unknown else e.allowed) from None
    return resolve_config(base, {"method": method, "initializer": init or "none", **dof,
                                 **overrides})


__all__ = ["NAMED", "STUDY", "names", "preset"]
