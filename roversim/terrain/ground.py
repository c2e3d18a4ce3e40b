"""The ground surface: flat, fractional Brownian (rough), with optional craters.

The ground is a regular height grid z(x, y) (metres, z up) covering the field plus a margin, or
the plane z = 0 when flat with no craters. Heights between grid nodes are bilinear, which is
exactly the surface of the triangulated grid mesh along the cell diagonal split used here only
approximately; the mesh itself is the geometry the physics and the sensors see.

Models (sources tagged [S] published, [E] commonly quoted engineering figures):
- Roughness: spectral synthesis of fractional Brownian surfaces, power spectrum
  P(k) ~ k^-(2H + 2), Hurst exponent H ~ 0.5-0.7 below about 1 m (Helfenstein & Shepard 1999
  [S]); the amplitude is set so the RMS slope over ``SLOPE_BASELINE_M`` (about a wheelbase)
  equals ``rms_slope_deg``, a few degrees for mare, ~10 for highlands [E].
- Craters: lunar equilibrium N(>=D) = 10^-1.1 D^-2 per m^2 (Trask 1966 [S], confirmed by Minton
  et al. 2019 [P]) or the VIPER spec 0.0292 D^-1.92 [S]; radial profile of Fassett & Thomson
  2014 eq. 4 [S] (floor, wall and rim polynomials in units of D, r = distance / radius),
  scaled so the depth/diameter ratio, rim crest to floor as crater morphometry measures it
  (Pike 1977; the unscaled profile's 0.218 is Pike's fresh 0.2), matches ``CRATER_DEPTH_RATIO``
  (about 0.10-0.11 for small fresh craters, Stopar et al. 2017 [S]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from roversim.config import TerrainConfig

CRATER_LAWS = {"trask": (10 ** -1.1, -2.0), "viper": (0.0292, -1.92)}
FT_FLOOR_DEPTH = 0.181  # Fassett & Thomson floor depth below the surroundings, in units of D
FT_RIM_RADIUS = 0.98  # ... and the rim crest's radius (the wall and rim polynomials meet there)
# depth / diameter of the craters (formerly the key ``craters.depth_ratio``, never set): 0.11,
# small fresh lunar craters measure 0.10-0.11 (Stopar et al. 2017)
CRATER_DEPTH_RATIO = 0.11
# baseline of the RMS slope that ``ground.rms_slope_deg`` sets: 0.5 m, about the rover's
# wheelbase, so the slope is the one a wheel pair rides (formerly ``ground.slope_baseline_m``)
SLOPE_BASELINE_M = 0.5
# an fbm ground's RMS slope when ``ground.rms_slope_deg`` is null: mare-like [E]
FBM_RMS_SLOPE_DEG = 3.0
# the ground extends this far beyond the rock field on every side, so the rover and the sensor
# footprints near the edge still see ground (formerly ``ground.margin_m``, never set)
GROUND_MARGIN_M = 5.0


@dataclass
class Crater:
    x: float
    y: float
    diameter: float


@dataclass
class Ground:
    """A height grid (``heights[iy, ix]`` at ``x0 + ix*res``, ``y0 + iy*res``) or a flat plane."""

    x0: float = 0.0
    y0: float = 0.0
    resolution: float = 1.0
    heights: np.ndarray | None = None  # None = the plane z = 0
    craters: list[Crater] = field(default_factory=list)
    extent: tuple[float, float, float, float] = (0.0, 100.0, 0.0, 100.0)  # xmin, xmax, ymin, ymax

    @property
    def is_flat(self) -> bool:
        return self.heights is None

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Ground height at points (bilinear on the grid, 0 for the plane); beyond the grid the
        edge's height, NaN where x or y is NaN."""
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        unknown = np.isnan(x) | np.isnan(y)
        if self.heights is None:
            return np.where(unknown, np.nan, 0.0)
        h = self.heights
        fx = np.clip((x - self.x0) / self.resolution, 0, h.shape[1] - 1.000001)
        fy = np.clip((y - self.y0) / self.resolution, 0, h.shape[0] - 1.000001)
        if unknown.any():  # looked up at the corner, then unknown
            return np.where(unknown, np.nan, self.height_at(np.where(unknown, self.x0, x),
                                                            np.where(unknown, self.y0, y)))
        ix, iy = np.floor(fx).astype(int), np.floor(fy).astype(int)
        tx, ty = fx - ix, fy - iy
        # split each cell along the (ix, iy)-(ix+1, iy+1) diagonal, as the mesh does
        h00 = h[iy, ix]
        h11 = h[iy + 1, ix + 1]
        h10 = h[iy, ix + 1]
        h01 = h[iy + 1, ix]
        lower = tx >= ty
        z_lower = h00 + tx * (h10 - h00) + ty * (h11 - h10)
        z_upper = h00 + ty * (h01 - h00) + tx * (h11 - h01)
        return np.where(lower, z_lower, z_upper)

    def surface(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Height and upward unit normal (n, 3) of the ground at points (x, y): the plane of the
        mesh triangle under each point (the same triangles as :meth:`height_at` and
        :meth:`mesh`)."""
        x = np.atleast_1d(np.asarray(x, float))
        y = np.atleast_1d(np.asarray(y, float))
        if self.heights is None:
            n = np.zeros((len(x), 3))
            n[:, 2] = 1.0
            return np.zeros(len(x)), n
        h, res = self.heights, self.resolution
        fx = np.clip((x - self.x0) / res, 0, h.shape[1] - 1.000001)
        fy = np.clip((y - self.y0) / res, 0, h.shape[0] - 1.000001)
        ix, iy = np.floor(fx).astype(int), np.floor(fy).astype(int)
        tx, ty = fx - ix, fy - iy
        h00, h11 = h[iy, ix], h[iy + 1, ix + 1]
        h10, h01 = h[iy, ix + 1], h[iy + 1, ix]
        lower = tx >= ty
        dzdx = np.where(lower, h10 - h00, h11 - h01) / res
        dzdy = np.where(lower, h11 - h10, h01 - h00) / res
        z = np.where(lower, h00 + tx * (h10 - h00) + ty * (h11 - h10),
                     h00 + ty * (h01 - h00) + tx * (h11 - h01))
        n = np.column_stack([-dzdx, -dzdy, np.ones(len(x))])
        return z, n / np.linalg.norm(n, axis=1, keepdims=True)

    def crop(self, xmin: float, xmax: float, ymin: float, ymax: float) -> "Ground":
        """The ground restricted to a rectangle (whole grid cells; craters kept if they reach it)."""
        ex = (max(xmin, self.extent[0]), min(xmax, self.extent[1]),
              max(ymin, self.extent[2]), min(ymax, self.extent[3]))
        if self.heights is None:
            return Ground(extent=ex)
        ny, nx = self.heights.shape
        ix0 = int(np.clip(np.floor((ex[0] - self.x0) / self.resolution), 0, nx - 2))
        ix1 = int(np.clip(np.ceil((ex[1] - self.x0) / self.resolution), ix0 + 1, nx - 1))
        iy0 = int(np.clip(np.floor((ex[2] - self.y0) / self.resolution), 0, ny - 2))
        iy1 = int(np.clip(np.ceil((ex[3] - self.y0) / self.resolution), iy0 + 1, ny - 1))
        x0 = self.x0 + ix0 * self.resolution
        y0 = self.y0 + iy0 * self.resolution
        return Ground(x0=x0, y0=y0, resolution=self.resolution,
                      heights=self.heights[iy0:iy1 + 1, ix0:ix1 + 1].copy(), craters=self.craters,
                      extent=(x0, self.x0 + ix1 * self.resolution, y0, self.y0 + iy1 * self.resolution))

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Triangle mesh (vertices, faces) of the ground, outward normals up."""
        xmin, xmax, ymin, ymax = self.extent
        if self.heights is None:
            V = np.array([[xmin, ymin, 0.0], [xmax, ymin, 0.0], [xmax, ymax, 0.0], [xmin, ymax, 0.0]])
            F = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
            return V, F
        ny, nx = self.heights.shape
        xs = self.x0 + self.resolution * np.arange(nx)
        ys = self.y0 + self.resolution * np.arange(ny)
        X, Y = np.meshgrid(xs, ys)
        V = np.column_stack([X.ravel(), Y.ravel(), self.heights.ravel()])
        idx = np.arange(nx * ny).reshape(ny, nx)
        a = idx[:-1, :-1].ravel()
        b = idx[:-1, 1:].ravel()
        c = idx[1:, 1:].ravel()
        d = idx[1:, :-1].ravel()
        F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)
        return V, F


