"""Known-transform pairs of real local maps: the unit trial of every registration study.

A pair is two captures of the mast camera (``roversim.sensors``) on a rock field, from two
stations on a straight line spaced for the target overlap (``roversim.mapping.stations``, 70 %
as in the study), the **target** map k-1 at the first station and the **source** map k at the
second. The source's odometry pose is its true pose perturbed by a seeded initial error: yaw
uniform in ``+/-yaw_range_deg`` and an offset uniform on each horizontal axis in
``+/-offset_m`` (the study's protocol, NOTES.md section 3). The registration's job is to recover
``T_true`` (true ``T_target_source``) from ``T_init`` (odometry's).

Attitude: ``level`` stands the rover level at each station (flat ground's case); ``terrain``
gives it the roll and pitch of the least-squares plane through the ground under its six wheels
(``roversim.rover.urdf.RoverGeometry``; rocks under a wheel are not modelled), so on rough
ground the mast looks up and down the slopes as a real rover's does. The maps are registered in
their **level frames** (``LocalMap.points_level``: the attitude sensor removes roll and pitch),
so ``T_true`` and ``T_init`` are level-frame poses and :attr:`MapPair.source_points` /
:attr:`MapPair.target_points` the level-frame points; on level stations they equal the base
frame's.

Stations are drawn uniformly inside the field less a margin, the heading uniformly; the camera
only sees rocks near the stations, so the scene is cut to them (``RockField.around``), which
keeps a pair cheap on a 100 m x 100 m field.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.spatial import cKDTree

from roversim.geometry import invert, pose, transform_points
from roversim.mapping.localmap import LocalMap, capture_local_map
from roversim.mapping.metrics import level_pose
from roversim.mapping.stations import overlap_fraction, station_spacing
from roversim.rover.urdf import RoverGeometry
from roversim.sensors.camera import CameraModel
from roversim.sensors.depth import DepthCamera

if TYPE_CHECKING:
    from roversim.config import CameraConfig
    from roversim.terrain.field import RockField

BASE_HEIGHT_M = 0.4  # base-link origin above the ground (assets/rover/rover.urdf, CameraConfig)
Attitude = Literal["level", "terrain"]
ATTITUDES: tuple[str, ...] = ("level", "terrain")


@dataclass
class MapPair:
    """Two local maps with their true and initial relative poses (``T_target_source``, level
    frames: see the module docstring)."""

    source: LocalMap
    target: LocalMap
    T_true: np.ndarray
    T_init: np.ndarray
    overlap_true: float
    yaw_error_rad: float
    offset_xy_m: tuple[float, float]
    spacing_m: float

    @property
    def source_points(self) -> np.ndarray:
        """The source map's points in its level frame (what is registered)."""
        return self.source.points_level()

    @property
    def target_points(self) -> np.ndarray:
        """The target map's points in its level frame."""
        return self.target.points_level()


def base_pose(field: RockField, x: float, y: float, heading: float,
              base_height_m: float = BASE_HEIGHT_M, attitude: Attitude = "level") -> np.ndarray:
    """The base pose standing at (x, y) with ``heading``, ``base_height_m`` above the ground:
    level, or (``attitude="terrain"``) tilted to the plane through the ground under the wheels."""
    if attitude == "level":
        z = float(field.ground.height_at(x, y)) + base_height_m
        return pose(x, y, z, 0.0, 0.0, heading)
    if attitude != "terrain":
        raise ValueError(f"attitude {attitude!r}; allowed: {', '.join(ATTITUDES)}")
    wheels = np.array([p[:2] for p in RoverGeometry().wheel_positions.values()])
    c, s = math.cos(heading), math.sin(heading)
    wx = x + c * wheels[:, 0] - s * wheels[:, 1]
    wy = y + s * wheels[:, 0] + c * wheels[:, 1]
    wz = np.asarray(field.ground.height_at(wx, wy), float)
    # z = a + b u + d v in the rover's own axes (u forward, v left): pitch from b, roll from d
    A = np.column_stack([np.ones(len(wheels)), wheels[:, 0], wheels[:, 1]])
    a, b, d = np.linalg.lstsq(A, wz, rcond=None)[0]
    pitch, roll = -math.atan(b), math.atan(d)
    T = pose(x, y, 0.0, roll, pitch, heading)
    T[:3, 3] = (x, y, a) + T[:3, 2] * base_height_m  # the base above the plane, along its normal
    return T


