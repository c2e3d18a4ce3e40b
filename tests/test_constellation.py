"""Rock-pair candidate poses (roversim.mapping.registration.constellation) against known
transforms: rocks as point blobs at known centres, the source the target's rocks seen from a
pose the test chooses."""

import math

import numpy as np
import pytest

from roversim.geometry import invert, pose, rot_z, transform_points
from roversim.mapping.metrics import pose_error
from roversim.mapping.registration import constellation as cst


def _blob(rng: np.random.Generator, centre: tuple[float, float], radius: float,
          n: int = 200) -> np.ndarray:
    """Points of a rock: a half-ellipsoid of ``radius`` standing on the ground at ``centre``."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u[:, 2] = np.abs(u[:, 2])
    return u * [radius, radius, 0.6 * radius] + [centre[0], centre[1], 0.0]


def test_rocks_are_the_connected_groups_at_their_centres():
    rng = np.random.default_rng(1)
    centres = [(2.0, 0.5), (3.5, -1.0), (5.0, 1.2)]
    pts = np.vstack([_blob(rng, c, 0.1, 300 - 50 * k) for k, c in enumerate(centres)])
    r = cst.rocks(pts)
    assert len(r.xy) == 3
    assert r.size.tolist() == [300, 250, 200]  # largest first
    # a half-ellipsoid's point centroid lies over its centre (symmetric about the vertical)
    assert np.allclose(r.xy, centres, atol=0.02)


@pytest.mark.parametrize("yaw_deg,dx,dy", [(25.0, 0.4, -0.3), (-30.0, -0.5, 0.5), (8.0, 0.0, 0.2)])
def test_two_or_more_rocks_give_the_true_pose(yaw_deg, dx, dy):
    rng = np.random.default_rng(7)
    world = [(3.0, 0.4), (4.2, -1.1), (5.1, 0.9), (6.0, -0.2)]
    extra_target = [(1.5, -0.5)]  # behind the source camera: the target alone sees it
    T_ws = pose(1.5, 0.0, 0.0, yaw=0.1)  # the source station in the target frame (truth)
    target = np.vstack([_blob(rng, c, 0.12) for c in world + extra_target])
    source = transform_points(invert(T_ws), np.vstack([_blob(rng, c, 0.12) for c in world]))
    # odometry wrong by (yaw, dx, dy): turned about the source's own origin, then shifted
    T0 = T_ws.copy()
    T0[:3, :3] = rot_z(math.radians(yaw_deg)) @ T_ws[:3, :3]
    T0[:3, 3] += [dx, dy, 0.0]
    out = cst.candidates(source, target, T0, yaw_range_deg=35.0, max_offset_m=1.0, count=3)
    assert out, "no candidate"
    pe = pose_error(out[0], T_ws)
    assert pe.error_m < 0.03 and pe.yaw_error_deg < 0.5, (pe.error_m, pe.yaw_error_deg)


def test_one_rock_or_a_pose_outside_the_prior_gives_nothing():
    rng = np.random.default_rng(3)
    one = _blob(rng, (3.0, 0.0), 0.15)
    assert cst.candidates(one, one + [0.1, 0.0, 0.0], np.eye(4), yaw_range_deg=35.0,
                          max_offset_m=1.0) == []
    world = [(3.0, 0.4), (4.2, -1.1), (5.1, 0.9)]
    target = np.vstack([_blob(rng, c, 0.12) for c in world])
    # the truth is 60 deg from odometry: outside a +/-35 deg prior
    source = transform_points(pose(0, 0, 0, yaw=math.radians(60.0)), target)
    assert cst.candidates(source, target, np.eye(4), yaw_range_deg=35.0, max_offset_m=1.0) == []
