"""Reference backend: PyBullet ``rayTestBatch`` against the physics world's own bodies.

Slower than Embree (about 0.5 M rays/s on one core) but it is the physics engine's view of the
same geometry, so it checks the fast backend. Bodies in ``ignore_bodies`` (the rover's own
body and links) never occlude: the world casts a ray that hits one again from just past the hit.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np


class BulletCaster:
    """First-hit ray caster that asks the world for its ray hits (:meth:`World.ray_hits`,
    PyBullet ``rayTestBatch`` underneath); this module itself never calls PyBullet."""

    name = "bullet"

    def __init__(self, world, ignore_bodies: Iterable[int] = ()) -> None:  # noqa: ANN001
        self.world = world
        self.ignore = np.array(sorted(set(int(b) for b in ignore_bodies)), np.int64)

    def _first_hit(self, origins: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Hit fraction along each segment (NaN none), skipping ignored bodies."""
        return self.world.ray_hits(origins, ends, self.ignore)

    def cast(self, origin: np.ndarray, dirs: np.ndarray, t_max: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """First hit of each ray ``origin + t * dir``, ``0 < t <= t_max`` (t in units of |dir|).

        Returns ``(t, face)`` like the Embree caster; ``face`` is -1 (Bullet reports bodies).
        """
        dirs = np.asarray(dirs, float)
        origins = np.ascontiguousarray(np.broadcast_to(np.asarray(origin, float), dirs.shape))
        frac = self._first_hit(origins, origins + dirs * t_max)
        return frac * t_max, np.full(len(dirs), -1, np.int64)

    def occluded(self, origins: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """True where the segment from each origin to its end crosses a static body."""
        ends = np.asarray(ends, float)
        origins = np.ascontiguousarray(np.broadcast_to(np.asarray(origins, float), ends.shape))
        if not len(ends):
            return np.zeros(0, bool)
        frac = self._first_hit(origins, ends)
        return np.isfinite(frac) & (frac < 1.0)

    def occluded_dirs(self, origin: np.ndarray, segments: np.ndarray, s_max: float = 1.0
                      ) -> np.ndarray:
        """True where ``origin + s * segment`` crosses a static body for some 0 < s < s_max."""
        seg = np.asarray(segments, float) * s_max
        o = np.asarray(origin, float)
        return self.occluded(np.broadcast_to(o, seg.shape), o + seg)
