"""The rover's local elevation memory and the patch the agent observes.

Each depth frame's points are placed in the world by the pose the rover *believes* (odometry, a
corrected estimate, or the truth when the environment is told to use it) and binned into 10 cm
cells of a grid fixed to that frame; a cell seen in the new frame takes the frame's value (the
highest point by default, the obstacle convention of ``roversim.mapping.localmap``), so the map
near the rover is always the latest look and drift shows up as a map that no longer matches the
terrain, as on a real rover. The camera looks 1.7-6.4 m ahead, so the ground right around the
rover is known only from earlier frames.

The patch is a square of ``n x n`` cells in the rover's believed, levelled frame: row 0 is the
farthest ahead, the last row ``behind_m`` behind the base; column 0 is the leftmost. Heights are
relative to the believed wheel plane (base height minus its rest height above the ground).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _max_into(buf: np.ndarray, loc: np.ndarray, z: np.ndarray) -> None:
    """``np.maximum.at(buf, loc, z)`` compiled: NumPy's unbuffered ``at`` takes about a
    millisecond for a frame's ten thousand points, a tenth of an environment step."""
    for i in range(len(loc)):
        if z[i] > buf[loc[i]]:
            buf[loc[i]] = z[i]


class ElevationMemory:
    """A 2.5D grid over a rectangle of the believed world frame (NaN = never seen)."""

    def __init__(self, extent: tuple[float, float, float, float], resolution: float = 0.1,
                 reducer: str = "max") -> None:
        if reducer not in ("max", "mean"):
            raise ValueError(f"unknown reducer {reducer!r}; allowed: max, mean")
        x0, x1, y0, y1 = extent
        self.x0, self.y0, self.res = float(x0), float(y0), float(resolution)
        self.nx = int(math.ceil((x1 - x0) / resolution))
        self.ny = int(math.ceil((y1 - y0) / resolution))
        self.reducer = reducer
        self.heights = np.full(self.ny * self.nx, np.nan, np.float32)

    def clear(self) -> None:
        self.heights.fill(np.nan)

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell index of each (x, y) and whether it lies on the grid."""
        ix = np.floor((xy[:, 0] - self.x0) / self.res).astype(np.int64)
        iy = np.floor((xy[:, 1] - self.y0) / self.res).astype(np.int64)
        ok = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        return iy * self.nx + ix, ok

    def insert(self, points_world: np.ndarray) -> int:
        """Write one frame's points (N, 3); returns the number of cells it updated."""
        if len(points_world) == 0:
            return 0
        ix = np.floor((points_world[:, 0] - self.x0) / self.res).astype(np.int64)
        iy = np.floor((points_world[:, 1] - self.y0) / self.res).astype(np.int64)
        ok = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        if not ok.all():
            ix, iy = ix[ok], iy[ok]
        z = points_world[ok, 2] if not ok.all() else points_world[:, 2]
        if len(z) == 0:
            return 0
        # reduce inside the frame's bounding box of cells (small), then write the seen cells
        i0, j0 = int(ix.min()), int(iy.min())
        w = int(ix.max()) + 1 - i0
        h = int(iy.max()) + 1 - j0
        loc = (iy - j0) * w + (ix - i0)
        if self.reducer == "max":
            buf = np.full(w * h, -np.inf)
            _max_into(buf, loc, np.asarray(z, float))
            seen = np.flatnonzero(np.isfinite(buf))
            vals = buf[seen]
        else:
            cnt = np.bincount(loc, minlength=w * h)
            seen = np.flatnonzero(cnt)
            vals = np.bincount(loc, weights=z, minlength=w * h)[seen] / cnt[seen]
        self.heights[(seen // w + j0) * self.nx + seen % w + i0] = vals
        return len(seen)

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """Heights at points (N, 2) (nearest cell; NaN off the grid or never seen)."""
        flat, ok = self.cells(xy)
        out = np.full(len(xy), np.nan, np.float32)
        out[ok] = self.heights[flat[ok]]
        return out


class PatchSampler:
    """The agent's view of an :class:`ElevationMemory`: an n x n patch in the rover frame."""

    def __init__(self, cells: int = 64, resolution: float = 0.1, behind_m: float = 1.6,
                 clip_m: float = 3.0) -> None:
        self.n, self.res = int(cells), float(resolution)
        self.behind, self.clip = float(behind_m), float(clip_m)
        # cell centres: row 0 farthest ahead, column 0 leftmost
        fwd = -self.behind + self.res * (self.n - 1 - np.arange(self.n) + 0.5)
        left = self.res * (0.5 * self.n - np.arange(self.n) - 0.5)
        X, Y = np.meshgrid(fwd, left, indexing="ij")
        self.local = np.column_stack([X.ravel(), Y.ravel()])

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(behind, ahead, right, left) edges of the patch in the rover frame."""
        half = 0.5 * self.n * self.res
        return (-self.behind, self.n * self.res - self.behind, -half, half)

    def world_xy(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Cell centres in the world for a rover at (x, y, yaw)."""
        c, s = math.cos(yaw), math.sin(yaw)
        L = self.local
        out = np.empty_like(L)
        out[:, 0] = x + c * L[:, 0] - s * L[:, 1]
        out[:, 1] = y + s * L[:, 0] + c * L[:, 1]
        return out

    def patch(self, memory: ElevationMemory, x: float, y: float, yaw: float,
              plane_z: float) -> np.ndarray:
        """A fresh (2, n, n) float32 array: heights above ``plane_z`` (0 where unknown), mask."""
        h = memory.sample(self.world_xy(x, y, yaw)).reshape(self.n, self.n)
        out = np.empty((2, self.n, self.n), np.float32)
        known = np.isfinite(h)
        out[1] = known
        np.subtract(h, np.float32(plane_z), out=out[0])
        out[0][~known] = 0.0
        np.clip(out[0], -self.clip, self.clip, out=out[0])
        return out
