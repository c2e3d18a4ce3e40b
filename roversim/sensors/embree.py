"""Fast backend: first-hit ray casting with Open3D's ``RaycastingScene`` (Intel Embree).

It casts against ``world.scene = (V, F, owner)``, exactly the triangles PyBullet holds (see
``roversim.world.bullet``). The rover is not in that mesh, so its body never occludes.

Building the BVH is the expensive part (about 0.9 s for the 1.1 M triangles of a default
Surveyor VII field on 2 cores); a caster is built once and reused for every frame, and
:func:`caster_for_world` keeps one per world. ``bounds`` keeps only the triangles whose
bounding box meets a box: exact for any ray that stays inside that box (a camera anywhere in
the box's interior shrunk by the maximum ray length).

Threads: a caster casts on ``nthreads`` threads; the default,
:func:`roversim.threads.default_threads` (``$ROVERSIM_THREADS``, else 0), means every core;
sweep workers cast on one. Ray casts are exact: the thread count changes no result.

Embree works in float32. To keep sub-millimetre accuracy far from the origin, vertices and ray
origins are shifted by the centre of the mesh (in float64) before the cast.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np

from roversim._open3d import o3d
from roversim.sensors.frame_compiled import fill_rows, first_hits
from roversim.threads import default_threads

if TYPE_CHECKING:
    from roversim.world import World


class EmbreeCaster:
    """First-hit ray caster over a triangle mesh (vertices (M, 3), faces (K, 3)). Its ray
    buffers are reused from call to call: one caller (thread) at a time."""

    name = "embree"

    def __init__(self, V: np.ndarray, F: np.ndarray,
                 bounds: tuple[float, float, float, float, float, float] | None = None,
                 nthreads: int | None = None) -> None:
        V = np.asarray(V, float)
        F = np.asarray(F)
        if V.ndim != 2 or V.shape[1] != 3 or not np.all(np.isfinite(V)):
            raise ValueError(f"vertices must be a finite (M, 3) array, got shape {V.shape}"
                             + ("" if V.ndim != 2 or V.shape[1] != 3 else " with non-finite entries"))
        if F.ndim != 2 or F.shape[1] != 3 or (F.size and F.dtype.kind not in "iu"):
            raise ValueError(f"faces must be an integer (K, 3) array, got {F.dtype} of shape {F.shape}")
        F = F.astype(np.int64)
        if F.size and (F.min() < 0 or F.max() >= len(V)):
            raise ValueError(f"faces index vertices 0 .. {len(V) - 1}, got {F.min()} .. {F.max()}")
        self.face_index = None  # original face index of each kept face (None = all kept)
        if bounds is not None:
            lo = np.asarray(bounds[0::2], float)
            hi = np.asarray(bounds[1::2], float)
            tri = V[F]
            keep = np.all((tri.max(axis=1) >= lo) & (tri.min(axis=1) <= hi), axis=1)
            self.face_index = np.flatnonzero(keep)
            F = F[keep]
        self.offset = 0.5 * (V.min(axis=0) + V.max(axis=0)) if len(V) else np.zeros(3)
        self.n_faces = len(F)
        self.nthreads = default_threads() if nthreads is None else int(nthreads)
        self._buffers: dict[int, np.ndarray] = {}
        self.scene = o3d.t.geometry.RaycastingScene()
        if len(F):
            self.scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(V - self.offset, np.float32)),
                                     o3d.core.Tensor(np.ascontiguousarray(F, np.uint32)))

    def ray_buffer(self, n: int, slot: int = 0) -> np.ndarray:
        """An (n, 6) float32 view of this caster's ray buffer ``slot``: rows (origin, direction)
        in the caster's frame (origins through :meth:`local`), cast in place by
        :meth:`cast_buffer` / :meth:`occluded_buffer`. The buffer is reused: its content lasts
        until the next call that uses the same slot."""
        buf = self._buffers.get(slot)
        if buf is None or len(buf) < n:
            buf = self._buffers[slot] = np.empty((n, 6), np.float32)
        return buf[:n]

    def direction_buffer(self, n: int, slot: int = 0) -> np.ndarray:
        """The (n, 3) direction columns of :meth:`ray_buffer`: directions written here and
        passed to :meth:`cast` / :meth:`occluded_dirs` are not copied again."""
        return self.ray_buffer(n, slot)[:, 3:]

    def local(self, origin: np.ndarray) -> np.ndarray:
        """A world point (3,) as a float32 ray origin in the caster's shifted frame."""
        return (np.asarray(origin, float) - self.offset).astype(np.float32)

    def _rays(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(N, 6) float32 rays in the shifted frame; ``origins`` is (3,) or (N, 3). Built in a
        reused buffer (fresh 7 MB arrays per frame cost page faults); directions already in a
        :meth:`direction_buffer` stay where they are."""
        n = len(dirs)
        buf = next((b for b in self._buffers.values()
                    if len(b) >= n and dirs.base is b and dirs.strides == (24, 4)
                    and dirs.ctypes.data == b.ctypes.data + 12), None)
        if buf is None:
            buf = self.direction_buffer(n, slot=-1).base
            buf[:n, 3:] = dirs
        rays = buf[:n]
        if np.ndim(origins) == 1:
            fill_rows(rays[:, :3], self.local(origins))  # one origin: a compiled fill
        else:
            rays[:, :3] = np.asarray(origins, float) - self.offset
        return rays

    def cast(self, origin: np.ndarray, dirs: np.ndarray, t_max: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """First hit of each ray ``origin + t * dir`` with ``0 < t <= t_max``.

        ``origin`` (3,) or (N, 3); ``t`` is in units of ``|dir|`` and compared with ``t_max`` in
        float32, Embree's precision. Returns ``(t (N,) float32, face (N,) int64)``: NaN and -1
        for no hit; ``face`` indexes the constructor's faces.
        """
        if self.n_faces == 0:
            return np.full(len(dirs), np.nan, np.float32), np.full(len(dirs), -1, np.int64)
        return self._first_hits(self._rays(origin, dirs), t_max)

    def cast_buffer(self, n: int, t_max: float, slot: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`cast` of the first ``n`` rays already in :meth:`ray_buffer` ``slot``."""
        if self.n_faces == 0:
            return np.full(n, np.nan, np.float32), np.full(n, -1, np.int64)
        return self._first_hits(self.ray_buffer(n, slot), t_max)

    def _first_hits(self, rays: np.ndarray, t_max: float) -> tuple[np.ndarray, np.ndarray]:
        # the buffer goes to Embree without a copy
        ans = self.scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=self.nthreads)
        t = ans["t_hit"].numpy()
        face = np.empty(len(rays), np.int64)
        index = self.face_index if self.face_index is not None else np.zeros(0, np.int64)
        first_hits(t, ans["primitive_ids"].numpy(), np.float32(t_max), index, face)
        return t, face

    def occluded(self, origins: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """True where the open segment from each origin to its end crosses a triangle."""
        ends = np.asarray(ends, float)
        return self.occluded_dirs(origins, ends - np.asarray(origins, float))

    def occluded_dirs(self, origin: np.ndarray, segments: np.ndarray, s_max: float = 1.0
                      ) -> np.ndarray:
        """True where ``origin + s * segment`` crosses a triangle for some 0 < s < s_max."""
        if self.n_faces == 0 or len(segments) == 0:
            return np.zeros(len(segments), bool)
        return self._occluded(self._rays(origin, segments), s_max)

    def occluded_buffer(self, n: int, s_max: float = 1.0, slot: int = 1) -> np.ndarray:
        """:meth:`occluded_dirs` of the first ``n`` segments already in :meth:`ray_buffer`
        ``slot`` (rows: origin, segment)."""
        if self.n_faces == 0 or n == 0:
            return np.zeros(n, bool)
        return self._occluded(self.ray_buffer(n, slot), s_max)

    def _occluded(self, rays: np.ndarray, s_max: float) -> np.ndarray:
        res = self.scene.test_occlusions(o3d.core.Tensor.from_numpy(rays), tnear=0.0,
                                         tfar=float(s_max), nthreads=self.nthreads)
        return res.numpy().astype(bool)


_WORLD_CASTERS: dict[int, tuple[weakref.ref, EmbreeCaster]] = {}


def caster_for_world(world: World) -> EmbreeCaster:
    """The world's Embree caster over ``world.scene``, built on first use and then reused."""
    key = id(world)
    hit = _WORLD_CASTERS.get(key)
    if hit is not None and hit[0]() is world:
        return hit[1]
    if world.scene is None:
        raise ValueError("the world has no scene mesh (built with keep_scene=False)")
    V, F, _ = world.scene
    caster = EmbreeCaster(V, F)
    _WORLD_CASTERS[key] = (weakref.ref(world, lambda _r, k=key: _WORLD_CASTERS.pop(k, None)), caster)
    return caster