def fbm_heights(nx: int, ny: int, res: float, hurst: float, rng: np.random.Generator) -> np.ndarray:
    """Zero-mean fractional Brownian surface by spectral synthesis (unit-free amplitude)."""
    kx = np.fft.fftfreq(nx, d=res)
    ky = np.fft.fftfreq(ny, d=res)
    K = np.sqrt(kx[None, :] ** 2 + ky[:, None] ** 2)
    K[0, 0] = np.inf
    amp = K ** (-(hurst + 1.0))  # |F| ~ k^-(H+1)  <=>  P(k) ~ k^-(2H+2)
    noise = rng.normal(size=(ny, nx)) + 1j * rng.normal(size=(ny, nx))
    z = np.real(np.fft.ifft2(noise * amp))
    return z - z.mean()


def rms_slope(heights: np.ndarray, res: float, baseline: float) -> float:
    """RMS slope (radians) of height differences over ``baseline`` along x and y."""
    s = max(1, int(round(baseline / res)))
    dx = (heights[:, s:] - heights[:, :-s]) / (s * res)
    dy = (heights[s:, :] - heights[:-s, :]) / (s * res)
    return float(np.arctan(np.sqrt(0.5 * (np.mean(dx ** 2) + np.mean(dy ** 2)))))


def crater_profile(r: np.ndarray) -> np.ndarray:
    """Fassett & Thomson 2014 eq. 4: height in units of D against r = distance / radius."""
    r = np.asarray(r, float)
    z = np.zeros_like(r)
    floor = r <= 0.2
    wall = (r > 0.2) & (r <= 0.98)
    rim = (r > 0.98) & (r <= 1.5)
    z[floor] = -0.181
    rw = r[wall]
    z[wall] = -0.228809953 + 0.227533882 * rw + 0.083116795 * rw ** 2 - 0.039499407 * rw ** 3
    rr = r[rim]
    z[rim] = 0.188253307 - 0.187050452 * rr + 0.01844746 * rr ** 2 + 0.01505647 * rr ** 3
    return z


