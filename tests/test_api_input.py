"""Bad input to the Python API is refused with a ValueError or ConfigError naming the argument,
before it reaches PyBullet, Embree or NumPy, where it would give a wrong answer without a word
(a NaN command loses the rover for good, a bad face index blanks most of a frame, the string
"0" counts as a success) or allocate without bound (one stray far point, a tiny rock size)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import roversim  # noqa: F401  (registers the environments)
from roversim import stats
from roversim.config import CameraConfig, TerrainConfig, load_scenario
from roversim.errors import ConfigError
from roversim.experiments.pairs import make_pair
from roversim.geometry import pose
from roversim.mapping.registration import register
from roversim.rover import Rover
from roversim.sensors import DepthCamera
from roversim.terrain import generate_field
from roversim.world import build_world

SMALL_ENV = dict(goal_distance_m=5.0, field_size_m=18.0, panorama_views=1, observation="compact")


def test_a_nan_action_is_refused_and_the_environment_drives_on():
    env = gym.make("roversim/LunarNav-v0", **SMALL_ENV)
    _, info = env.reset(seed=0)
    xy0 = np.array(info["true_xy_yaw"][:2])
    for bad in ([np.nan, 0.0], [0.0, 0.0, 0.0]):
        with pytest.raises(ValueError, match="the action must be 2 numbers"):
            env.step(np.array(bad, np.float32))
    for _ in range(10):  # full speed for 2 s: the rover still moves (a NaN would have lost it)
        _, _, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
    assert not (term or trunc)
    assert np.hypot(*(np.array(info["true_xy_yaw"][:2]) - xy0)) > 0.2
    for bad in (float("nan"), float("inf"), "north", True):
        with pytest.raises(ConfigError, match="options.start_yaw"):
            env.reset(seed=0, options={"start_yaw": bad})
    with pytest.raises(ConfigError, match="options.start_xy"):
        env.reset(seed=0, options={"start_xy": "55"})
    env.close()


@pytest.fixture(scope="module")
def small_field():
    return generate_field(TerrainConfig(area_m=(10.0, 10.0)), 3)


def test_the_rover_refuses_a_non_finite_command_or_pose(small_field):
    with build_world(small_field) as w:
        with pytest.raises(ValueError, match="start_pose has a non-finite entry"):
            Rover(w, pose(np.nan, 5.0, 0.45, 0.0, 0.0, 0.0))
        r = Rover(w, pose(5.0, 5.0, 0.45, 0.0, 0.0, 0.0))
        with pytest.raises(ValueError, match="command must be finite"):
            r.command(math.nan, 0.0)
        scaled = pose(5.0, 5.0, 0.45, 0.0, 0.0, 0.0)
        scaled[:3, :3] *= 2.0
        with pytest.raises(ValueError, match="start_pose must be rigid"):
            r.reset(scaled)


def test_a_camera_refuses_a_bad_scene_or_pose(small_field):
    V, F, owner = small_field.scene_mesh()
    cfg, P = CameraConfig(width_px=64, height_px=48), pose(5.0, 5.0, 0.4, 0.0, 0.0, 0.0)
    out_of_range, nan_vertex = F.copy(), V.copy()
    out_of_range[0, 0] = len(V)
    nan_vertex[0] = np.nan
    for scene, needle in (((V, out_of_range, owner), "faces index vertices"),
                          ((nan_vertex, F, owner), "vertices must be a finite"),
                          ((V[:, :2], F, owner), r"\(M, 3\)"),
                          ((V, F.astype(float), owner), "integer"),
                          ((V, F, owner[:3]), "one entry per face")):
        with pytest.raises(ValueError, match=needle):
            DepthCamera.from_config(cfg, scene=scene)
    cam = DepthCamera.from_config(cfg, scene=(V, F, owner))
    rng = np.random.default_rng(1)
    assert np.isfinite(cam.render(P, rng).depth).sum() > 1000  # the good scene sees the ground
    bad = P.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="T_world_base has a non-finite entry"):
        cam.render(bad, rng)
    with pytest.raises(ValueError, match="numpy Generator"):
        cam.render(P, 1)


def _plane(n: int, size: float, seed: int) -> np.ndarray:
    g = np.random.default_rng(seed)
    return np.column_stack([g.uniform(0, size, n), g.uniform(0, size, n), g.normal(0, 0.01, n)])


def test_register_refuses_a_bad_init_seed_sigma_or_a_stray_far_point():
    src, tgt = _plane(400, 5.0, 1), _plane(400, 5.0, 2)
    far = src.copy()
    far[0] = [1000.0, 1000.0, 0.0]
    with pytest.raises(ValueError, match="source points span"):
        register(far, tgt)
    T = np.eye(4)
    for bad, needle in ((np.full((4, 4), np.nan), "init has a non-finite"),
                        (np.diag([2.0, 2.0, 2.0, 1.0]), "init must be rigid"),
                        (np.diag([1.0, 1.0, -1.0, 1.0]), "init must be rigid"),
                        (T[:3, :3], "init must be a 4x4")):
        with pytest.raises(ValueError, match=needle):
            register(src, tgt, bad)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        register(src, tgt, seed=1.5)
    with pytest.raises(ValueError, match="sigma must be a function"):
        register(src, tgt, sigma=0.01)
    for bad in (lambda q: np.full(len(q), np.nan), lambda q: np.ones(3)):
        with pytest.raises(ValueError, match="sigma must give one finite standard deviation"):
            register(src + [0.0, 0.0, 0.3], tgt + [0.0, 0.0, 0.3], sigma=bad, initializer="none",
                     obstacles={"min_height_m": 0.0})


def test_fields_and_pairs_refuse_what_cannot_be_drawn(small_field):
    with pytest.raises(ConfigError, match="terrain.min_diameter_m: the field would hold about"):
        generate_field(TerrainConfig(area_m=(10.0, 10.0), min_diameter_m=1e-4), 1)
    with pytest.raises(ValueError, match="seed must be a non-negative integer, got 1.7"):
        generate_field(TerrainConfig(area_m=(10.0, 10.0)), 1.7)
    cam, rng = CameraConfig(width_px=64, height_px=48), np.random.default_rng(0)
    for kw, needle in (({"spacing_m": float("nan")}, "spacing_m"),
                       ({"station_xy": (500.0, 500.0)}, "station_xy"),
                       ({"noise": "off"}, "noise"), ({"yaw_range_deg": -10.0}, "yaw_range_deg")):
        with pytest.raises(ValueError, match=needle):
            make_pair(small_field, cam, rng, **kw)
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        make_pair(small_field, cam, 1)
    quiet = DepthCamera.from_config(cam, scene=small_field.scene_mesh(), backend="embree",
                                    noise=False)
    with pytest.raises(ValueError, match="noise=True but the given camera's noise is off"):
        make_pair(small_field, cam, rng, camera=quiet, noise=True)  # it used to be dropped


def test_rates_count_only_true_flags():
    assert stats.rate_summary([True, False, 1, 0])["successes"] == 2
    for bad in (["0", "0", "0"], ["False"], [math.nan, 0.0], [2]):
        with pytest.raises(ValueError, match="booleans or 0/1"):
            stats.rate_summary(bad)
    with pytest.raises(ValueError, match="level is a probability"):
        stats.t_interval([1.0, 2.0, 3.0, 4.0], level=95)
    for k, n in ((20, 15), (2.5, 5)):  # more successes than trials, half a success
        with pytest.raises(ValueError, match="whole counts 0 <= successes <= trials"):
            stats.wilson_interval(k, n)
    with pytest.raises(ValueError, match="one entry per trial"):
        stats.cluster_interval([1, 0, 1, 1], ["a", "b"], np.random.default_rng(0))


def test_scenario_overrides_take_numpy_values_and_own_their_mistakes():
    scen = load_scenario(None, {"seed": np.int64(3), "terrain.area_m": np.array([20.0, 20.0])})
    assert scen.seed == 3 and scen.terrain.area_m == (20.0, 20.0)
    with pytest.raises(ConfigError, match=r"^command line: terrain.area_m.1"):
        load_scenario(None, {"terrain.area_m": [10.0]})


def test_a_world_refuses_an_unknown_body_a_bad_step_or_missing_meshes(small_field):
    for kw, needle in (({"gravity_body": "jupiter"}, "unknown gravity_body 'jupiter'"),
                       ({"timestep_s": 0.0}, "timestep_s must be a positive step"),
                       ({"meshes": small_field.rock_meshes()[:2]}, "one \\(V, F\\) per rock")):
        with pytest.raises(ValueError, match=needle):
            build_world(small_field, **kw)


def test_registration_settings_and_local_maps_refuse_what_they_cannot_use(small_field):
    from roversim.mapping.localmap import capture_local_map
    from roversim.mapping.registration.presets import preset

    with pytest.raises(ConfigError, match="dims: unknown dims"):
        preset("study", dims="2D")
    src = _plane(400, 5.0, 1)
    with pytest.raises(ConfigError, match="cfg: must be a RegistrationConfig"):
        register(src, src, None, {"method": "icp"})
    V, F, owner = small_field.scene_mesh()
    cam = DepthCamera.from_config(CameraConfig(width_px=64, height_px=48), scene=(V, F, owner))
    P = pose(5.0, 5.0, 0.4, 0.0, 0.0, 0.0)
    for kw, needle in (({"grid_resolution_m": 0.0}, "grid_resolution_m"),
                       ({"grid_reducer": "median"}, "grid_reducer")):
        with pytest.raises(ValueError, match=needle):
            capture_local_map(cam, P, P, np.random.default_rng(0), **kw)
    odom = P.copy()
    odom[0, 3] = np.nan
    with pytest.raises(ValueError, match="T_world_base_believed has a non-finite entry"):
        capture_local_map(cam, P, odom, np.random.default_rng(0))


def test_environment_keywords_take_numpy_numbers():
    from roversim.envs.config import nav_config

    c = nav_config(goal_distance_m=np.float32(5.0), field_size_m=18.0, slip=np.float32(0.25))
    assert c.goal_distance_m == (5.0, 5.0) and c.slip.model == "constant"
    assert c.slip.ratio == pytest.approx(0.25)


def test_rocks_placed_by_hand_need_finite_paired_positions():
    from roversim.terrain.field import field_with_rocks_at

    cfg = TerrainConfig(area_m=(10.0, 10.0))
    assert len(field_with_rocks_at(cfg, 1, np.array([1.0, 2.0]), np.array([3.0, 4.0]))) == 2
    for x, y, needle in (([1.0, 2.0], [1.0], "one length"), ([np.nan], [1.0], "finite")):
        with pytest.raises(ValueError, match=needle):
            field_with_rocks_at(cfg, 1, np.array(x), np.array(y))


def test_planar_registration_takes_planar_scans_and_refuses_3d_maps():
    """``dof: 2d`` finds a known planar motion of a scan of four rock outlines at one height;
    the same outlines as 3-D walls (0.3 m tall) are refused: projected onto the plane, a 3-D map
    of ground and rocks is a featureless disc that converged anywhere and still looked
    constrained (six default pairs ended 0.5-1.0 m off, every one marked ok)."""
    rng = np.random.default_rng(4)
    centres = np.array([(1.0, 0.5, 0.3), (2.5, -1.0, 0.5), (3.5, 1.2, 0.4), (1.8, 2.0, 0.25)])
    c = centres[rng.integers(0, len(centres), 2000)]
    ang = rng.uniform(0.0, 2.0 * np.pi, 2000)
    tgt = np.column_stack([c[:, 0] + c[:, 2] * np.cos(ang), c[:, 1] + c[:, 2] * np.sin(ang),
                           np.full(2000, 0.3)])
    T = pose(0.2, -0.1, 0.0, 0.0, 0.0, math.radians(4.0))
    src = (tgt - T[:3, 3]) @ T[:3, :3]  # T maps the source onto the target
    r = register(src, tgt, dof="2d")
    assert np.allclose(r.transform[:2, 3], T[:2, 3], atol=0.01)
    assert abs(math.degrees(math.atan2(r.transform[1, 0], r.transform[0, 0])) - 4.0) < 0.2
    walls = tgt.copy()
    walls[:, 2] = rng.uniform(0.0, 0.3, len(walls))
    with pytest.raises(ValueError, match="the target points span 0.3 m in z: use dof '3d'"):
        register(src, walls, dof="2d")
