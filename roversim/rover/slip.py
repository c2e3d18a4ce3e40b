"""Slip models: the longitudinal slip ratio s = 1 - v / (r omega) applied to the wheels.

These models prescribe slip rather than compute it from a soil model (``slip.model:
terramechanics`` does that instead, ``roversim.rover.soil_contact``; see ``docs/rover.md``): a
model here sets s, and ``roversim.rover.rover`` applies it. The drive motor turns at omega and its
encoder counts omega; between the motor and the ground sits a notional slip layer (standing for the sheared
regolith under the tyre) that absorbs s * omega, so each tyre's velocity servo is commanded at
(1 - s) * omega, the encoder is credited with s * omega * dt, and the contact solver, with
ordinary Coulomb friction bounded by mu * N, moves the chassis (1 - s) * r * omega per second.
Where the terrain resists more than friction allows (a rock face, a wheel in the air) the
solver's own sliding adds to the prescribed slip, and the measured slip shows it.

Models (s as in terramechanics, Bekker / Wong):
- ``none``: s = 0; ``constant``: s = ratio.
- ``stochastic``: s redrawn every ``segment_m`` of wheel travel, normal(mean, std) or
  uniform(low, high), clipped to [low, high].
- ``slope``: BenchNav (Endo, Honda & Ishigami 2024) [S]: s = a 1e-3 |phi|^n + c for phi >= 0
  (uphill along the travel direction, degrees), -a 1e-3 |phi|^n + c downhill, plus normal noise
  (sigma ~ 0.05), clipped to [-1, 1]. Example a = 1, n = 2, c = 0.1: 0.20 at 10 deg, 0.50 at 20.
Lateral slip and yaw drift are fixed per drive: a slip angle added to every wheel's rolling
direction, and a left/right slip difference.
"""

from __future__ import annotations

import math

import numpy as np


def benchnav_slip(phi_deg: float | np.ndarray, a: float, n: float, c: float) -> float | np.ndarray:
    """The noise-free BenchNav slip for slope ``phi_deg`` (positive uphill), not clipped."""
    phi = np.asarray(phi_deg, float)
    base = a * 1e-3 * np.abs(phi) ** n
    out = np.where(phi >= 0.0, base + c, -base + c)
    return float(out) if out.ndim == 0 else out


class SlipModel:
    """Slip ratio as a function of the wheel travel so far and the slope under the rover.

    Randomness (segment draws, slope noise) comes only from the Generator handed in; draws
    happen when the wheel travel enters a new segment, so the sequence depends only on the seed
    and the distance driven, not on the control rate.
    """

    def __init__(self, cfg, rng: np.random.Generator) -> None:  # noqa: ANN001
        self.cfg = cfg
        self.rng = rng
        self._segment = -1
        self._draw = 0.0
        self.lateral_rad = math.radians(cfg.lateral_slip_deg)
        self.dslip = float(cfg.yaw_drift_dslip)

    def _segment_draw(self, travel_m: float) -> float:
        k = int(math.floor(max(travel_m, 0.0) / self.cfg.segment_m))
        while self._segment < k:  # draw every segment passed, in order (rate independent)
            self._segment += 1
            self._draw = self._new_draw()
        return self._draw

    def _new_draw(self) -> float:
        c = self.cfg
        if c.model == "stochastic":
            if c.distribution == "uniform":
                return float(self.rng.uniform(c.low, c.high))
            return float(np.clip(self.rng.normal(c.mean, c.std), c.low, c.high))
        if c.model == "slope":
            return float(self.rng.normal(0.0, c.slope_noise_std)) if c.slope_noise_std > 0 else 0.0
        return 0.0

    def ratio(self, travel_m: float, slope_deg: float) -> float:
        """Nominal slip s for the wheels' travel so far (m) and the slope along travel (deg)."""
        c = self.cfg
        if c.model == "none":
            return 0.0
        if c.model == "constant":
            return float(c.ratio)
        if c.model == "stochastic":
            return self._segment_draw(travel_m)
        s = benchnav_slip(slope_deg, c.slope_a, c.slope_n, c.slope_c) + self._segment_draw(travel_m)
        return float(np.clip(s, -1.0, 1.0))

    def per_wheel(self, s: float, left: np.ndarray) -> np.ndarray:
        """Per-wheel slip with the yaw-drift difference (left + d/2, right - d/2), in [-1, 1]."""
        return np.clip(np.where(left, s + 0.5 * self.dslip, s - 0.5 * self.dslip), -1.0, 1.0)


def keys_read(cfg) -> set[str]:  # noqa: ANN001
    """The ``slip`` keys a ``SlipConfig`` of its ``model`` reads (``model`` itself aside): a
    sweep of any other key would drive the same drive at every value."""
    turn = {"lateral_slip_deg", "yaw_drift_dslip"}  # every prescribed model turns the wheels
    if cfg.model == "terramechanics":
        return {"soil"}
    if cfg.model == "constant":
        return {"ratio"} | turn
    if cfg.model == "stochastic":
        spread = {"mean", "std", "low", "high"} if cfg.distribution == "normal" else {"low", "high"}
        return {"distribution", "segment_m"} | spread | turn
    if cfg.model == "slope":
        return {"slope_a", "slope_n", "slope_c", "slope_noise_std", "segment_m"} | turn
    return turn


def make_slip_model(cfg, rng: np.random.Generator) -> SlipModel:  # noqa: ANN001
    """The slip model of a ``SlipConfig`` with its own random stream."""
    return SlipModel(cfg, rng)
