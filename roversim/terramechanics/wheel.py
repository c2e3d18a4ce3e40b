"""The rigid-wheel model on deformable soil: Bekker pressure-sinkage, Wong-Reece stress
distributions, Janosi-Hanamoto shear, integrated over the contact arc.

Wheel radius r, width b, sinkage z (of the wheel's lowest point below the undisturbed surface),
slip s = 1 - v / (r omega). Angles theta are measured at the axle from the downward vertical,
positive towards the direction of travel (Wong, *Theory of Ground Vehicles*, ch. 2; Wong & Reece
1967, J. Terramechanics 4(1)):

- entry angle theta_f = arccos(1 - z / r), exit theta_r = -arccos(1 - lambda z / r);
- peak-stress angle theta_m = (a0 + a1 s) theta_f;
- normal stress sigma = (k_c / b + k_phi) r^n (cos theta - cos theta_f)^n in front of theta_m,
  and at the equivalent angle theta_f - (theta - theta_r)(theta_f - theta_m)/(theta_m - theta_r)
  behind it;
- shear displacement j = r_s [theta_f - theta - (1 - s)(sin theta_f - sin theta)] and stress
  tau = (c + sigma tan phi)(1 - exp(-|j| / K_x)) sign(j) (Janosi & Hanamoto 1961);
- lateral shear with slip angle beta (Ishigami et al. 2007, J. Field Robotics 24(3)):
  j_y = r (1 - s)(theta_f - theta) tan beta, tau_y = (c + sigma tan phi)(1 - exp(-|j_y| / K_y));
  (1 - s) tan beta is the lateral velocity over the rim speed, v_y / (r omega), which callers may
  pass directly as ``lateral`` (it stays finite for a wheel spinning in place or sliding locked);
  the bulldozing force on the wheel's side face is not modelled;
- grousers (Ding et al. 2011): shear radius r_s = r + h for grouser height h; sinkage exponent
  n + n1 |s|.

Integrals per wheel: load W = r b INT (sigma cos + tau sin), drawbar pull DP = r b INT (tau cos -
sigma sin), resisting torque T = r_s r b INT tau, lateral force F_y = r b INT tau_y. The
quadrature is Gauss-Legendre on the two smooth pieces [theta_r, theta_m] and [theta_m,
theta_f] (the stress has a kink at theta_m), vectorised over wheels.

``rolling`` in [0, 1] turns the rolling-wheel distribution into the static one: Wong-Reece
describes a wheel rolling through the soil (stress peak shifted forward, compaction resistance
sigma sin theta, a shear displacement that builds up along the arc even at zero slip); a wheel
at rest presses straight down (peak under the axle, theta_m = 0, no compaction resistance, shear
only from slip), which is Bekker's static case. The rover passes a factor that goes from 0 at
rest to 1 at a few millimetres per second of hub travel.

Gravity: the soil parameters are the same at every gravity; only the wheel load scales with g.
Hu et al. 2024 (arXiv 2405.11001) find that reduced gravity also weakens the soil itself, so this
assumption overstates mobility at lunar gravity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from roversim.terramechanics.soil import Soil

# Gauss-Legendre nodes per piece of the contact arc: 12 match adaptive quadrature of the same
# stresses to better than 1e-6 relative on smooth pieces (``tests/test_terramechanics.py``)
NODES_PER_PIECE = 12


@dataclass
class WheelForces:
    """Integrated soil reaction per wheel (arrays of one shape, SI units; the wheel's terrain
    frame: load along the surface normal, drawbar pull along travel, torque resisting spin)."""

    load_n: np.ndarray           # W
    drawbar_n: np.ndarray        # DP (traction minus compaction resistance)
    torque_nm: np.ndarray        # T
    lateral_n: np.ndarray        # F_y, against the lateral slip (sign of -tan beta)
    compaction_n: np.ndarray     # r b INT sigma sin theta (the resistance part of DP)
    theta_f: np.ndarray          # entry angle (rad)


class WheelSoilModel:
    """One soil under rigid wheels of radius ``radius_m`` and width ``width_m``."""

    def __init__(self, soil: Soil, radius_m: float, width_m: float, *,
                 grouser_height_m: float = 0.0, nodes: int = NODES_PER_PIECE) -> None:
        soil.check()
        self.soil = soil
        self.r = float(radius_m)
        self.b = float(width_m)
        self.r_shear = self.r + float(grouser_height_m)
        x, w = np.polynomial.legendre.leggauss(int(nodes))
        self._x = 0.5 * (x + 1.0)          # nodes on [0, 1]
        self._w = 0.5 * w
        # both pieces at once: angle = theta_r + width_lo A + width_hi B, integral = q @ W
        zero, one = np.zeros_like(self._x), np.ones_like(self._x)
        self._A = np.concatenate([self._x, one])
        self._B = np.concatenate([zero, self._x])
        self._W = np.column_stack([np.concatenate([self._w, zero]), np.concatenate([zero, self._w])])
        self.k_eq = soil.k_c / self.b + soil.k_phi

    # --- the distributions ------------------------------------------------------------------

    def angles(self, z: np.ndarray, s: np.ndarray, rolling: np.ndarray | float = 1.0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(theta_f, theta_r, theta_m) for sinkage z and slip s."""
        soil = self.soil
        zr = np.minimum(np.maximum(np.asarray(z, float) * (1.0 / self.r), 0.0), 1.0)
        theta_f = np.arccos(1.0 - zr)
        theta_r = -np.arccos(1.0 - soil.rebound * zr) if soil.rebound > 0 else np.zeros_like(zr)
        a = (soil.a0 + soil.a1 * np.abs(s)) * np.asarray(rolling, float)
        theta_m = np.clip(a, 0.0, 1.0) * theta_f     # from the vertical, whatever the rebound
        return theta_f, theta_r, theta_m

    def stresses(self, theta: np.ndarray, z: np.ndarray, s: np.ndarray,
                 beta: np.ndarray | float = 0.0, rolling: np.ndarray | float = 1.0,
                 lateral: np.ndarray | float | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Normal, longitudinal shear and lateral shear stress (Pa) at angles ``theta``
        (broadcast against z, s, beta, rolling, lateral); zero outside the contact arc.
        ``lateral``: the lateral slip v_y / (r omega), default (1 - s) tan beta."""
        z, s = np.asarray(z, float), np.asarray(s, float)
        beta = np.asarray(beta, float)
        lat = (1.0 - s) * np.tan(beta) if lateral is None else np.asarray(lateral, float)
        theta_f, theta_r, theta_m = self.angles(z, s, rolling)
        sigma, tau, tau_y = self._arc_stresses(theta, theta_f, theta_r, theta_m, s, beta,
                                               np.asarray(rolling, float), lat)
        inside = (theta <= theta_f) & (theta >= theta_r) & (theta_f > 0.0)
        return (np.where(inside, sigma, 0.0), np.where(inside, tau, 0.0),
                np.where(inside, tau_y, 0.0))

    def _arc_stresses(self, theta: np.ndarray, theta_f: np.ndarray, theta_r: np.ndarray,
                      theta_m: np.ndarray, s: np.ndarray, beta: np.ndarray, rolling: np.ndarray,
                      lateral: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The stresses at angles on the contact arc (the one formula of the model)."""
        soil = self.soil
        span = np.maximum(theta_m - theta_r, 1e-12)   # zero width: only theta = theta_r there
        eq = np.where(theta >= theta_m, theta,
                      theta_f - (theta - theta_r) * (theta_f - theta_m) / span)
        base = np.maximum(np.cos(eq) - np.cos(theta_f), 0.0)
        if soil.n1 == 0.0:
            sigma = (self.k_eq * self.r ** soil.n) * (base if soil.n == 1.0 else base ** soil.n)
        else:
            n = soil.n + soil.n1 * np.abs(s)
            sigma = self.k_eq * self.r ** n * base ** n
        strength = soil.c_pa + sigma * soil.tan_phi
        # the geometric part of the shear displacement (nonzero at zero slip) needs rolling
        dsin = np.sin(theta_f) - np.sin(theta)
        j = self.r_shear * (rolling * ((theta_f - theta) - dsin) + s * dsin)
        kx = soil.k_x + soil.k_x1 * np.abs(beta) if soil.k_x1 else soil.k_x
        tau = strength * np.copysign(1.0 - np.exp(-np.abs(j) / kx), j)
        jy = self.r * (theta_f - theta) * lateral
        ky = soil.k_y + soil.k_y1 * np.abs(beta) if soil.k_y1 else soil.k_y
        tau_y = strength * np.copysign(1.0 - np.exp(-np.abs(jy) / ky), jy)
        return sigma, tau, tau_y

    # --- the integrals ----------------------------------------------------------------------

    def forces(self, z: np.ndarray | float, s: np.ndarray | float, beta: np.ndarray | float = 0.0,
               rolling: np.ndarray | float = 1.0,
               lateral: np.ndarray | float | None = None) -> WheelForces:
        """Soil reaction for sinkage z (m), slip s and slip angle beta (rad), arrays of one
        shape (or scalars); a wheel with z <= 0 gets zero. ``lateral``: the lateral slip
        v_y / (r omega) (default (1 - s) tan beta; beta then only sets the shear moduli)."""
        if lateral is None:
            lateral = (1.0 - np.asarray(s, float)) * np.tan(np.asarray(beta, float))
        args = [np.asarray(a, float) for a in (z, s, beta, rolling, lateral)]
        shape = args[0].shape
        if len(shape) != 1 or any(a.shape != shape for a in args[1:]):   # not the rover's path
            shape = np.broadcast_shapes(*(a.shape for a in args)) or (1,)
            args = [np.broadcast_to(a, shape).ravel() for a in args]
        z, s, beta, rolling, lateral = args
        theta_f, theta_r, theta_m = self.angles(z, s, rolling)
        col = (slice(None), None)
        w_lo, w_hi = (theta_m - theta_r)[col], (theta_f - theta_m)[col]   # the two pieces
        # nodes on the two pieces, (k, 2N)
        th = theta_r[col] + w_lo * self._A + w_hi * self._B
        sigma, tau, tau_y = self._arc_stresses(th, theta_f[col], theta_r[col], theta_m[col],
                                               s[col], beta[col], rolling[col], lateral[col])
        c, sn = np.cos(th), np.sin(th)
        q = np.empty((5,) + th.shape)
        np.multiply(sigma, sn, out=q[1])
        np.multiply(tau, c, out=q[2])
        q[0] = sigma * c + tau * sn
        q[3] = tau
        q[4] = tau_y
        ints = q @ self._W                                       # (5, k, 2): the two pieces
        ints = (ints[..., 0] * w_lo[:, 0] + ints[..., 1] * w_hi[:, 0]) * (self.r * self.b)
        load, comp, shear_x, tau_int, lateral = ints
        comp = rolling * comp     # a wheel at rest has no compaction resistance
        out = (load, shear_x - comp, self.r_shear * tau_int, -lateral, comp, theta_f)
        if len(shape) == 1:
            return WheelForces(*out)
        return WheelForces(*(a.reshape(shape) for a in out))

    def shear_strength(self, z: np.ndarray) -> np.ndarray:
        """Horizontal shear strength r b INT (c + sigma tan phi) cos theta of the static contact
        arc at sinkage z (N): the most a wheel at rest can be held by the soil."""
        z = np.atleast_1d(np.asarray(z, float))
        theta_f = np.arccos(1.0 - np.clip(z / self.r, 0.0, 1.0))
        th = np.outer(theta_f, self._x)
        sigma, _, _ = self.stresses(th, z[:, None], 0.0, 0.0, 0.0)
        strength = (self.soil.c_pa + sigma * self.soil.tan_phi) * np.cos(th)
        return np.where(z > 0.0, self.r * self.b * theta_f * (strength @ self._w), 0.0)

    # --- single-wheel equilibria ------------------------------------------------------------

    def sinkage(self, load_n: float, s: float = 0.0, rolling: float = 1.0) -> float:
        """Sinkage z at which the soil carries ``load_n`` (root of W(z) = load)."""
        if load_n <= 0.0:
            return 0.0
        f = lambda z: float(self.forces(z, s, 0.0, rolling).load_n[0]) - load_n  # noqa: E731
        hi = self.r
        if f(hi) < 0.0:
            return math.nan      # the wheel would sink past its axle
        return float(brentq(f, 1e-12, hi, xtol=1e-12, rtol=1e-10))

    def drawbar_at(self, load_n: float, s: float) -> float:
        """Drawbar pull of a wheel carrying ``load_n`` at slip s (its sinkage found first)."""
        z = self.sinkage(load_n, s)
        return math.nan if math.isnan(z) else float(self.forces(z, s).drawbar_n[0])


def steady_state(model: WheelSoilModel, weight_n: float, slope_deg: float
                 ) -> tuple[float, float]:
    """(slip, sinkage) of a wheel whose share of the weight is ``weight_n``, driving straight
    up a slope: the soil carries weight cos(slope) and the drawbar pull balances weight
    sin(slope). (nan, nan) where no slip below 1 balances it (the wheel cannot climb)."""
    a = math.radians(slope_deg)
    normal, need = weight_n * math.cos(a), weight_n * math.sin(a)
    g = lambda s: model.drawbar_at(normal, s) - need  # noqa: E731
    lo, hi = -0.5, 1.0
    if not g(hi) > 0.0:
        return math.nan, math.nan
    while g(lo) > 0.0 and lo > -0.99:
        lo = max(-0.99, lo - 0.25)
    s = float(brentq(g, lo, hi, xtol=1e-9))
    return s, model.sinkage(normal, s)


def max_gradeable_slope_deg(model: WheelSoilModel, weight_n: float) -> float:
    """Steepest slope a wheel carrying ``weight_n`` climbs: where the drawbar pull at 100 %
    slip balances the downslope weight (it stays below the friction angle on cohesionless soil)."""
    h = lambda a: model.drawbar_at(weight_n * math.cos(a), 1.0) - weight_n * math.sin(a)  # noqa: E731
    if h(0.0) <= 0.0:
        return 0.0
    return math.degrees(brentq(h, 0.0, math.radians(89.0), xtol=1e-9))


def bekker_sinkage(load_n: float, soil: Soil, radius_m: float, width_m: float) -> float:
    """Bekker's closed-form sinkage of a rigid wheel, independent of any quadrature:
    z0 = [3 W / ((3 - n)(k_c + b k_phi) sqrt(2 r))]^(2 / (2n + 1)) (Bekker 1969, *Introduction
    to Terrain-Vehicle Systems*; Wong, *Theory of Ground Vehicles*, eq. 2.42)."""
    n = soil.n
    k = soil.k_c + width_m * soil.k_phi
    return (3.0 * load_n / ((3.0 - n) * k * math.sqrt(2.0 * radius_m))) ** (2.0 / (2.0 * n + 1.0))


__all__ = ["WheelForces", "WheelSoilModel", "steady_state", "max_gradeable_slope_deg",
           "bekker_sinkage", "NODES_PER_PIECE"]