def perturb(T_world_base: np.ndarray, yaw_rad: float, dx: float, dy: float) -> np.ndarray:
    """The pose turned by ``yaw_rad`` about its own vertical axis and shifted by (dx, dy)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T = np.array(T_world_base, float)
    T[:3, :3] = R @ T[:3, :3]
    T[0, 3] += dx
    T[1, 3] += dy
    return T


def pair_spacing(camera_cfg: CameraConfig, target_overlap: float = 0.7,
                 base_height_m: float = BASE_HEIGHT_M) -> float:
    """Station spacing for ``target_overlap`` with this camera (flat-ground prediction)."""
    return station_spacing(CameraModel.from_config(camera_cfg), target_overlap, base_height_m)


def _check_pair_args(rng: object, area: tuple[float, float], station_xy: object,
                     heading_rad: object, spacing_m: object, yaw_range_deg: float,
                     offset_m: float, margin_m: float, noise: object) -> None:
    """A ValueError naming the first argument of :func:`make_pair` that cannot make a pair
    (an empty map and NaN poses are no answer)."""
    def finite(v: object) -> bool:
        return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)

    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    if station_xy is not None:
        xy = tuple(station_xy) if isinstance(station_xy, (tuple, list, np.ndarray)) else ()
        if len(xy) != 2 or not all(finite(v) for v in xy) or not (
                0 <= xy[0] <= area[0] and 0 <= xy[1] <= area[1]):
            raise ValueError(f"station_xy must be a point (x, y) in the field's 0-{area[0]:g} x "
                             f"0-{area[1]:g} m, got {station_xy!r}")
    if heading_rad is not None and not finite(heading_rad):
        raise ValueError(f"heading_rad must be a finite angle, got {heading_rad!r}")
    if spacing_m is not None and not (finite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m must be a positive distance, got {spacing_m!r}")
    for name, v in (("yaw_range_deg", yaw_range_deg), ("offset_m", offset_m),
                    ("margin_m", margin_m)):
        if not (finite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    if noise is not None and not isinstance(noise, (bool, np.bool_)):
        raise ValueError(f"noise must be True, False or None (the camera's setting), got {noise!r}")


def make_pair(field: RockField, camera_cfg: CameraConfig, rng: np.random.Generator, *,
              target_overlap: float = 0.7, spacing_m: float | None = None, yaw_range_deg: float = 10.0,
              offset_m: float = 0.5,
              yaw_error_deg: float | None = None, station_xy: tuple[float, float] | None = None,
              heading_rad: float | None = None, margin_m: float = 10.0,
              base_height_m: float = BASE_HEIGHT_M, noise: bool | None = None,
              camera: DepthCamera | None = None, attitude: Attitude = "level") -> MapPair:
    """One seeded pair on ``field`` (a :class:`roversim.terrain.field.RockField`).

    Draws, in this order from ``rng``: the first station (uniform in the field less
    ``margin_m``) and heading (unless given), the yaw error (uniform in ``+/-yaw_range_deg``
    unless ``yaw_error_deg`` fixes it), the offset (uniform per axis in ``+/-offset_m``), then
    the stereo noise of the two frames. ``camera`` reuses a DepthCamera built over the whole
    field (faster for many pairs on one field); by default one is built over the rocks near the
    two stations. ``attitude``: ``level`` or ``terrain`` (see the module docstring).
    """
    ax, ay = field.area_m
    _check_pair_args(rng, field.area_m, station_xy, heading_rad, spacing_m, yaw_range_deg,
                     offset_m, margin_m, noise)
    if station_xy is None:
        m = min(margin_m, 0.45 * ax, 0.45 * ay)
        station_xy = (float(rng.uniform(m, ax - m)), float(rng.uniform(m, ay - m)))
    heading = float(rng.uniform(-math.pi, math.pi)) if heading_rad is None else float(heading_rad)
    yaw_err = (math.radians(float(rng.uniform(-yaw_range_deg, yaw_range_deg)))
               if yaw_error_deg is None else math.radians(yaw_error_deg))
    dx, dy = (float(v) for v in rng.uniform(-offset_m, offset_m, 2))
    s = pair_spacing(camera_cfg, target_overlap, base_height_m) if spacing_m is None else spacing_m
    x0, y0 = station_xy
    x1, y1 = x0 + s * math.cos(heading), y0 + s * math.sin(heading)
    T_wt = base_pose(field, x0, y0, heading, base_height_m, attitude)
    T_ws = base_pose(field, x1, y1, heading, base_height_m, attitude)
    if camera is None:
        reach = camera_cfg.max_range_m * 1.3 + camera_cfg.mast_x_m + s + 1.0
        local = field.around(0.5 * (x0 + x1), 0.5 * (y0 + y1), reach)
        cam = DepthCamera.from_config(camera_cfg, scene=local.scene_mesh(), backend="embree",
                                      noise=noise)
    else:
        if noise is not None and bool(noise) != (camera.noise is not None):
            raise ValueError(f"noise={noise} but the given camera's noise is "
                             f"{'on' if camera.noise is not None else 'off'}: the camera renders "
                             "the maps, so build it with the noise wanted or pass noise=None")
        cam = camera
    target = capture_local_map(cam, T_wt, T_wt, rng, index=0, keep_depth=False)
    source = capture_local_map(cam, T_ws, perturb(T_ws, yaw_err, dx, dy), rng, index=1,
                               keep_depth=False)
    T_true = invert(level_pose(target, "true")) @ level_pose(source, "true")
    T_init = invert(level_pose(target, "odom")) @ level_pose(source, "odom")
    return MapPair(source, target, T_true, T_init, overlap_fraction(source, target),
                   yaw_err, (dx, dy), s)


def true_overlap_points(pair: MapPair, radius: float = 0.1) -> float:
    """Point-level overlap at the true pose: fraction of source points within ``radius`` of a
    target point (a second definition beside the cell overlap, for diagnostics)."""

    moved = transform_points(pair.T_true, pair.source_points)
    d, _ = cKDTree(pair.target_points).query(moved, distance_upper_bound=radius, workers=1)
    return float(np.isfinite(d).mean())


ROCK_MIN_HEIGHT_M = 0.05  # a rock counts from this height (the drive scenarios' obstacle threshold)
ROCK_MIN_POINTS = 10  # ... and when this many of a map's points lie on it above that height


def rocks_in_both(field: RockField, pair: MapPair, min_height_m: float = ROCK_MIN_HEIGHT_M,
                  min_points: int = ROCK_MIN_POINTS) -> int:
    """How many of the field's rocks both maps see: rocks at least ``min_height_m`` tall with
    ``min_points`` points of each map on them (within the rock's radius of its centre and more
    than ``min_height_m`` above the ground). A measure of what the scene offers a registration,
    taken from the truth: on a plain, fewer than two such rocks leave the heading unobservable
    (two rocks fix x, y and yaw; one fixes x and y only), whatever the method."""
    rocks = np.flatnonzero(field.top - field.ground.height_at(field.x, field.y) >= min_height_m)
    for lm in (pair.target, pair.source):
        w = lm.points_world("true")
        up = w[w[:, 2] - field.ground.height_at(w[:, 0], w[:, 1]) > min_height_m, :2]
        if len(up) == 0 or len(rocks) == 0:
            return 0
        # only rocks whose disc reaches the map's raised points can hold any of them
        xy, r = np.stack([field.x[rocks], field.y[rocks]], axis=1), 0.5 * field.diameter[rocks]
        near = np.all((xy + r[:, None] >= up.min(axis=0)) & (xy - r[:, None] <= up.max(axis=0)),
                      axis=1)
        rocks, xy, r = rocks[near], xy[near], r[near]
        n = cKDTree(up).query_ball_point(xy, r=r, return_length=True) if len(rocks) else []
        rocks = rocks[np.asarray(n, int) >= min_points]
    return len(rocks)


__all__ = ["ATTITUDES", "Attitude", "MapPair", "make_pair", "pair_spacing", "perturb", "base_pose",
           "true_overlap_points", "BASE_HEIGHT_M", "rocks_in_both"]
