"""Registration errors, defined once and used everywhere.

For an estimated ``T_est`` and true ``T_true`` (both ``T_target_source``), with the source map's
origin at ``origin`` in its own frame (the rover's base at capture, (0, 0, 0) for local maps):

- ``error_m``: horizontal distance between where ``T_est`` and ``T_true`` put that origin;
- ``yaw_error_deg``: the heading of ``T_est T_true^-1``, in degrees, absolute, wrapped;
- success: ``error_m < SUCCESS_ERROR_M`` (5 cm, half a 10 cm map cell, as in the study) and
  ``yaw_error_deg < SUCCESS_YAW_DEG`` (0.5 deg): the one success criterion of the main job,
  the studies and the sweeps.

:func:`score_pairs` scores the mapping pipeline's estimates against the ground truth: the
pipeline estimates (``roversim.mapping.pipeline``), this module scores.

Success rates come with Wilson 95 % score intervals (Wilson 1927: with 15 trials a cell the
interval is about +/-0.2, so claims need 50-100).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from roversim.geometry import invert, wrap_angle, yaw_of
from roversim.mapping.localmap import LocalMap
from roversim.mapping.stations import overlap_fraction
from roversim.stats import wilson_interval

SUCCESS_ERROR_M = 0.05  # half a 10 cm map cell, the study's criterion
SUCCESS_YAW_DEG = 0.5  # the study's criterion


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


def is_success(err: PoseError, success_error_m: float = SUCCESS_ERROR_M,
               success_yaw_deg: float = SUCCESS_YAW_DEG) -> bool:
    """Under both thresholds."""
    return err.error_m < success_error_m and err.yaw_error_deg < success_yaw_deg


def level_pose(lm: LocalMap, which: str = "odom") -> np.ndarray:
    """``L = T_world_base @ inv(T_level_base)``: the map's level frame in the world."""
    return lm.T_world_base(which) @ invert(lm.T_level_base)


@dataclass
class PairRecord:
    """One registration of map ``index`` onto map ``index - 1``, scored against the truth."""

    index: int
    error_before_m: float
    error_after_m: float
    yaw_error_before_deg: float
    yaw_error_after_deg: float
    overlap_estimated: float
    overlap_true: float
    converged: bool
    accepted: bool
    success: bool
    iterations: int
    rmse_m: float
    seconds: float
    verdict: str = ""  # the registration's confidence verdict ("" when none ran)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def score_pair(prev: LocalMap, lm: LocalMap, est: Any) -> PairRecord:
    """Score one pipeline estimate (``roversim.mapping.pipeline.PairEstimate`` of ``lm`` onto
    ``prev``): the relative pose's errors from odometry and after, against the true relative
    pose, and the true cell overlap."""
    truth = invert(level_pose(prev, "true")) @ level_pose(lm, "true")
    before, after = pose_error(est.T_odometry, truth), pose_error(est.T_used, truth)
    return PairRecord(lm.index, before.error_m, after.error_m, before.yaw_error_deg,
                      after.yaw_error_deg, est.overlap_estimated,
                      float(overlap_fraction(lm, prev)), est.converged, est.accepted,
                      is_success(after), est.iterations, est.rmse_m, est.seconds,
                      getattr(est, "verdict", ""))


def score_pairs(maps: Sequence[LocalMap], estimates: Sequence[Any]) -> list[PairRecord]:
    """Score every estimate; estimate i registered ``maps[i + 1]`` onto ``maps[i]``."""
    return [score_pair(maps[i], maps[i + 1], e) for i, e in enumerate(estimates)]


__all__ = ["PoseError", "PairRecord", "SUCCESS_ERROR_M", "SUCCESS_YAW_DEG", "is_success",
           "level_pose", "pose_error", "score_pair", "score_pairs", "wilson_interval"]
