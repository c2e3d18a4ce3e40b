"""A rock field: rocks drawn from a size-frequency law, placed on the ground, and their meshes.

Rocks are stored column-wise (one numpy array per attribute) because a Surveyor VII field of
100 m x 100 m holds about 10,500 rocks. ``z_m`` is the rock's base (below the ground when it is
partly buried), so its top is at ``z_m + height_m``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roversim.config import SHAPE_PATTERN, SHAPES_ALLOWED, TerrainConfig
from roversim.errors import ConfigError
from roversim.io import atomic_writer
from roversim.rng import generator
from roversim.terrain.ground import Ground, make_ground
from roversim.terrain.sfd import SizeFrequencyLaw, law_for, sample_diameters
from roversim.terrain.shapes import irregular_meshes, irregular_params, irregular_subdivisions, rock_mesh

# relative amplitude of the fractal radial displacement of irregular rocks: 0.25 gives angular,
# blocky outlines without self-intersection (0.6 is the mesh generator's limit); formerly the
# scenario key ``terrain.irregular_roughness``, which no scenario or test ever set
IRREGULAR_ROUGHNESS = 0.25
# the most rocks a field is drawn with: 10^8 rocks are gigabytes of arrays before any mesh (the
# default field has about 10^4); the commands refuse far smaller jobs that would not fit
# (roversim.experiments.job_size), this stops a Python caller before the allocation kills it
MAX_ROCKS = 1e8
ROCK_COLUMNS = ("id", "x_m", "y_m", "z_m", "yaw_rad", "diameter_m", "height_m", "shape")


@dataclass
class RockField:
    """Rocks (column arrays), the ground under them, and how they were made."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    yaw: np.ndarray
    diameter: np.ndarray
    height: np.ndarray
    shape: np.ndarray  # dtype object / str
    ground: Ground
    area_m: tuple[float, float]
    law: SizeFrequencyLaw | None
    seed: int
    roughness: float = 0.25
    mesh_params: np.ndarray | None = None  # (n, IRREGULAR_PARAMS) shape parameters per rock

    def __post_init__(self) -> None:
        if self.mesh_params is None:
            self.mesh_params = irregular_params(generator(self.seed, "rock_meshes"), len(self.x))

    def __len__(self) -> int:
        return len(self.x)

    @property
    def top(self) -> np.ndarray:
        return self.z + self.height

    def rock_meshes(self, indices: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Rock meshes in the world frame (vertices, faces), for all rocks or ``indices``.

        Irregular rocks use the per-rock parameters drawn with the field, batched by mesh
        detail, so a rock's mesh is the same whether it is made alone or with the whole field.
        """
        idx = np.arange(len(self)) if indices is None else np.asarray(indices, dtype=np.int64)
        local: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        irr = idx[self.shape[idx] == "irregular"]
        levels = np.array([irregular_subdivisions(d) for d in self.diameter[irr]], dtype=int)
        for lev in (1, 2, 3):
            sel = irr[levels == lev]
            if len(sel):
                V, F = irregular_meshes(self.diameter[sel], self.height[sel], self.mesh_params[sel],
                                        self.roughness, lev)
                for k, i in enumerate(sel):
                    local[int(i)] = (V[k], F)
        out = []
        for i in idx:
            i = int(i)
            V, F = local[i] if i in local else rock_mesh(
                str(self.shape[i]), float(self.diameter[i]), float(self.height[i]))
            c, s = math.cos(self.yaw[i]), math.sin(self.yaw[i])
            W = np.empty_like(V)
            W[:, 0] = c * V[:, 0] - s * V[:, 1] + self.x[i]
            W[:, 1] = s * V[:, 0] + c * V[:, 1] + self.y[i]
            W[:, 2] = V[:, 2] + self.z[i]
            out.append((W, F))
        return out

    def near(self, x: float, y: float, radius: float) -> np.ndarray:
        """Indices of the rocks whose footprint reaches within ``radius`` of (x, y)."""
        return np.flatnonzero(np.hypot(self.x - x, self.y - y) <= radius + 0.5 * self.diameter)

    def subset(self, indices: np.ndarray, extent: tuple[float, float, float, float] | None = None
               ) -> "RockField":
        """The same rocks (same meshes) restricted to ``indices``, the ground cropped to ``extent``."""
        idx = np.asarray(indices, dtype=np.int64)
        ground = self.ground if extent is None else self.ground.crop(*extent)
        return RockField(self.x[idx], self.y[idx], self.z[idx], self.yaw[idx], self.diameter[idx],
                         self.height[idx], self.shape[idx], ground, self.area_m, self.law,
                         self.seed, self.roughness, self.mesh_params[idx])

    def around(self, x: float, y: float, radius: float) -> "RockField":
        """The part of the field within ``radius`` of (x, y): what a sensor there can see."""
        return self.subset(self.near(x, y, radius), (x - radius, x + radius, y - radius, y + radius))

    def scene_mesh(self, meshes: list[tuple[np.ndarray, np.ndarray]] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The whole scene as one mesh: vertices, faces and the owner of each face (-1 = ground)."""
        meshes = self.rock_meshes() if meshes is None else meshes
        gV, gF = self.ground.mesh()
        Vs, Fs, owners = [gV], [gF], [np.full(len(gF), -1, dtype=np.int64)]
        off = len(gV)
        for i, (V, F) in enumerate(meshes):
            Vs.append(V)
            Fs.append(F + off)
            owners.append(np.full(len(F), i, dtype=np.int64))
            off += len(V)
        return np.vstack(Vs), np.vstack(Fs), np.concatenate(owners)

    def counts_at_least(self, diameters: list[float]) -> dict[str, int]:
        return {f">={d:g}m": int((self.diameter >= d).sum()) for d in diameters}


def _place(n: int, area: tuple[float, float], diam: np.ndarray, spacing: float,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Uniform positions; with ``spacing`` > 0, footprint circles keep that gap (largest first)."""
    if spacing <= 0.0:
        return rng.uniform(0, area[0], n), rng.uniform(0, area[1], n)
    order = np.argsort(-diam)
    xs, ys = np.full(n, np.nan), np.full(n, np.nan)
    cell = float(diam.max()) + spacing
    grid: dict[tuple[int, int], list[int]] = {}
    for i in order:
        for _ in range(100):
            x, y = rng.uniform(0, area[0]), rng.uniform(0, area[1])
            cx, cy = int(x // cell), int(y // cell)
            ok = True
            for gx in (cx - 1, cx, cx + 1):
                for gy in (cy - 1, cy, cy + 1):
                    for j in grid.get((gx, gy), ()):
                        if math.hypot(x - xs[j], y - ys[j]) < 0.5 * (diam[i] + diam[j]) + spacing:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                xs[i], ys[i] = x, y
                grid.setdefault((cx, cy), []).append(int(i))
                break
        else:
            raise ConfigError("cannot place the rocks with this minimum spacing",
                              key="terrain.min_spacing_m", value=spacing,
                              allowed="a smaller spacing or a sparser site")
    return xs, ys


def _base_z(ground: Ground, x: np.ndarray, y: np.ndarray, diam: np.ndarray) -> np.ndarray:
    """Lowest ground height under each footprint (centre and 8 points on the rim)."""
    z = ground.height_at(x, y)
    if ground.is_flat:
        return z
    for a in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        z = np.minimum(z, ground.height_at(x + 0.5 * diam * np.cos(a), y + 0.5 * diam * np.sin(a)))
    return z


def _draw_rocks(cfg: TerrainConfig, d: np.ndarray, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Shape, height, burial fraction and yaw of rocks of diameters ``d`` (in that draw order)."""
    n = len(d)
    shapes = np.array(cfg.shapes, dtype=object)[rng.integers(0, len(cfg.shapes), n)]
    ratio = np.clip(rng.normal(cfg.height_ratio_mean, cfg.height_ratio_std, n),
                    cfg.height_ratio_min, cfg.height_ratio_max)
    h = ratio * d
    burial = rng.uniform(0.0, cfg.burial_max_fraction, n)
    yaw = rng.uniform(-np.pi, np.pi, n)
    return shapes, h, burial, yaw


def _base_heights(ground: Ground, x: np.ndarray, y: np.ndarray, d: np.ndarray, h: np.ndarray,
                  burial: np.ndarray) -> np.ndarray:
    """Rock bases: sunk by their burial below the lowest ground under the footprint."""
    z = _base_z(ground, x, y, d) - burial * h
    # on steep ground (crater walls) keep at least 10 % of the rock above the ground at its centre
    return np.maximum(z, ground.height_at(x, y) - 0.9 * h)


def generate_field(terrain_cfg: TerrainConfig, seed: int) -> RockField:
    """Draw a rock field for a ``TerrainConfig`` (or load ``rocks_csv``) from one seed."""
    cfg = terrain_cfg
    area = (float(cfg.area_m[0]), float(cfg.area_m[1]))
    ground = make_ground(cfg, area, generator(seed, "ground"))
    if cfg.rocks_csv:
        return load_rocks_csv(Path(cfg.rocks_csv), ground, area, seed, IRREGULAR_ROUGHNESS)
    law = law_for(cfg.site, golombek_k=cfg.golombek_k, K=cfg.power_law_K_per_m2,
                  gamma=cfg.power_law_gamma)
    area_m2 = area[0] * area[1] * cfg.density_scale
    expected = law.expected_count(area_m2, cfg.min_diameter_m, cfg.max_diameter_m)
    if expected > MAX_ROCKS:
        raise ConfigError(f"the field would hold about {expected:.3g} rocks (at most "
                          f"{MAX_ROCKS:.0e}); raise the smallest diameter or shrink the area",
                          key="terrain.min_diameter_m", value=cfg.min_diameter_m)
    rng = generator(seed, "rocks")
    d = sample_diameters(law, area[0] * area[1] * cfg.density_scale, cfg.min_diameter_m,
                         cfg.max_diameter_m, rng)
    shapes, h, burial, yaw = _draw_rocks(cfg, d, rng)
    x, y = _place(len(d), area, d, cfg.min_spacing_m, rng)
    z = _base_heights(ground, x, y, d, h, burial)
    return RockField(x, y, z, yaw, d, h, shapes, ground, area, law, seed, IRREGULAR_ROUGHNESS)


def field_with_rocks_at(terrain_cfg: TerrainConfig, seed: int, x: np.ndarray, y: np.ndarray
                        ) -> RockField:
    """A field of exactly ``len(x)`` rocks at the given positions, on the ground
    :func:`generate_field` draws for ``seed``: diameters from the site's law within
    [``min_diameter_m``, ``max_diameter_m``), heights, burial, yaw and shape drawn as it does.
    For studies that fix how many rocks a sensor sees."""
    cfg = terrain_cfg
    area = (float(cfg.area_m[0]), float(cfg.area_m[1]))
    ground = make_ground(cfg, area, generator(seed, "ground"))
    law = law_for(cfg.site, golombek_k=cfg.golombek_k, K=cfg.power_law_K_per_m2,
                  gamma=cfg.power_law_gamma)
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"x and y must be 1-D arrays of one length, got shapes {x.shape} and "
                         f"{y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("rock positions must be finite")
    rng = generator(seed, "rocks_at")
    d = law.inverse_cdf(rng.random(len(x)), cfg.min_diameter_m, cfg.max_diameter_m)
    shapes, h, burial, yaw = _draw_rocks(cfg, d, rng)
    z = _base_heights(ground, x, y, d, h, burial)
    return RockField(x, y, z, yaw, d, h, shapes, ground, area, law, seed, IRREGULAR_ROUGHNESS)


def write_rocks_csv(field: RockField, path: Path) -> None:
    """Write ``rocks.csv`` atomically (columns ``ROCK_COLUMNS``)."""

    with atomic_writer(path) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(ROCK_COLUMNS)
        for i in range(len(field)):
            w.writerow([i, f"{field.x[i]:.6f}", f"{field.y[i]:.6f}", f"{field.z[i]:.6f}",
                        f"{field.yaw[i]:.6f}", f"{field.diameter[i]:.6f}", f"{field.height[i]:.6f}",
                        field.shape[i]])


def load_rocks_csv(path: Path, ground: Ground, area: tuple[float, float], seed: int,
                   roughness: float = 0.25) -> RockField:
    """Read a user's rock list. Required columns: x_m, y_m, diameter_m, height_m, shape;
    optional: z_m (base height; default: on the ground), yaw_rad (default 0), id."""

    if not path.is_file():
        raise ConfigError("file not found", file=str(path), key="terrain.rocks_csv")
    required = ("x_m", "y_m", "diameter_m", "height_m", "shape")
    cols: dict[str, list] = {k: [] for k in ("x_m", "y_m", "z_m", "yaw_rad", "diameter_m",
                                             "height_m", "shape")}
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = [c for c in required if c not in (reader.fieldnames or [])]
        if missing:
            raise ConfigError(f"missing column(s) {', '.join(missing)}", file=str(path),
                              allowed="columns " + ", ".join(ROCK_COLUMNS))
        for row_no, row in enumerate(reader, start=2):
            for k in ("x_m", "y_m", "diameter_m", "height_m", "z_m", "yaw_rad"):
                v = row.get(k)
                if v in (None, "") and k in ("z_m", "yaw_rad"):
                    cols[k].append(np.nan if k == "z_m" else 0.0)
                    continue
                try:
                    val = float(v)  # type: ignore[arg-type]
                except (TypeError, ValueError):
                    val = math.nan
                if not math.isfinite(val):
                    raise ConfigError("not a finite number", file=str(path),
                                      key=f"line {row_no}: {k}", value=v)
                if k in ("x_m", "y_m"):
                    side = area[0] if k == "x_m" else area[1]
                    if not 0.0 <= val <= side:
                        raise ConfigError("rock outside the field (terrain.area_m)", file=str(path),
                                          key=f"line {row_no}: {k}", value=val,
                                          allowed=f"[0, {side:g}] m")
                if k in ("diameter_m", "height_m") and not val > 0:
                    raise ConfigError("must be positive", file=str(path),
                                      key=f"line {row_no}: {k}", value=v)
                cols[k].append(val)
            s = (row.get("shape") or "").strip()
            m = SHAPE_PATTERN.match(s)
            if not m or (m.group(2) is not None and int(m.group(2)) < 3):
                raise ConfigError("unknown shape", file=str(path), key=f"line {row_no}: shape",
                                  value=s, allowed=SHAPES_ALLOWED)
            cols["shape"].append(s)
    a = {k: np.asarray(v, dtype=float) for k, v in cols.items() if k != "shape"}
    z = a["z_m"]
    on_ground = np.isnan(z)
    if on_ground.any():
        z[on_ground] = _base_z(ground, a["x_m"][on_ground], a["y_m"][on_ground],
                               a["diameter_m"][on_ground])
    return RockField(a["x_m"], a["y_m"], z, a["yaw_rad"], a["diameter_m"], a["height_m"],
                     np.asarray(cols["shape"], dtype=object), ground, area, None, seed, roughness)
