"""The registration's confidence verdict against geometry whose observability is known:
three planes fix everything (closed form), a rockless plain nothing horizontal, one round rock
x and y but not yaw, several boxes everything (Gelfand et al. 2003)."""

from __future__ import annotations

import numpy as np
import pytest

from roversim.config import Scenario
from roversim.experiments.pairs import make_pair
from roversim.geometry import pose, transform_points
from roversim.mapping.metrics import pose_error
from roversim.mapping.registration import register
from roversim.mapping.registration.verdict import decide, observability
from roversim.rng import generator
from roversim.terrain.field import generate_field

RNG_NOISE = 0.002


def _ground(rng: np.random.Generator, n: int = 40000, half: float = 3.0) -> np.ndarray:
    xy = rng.uniform(-half, half, (n, 2))
    return np.column_stack([xy, rng.normal(0, RNG_NOISE, n)])


def _cylinder(rng: np.random.Generator, cx: float, cy: float, r: float, h: float,
              n: int = 3000) -> np.ndarray:
    a = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, h, n)
    side = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), z])
    return side + rng.normal(0, RNG_NOISE, side.shape)


def _box(rng: np.random.Generator, cx: float, cy: float, sx: float, sy: float, h: float,
         yaw: float, n: int = 3000) -> np.ndarray:
    faces = []
    for k in range(4):  # four vertical faces
        t = rng.uniform(-0.5, 0.5, n // 4)
        z = rng.uniform(0, h, n // 4)
        if k < 2:
            p = np.column_stack([t * sx, np.full_like(t, (k - 0.5) * sy), z])
        else:
            p = np.column_stack([np.full_like(t, (k - 2.5) * sx), t * sy, z])
        faces.append(p)
    p = np.vstack(faces)
    c, s = np.cos(yaw), np.sin(yaw)
    p[:, :2] = p[:, :2] @ np.array([[c, s], [-s, c]]) + (cx, cy)
    return p + rng.normal(0, RNG_NOISE, p.shape)


def _pair(points: np.ndarray, T_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(source, target): the target is the scene, the source the same scene seen from T_true
    (source points mapped by T_true land on the target)."""
    return transform_points(np.linalg.inv(T_true), points), points


def test_three_planes_are_observable_with_the_closed_form_spread():
    """Points on the three faces of a corner: the point-to-plane information is diagonal
    (N per axis), so the predicted std of x is sigma / sqrt(points per axis) x cell factor."""
    rng = np.random.default_rng(0)
    n = 3000
    u, v = rng.uniform(0.05, 1, (2, n))
    pts = np.vstack([np.column_stack([np.zeros(n), u, v]),
                     np.column_stack([u, np.zeros(n), v]),
                     np.column_stack([u, v, np.zeros(n)])])
    normals = np.repeat(np.eye(3), n, axis=0)
    moved = pts + normals * rng.normal(0, 0.004, (len(pts), 1))  # residuals along the normals
    obs = observability(moved, pts, normals, np.zeros(len(pts)), np.arange(len(pts)), 0.05)
    assert obs.inlier_fraction == 1.0
    assert max(obs.std_x_m, obs.std_y_m, obs.std_z_m) < 0.002
    assert np.isfinite(obs.std_yaw_deg) and obs.std_yaw_deg < 0.5


def test_featureless_ground_is_not_ok():
    """Stereo maps of a nearly rockless plain (SynthTerrain's low-density law): the verdict
    says the answer is not known (the registration's own answer there is the footprint
    coincidence, a metre off)."""
    scen = Scenario.model_validate({"terrain": {"site": "synthterrain_low",
                                                "area_m": [30.0, 30.0]}})
    for k in range(3):
        field = generate_field(scen.terrain, 7000 + k)
        pr = make_pair(field, scen.camera, generator(7000, "verdict", k), margin_m=8.0)
        r = register(pr.source_points, pr.target_points, pr.T_init, scen.registration)
        assert r.verdict.status != "ok", (k, r.verdict)


def test_one_round_rock_fixes_x_and_y_but_not_yaw():
    rng = np.random.default_rng(2)
    scene = np.vstack([_ground(rng), _cylinder(rng, 1.0, 0.5, 0.25, 0.3)])
    T_true = pose(0.5, -0.2, 0.0, yaw=np.radians(3.0))
    src, tgt = _pair(scene, T_true)
    r = register(src, tgt, T_true, initializer="none", rough_ground_deg=None)
    v = r.verdict
    assert r.refined_on == "obstacles"
    assert v.status == "degenerate" and "yaw" in v.axes
    assert "x" not in v.axes and "y" not in v.axes


@pytest.mark.parametrize("incline_deg", [0.0, 10.0])
def test_several_boxes_are_ok_and_the_ok_answer_is_right(incline_deg):
    """On level ground and on a uniform 10 deg incline (which tilts but does not roll, so the
    rocks are refined on, not the ground's relief)."""
    rng = np.random.default_rng(3)
    boxes = [_box(rng, x, y, 0.4, 0.25, 0.3, a) for x, y, a in
             [(1.0, 1.0, 0.3), (-1.2, 0.8, 1.1), (0.5, -1.5, 0.7), (-1.0, -1.0, 0.0),
              (2.0, -0.3, 0.5)]]
    scene = np.vstack([_ground(rng), *boxes])
    scene[:, 2] += np.tan(np.radians(incline_deg)) * scene[:, 0]
    T_true = pose(0.6, 0.1, 0.0, yaw=np.radians(4.0))
    src, tgt = _pair(scene, T_true)
    init = pose(0.65, 0.05, 0.0, yaw=np.radians(5.0))
    r = register(src, tgt, init, initializer="none")
    e = pose_error(r.transform, T_true)
    assert r.refined_on == "obstacles"
    assert r.verdict.status == "ok", r.verdict.reason
    assert e.error_m < 0.01 and e.yaw_error_deg < 0.2


def test_no_support_is_failed():
    obs = observability(np.zeros((100, 3)), np.zeros((1, 3)), np.array([[0, 0, 1.0]]),
                        np.full(100, np.inf), np.full(100, 1), 0.05)
    assert decide(obs).status == "failed"
    assert decide(obs, finite=False).reason == "the pose is not finite"


def test_terrain_attitude_tilts_the_rover_with_an_incline():
    """On a uniform 10 deg incline rising along +x, a rover heading +x pitches nose-up by 10
    deg and one heading +y rolls by 10 deg (left side down), its base 0.4 m off the plane."""
    scen = Scenario.model_validate({"terrain": {"area_m": [20.0, 20.0],
                                                "ground": {"type": "incline", "incline_deg": 10.0}}})
    field = generate_field(scen.terrain, 1)
    from roversim.experiments.pairs import base_pose
    from roversim.geometry import rpy_from_matrix
    roll, pitch, _ = rpy_from_matrix(base_pose(field, 10.0, 10.0, 0.0, attitude="terrain")[:3, :3])
    assert abs(np.degrees(pitch) + 10.0) < 0.1 and abs(roll) < 1e-3
    T = base_pose(field, 10.0, 10.0, np.pi / 2, attitude="terrain")
    roll, pitch, _ = rpy_from_matrix(T[:3, :3])
    assert abs(np.degrees(roll) + 10.0) < 0.1 and abs(pitch) < 1e-3
    ground = float(field.ground.height_at(T[0, 3], T[1, 3]))  # the plane under the base
    assert abs((T[2, 3] - ground) * np.cos(np.radians(10.0)) - 0.4) < 0.01
