"""Rock meshes: regular N-gonal prisms, cylinders and irregular rocks, and their 2D footprints.

All meshes are in the rock's own frame: the vertical axis is z, the base is at z = 0, the top at
z = height, and the footprint is centred on the z axis. Conventions (documented in the README):

- ``prismN``: a right prism whose horizontal section is the regular N-gon **inscribed** in the
  circle of the rock's diameter D (its vertices lie on radius D/2); one vertex on the +x axis.
- ``cylinder``: a right circular cylinder of diameter D, its circle approximated by a polygon
  whose vertices lie on radius D/2 (at least 24 sides, sagitta under 1 mm).
- ``irregular``: a star-shaped body built from a subdivided icosahedron with fractal (multi-octave)
  radial displacement, an elongation drawn per rock, then scaled so that its horizontal extent
  from the axis is D/2 and its height exactly H. A star-shaped radial displacement of a sphere
  cannot self-intersect, so the mesh stays watertight; real rocks are fractal (the study's open
  question) and this gives them angular, lumpy silhouettes.

Every mesh is a closed, consistently outward-oriented triangle surface with positive volume.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

import numpy as np

SAGITTA_TOL_M = 0.001
_PRISM = re.compile(r"^prism(\d+)$")


def polygon_sides(shape: str, diameter: float) -> int:
    """Number of sides of the horizontal section for ``prismN`` or ``cylinder``."""
    m = _PRISM.match(shape)
    if m:
        return int(m.group(1))
    if shape == "cylinder":
        r = diameter / 2.0
        if r <= SAGITTA_TOL_M:
            return 24
        return int(min(128, max(24, math.ceil(math.pi / math.acos(1.0 - SAGITTA_TOL_M / r)))))
    raise ValueError(f"{shape!r} has no polygonal section")


def footprint_2d(shape: str, diameter: float, yaw: float = 0.0) -> np.ndarray:
    """The 2D footprint (M, 2), counter-clockwise: inscribed N-gon or circle polygon."""
    n = polygon_sides(shape, diameter)
    ang = yaw + 2.0 * np.pi * np.arange(n) / n
    return 0.5 * diameter * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def prism_mesh(polygon: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed right prism over a convex CCW polygon (M, 2), base z = 0, top z = height."""
    m = len(polygon)
    bot = np.column_stack([polygon, np.zeros(m)])
    top = np.column_stack([polygon, np.full(m, height)])
    verts = np.vstack([bot, top, [[0.0, 0.0, 0.0], [0.0, 0.0, height]]])
    i = np.arange(m)
    j = (i + 1) % m
    cb, ct = 2 * m, 2 * m + 1
    sides = np.concatenate([np.stack([i, j, m + j], 1), np.stack([i, m + j, m + i], 1)])
    top_f = np.stack([np.full(m, ct), m + i, m + j], 1)
    bot_f = np.stack([np.full(m, cb), j, i], 1)
    return verts, np.concatenate([sides, top_f, bot_f]).astype(np.int64)


@lru_cache(maxsize=8)
def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere vertices and outward faces (cached template)."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = [tuple(x) for x in f]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int, cache: dict[tuple[int, int], int] = cache) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                p = verts[a] + verts[b]
                verts.append(p / np.linalg.norm(p))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    V = np.array(verts)
    F = np.array(faces, dtype=np.int64)
    return V, F


def irregular_subdivisions(diameter: float) -> int:
    """Mesh detail by size: small rocks need few triangles, large ones show their roughness."""
    return 1 if diameter < 0.25 else (2 if diameter < 0.8 else 3)


IRREGULAR_OCTAVES = 4
IRREGULAR_PARAMS = IRREGULAR_OCTAVES * 12 + 1  # per octave 3 unit directions + 3 phases; elongation


def irregular_params(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random shape parameters of ``n`` irregular rocks, (n, IRREGULAR_PARAMS).

    Drawn once per field, so any subset of rocks gets the same meshes as the whole field.
    """
    dirs = rng.normal(size=(n, IRREGULAR_OCTAVES, 3, 3))
    dirs /= np.linalg.norm(dirs, axis=3, keepdims=True)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(n, IRREGULAR_OCTAVES, 3))
    elong = rng.uniform(0.7, 1.0, size=(n, 1))
    return np.concatenate([dirs.reshape(n, 9 * IRREGULAR_OCTAVES),
                           phases.reshape(n, 3 * IRREGULAR_OCTAVES), elong], axis=1)


def irregular_meshes(diameters: np.ndarray, heights: np.ndarray, params: np.ndarray,
                     roughness: float = 0.25, subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A batch of fractal-roughened star-shaped rocks sharing one mesh topology.

    Returns vertices (n, V, 3) and the shared faces (F, 3). Each rock's horizontal extent from
    its axis is D/2 and its height exactly H. The radial displacement sums four octaves of random
    cosine waves whose amplitude falls as 2^(-0.7 octave), i.e. a Hurst exponent of 0.7, the
    regolith/rock roughness range of Helfenstein & Shepard 1999 [S].
    """
    diameters = np.asarray(diameters, float)
    heights = np.asarray(heights, float)
    params = np.asarray(params, float).reshape(len(diameters), IRREGULAR_PARAMS)
    n = len(diameters)
    k = IRREGULAR_OCTAVES
    dirs_all = params[:, : 9 * k].reshape(n, k, 3, 3)
    phases_all = params[:, 9 * k: 12 * k].reshape(n, k, 3)
    elong = params[:, -1]
    V0, F = _icosphere(subdivisions)
    r = np.ones((n, len(V0)))
    amp = roughness
    for octave in range(k):
        freq = 1.5 * 2.0 ** octave
        proj = np.einsum("vk,njk->nvj", V0, dirs_all[:, octave])
        r += amp * np.cos(freq * proj + phases_all[:, octave, None, :]).sum(axis=2) / math.sqrt(3.0)
        amp *= 2.0 ** -0.7
    r = np.clip(r, 0.35, None)
    V = V0[None, :, :] * r[:, :, None]
    V[:, :, 1] *= elong[:, None]
    V[:, :, 2] -= V[:, :, 2].min(axis=1, keepdims=True)
    horiz = np.sqrt(V[:, :, 0] ** 2 + V[:, :, 1] ** 2).max(axis=1)
    s = 0.5 * diameters / horiz
    V[:, :, 0] *= s[:, None]
    V[:, :, 1] *= s[:, None]
    V[:, :, 2] *= (heights / V[:, :, 2].max(axis=1))[:, None]
    return V, F.copy()


def irregular_mesh(diameter: float, height: float, rng: np.random.Generator,
                   roughness: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """One irregular rock (see :func:`irregular_meshes`)."""
    V, F = irregular_meshes(np.array([diameter]), np.array([height]), irregular_params(rng, 1),
                            roughness, irregular_subdivisions(diameter))
    return V[0], F


def rock_mesh(shape: str, diameter: float, height: float, rng: np.random.Generator | None = None,
              roughness: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and faces (F, 3) of one rock in its own frame (base z = 0)."""
    if shape == "irregular":
        if rng is None:
            raise ValueError("irregular rocks need a random generator")
        return irregular_mesh(diameter, height, rng, roughness)
    return prism_mesh(footprint_2d(shape, diameter), height)
