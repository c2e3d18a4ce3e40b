"""One physics step of the wheel-soil contact of rolling wheels, compiled (Numba).

The same steps as :meth:`roversim.rover.soil_contact.SoilContact.wrenches` on wheels that are
not braked, operation for operation, one wheel at a time: the ground's tangent plane under the
rim (:meth:`roversim.terrain.ground.Ground.surface`), sinkage, the wheel's travel frame, slip
and lateral slip relaxed over one contact length, the rigid-wheel model's integrals (the
formulas of :meth:`roversim.terramechanics.wheel.WheelSoilModel.forces`, one quadrature node at
a time: Bekker pressure-sinkage, Wong-Reece stress distributions, Janosi-Hanamoto shear), and
the force at the rim with the torque about the axle. What differs is in the last bits: the
order of the sums (the quadrature sequential here, a matrix product there; the short dot
products and norms) and the elementary functions (the C library's here, NumPy's own there):
about 1e-14 relative on a step (``tests/test_terramechanics_compiled.py``,
``tools/soil_step_agreement.py``). Non-finite wheel states (a simulation that blew up) are
refused before any state changes and take the NumPy step, which reports them as it always
did. The braked wheel's static shear and the hand-over when a brake is released stay in NumPy
(a handful of steps per stop).

Why: on six wheels the NumPy version's hundred-odd array calls per step cost more than their
arithmetic; a terramechanics drive spent about half of its time there (``docs/benchmarks.md``).
Both kernels live in this one module because Numba's cache does not see changes to a compiled
function another module calls.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from roversim.terramechanics.wheel import WheelSoilModel

# the layout of ``params``: the wheel's geometry and the soil's parameters, in SI units
R, B, R_SHEAR, K_EQ, N, N1, REBOUND, A0, A1, C_PA, TAN_PHI, K_X, K_X1, K_Y, K_Y1 = range(15)
OUT = 6  # load, drawbar pull, torque, lateral force, compaction resistance, entry angle


def pack(model: WheelSoilModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(params, nodes on [0, 1], weights) of a model, the kernels' arguments."""
    s = model.soil
    params = np.array([model.r, model.b, model.r_shear, model.k_eq, s.n, s.n1, s.rebound, s.a0,
                       s.a1, s.c_pa, s.tan_phi, s.k_x, s.k_x1, s.k_y, s.k_y1], float)
    return params, np.ascontiguousarray(model._x), np.ascontiguousarray(model._w)


