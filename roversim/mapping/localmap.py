"""Local maps: the points one station's depth frame sees, with the poses it was taken from.

A :class:`LocalMap` holds its points in the rover's **base frame at capture** (x forward, y left,
z up), the **true** base pose (ground truth, for evaluation only) and the **odometry** base pose
(what the rover believes; it places the map in the world). Its 2.5D elevation grid is built in
the map's **level frame**: origin at the base, z along world up, x along the base heading,
levelled with the roll and pitch of the odometry pose (a rover levels its maps with its
inclinometer / IMU); on level ground the level frame is the base frame.

:func:`capture_local_map` is the one call the registration and Monte Carlo code use to make a
local map from a camera and a pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from roversim.arrays import col_max, col_min
from roversim.geometry import invert, rot_z, transform_points, yaw_of
from roversim.sensors.camera import View, Views

if TYPE_CHECKING:
    from roversim.sensors.depth import DepthCamera

Reducer = Literal["max", "mean"]


@dataclass
class ElevationGrid:
    """A 2.5D height grid: ``heights[iy, ix]`` over the cell ``[x0 + ix*res, x0 + (ix+1)*res)``
    x ``[y0 + iy*res, ...)``; NaN = unknown; ``counts`` = points per cell."""

    x0: float
    y0: float
    resolution: float
    heights: np.ndarray
    counts: np.ndarray

    @property
    def observed(self) -> np.ndarray:
        return self.counts > 0

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates (x along columns, y along rows)."""
        ny, nx = self.heights.shape
        return (self.x0 + self.resolution * (np.arange(nx) + 0.5),
                self.y0 + self.resolution * (np.arange(ny) + 0.5))


def elevation_grid(points: np.ndarray, resolution: float = 0.1, reducer: Reducer = "max"
                   ) -> ElevationGrid:
    """Bin points (N, 3) into square cells aligned to multiples of ``resolution``.

    ``max`` keeps the highest point per cell (what an obstacle map wants), ``mean`` the
    average height. Cells without points are NaN.
    """
    pts = np.asarray(points, float)
    if resolution <= 0:
        raise ValueError("resolution must be positive")
    if len(pts) == 0:
        return ElevationGrid(0.0, 0.0, resolution, np.full((0, 0), np.nan), np.zeros((0, 0), int))
    ij = np.floor(pts[:, :2] / resolution).astype(np.int64)
    lo = col_min(ij)
    ij -= lo
    nx, ny = (col_max(ij) + 1).tolist()
    flat = ij[:, 1] * nx + ij[:, 0]
    counts = np.bincount(flat, minlength=nx * ny)
    if reducer == "max":
        h = np.full(nx * ny, -np.inf)
        np.maximum.at(h, flat, pts[:, 2])
    elif reducer == "mean":
        h = np.bincount(flat, weights=pts[:, 2], minlength=nx * ny) / np.maximum(counts, 1)
    else:
        raise ValueError(f"unknown reducer {reducer!r}; allowed: max, mean")
    h = np.where(counts > 0, h, np.nan)
    return ElevationGrid(float(lo[0] * resolution), float(lo[1] * resolution), resolution,
                         h.reshape(ny, nx), counts.reshape(ny, nx))