def rim_to_floor() -> float:
    """The Fassett & Thomson profile's depth from rim crest to floor, in units of D (0.218)."""
    return float(crater_profile(np.array([FT_RIM_RADIUS]))[0]) + FT_FLOOR_DEPTH


def sample_craters(law: str, area_m2: float, d_min: float, d_max: float,
                   extent: tuple[float, float, float, float], rng: np.random.Generator) -> list[Crater]:
    """Poisson number of craters from the equilibrium law, diameters by inverse CDF."""
    K, g = CRATER_LAWS[law]
    na, nb = K * d_min ** g, K * d_max ** g
    n = rng.poisson(area_m2 * (na - nb))
    u = rng.random(n)
    d = ((na - u * (na - nb)) / K) ** (1.0 / g)
    xs = rng.uniform(extent[0], extent[1], n)
    ys = rng.uniform(extent[2], extent[3], n)
    return [Crater(float(x), float(y), float(di)) for x, y, di in zip(xs, ys, d)]


def make_ground(cfg: TerrainConfig, area_m: tuple[float, float], rng: np.random.Generator) -> Ground:
    """Build the ground for a ``TerrainConfig`` over [0, W] x [0, L] plus the margin."""
    g = cfg.ground
    m = GROUND_MARGIN_M
    extent = (-m, area_m[0] + m, -m, area_m[1] + m)
    if g.type == "flat" and not cfg.craters.enabled:
        return Ground(extent=extent)
    res = g.resolution_m
    nx = int(math.ceil((extent[1] - extent[0]) / res)) + 1
    ny = int(math.ceil((extent[3] - extent[2]) / res)) + 1
    h = np.zeros((ny, nx))
    # relief: fbm always (FBM_RMS_SLOPE_DEG unless set), an incline only when it is set
    rms = g.rms_slope_deg if g.rms_slope_deg is not None else \
        (FBM_RMS_SLOPE_DEG if g.type == "fbm" else 0.0)
    if g.type in ("fbm", "incline") and rms > 0:
        z = fbm_heights(nx, ny, res, g.hurst, rng)
        s = rms_slope(z, res, SLOPE_BASELINE_M)
        h = z * (math.tan(math.radians(rms)) / math.tan(s))
    if g.type == "incline":
        xs = extent[0] + res * np.arange(nx)
        h = h + math.tan(math.radians(g.incline_deg)) * xs[None, :]
    craters: list[Crater] = []
    if cfg.craters.enabled:
        c = cfg.craters
        craters = sample_craters(c.law, area_m[0] * area_m[1], c.min_diameter_m, c.max_diameter_m,
                                 (0.0, area_m[0], 0.0, area_m[1]), rng)
        xs = extent[0] + res * np.arange(nx)
        ys = extent[2] + res * np.arange(ny)
        scale = CRATER_DEPTH_RATIO / rim_to_floor()
        for cr in craters:
            R = cr.diameter / 2.0
            ix0, ix1 = np.searchsorted(xs, [cr.x - 1.5 * R, cr.x + 1.5 * R])
            iy0, iy1 = np.searchsorted(ys, [cr.y - 1.5 * R, cr.y + 1.5 * R])
            X, Y = np.meshgrid(xs[ix0:ix1], ys[iy0:iy1])
            r = np.hypot(X - cr.x, Y - cr.y) / R
            h[iy0:iy1, ix0:ix1] += scale * cr.diameter * crater_profile(r)
    return Ground(x0=extent[0], y0=extent[2], resolution=res, heights=h, craters=craters,
                  extent=(extent[0], extent[0] + res * (nx - 1), extent[2], extent[2] + res * (ny - 1)))
