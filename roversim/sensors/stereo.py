"""Stereo error model: disparity noise, sub-pixel quantization, range window.

A rectified pair with focal length f (pixels) and baseline B (metres) measures the disparity
d = f B / z of a point at depth z. The matcher's error is modelled on d, where it is roughly
constant: ``d_meas = q * round((d + sigma_d * N(0, 1)) / q)`` for a sub-pixel step q (no
rounding when q = 0), and ``z_meas = f B / d_meas``. To first order the depth error then has the
standard deviation ``sigma_z = z^2 * sigma_d / (f B)`` (plus ``q / sqrt(12)`` added in quadrature
to sigma_d by the rounding). The matcher searches disparities only in
``[f B / max_range, f B / min_range]``; a measurement outside that window is no data (NaN).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from roversim.sensors.camera import CameraModel

if TYPE_CHECKING:
    from roversim.config import CameraConfig


@dataclass(frozen=True)
class StereoNoise:
    """Disparity noise ``sigma_px`` and quantization step ``step_px`` (0 = continuous)."""

    sigma_px: float = 0.2
    step_px: float = 0.0625

    @classmethod
    def from_config(cls, cfg: CameraConfig) -> "StereoNoise | None":
        """The noise of a ``CameraConfig``, or None when ``noise`` is off (exact depth)."""
        return cls(cfg.sigma_disparity_px, cfg.disparity_step_px) if cfg.noise else None


def depth_sigma(z: np.ndarray | float, f_px: float, baseline_m: float,
                sigma_px: float) -> np.ndarray | float:
    """First-order depth standard deviation ``z^2 sigma_d / (f B)`` (metres)."""
    return np.asarray(z) ** 2 * sigma_px / (f_px * baseline_m)


def measure_depth(z_true: np.ndarray, f_px: float, baseline_m: float, noise: StereoNoise | None,
                  rng: np.random.Generator | None) -> np.ndarray:
    """Measured depth for true depths ``z_true`` (> 0): exact when ``noise`` is None.

    Draws one standard normal per element from ``rng`` (needed when noise is on). A disparity
    that rounds to 0 or below gives NaN.
    """
    z_true = np.asarray(z_true, float)  # float64: the noise is drawn and applied in double
    if noise is None:
        return z_true.copy()
    if rng is None:
        raise ValueError("stereo noise is on: pass a numpy Generator (rng)")
    fb = f_px * baseline_m
    d = rng.standard_normal(z_true.shape)
    d *= noise.sigma_px
    d += fb / z_true
    if noise.step_px > 0:
        d /= noise.step_px
        np.round(d, out=d)
        d *= noise.step_px
    d[~(d > 0)] = np.nan
    np.divide(fb, d, out=d)
    return d


def in_window(z: np.ndarray, min_range_m: float, max_range_m: float) -> np.ndarray:
    """True where a depth lies in the matcher's window (NaN counts as outside)."""
    with np.errstate(invalid="ignore"):
        return (z >= min_range_m) & (z <= max_range_m)


@dataclass(frozen=True, eq=False)
class PointSigma:
    """The error model of a map's points: standard deviation (m) of each point along its ray.

    A point ``p`` (base frame) seen by the left camera at ``c`` with optical axis ``a`` has the
    depth ``z = (p - c) . a``; its depth error ``sigma_z = z^2 sigma_d / (f B)`` (``sigma_d`` with
    the sub-pixel step's ``q / sqrt(12)`` in quadrature) stretches along the ray, so the point
    moves by ``sigma_z |p - c| / z``. Registration weights each pair by the inverse of the
    summed variances of its two points (``roversim.mapping.registration``): the depth error at
    6 m is 36 times that at 1 m, so the map that sees a rock near should set the pose.
    Calling the model on ``(N, 3)`` points returns ``(N,)`` sigmas.
    """

    origin: np.ndarray  # left camera centre in the base frame
    axis: np.ndarray  # its optical axis (unit) in the base frame
    f_px: float
    baseline_m: float
    sigma_px: float

    @classmethod
    def from_config(cls, cfg: CameraConfig) -> "PointSigma":
        """From a :class:`roversim.config.CameraConfig` (level rover; the head's mount)."""
        m = CameraModel.from_config(cfg)
        T = m.mount(np.eye(3))
        s = float(np.hypot(cfg.sigma_disparity_px, cfg.disparity_step_px / np.sqrt(12.0)))
        return cls(T[:3, 3].copy(), T[:3, 2].copy(), m.f_px, m.baseline_m, s)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        v = np.asarray(points, float)[:, :3] - self.origin
        dist = np.sqrt(np.einsum("ij,ij->i", v, v))
        z = np.maximum(v @ self.axis, 1e-6)
        return depth_sigma(z, self.f_px, self.baseline_m, self.sigma_px) * dist / z