@njit(cache=True)
def wheel_forces(z: float, s: float, beta: float, rolling: float, lateral: float,
                 p: np.ndarray, x: np.ndarray, w: np.ndarray, out: np.ndarray) -> None:
    """One wheel's soil reaction into ``out`` (the :class:`WheelForces` fields in order) for
    sinkage z, slip s, slip angle beta, rolling factor and lateral slip v_y / (r omega)."""
    r = p[R]
    zr = min(max(z * (1.0 / r), 0.0), 1.0)
    theta_f = math.acos(1.0 - zr)
    a = min(max((p[A0] + p[A1] * abs(s)) * rolling, 0.0), 1.0)
    theta_r = -math.acos(1.0 - p[REBOUND] * zr) if p[REBOUND] > 0 else 0.0
    theta_m = a * theta_f              # Wong-Reece: from the vertical, whatever the rebound
    w_lo = theta_m - theta_r
    w_hi = theta_f - theta_m
    span = max(theta_m - theta_r, 1e-12)
    cos_f = math.cos(theta_f)
    sin_f = math.sin(theta_f)
    n = p[N] + p[N1] * abs(s) if p[N1] != 0.0 else p[N]
    k_r = p[K_EQ] * r ** n
    kx = p[K_X] + p[K_X1] * abs(beta) if p[K_X1] != 0.0 else p[K_X]
    ky = p[K_Y] + p[K_Y1] * abs(beta) if p[K_Y1] != 0.0 else p[K_Y]
    sums = np.zeros((2, 5))
    for piece in range(2):
        for i in range(len(x)):
            if piece == 0:
                th = theta_r + w_lo * x[i]
            else:
                th = (theta_r + w_lo) + w_hi * x[i]
            eq = th if th >= theta_m else theta_f - (th - theta_r) * (theta_f - theta_m) / span
            base = max(math.cos(eq) - cos_f, 0.0)
            sigma = k_r * (base if n == 1.0 else base ** n)
            strength = p[C_PA] + sigma * p[TAN_PHI]
            dsin = sin_f - math.sin(th)
            j = p[R_SHEAR] * (rolling * ((theta_f - th) - dsin) + s * dsin)
            tau = strength * math.copysign(1.0 - math.exp(-abs(j) / kx), j)
            jy = r * (theta_f - th) * lateral
            tau_y = strength * math.copysign(1.0 - math.exp(-abs(jy) / ky), jy)
            c, sn = math.cos(th), math.sin(th)
            wi = w[i]
            sums[piece, 0] += (sigma * c + tau * sn) * wi
            sums[piece, 1] += (sigma * sn) * wi
            sums[piece, 2] += (tau * c) * wi
            sums[piece, 3] += tau * wi
            sums[piece, 4] += tau_y * wi
    area = r * p[B]
    load = (sums[0, 0] * w_lo + sums[1, 0] * w_hi) * area
    comp = rolling * ((sums[0, 1] * w_lo + sums[1, 1] * w_hi) * area)
    shear_x = (sums[0, 2] * w_lo + sums[1, 2] * w_hi) * area
    tau_int = (sums[0, 3] * w_lo + sums[1, 3] * w_hi) * area
    lat = (sums[0, 4] * w_lo + sums[1, 4] * w_hi) * area
    out[0] = load
    out[1] = shear_x - comp
    out[2] = p[R_SHEAR] * tau_int
    out[3] = -lat
    out[4] = comp
    out[5] = theta_f


