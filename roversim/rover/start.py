"""Where a drive starts: a pose inside the field with a clear corridor ahead.

The study puts its measurement stations uniformly at random inside the 100 m x 100 m field and
drives straight between them. Here the start (x, y, heading) is drawn uniformly from the seed's
``start_pose`` stream, and redrawn until

- the start and the end of the drive (plus the rover's half length) stay ``margin_m`` inside
  the field, and
- no rock whose top stands more than ``max_rock_height_m`` above the ground lies in the
  corridor the rover sweeps (its half width plus the rock's radius on each side), from a rover
  length behind the start to a rover length past the end.

Lower rocks stay: the rover drives over them. Both x/y and heading can be fixed instead.
"""

from __future__ import annotations

import math

import numpy as np

from roversim.errors import ConfigError
from roversim.geometry import pose
from roversim.terrain.field import RockField

ROVER_HALF_LENGTH_M = 0.8   # wheel centre 0.5 m + tyre 0.2 m + 0.1 m
ROVER_HALF_WIDTH_M = 0.7    # wheel centre 0.5 m + half tyre 0.08 m + 0.12 m
# a drawn start keeps the whole drive this far inside the field's edges (formerly the key
# ``drive.start_margin_m``, never set by a scenario or test)
START_MARGIN_M = 2.0
# no rock whose top stands higher than this above the ground may touch the corridor the rover
# sweeps: 0.25 m, under the default rover's 0.30 m ground clearance (formerly the key
# ``drive.corridor_max_rock_height_m``, never set by a scenario or test)
CORRIDOR_MAX_ROCK_HEIGHT_M = 0.25


def exposed_height(field: RockField) -> np.ndarray:
    """How far each rock's top stands above the ground at its centre."""
    if len(field) == 0:
        return np.zeros(0)
    return field.top - field.ground.height_at(field.x, field.y)


def corridor_rocks(field: RockField, x: float, y: float, yaw: float, length_m: float,
                   half_width_m: float = ROVER_HALF_WIDTH_M, back_m: float = ROVER_HALF_LENGTH_M,
                   front_m: float = ROVER_HALF_LENGTH_M) -> np.ndarray:
    """Indices of rocks touching the swept corridor of a straight drive."""
    if len(field) == 0:
        return np.zeros(0, dtype=np.int64)
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = field.x - x, field.y - y
    along = c * dx + s * dy
    lateral = -s * dx + c * dy
    rad = 0.5 * field.diameter
    inside = ((along >= -back_m - rad) & (along <= length_m + front_m + rad)
              & (np.abs(lateral) <= half_width_m + rad))
    return np.flatnonzero(inside)


def spawn_pose(field: RockField, x: float, y: float, yaw: float, rest_height_m: float,
               wheel_xy: np.ndarray | None = None, drop_m: float = 0.02) -> np.ndarray:
    """A pose a little above the ground and any rock under the wheels, to settle from."""
    if wheel_xy is None:
        wheel_xy = np.array([[a, b] for a in (0.5, 0.0, -0.5) for b in (0.5, -0.5)])
    c, s = math.cos(yaw), math.sin(yaw)
    wx = x + c * wheel_xy[:, 0] - s * wheel_xy[:, 1]
    wy = y + s * wheel_xy[:, 0] + c * wheel_xy[:, 1]
    z = float(np.max(field.ground.height_at(wx, wy)))
    if len(field):
        d = np.hypot(field.x[:, None] - wx[None, :], field.y[:, None] - wy[None, :])
        near = (d <= 0.5 * field.diameter[:, None] + 0.3).any(axis=1)
        if near.any():
            z = max(z, float(field.top[near].max()))
    return pose(x, y, z + rest_height_m + drop_m, 0.0, 0.0, yaw)


def choose_start(field: RockField, distance_m: float, rng: np.random.Generator, *,
                 margin_m: float = START_MARGIN_M,
                 max_rock_height_m: float = CORRIDOR_MAX_ROCK_HEIGHT_M,
                 xy: tuple[float, float] | None = None, yaw: float | None = None,
                 tries: int = 5000) -> tuple[float, float, float]:
    """(x, y, heading) of a straight drive's start (see the module docstring)."""
    W, L = field.area_m
    reach = distance_m + ROVER_HALF_LENGTH_M
    tall = exposed_height(field) > max_rock_height_m
    sub = _subset(field, tall)
    lo = margin_m + ROVER_HALF_LENGTH_M
    if xy is not None:
        x, y = float(xy[0]), float(xy[1])
        if not (0.0 <= x <= W and 0.0 <= y <= L):
            raise ConfigError("start outside the field", key="drive.start_xy_m", value=[x, y],
                              allowed=f"x in [0, {W:g}], y in [0, {L:g}]")
    if W - 2 * lo < 0 or L - 2 * lo < 0 or (xy is None and yaw is None and reach > math.hypot(
            W - 2 * lo, L - 2 * lo)):
        raise ConfigError("the drive does not fit in the field", key="drive.distance_m",
                          value=distance_m, allowed=f"field {W:g} m x {L:g} m with margin {margin_m:g} m")
    fits = False
    for _ in range(tries):
        h = float(rng.uniform(-math.pi, math.pi)) if yaw is None else float(yaw)
        if xy is None:
            x, y = float(rng.uniform(lo, W - lo)), float(rng.uniform(lo, L - lo))
        ex, ey = x + reach * math.cos(h), y + reach * math.sin(h)
        if xy is None and not (margin_m <= ex <= W - margin_m and margin_m <= ey <= L - margin_m):
            continue
        fits = True
        if xy is not None and yaw is not None:
            return x, y, h
        if len(corridor_rocks(sub, x, y, h, distance_m)) == 0:
            return x, y, h
    if not fits:
        raise ConfigError("the drive does not fit in the field from any drawn start",
                          key="drive.distance_m", value=distance_m,
                          allowed=f"field {W:g} m x {L:g} m with margin {margin_m:g} m")
    raise ConfigError("found no start with a clear corridor", key="drive.distance_m",
                      value=distance_m, allowed="a shorter drive, a sparser site or a fixed start "
                      f"(drive.start_xy_m, start_yaw_deg); rocks above {max_rock_height_m:g} m block it")


def _subset(field: RockField, mask: np.ndarray) -> RockField:
    return field.subset(np.flatnonzero(mask))
