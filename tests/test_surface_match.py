"""Least-squares elevation-model matching (roversim.mapping.registration.surface_match) on
rolling surfaces given in closed form: the known transform is recovered, also when both maps
share one sampling pattern in their own frames (the trap of point-based refinement)."""

import math

import numpy as np
import pytest

from roversim.geometry import invert, pose, transform_points
from roversim.mapping.metrics import pose_error
from roversim.mapping.registration.surface_match import surface_match


def _height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rolling ground: a few smooth undulations 5-15 cm high over metres."""
    return (0.12 * np.sin(0.9 * x + 0.3) * np.cos(0.7 * y) + 0.06 * np.sin(1.7 * y - 0.4 * x)
            + 0.04 * np.cos(2.3 * x + 1.1 * y))


def _pattern(rng: np.random.Generator, n: int) -> np.ndarray:
    """A camera-like footprint in the map's own frame: 1.5-6 m ahead, +/-35 deg."""
    r = 1.5 + 4.5 * np.sqrt(rng.random(n))
    a = np.deg2rad(35.0) * (2.0 * rng.random(n) - 1.0)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def _map(xy_local: np.ndarray, T_world_map: np.ndarray, rng: np.random.Generator,
         sigma: float = 0.003) -> np.ndarray:
    """Points of the surface at the map frame's ``xy_local`` sample positions, in that frame."""
    w = transform_points(T_world_map, np.column_stack([xy_local, np.zeros(len(xy_local))]))
    w[:, 2] = _height(w[:, 0], w[:, 1]) + sigma * rng.standard_normal(len(w))
    return transform_points(invert(T_world_map), w)


@pytest.mark.parametrize("shared_pattern", [False, True])
def test_recovers_the_known_transform(shared_pattern):
    rng = np.random.default_rng(4)
    T_wt = pose(0.0, 0.0, 0.0)
    T_ws = pose(1.2, 0.3, 0.0, yaw=math.radians(6.0))  # truth: T_target_source = T_ws
    xy_t = _pattern(rng, 60_000)
    xy_s = xy_t if shared_pattern else _pattern(rng, 60_000)
    target, source = _map(xy_t, T_wt, rng), _map(xy_s, T_ws, rng)
    T_true = invert(T_wt) @ T_ws
    T0 = T_true @ pose(0.08, -0.06, 0.02, yaw=math.radians(1.5))  # a grid answer's error
    r = surface_match(source, target, T0)
    pe = pose_error(r.T, T_true)
    assert pe.error_m < 0.005 and pe.yaw_error_deg < 0.05, (pe.error_m, pe.yaw_error_deg)
    assert r.converged and r.cells > 1000


def test_unconstrained_directions_do_not_move():
    """A plane fixes only the height; a trough (relief across x only) fixes x and the height
    but not y. What the relief does not constrain stays where the start put it."""
    rng = np.random.default_rng(5)
    T0 = pose(1.0, 0.2, 0.0, yaw=math.radians(3.0))
    xy_t, xy_s = _pattern(rng, 60_000), _pattern(rng, 60_000)
    target = np.column_stack([xy_t, 0.001 * rng.standard_normal(len(xy_t))])
    source = np.column_stack([xy_s, np.full(len(xy_s), -0.05)])
    r = surface_match(source, target, T0)
    assert abs(r.T[2, 3] - 0.05) < 0.002  # the height offset is found
    assert np.abs(r.T[:3, :3] - T0[:3, :3]).max() < 1e-6  # yaw untouched (rounding only)
    assert np.hypot(*(r.T[:2, 3] - T0[:2, 3])) < 1e-4  # x, y untouched

    def trough(x: np.ndarray) -> np.ndarray:
        return 0.1 * np.sin(1.3 * x)

    T_true = pose(1.0, 0.2, 0.0)  # level, no yaw: the trough runs along y in both frames
    target = np.column_stack([xy_t, trough(xy_t[:, 0])])
    w = xy_s + T_true[:2, 3]
    source = np.column_stack([xy_s, trough(w[:, 0])])
    T0 = T_true @ pose(0.06, 0.1, 0.0)
    r = surface_match(source, target, T0)
    assert abs(r.T[0, 3] - T_true[0, 3]) < 0.003  # across the trough: found
    assert abs(r.T[1, 3] - T0[1, 3]) < 0.003  # along it: left where it was
