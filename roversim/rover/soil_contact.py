"""Wheel-soil forces for the rover's wheels, from their state in the world (NumPy; rolling wheels by
the same step compiled, :mod:`roversim.rover.soil_compiled`).

Every physics step, per wheel: the ground's tangent plane under the wheel (the mesh triangle
under its lowest point, :meth:`roversim.terrain.ground.Ground.surface`); sinkage z = r - d for
the hub's distance d from that plane; the travel direction f = axle x normal and the lateral
l = normal x f; slip s = 1 - v / (r omega) from the hub velocity along f and the wheel's spin
about its axle (skid s = r omega / v - 1 when the hub outruns the rim; reversing mirrors both);
the lateral slip v_l / max(r omega, v_f) (Ishigami's (1 - s) tan beta, finite for a wheel
that spins in place or slides locked), both as transient states that build up over one contact
length of travel (:meth:`SoilContact._relax`); then the rigid-wheel model
(:class:`roversim.terramechanics.WheelSoilModel`) gives load, drawbar pull, resisting torque and
lateral force. They are returned as one world-frame force at the lowest point of the rim plus
the torque that makes the moment about the axle equal the soil's resisting torque.

A braked wheel (``held``) is not rolling: its shear displacement is the distance its rim has
moved over the soil since the brake came on, so the soil holds it with Janosi's law of that
displacement, tau = (c + sigma tan phi)(1 - exp(-|j| / K)), longitudinally and laterally: a
rover parked on a slope settles by a fraction of K and stays, instead of creeping.

Numerical devices rather than soil physics:
- below ``REST_SPEED_MPS`` a rolling wheel's slip and slip angle use that speed as their
  denominator (no division by zero while starting), and as the hub's speed falls below it the
  rolling distribution fades into the static one (``rolling`` in the model);
- a damping of ``NORMAL_DAMPING_RATIO`` of critical on the hub's velocity along the normal
  (the model's pressure-sinkage law is rate independent and elastic in this use; real soil
  barely rebounds, so a wheel would otherwise bounce on it), and the same ratio on a held
  wheel's shear spring.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from roversim.rover.soil_compiled import pack, rolling_wrenches, rolling_wrenches_of_links, y_axes
from roversim.terrain.ground import Ground
from roversim.terramechanics.wheel import WheelSoilModel

REST_SPEED_MPS = 0.005
NORMAL_DAMPING_RATIO = 0.5
MIN_RELAXATION_M = 0.01   # shortest relaxation length (a wheel barely in the soil)
BISECTIONS = 20           # steps of the inverse that hands a released brake's shear to the transient


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays (np.cross costs ten times more on six rows)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=1)


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.maximum(np.sqrt((a * a).sum(axis=1)), 1e-9)[:, None]


class SoilContact:
    """The soil under a rover's wheels: ``wrenches`` turns wheel states into soil forces."""

    def __init__(self, model: WheelSoilModel, ground: Ground, wheel_load_n: float,
                 wheel_mass_share_kg: float, timestep_s: float, *, compiled: bool = True) -> None:
        self.dt = float(timestep_s)
        self.model = model
        self.ground = ground
        # rolling wheels by the compiled step (soil_compiled); False: this module's NumPy
        # formulation throughout, the reference the tests compare the compiled step with
        self.compiled = bool(compiled)
        self._kernel_model = pack(model)
        # the compiled step's height grid, its (x0, y0, resolution), and its constants, as
        # arrays (fewer arguments: each costs dispatch time every physics step)
        if ground.heights is None:
            self._heights, self._grid_xyr = np.zeros((0, 0)), np.array([0.0, 0.0, 1.0])
        else:
            self._heights = np.ascontiguousarray(ground.heights, float)
            self._grid_xyr = np.array([ground.x0, ground.y0, ground.resolution], float)
        z0 = model.sinkage(wheel_load_n, 0.0, rolling=0.0)
        # normal stiffness at the static sinkage (W ~ z^(n + 1/2) for Bekker's law)
        k = (model.soil.n + 0.5) * wheel_load_n / max(z0, 1e-6)
        self.damping = NORMAL_DAMPING_RATIO * 2.0 * math.sqrt(k * wheel_mass_share_kg)
        self._consts = np.array([self.dt, self.damping, REST_SPEED_MPS, MIN_RELAXATION_M])
        self.mass_share_kg = float(wheel_mass_share_kg)
        self._anchor: np.ndarray | None = None   # rim points where the brake came on
        self._held_force: tuple[np.ndarray, np.ndarray] | None = None  # its last shear (x, y)
        self._normal = np.zeros((0, 3))          # ground normals under the wheels, last step
        self._s = np.zeros(0)                    # transient slip, lateral slip and rolling
        self._lat = np.zeros(0)                  # (zero while braked: ``_relax``)
        self._rolling = np.zeros(0)
        self._last = (np.zeros(0), np.zeros(0), np.zeros(0, bool), False)
        self.slip_sum = np.zeros(0)     # per wheel, over rolling steps (``take_mean_slip``)
        self.slip_count = np.zeros(0)

    def wrenches(self, centres: np.ndarray, axles: np.ndarray, v: np.ndarray, w: np.ndarray,
                 held: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(forces, application points, torques), world frame, (k, 3) each, for wheels with
        centres, unit axle directions, hub velocities and angular velocities (k, 3); ``held``:
        the wheels are braked."""
        if self._compiled_applies(len(centres), held):
            f64 = np.float64
            out = self._rolling_compiled(rolling_wrenches, np.asarray(centres, f64),
                                         np.asarray(axles, f64), np.asarray(v, f64),
                                         np.asarray(w, f64))
            if out is not None:
                return out
        return self._numpy_step(centres, axles, v, w, held)

    def wrenches_of_links(self, links: np.ndarray, held: bool = False
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`wrenches` from the wheels' link states, (k, 13) rows of centre, quaternion
        (x, y, z, w), hub velocity and angular velocity (``RoverBody.wheel_links``): one
        compiled call a physics step for rolling wheels."""
        links = np.asarray(links, np.float64)
        if self._compiled_applies(len(links), held):
            out = self._rolling_compiled(rolling_wrenches_of_links, links)
            if out is not None:
                return out
        return self._numpy_step(links[:, 0:3], y_axes(links), links[:, 7:10], links[:, 10:13],
                                held)

    def _numpy_step(self, centres: np.ndarray, axles: np.ndarray, v: np.ndarray, w: np.ndarray,
                    held: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`wrenches` in NumPy: every step when ``compiled`` is off, and the braked
        wheels, the release, the first step and non-finite states when it is on."""
        m = self.model
        r = m.r
        # the tangent plane at the rim's lowest point, found with the last step's normal
        n_prev = self._normal if len(self._normal) == len(centres) else np.tile([0.0, 0.0, 1.0],
                                                                               (len(centres), 1))
        foot = centres - r * n_prev
        h, n = self.ground.surface(foot[:, 0], foot[:, 1])
        self._normal = n
        # the hub's distance from the tangent plane through the foot (foot_x, foot_y, h): the
        # foot lies r * n_prev from the hub, so on an incline of angle a the horizontal part
        # adds r sin^2(a) to the vertical part's (cz - h) cos(a)
        d = _dot(centres - np.column_stack([foot[:, 0], foot[:, 1], h]), n)
        z = r - d
        inside = z > 0.0
        f = _unit(_cross(axles, n))
        lat = _cross(n, f)
        vf, vl, vn = _dot(v, f), _dot(v, lat), _dot(v, n)
        rim = r * _dot(w, axles)                     # r omega, positive rolling along f
        speed = np.maximum(np.abs(rim), np.abs(vf))
        # slip in the wheel's own frame (positive: the rim outruns the hub along f), relaxed in
        # that fixed frame; the model then sees it in the direction of travel: the rim's, or
        # the hub's when the rim is (nearly) still
        s_kin = (rim - vf) / np.maximum(speed, REST_SPEED_MPS)
        lat_kin = vl / np.maximum(speed, REST_SPEED_MPS)
        # the compacted bow wave forms as the hub advances into new soil (not while a wheel
        # spins in place)
        s_f, lat_slip, rolling = self._relax(s_kin, lat_kin, np.minimum(np.abs(vf) / REST_SPEED_MPS, 1.0),
                                             speed, z, held)
        sgn = np.where(np.abs(rim) >= 0.5 * REST_SPEED_MPS, np.sign(rim), np.sign(vf))
        sgn = np.where(sgn == 0.0, 1.0, sgn)
        s = np.clip(sgn * s_f, -1.0, 1.0)
        beta = np.arctan(lat_slip)        # for the shear moduli's growth with slip angle
        zc = np.where(inside, z, 0.0)
        point = centres - (r - zc)[:, None] * n
        F = m.forces(zc, s, beta, rolling, lat_slip)
        load = np.where(inside, np.maximum(F.load_n - self.damping * vn, 0.0), 0.0)
        if held:
            # a wheel's anchor is where its rim touched the soil while braked
            self._anchor = point.copy() if self._anchor is None else \
                np.where(inside[:, None], self._anchor, point)
            dp, fy = self._held_shear(point, f, lat, vf, vl, zc)
        else:
            self._anchor = None
            dp, fy = sgn * F.drawbar_n, F.lateral_n
        # (a wheel out of the soil, z = 0, gets zero drawbar, lateral force and torque)
        force = load[:, None] * n + dp[:, None] * f + fy[:, None] * lat
        # the torque that makes the moment about the axle the soil's resisting torque (the
        # force's moment about the other axes, e.g. of the lateral force, is real and stays);
        # the force at the rim, (r - z) below the hub along -n, has the axle moment
        # a . (-(r - z) n x F) = -(r - z) F . f = -(r - z) dp
        axial = (r - zc) * dp - sgn * F.torque_nm
        torque = axial[:, None] * axles
        self._record(s, zc, inside, held)
        return force, point, torque

    def _compiled_applies(self, k: int, held: bool) -> bool:
        """Whether the compiled step may take ``k`` wheels: rolling, past their first step."""
        return (self.compiled and not held and self._anchor is None and len(self._s) == k
                and len(self._normal) == k)

    def _rolling_compiled(self, kernel: Callable[..., bool], *wheels: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The compiled step of rolling wheels past their first step (the same formulas and
        :meth:`_record`'s bookkeeping; :mod:`roversim.rover.soil_compiled`): ``kernel``
        (``rolling_wrenches`` on centres, axles, v, w, or ``rolling_wrenches_of_links`` on
        link-state rows) updates the states and the mean-slip sums in place. None, with
        nothing changed, when a wheel's state is not finite."""
        k = len(wheels[0])
        self._size_slip_sums(k)
        wrench, slip_sinkage, inside = np.empty((3, k, 3)), np.empty((2, k)), np.empty(k, bool)
        params, nodes, weights = self._kernel_model
        if not kernel(*wheels, self._normal, self._s, self._lat, self._rolling, self._heights,
                      self._grid_xyr, params, nodes, weights, self._consts, wrench,
                      slip_sinkage, inside, self.slip_sum, self.slip_count):
            return None
        self._last = (slip_sinkage[0], slip_sinkage[1], inside, False)
        return wrench[0], wrench[1], wrench[2]

    def _record(self, s: np.ndarray, zc: np.ndarray, inside: np.ndarray, held: bool) -> None:
        """Keep the step's slip, sinkage and contact, and add rolling steps to the mean slip."""
        self._last = (s, zc, inside, held)
        if not held:
            self._size_slip_sums(len(s))
            self.slip_sum += s * inside
            self.slip_count += inside

    def _size_slip_sums(self, k: int) -> None:
        """Mean-slip sums for ``k`` wheels: restarted when the wheel count changes."""
        if len(self.slip_sum) != k:
            self.slip_sum, self.slip_count = np.zeros(k), np.zeros(k)

    @property
    def slip(self) -> np.ndarray:
        """Per-wheel slip of the last step in the direction of travel (NaN out of the soil, 0
        braked)."""
        s, _, inside, held = self._last
        return np.where(inside, 0.0 if held else s, np.nan)

    @property
    def sinkage(self) -> np.ndarray:
        """Per-wheel sinkage of the last step (m; 0 out of the soil)."""
        return self._last[1].copy()

    @property
    def in_soil(self) -> np.ndarray:
        """Which wheels touched the soil in the last step."""
        return self._last[2].copy()

    def take_mean_slip(self) -> float:
        """Mean slip of the wheels in the soil over the rolling steps since the last call (0
        when none), and restart the average."""
        n = float(self.slip_count.sum())
        mean = float(self.slip_sum.sum()) / n if n > 0 else 0.0
        self.slip_sum = np.zeros_like(self.slip_sum)
        self.slip_count = np.zeros_like(self.slip_count)
        return mean

    def _relax(self, s_kin: np.ndarray, lat_kin: np.ndarray, rolling_kin: np.ndarray,
               speed: np.ndarray, z: np.ndarray, held: bool
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Slip, lateral slip and rolling factor that build up over one contact length of
        travel (transient slip, the relaxation length of tyre models): the soil's shear
        displacement and the bow wave of compacted soil accumulate along the contact arc, so a
        change of the wheel's kinematics reaches the stresses after the soil has passed under
        the wheel. In steady rolling the states equal the kinematic values. Integrated exactly
        per step, which also keeps the stiff slip-velocity coupling of heavy wheels stable (a
        force of the instantaneous slip goes unstable once its damping exceeds 2 m / dt, as it
        does for a 130 N wheel on Toyoura sand at 1/120 s)."""
        if held or len(self._s) != len(s_kin):
            self._s = np.zeros(len(s_kin))
            self._lat = np.zeros(len(s_kin))
            self._rolling = np.zeros(len(s_kin))
            if held:
                return self._s, self._lat, self._rolling
        elif self._anchor is not None and self._held_force is not None:
            # the brake was just released: start from the shear that held the wheel, so the
            # soil keeps holding it while the transient builds (no slide back at every start)
            self._s, self._lat = self._states_for(z, *self._held_force)
        r = self.model.r
        length = np.maximum(r * np.arccos(1.0 - np.clip(z / r, 0.0, 1.0)), MIN_RELAXATION_M)
        keep = np.exp(-speed * self.dt / length)
        self._s = s_kin + (self._s - s_kin) * keep
        self._lat = lat_kin + (self._lat - lat_kin) * keep
        self._rolling = rolling_kin + (self._rolling - rolling_kin) * keep
        return self._s, self._lat, self._rolling

    def _held_shear(self, point: np.ndarray, f: np.ndarray, lat: np.ndarray, vf: np.ndarray,
                    vl: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Longitudinal and lateral soil force on braked wheels: Janosi's law of the rims'
        displacement since braking, with the shear strength of the static contact arc."""
        m, soil = self.model, self.model.soil
        strength = m.shear_strength(z)
        d = point - self._anchor
        dx = _dot(d, f)
        dy = _dot(d, lat)
        fx = -strength * (1.0 - np.exp(-np.abs(dx) / soil.k_x)) * np.sign(dx)
        fy = -strength * (1.0 - np.exp(-np.abs(dy) / soil.k_y)) * np.sign(dy)
        # damping of the shear spring (its stiffness at zero displacement: strength / K)
        cx = NORMAL_DAMPING_RATIO * 2.0 * np.sqrt(strength / soil.k_x * self.mass_share_kg)
        cy = NORMAL_DAMPING_RATIO * 2.0 * np.sqrt(strength / soil.k_y * self.mass_share_kg)
        self._held_force = (fx, fy)
        return fx - cx * vf, fy - cy * vl

    def _states_for(self, z: np.ndarray, fx: np.ndarray, fy: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Slip and lateral slip whose static-contact shear (rolling 0) is (fx, fy): the
        inverse of the model by bisection (both forces are monotonic in their variable)."""
        m = self.model
        lo, hi = np.full(len(z), -1.0), np.full(len(z), 1.0)
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            up = m.forces(z, mid, 0.0, 0.0).drawbar_n < fx
            lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
        s = 0.5 * (lo + hi)
        lo, hi = np.full(len(z), -3.0), np.full(len(z), 3.0)
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            up = m.forces(z, s, np.arctan(mid), 0.0, mid).lateral_n > fy   # falls with the slip
            lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
        return s, 0.5 * (lo + hi)


__all__ = ["SoilContact", "REST_SPEED_MPS", "NORMAL_DAMPING_RATIO", "MIN_RELAXATION_M"]
