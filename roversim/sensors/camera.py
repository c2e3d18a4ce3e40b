"""The stereo camera model: pinhole intrinsics, mounting on the mast, pixel rays, projection.

Frames and conventions (used by everything in ``roversim.sensors``):

- **base**: the rover's base link, x forward, y left, z up (ROS REP-103).
- **mast head**: the midpoint of the stereo pair, at ``(mast_x_m, 0, mast_height_m)`` in the base
  frame, rotated by ``pitch_deg`` about the base y axis (positive = looking down, REP-103's
  positive pitch). With ``stabilized`` the head is a pan-tilt unit (pan about the base z axis,
  then tilt about the panned y axis) that points the optical axis ``pitch_deg`` below the
  horizon along the rover's heading, from the attitude the rover believes (its odometry pose,
  i.e. its IMU); the image still rolls with the rover, as a pan-tilt head cannot undo roll.
  ``T_base_cam`` is the mount on level ground; :meth:`CameraModel.mount` gives it for an
  attitude.
- **optical frame** (every camera quantity here): the OpenCV / REP-103 ``*_optical`` convention,
  x right, y down, z forward along the optical axis. ``T_base_cam`` is the optical frame of the
  **left (reference) camera**, B/2 to the left of the mast head; the right camera is B/2 to the
  right, i.e. at ``+baseline_m`` along the left camera's optical x.
- **pixels**: ``u`` = column + 0.5, ``v`` = row + 0.5 (pixel centres), principal point at the
  image centre, square pixels, ``f = (W / 2) / tan(hfov / 2)``; no lens distortion.
- **depth**: z along the left camera's optical axis, stereo's natural quantity (z = f B / d).
  The range along a pixel's ray is ``depth * |(x_n, y_n, 1)|`` with ``x_n = (u - cx) / f``,
  ``y_n = (v - cy) / f``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from roversim.geometry import rot_rpy
from roversim.sensors.frame_compiled import count_finite, fill_points, grid_rays, points_from_depth
from roversim.threads import beside, two_threads

if TYPE_CHECKING:
    from roversim.config import CameraConfig

# optical axes expressed in a body frame (x forward, y left, z up): columns x_opt, y_opt, z_opt
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0],
                           [-1.0, 0.0, 0.0],
                           [0.0, -1.0, 0.0]])


def mast_transform(mast_x_m: float, mast_height_m: float, pitch_rad: float,
                   lateral_m: float = 0.0) -> np.ndarray:
    """Optical frame of a camera on the mast head, ``lateral_m`` along the optical x (right)."""
    T = np.eye(4)
    T[:3, :3] = rot_rpy(0.0, pitch_rad, 0.0) @ R_BODY_OPTICAL
    T[:3, 3] = (mast_x_m, 0.0, mast_height_m)
    T[:3, 3] += T[:3, 0] * lateral_m
    return T


@dataclass(frozen=True, eq=False)
class CameraModel:
    """A rectified stereo pair: intrinsics shared by both cameras, left camera as reference."""

    width: int
    height: int
    f_px: float
    baseline_m: float
    min_range_m: float
    max_range_m: float
    T_base_cam: np.ndarray  # left (reference) camera optical frame in the base frame, level rover
    cx: float = field(default=-1.0)
    cy: float = field(default=-1.0)
    stabilized: bool = False
    mast_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pitch_rad: float = 0.0
    pans_rad: tuple[float, ...] = (0.0,)  # the mast's pan per frame of one local map

    def __post_init__(self) -> None:
        if self.cx < 0:
            object.__setattr__(self, "cx", self.width / 2.0)
        if self.cy < 0:
            object.__setattr__(self, "cy", self.height / 2.0)
        object.__setattr__(self, "_dirs", None)
        object.__setattr__(self, "_dirs32", None)
        object.__setattr__(self, "_u32", None)

    @classmethod
    def from_config(cls, cfg: CameraConfig) -> "CameraModel":
        """Build from a :class:`roversim.config.CameraConfig` (degrees converted here)."""
        f = (cfg.width_px / 2.0) / math.tan(math.radians(cfg.hfov_deg) / 2.0)
        T = mast_transform(cfg.mast_x_m, cfg.mast_height_m, math.radians(cfg.pitch_deg),
                           -cfg.baseline_m / 2.0)
        return cls(cfg.width_px, cfg.height_px, f, cfg.baseline_m, cfg.min_range_m,
                   cfg.max_range_m, T, stabilized=bool(getattr(cfg, "stabilized", False)),
                   mast_xyz=(cfg.mast_x_m, 0.0, cfg.mast_height_m),
                   pitch_rad=math.radians(cfg.pitch_deg),
                   pans_rad=tuple(math.radians(p) for p in getattr(cfg, "pan_deg", [0.0])))

    def mount(self, R_world_base: np.ndarray | None = None, pan_rad: float = 0.0) -> np.ndarray:
        """Left camera optical frame in the base frame for a base attitude ``R_world_base``,
        the mast head panned ``pan_rad`` to the left of the heading (one of :attr:`pans_rad`).

        Unpanned, fixed mounts (and ``R_world_base`` None) give :attr:`T_base_cam`; a fixed mount
        panned turns it about the mast head's vertical axis. A stabilized head pans and tilts so
        that the optical axis lies ``pitch_rad`` below the horizon along the base's heading plus
        ``pan_rad`` (level attitude when ``R_world_base`` is None).
        """
        if pan_rad == 0.0 and (not self.stabilized or R_world_base is None):
            return self.T_base_cam
        if not self.stabilized:
            return self._left_camera(rot_rpy(0.0, 0.0, pan_rad) @ self.T_base_cam[:3, :3])
        R = np.eye(3) if R_world_base is None else np.asarray(R_world_base, float)[:3, :3]
        psi = math.atan2(R[1, 0], R[0, 0]) + pan_rad
        e = self.pitch_rad
        a = R.T @ np.array([math.cos(e) * math.cos(psi), math.cos(e) * math.sin(psi), -math.sin(e)])
        pan = math.atan2(a[1], a[0])
        tilt = math.atan2(-a[2], math.hypot(a[0], a[1]))
        return self._left_camera(rot_rpy(0.0, 0.0, pan) @ rot_rpy(0.0, tilt, 0.0) @ R_BODY_OPTICAL)

    def _left_camera(self, R_base_optical: np.ndarray) -> np.ndarray:
        """The left camera's frame for a mast head turned to ``R_base_optical``: B/2 to the
        left of the mast head along the optical x."""
        T = np.eye(4)
        T[:3, :3] = R_base_optical
        T[:3, 3] = self.mast_xyz
        T[:3, 3] -= T[:3, 0] * (self.baseline_m / 2.0)
        return T

    @property
    def T_base_right(self) -> np.ndarray:
        """Optical frame of the right camera in the base frame (same orientation, +B along x)."""
        T = self.T_base_cam.copy()
        T[:3, 3] += T[:3, 0] * self.baseline_m
        return T

    @property
    def vfov_rad(self) -> float:
        return 2.0 * math.atan((self.height / 2.0) / self.f_px)

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan((self.width / 2.0) / self.f_px)

    def pixel_dirs(self) -> np.ndarray:
        """(H*W, 3) ray directions ``(x_n, y_n, 1)`` in the optical frame, row-major.

        Not unit vectors: the ray parameter along them *is* the depth z, so a caster's hit
        distance in units of this direction is the depth directly.
        """
        d = object.__getattribute__(self, "_dirs")
        if d is None:
            u = (np.arange(self.width) + 0.5 - self.cx) / self.f_px
            v = (np.arange(self.height) + 0.5 - self.cy) / self.f_px
            U, Vv = np.meshgrid(u, v)
            d = np.column_stack([U.ravel(), Vv.ravel(), np.ones(U.size)])
            d.setflags(write=False)
            object.__setattr__(self, "_dirs", d)
        return d

    def pixel_dirs32(self) -> np.ndarray:
        """``pixel_dirs()`` as float32 (what the ray casters consume), cached."""
        d = object.__getattribute__(self, "_dirs32")
        if d is None:
            d = self.pixel_dirs().astype(np.float32)
            d.setflags(write=False)
            object.__setattr__(self, "_dirs32", d)
        return d

    def dirs_in32(self, R: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(H*W, 3) float32 ``pixel_dirs()`` rotated by R (3x3): ``x_n R[:, 0] + y_n R[:, 1] + R[:, 2]``,
        into ``out`` when given (e.g. a caster's ray buffer).

        Written out instead of a matrix product: a BLAS call with an inner size of 3 is slower
        and spins threads that compete with the ray caster's; ``x_n`` depends only on the
        column and ``y_n`` only on the row (``roversim.sensors.frame_compiled.grid_rays``).
        """
        d = self.pixel_dirs32()
        out = np.empty((self.height * self.width, 3), np.float32) if out is None else out
        return grid_rays(d[:self.width, 0], d[::self.width, 1], np.asarray(R, np.float32), out)

    def u_left32(self) -> np.ndarray:
        """(H*W,) float32 column coordinate u of every pixel centre, row-major, cached."""
        d = object.__getattribute__(self, "_u32")
        if d is None:
            d = (self.pixel_dirs()[:, 0] * self.f_px + self.cx).astype(np.float32)
            d.setflags(write=False)
            object.__setattr__(self, "_u32", d)
        return d

    def points_in(self, depth: np.ndarray, T: np.ndarray) -> np.ndarray:
        """(N, 3) float64 points ``T (z (x_n, y_n, 1))`` of the finite depths of a (H, W) depth
        image, in the frame ``T`` (4x4) maps the optical frame to, row-major pixel order: the
        rotated rays ``(x_n R[:, 0] + y_n R[:, 1]) + R[:, 2]`` scaled by z, then moved."""
        d = self.pixel_dirs()
        T = np.asarray(T, float)
        z = np.ascontiguousarray(depth, float).ravel()
        grid = (d[:self.width, 0], d[::self.width, 1], np.ascontiguousarray(T[:3, :3]),
                np.ascontiguousarray(T[:3, 3]))
        H, W = self.height, self.width
        if len(z) != H * W or not two_threads(H * W):
            return points_from_depth(z, *grid)
        # large images: the lower rows filled on the helper thread beside the upper ones
        half = H // 2
        upper = count_finite(z[:half * W])
        out = np.empty((upper + count_finite(z[half * W:]), 3))
        lower = beside(fill_points, z, *grid, out, half, H, upper)
        fill_points(z, *grid, out, 0, half, 0)
        lower.result()
        return out

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel coordinates (u, v) and depth z of optical-frame points (u, v NaN behind)."""
        z = points_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 0, self.f_px * points_cam[:, 0] / z + self.cx, np.nan)
            v = np.where(z > 0, self.f_px * points_cam[:, 1] / z + self.cy, np.nan)
        return u, v, z

    def in_image(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """True where (u, v) lies on the sensor (NaN counts as outside)."""
        with np.errstate(invalid="ignore"):
            return (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)


@dataclass(frozen=True, eq=False)
class View:
    """The space one stereo frame can put points in: what projects into both images (the left
    image, and the right one at ``u - f B / z``) at a depth inside the matcher's window.

    ``T_frame_cam`` is the left camera's optical frame in the frame the points are given in
    (for a local map: its level frame). Stereo noise moves a point along its pixel's ray and
    the window is applied to the measured depth, so every point of a frame lies inside its view
    (exactly, but for the right image's edge, which the left-right check applies to the true
    depth); a point of another map outside it is one this frame could not have measured.
    Only the numbers the test needs are kept (a view travels with its local map).
    """

    T_frame_cam: np.ndarray
    f_px: float
    cx: float
    cy: float
    width: int
    height: int
    baseline_m: float
    min_range_m: float
    max_range_m: float

    @classmethod
    def of(cls, model: CameraModel, T_frame_cam: np.ndarray) -> "View":
        """The view of ``model``'s stereo pair with its left optical frame at ``T_frame_cam``."""
        return cls(np.array(T_frame_cam, float), model.f_px, model.cx, model.cy, model.width,
                   model.height, model.baseline_m, model.min_range_m, model.max_range_m)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of the ``(N, 3)`` points (in the view's frame) inside the view."""
        T = self.T_frame_cam
        q = (np.asarray(points, float)[:, :3] - T[:3, 3]) @ T[:3, :3]
        z = q[:, 2]
        with np.errstate(invalid="ignore", divide="ignore"):
            u = self.f_px * q[:, 0] / z + self.cx
            v = self.f_px * q[:, 1] / z + self.cy
            return ((z >= self.min_range_m) & (z <= self.max_range_m) & (u < self.width)
                    & (v >= 0) & (v < self.height) & (u - self.f_px * self.baseline_m / z >= 0))


@dataclass(frozen=True, eq=False)
class Views:
    """The space several frames of one local map (a mast pan) can put points in: the union of
    their :class:`View` s."""

    views: tuple[View, ...]

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of the ``(N, 3)`` points inside at least one of the views."""
        inside = self.views[0].contains(points)
        for v in self.views[1:]:
            inside |= v.contains(points)
        return inside


def depth_to_points(depth: np.ndarray, model: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Points in the left camera's optical frame for every finite depth pixel.

    Returns ``(points (N, 3), flat pixel indices (N,))``; NaN pixels are dropped.
    """
    flat = np.asarray(depth, float).ravel()
    idx = np.flatnonzero(np.isfinite(flat))
    return model.pixel_dirs()[idx] * flat[idx, None], idx