@dataclass
class LocalMap:
    """One station's local map (see the module docstring for the frames)."""

    points: np.ndarray  # (N, 3) base frame at capture, metres
    T_world_base_true: np.ndarray
    T_world_base_odom: np.ndarray
    index: int = 0
    depth: np.ndarray | None = None  # its depth image (H, W), or (frames, H, W) of a pan; NaN = none
    grid_resolution_m: float = 0.1
    grid_reducer: Reducer = "max"
    view: View | Views | None = field(default=None, compare=False)  # its frames' view, level frame
    _grid: ElevationGrid | None = field(default=None, repr=False, compare=False)
    _released: int | None = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.points) if self._released is None else self._released

    def release(self) -> None:
        """Drop the points and the depth image (a long drive keeps only the latest maps'):
        the poses, the point count and the elevation grid (built now) stay."""
        if self._released is None:
            _ = self.grid
            self._released = len(self.points)
            self.points = self.points[:0]
            self.depth = None

    def T_world_base(self, which: Literal["odom", "true"] = "odom") -> np.ndarray:
        if which not in ("odom", "true"):
            raise ValueError("which must be 'odom' or 'true'")
        return self.T_world_base_odom if which == "odom" else self.T_world_base_true

    def points_world(self, which: Literal["odom", "true"] = "odom") -> np.ndarray:
        """Points moved to the world by the odometry pose (default) or the true pose."""
        return transform_points(self.T_world_base(which), self.points)

    @property
    def T_level_base(self) -> np.ndarray:
        """Rotation from the base frame to the level frame (roll and pitch of the odom pose)."""
        T = np.eye(4)
        R = self.T_world_base_odom[:3, :3]
        T[:3, :3] = rot_z(-yaw_of(self.T_world_base_odom)) @ R
        return T

    def points_level(self) -> np.ndarray:
        return transform_points(self.T_level_base, self.points)

    @property
    def grid(self) -> ElevationGrid:
        """The local elevation grid in the level frame (built once)."""
        if self._grid is None:
            self._grid = elevation_grid(self.points_level(), self.grid_resolution_m,
                                        self.grid_reducer)
        return self._grid

    def relative_true_pose(self, other: "LocalMap") -> np.ndarray:
        """True ``T_other_self``: maps this map's base-frame points into ``other``'s base frame."""
        return invert(other.T_world_base_true) @ self.T_world_base_true

    def relative_odom_pose(self, other: "LocalMap") -> np.ndarray:
        """Odometry's ``T_other_self`` between the base frames: the initial guess of a 6-DoF
        registration of base-frame points. A 3d / 2d registration runs on ``points_level()``
        and starts from the level frames' pose (``metrics.level_pose``, as the pipeline does):
        this one, projected to x, y, z and yaw, would drop the attitude change between them."""
        return invert(other.T_world_base_odom) @ self.T_world_base_odom


def capture_local_map(sensor: DepthCamera, T_world_base_true: np.ndarray,
                      T_world_base_odom: np.ndarray | None = None,
                      rng: np.random.Generator | None = None, *, index: int = 0,
                      grid_resolution_m: float = 0.1, grid_reducer: Reducer = "max",
                      keep_depth: bool = True) -> LocalMap:
    """Capture a local map with ``sensor`` (a :class:`roversim.sensors.DepthCamera`): one frame
    per pan angle of its model (``CameraModel.pans_rad``), in that order, the points joined.

    The frame is rendered from the **true** base pose ``T_world_base_true`` (4x4, world frame);
    the map is placed in the world by ``T_world_base_odom`` (defaults to the true pose, i.e.
    perfect odometry), whose attitude also points a stabilized camera head. ``rng`` draws the stereo
    noise and is required when the sensor's noise is on; with noise off it is ignored. Same sensor,
    poses and Generator state -> same map.
    """
    T_true = np.asarray(T_world_base_true, float)
    T_odom = T_true.copy() if T_world_base_odom is None else np.asarray(T_world_base_odom, float)
    if T_true.shape != (4, 4) or T_odom.shape != (4, 4):
        raise ValueError("poses must be 4x4 matrices")
    if not (isinstance(grid_resolution_m, (int, float)) and 0.0 < grid_resolution_m <= 10.0):
        raise ValueError(f"grid_resolution_m must be a cell size in (0, 10] m, got "
                         f"{grid_resolution_m!r}")
    if grid_reducer not in ("max", "mean"):
        raise ValueError(f"grid_reducer must be max or mean, got {grid_reducer!r}")
    frames = [sensor.render(T_true, rng, T_odom, pan) for pan in sensor.model.pans_rad]
    if len(frames) == 1:
        points, depth = frames[0].points_base(), frames[0].depth
    else:
        points = np.concatenate([f.points_base() for f in frames])
        depth = np.stack([f.depth for f in frames])
    lm = LocalMap(points, T_true.copy(), T_odom.copy(), index, depth if keep_depth else None,
                  grid_resolution_m, grid_reducer)
    views = [f.view(lm.T_level_base) for f in frames]
    lm.view = views[0] if len(views) == 1 else Views(tuple(views))
    return lm