@njit(cache=True)
def forces_many(z: np.ndarray, s: np.ndarray, beta: np.ndarray, rolling: np.ndarray,
                lateral: np.ndarray, p: np.ndarray, x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(len(z), 6): :func:`wheel_forces` for each wheel."""
    out = np.empty((len(z), OUT))
    for k in range(len(z)):
        wheel_forces(z[k], s[k], beta[k], rolling[k], lateral[k], p, x, w, out[k])
    return out



@njit(cache=True)
def _surface(x: float, y: float, heights: np.ndarray, x0: float, y0: float, res: float,
             n_out: np.ndarray) -> float:
    """Height of the mesh triangle under (x, y), its upward unit normal into ``n_out``; level
    ground at z = 0 when ``heights`` is empty."""
    if heights.shape[0] == 0:
        n_out[0], n_out[1], n_out[2] = 0.0, 0.0, 1.0
        return 0.0
    fx = min(max((x - x0) / res, 0.0), heights.shape[1] - 1.000001)
    fy = min(max((y - y0) / res, 0.0), heights.shape[0] - 1.000001)
    ix, iy = int(math.floor(fx)), int(math.floor(fy))
    tx, ty = fx - ix, fy - iy
    h00, h11 = heights[iy, ix], heights[iy + 1, ix + 1]
    h10, h01 = heights[iy, ix + 1], heights[iy + 1, ix]
    if tx >= ty:
        dzdx, dzdy = (h10 - h00) / res, (h11 - h10) / res
        z = h00 + tx * (h10 - h00) + ty * (h11 - h10)
    else:
        dzdx, dzdy = (h11 - h01) / res, (h01 - h00) / res
        z = h00 + ty * (h01 - h00) + tx * (h11 - h01)
    norm = math.sqrt(dzdx * dzdx + dzdy * dzdy + 1.0)
    n_out[0], n_out[1], n_out[2] = -dzdx / norm, -dzdy / norm, 1.0 / norm
    return z


@njit(cache=True)
def rolling_wrenches(centres: np.ndarray, axles: np.ndarray, v: np.ndarray, w: np.ndarray,
                     normals: np.ndarray, s_state: np.ndarray, lat_state: np.ndarray,
                     roll_state: np.ndarray, heights: np.ndarray, grid: np.ndarray,
                     p: np.ndarray, nodes: np.ndarray, weights: np.ndarray, consts: np.ndarray,
                     wrench: np.ndarray, slip_sinkage: np.ndarray, inside_out: np.ndarray,
                     slip_sum: np.ndarray, slip_count: np.ndarray) -> bool:
    """Soil wrenches on rolling wheels, in place: ``normals`` (k, 3) holds the last step's
    ground normals and gets this step's; ``s_state``, ``lat_state``, ``roll_state`` (k,) the
    relaxed slip, lateral slip and rolling factor, updated; ``grid`` is (x0, y0, resolution)
    of ``heights``, ``consts`` (dt, damping, rest speed, minimum relaxation length). The step's
    results: ``wrench`` (3, k, 3) force, application point and torque; ``slip_sinkage`` (2, k)
    slip and sinkage (0 out of the soil); ``inside_out`` (k,) in the soil; and each wheel's
    slip in the soil added to ``slip_sum``, one to ``slip_count`` (``SoilContact._record``).
    A non-finite centre, hub velocity or angular velocity returns False before anything is
    touched (the caller takes the NumPy step); True otherwise."""
    for k in range(len(centres)):
        for i in range(3):
            if not (np.isfinite(centres[k, i]) and np.isfinite(v[k, i]) and np.isfinite(w[k, i])):
                return False
    x0, y0, res = grid[0], grid[1], grid[2]
    dt, damping, rest_speed, min_relaxation = consts[0], consts[1], consts[2], consts[3]
    r = p[R]
    n = np.empty(3)
    f = np.empty(3)
    lat = np.empty(3)
    out = np.empty(OUT)
    for k in range(len(centres)):
        cx, cy, cz = centres[k, 0], centres[k, 1], centres[k, 2]
        px, py = cx - r * normals[k, 0], cy - r * normals[k, 1]
        h = _surface(px, py, heights, x0, y0, res, n)
        normals[k, 0], normals[k, 1], normals[k, 2] = n[0], n[1], n[2]
        # the hub's distance from the tangent plane through the foot (SoilContact._numpy_step)
        z = r - ((cx - px) * n[0] + (cy - py) * n[1] + (cz - h) * n[2])
        inside = z > 0.0
        # travel direction f = unit(axle x n), lateral = n x f
        ax, ay, az = axles[k, 0], axles[k, 1], axles[k, 2]
        f0 = ay * n[2] - az * n[1]
        f1 = az * n[0] - ax * n[2]
        f2 = ax * n[1] - ay * n[0]
        fl = max(math.sqrt(f0 * f0 + f1 * f1 + f2 * f2), 1e-9)
        f[0], f[1], f[2] = f0 / fl, f1 / fl, f2 / fl
        lat[0] = n[1] * f[2] - n[2] * f[1]
        lat[1] = n[2] * f[0] - n[0] * f[2]
        lat[2] = n[0] * f[1] - n[1] * f[0]
        vf = v[k, 0] * f[0] + v[k, 1] * f[1] + v[k, 2] * f[2]
        vl = v[k, 0] * lat[0] + v[k, 1] * lat[1] + v[k, 2] * lat[2]
        vn = v[k, 0] * n[0] + v[k, 1] * n[1] + v[k, 2] * n[2]
        rim = r * (w[k, 0] * ax + w[k, 1] * ay + w[k, 2] * az)
        speed = max(abs(rim), abs(vf))
        s_kin = (rim - vf) / max(speed, rest_speed)
        lat_kin = vl / max(speed, rest_speed)
        roll_kin = min(abs(vf) / rest_speed, 1.0)
        # transient states over one contact length of travel (SoilContact._relax)
        length = max(r * math.acos(1.0 - min(max(z / r, 0.0), 1.0)), min_relaxation)
        keep = math.exp(-speed * dt / length)
        s_f = s_kin + (s_state[k] - s_kin) * keep
        lat_slip = lat_kin + (lat_state[k] - lat_kin) * keep
        rolling = roll_kin + (roll_state[k] - roll_kin) * keep
        s_state[k], lat_state[k], roll_state[k] = s_f, lat_slip, rolling
        sgn = np.sign(rim) if abs(rim) >= 0.5 * rest_speed else np.sign(vf)
        if sgn == 0.0:
            sgn = 1.0
        s = min(max(sgn * s_f, -1.0), 1.0)
        zc = z if inside else 0.0
        wheel_forces(zc, s, math.atan(lat_slip), rolling, lat_slip, p, nodes, weights, out)
        load = max(out[0] - damping * vn, 0.0) if inside else 0.0
        dp, fy = sgn * out[1], out[3]
        arm = r - zc
        for i in range(3):
            wrench[1, k, i] = centres[k, i] - arm * n[i]
            wrench[0, k, i] = load * n[i] + dp * f[i] + fy * lat[i]
        axial = arm * dp - sgn * out[2]
        wrench[2, k, 0], wrench[2, k, 1], wrench[2, k, 2] = axial * ax, axial * ay, axial * az
        slip_sinkage[0, k] = s
        slip_sinkage[1, k] = zc
        in_soil = zc > 0.0
        inside_out[k] = in_soil
        slip_sum[k] += s * (1.0 if in_soil else 0.0)
        slip_count[k] += 1.0 if in_soil else 0.0
    return True


@njit(cache=True)
def y_axes(a: np.ndarray) -> np.ndarray:
    """The rotated y axis ``(2 (xy - zw), 1 - 2 (x^2 + z^2), 2 (yz + xw))`` of each row's unit
    quaternion (x, y, z, w) in columns 3-6 of ``a`` (k, >= 7): a wheel's axle from its link
    state."""
    out = np.empty((len(a), 3))
    for i in range(len(a)):
        x, y, z, w = a[i, 3], a[i, 4], a[i, 5], a[i, 6]
        out[i, 0] = 2.0 * (x * y - z * w)
        out[i, 1] = 1.0 - 2.0 * (x * x + z * z)
        out[i, 2] = 2.0 * (y * z + x * w)
    return out


@njit(cache=True)
def rolling_wrenches_of_links(links: np.ndarray, normals: np.ndarray, s_state: np.ndarray,
                              lat_state: np.ndarray, roll_state: np.ndarray, heights: np.ndarray,
                              grid: np.ndarray, p: np.ndarray, nodes: np.ndarray,
                              weights: np.ndarray, consts: np.ndarray, wrench: np.ndarray,
                              slip_sinkage: np.ndarray, inside_out: np.ndarray,
                              slip_sum: np.ndarray, slip_count: np.ndarray) -> bool:
    """:func:`rolling_wrenches` on the wheels' link-state rows (k, 13: centre, quaternion,
    velocity, angular velocity), the axles from the quaternions (:func:`y_axes`): one call a
    physics step. In a drive each physics step leaves the caches cold, and every Python or
    NumPy call around the kernel then costs several microseconds."""
    return rolling_wrenches(links[:, 0:3], y_axes(links), links[:, 7:10], links[:, 10:13],
                            normals, s_state, lat_state, roll_state, heights, grid, p, nodes,
                            weights, consts, wrench, slip_sinkage, inside_out, slip_sum,
                            slip_count)


__all__ = ["pack", "wheel_forces", "forces_many", "rolling_wrenches", "y_axes",
           "rolling_wrenches_of_links", "OUT"]
