"""Registration errors, defined once and used everywhere.

For an estimated ``T_est`` and true ``T_true`` (both ``T_target_source``), with the source map's
origin at ``origin`` in its own frame (the rover's base at capture, (0, 0, 0) for local maps):

- ``error_m``: horizontal distance between where ``T_est`` and ``T_true`` put that origin;
- ``yaw_error_deg``: the heading of ``T_est T_true^-1``, in degrees, absolute, wrapped;
- success: ``error_m < success_error_m`` (5 cm, half a 10 cm map cell, as in the study) and
  ``yaw_error_deg < success_yaw_deg`` (0.5 deg).

Success rates come with Wilson 95 % score intervals (Wilson 1927: with 15 trials a cell the
interval is about +/-0.2, so claims need 50-100).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roversim.geometry import invert, yaw_of, wrap_angle
from roversim.stats import wilson_interval


@dataclass(frozen=True)
class PoseError:
    error_m: float
    yaw_error_deg: float
    z_error_m: float


def pose_error(T_est: np.ndarray, T_true: np.ndarray,
               origin: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0)) -> PoseError:
    """Errors of the map origin under ``T_est`` against ``T_true`` (see the module)."""
    o = np.append(np.asarray(origin, float), 1.0)
    pe = np.asarray(T_est, float) @ o
    pt = np.asarray(T_true, float) @ o
    dyaw = float(wrap_angle(yaw_of(np.asarray(T_est) @ invert(np.asarray(T_true)))))
    return PoseError(float(math.hypot(pe[0] - pt[0], pe[1] - pt[1])), abs(math.degrees(dyaw)),
                     float(pe[2] - pt[2]))


def is_success(err: PoseError, success_error_m: float = 0.05,
               success_yaw_deg: float = 0.5) -> bool:
    """Under both thresholds."""
    return err.error_m < success_error_m and err.yaw_error_deg < success_yaw_deg


__all__ = ["PoseError", "pose_error", "is_success", "wilson_interval"]
