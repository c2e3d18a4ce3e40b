"""The Gymnasium navigation environment (issue 7 acceptance 1, 2 and 4; fast).

Expectations come from outside the code under test: Gymnasium's own checker, the analytic
position of a rock placed from a CSV, the rover's speed and acceleration limits, the slip
definition (odometry overestimates the distance by s / (1 - s)), the reward's definition from
the distances the environment reports, the process's RSS and PyBullet's connection table.
Fields are kept small (a few metres to the goal) except where the default task is the point.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_helpers import rocks_csv
from gymnasium.utils.env_checker import check_env, data_equivalence

import roversim  # noqa: F401  (registers the ids)
from roversim.errors import ConfigError
from roversim.world._pybullet import p

V0 = "roversim/LunarNav-v0"
MAPPED = "roversim/LunarNavMapped-v0"
SMALL = dict(goal_distance_m=(6.0, 8.0))
ALONG_X = {"start_xy": (6.0, 8.0), "start_yaw": 0.0, "goal_xy": (14.0, 8.0)}


def _mapped_available() -> bool:
    try:
        import roversim.envs.mapped  # noqa: F401
    except ImportError:
        return False
    return True


IDS = [V0] + ([MAPPED] if _mapped_available() else [])




def connected_clients(upto: int = 256) -> list[int]:
    return [i for i in range(upto) if p.getConnectionInfo(physicsClientId=i)["isConnected"]]


# --- registration ----------------------------------------------------------------------------

def test_import_registers_ids_and_entry_point_without_heavy_imports():
    code = ("import sys, roversim, gymnasium\n"
            "ids = [k for k in gymnasium.registry if k.startswith('roversim/')]\n"
            "assert 'roversim/LunarNav-v0' in ids and 'roversim/LunarNavMapped-v0' in ids, ids\n"
            "assert 'pybullet' not in sys.modules and 'open3d' not in sys.modules\n"
            "from importlib.metadata import entry_points\n"
            "eps = [e for e in entry_points(group='gymnasium.envs') if e.name == 'roversim']\n"
            "assert eps and eps[0].value == 'roversim.envs:register_envs', eps\n"
            "eps[0].load()()\n")
    subprocess.run([sys.executable, "-c", code], check=True)


# --- acceptance 1 ------------------------------------------------------------------------------

@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes_without_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped)
    finally:
        env.close()


def test_make_spaces_and_fresh_arrays():
    env = gym.make(V0, observation="metric", **SMALL)
    try:
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs)
        assert set(obs) == {"elevation", "goal", "speed", "yaw_rate", "attitude", "time_left"}
        assert obs["elevation"].shape == (2 * 64 * 64,) and obs["elevation"].dtype == np.float32
        assert env.action_space.shape == (2,) and np.all(env.action_space.low == -1)
        # the mask channel is 0/1 and unknown heights are 0, never NaN
        e = obs["elevation"].reshape(2, 64, 64)
        assert np.isin(e[1], (0.0, 1.0)).all() and np.isfinite(e).all()
        assert np.all(e[0][e[1] == 0] == 0.0)
        # after the panorama, the ring 2-3 m around the rover is known in every direction
        rr, cc = np.mgrid[0:64, 0:64]
        fwd, left = 4.8 - 0.1 * (rr + 0.5), 3.2 - 0.1 * (cc + 0.5)
        ring = (np.hypot(fwd - 0.35, left) > 2.2) & (np.hypot(fwd - 0.35, left) < 3.0)
        assert e[1][ring].mean() > 0.9
        obs2, *_ = env.step(env.action_space.sample())
        for k in obs:
            assert not np.shares_memory(obs[k], obs2[k])
    finally:
        env.close()


def test_goal_is_in_the_believed_frame_and_odometry_drifts_with_slip():
    """Constant slip s: odometry counts the wheels' travel, the rover covers (1 - s) of it, so
    after a straight drive the believed position is s / (1 - s) of the true distance ahead."""
    s = 0.2
    env = gym.make(V0, slip=s, goal_distance_m=8.0, terrain={"min_diameter_m": 1.95})
    try:
        obs, info = env.reset(seed=5, options=ALONG_X)
        assert np.allclose(obs["goal"], [8.0, 0.0], atol=0.02)
        for _ in range(40):
            obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        true_xy, est = info["true_xy_yaw"][:2], info["estimated_xy_yaw"]
        d_true = float(np.hypot(*(true_xy - (6.0, 8.0))))
        assert info["localization_error_m"] == pytest.approx(d_true * s / (1 - s), rel=0.1)
        g = np.asarray(info["goal_xy"]) - est[:2]
        c, sn = math.cos(est[2]), math.sin(est[2])
        assert np.allclose(obs["goal"], [c * g[0] + sn * g[1], -sn * g[0] + c * g[1]], atol=1e-4)
        # measured speed: the wheels' (odometry) speed, 1 / (1 - s) of the true one at top speed
        assert obs["speed"][0] == pytest.approx(0.3, rel=0.03)
    finally:
        env.close()
    env = gym.make(V0, slip=s, pose="true", goal_distance_m=8.0, terrain={"min_diameter_m": 1.95})
    try:
        env.reset(seed=5, options=ALONG_X)
        for _ in range(20):
            obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        t = info["true_xy_yaw"]
        assert info["localization_error_m"] == 0.0
        assert obs["goal"][0] == pytest.approx(14.0 - t[0], abs=0.02)
    finally:
        env.close()


def test_terramechanics_slip_keyword_drives_on_soil():
    """``slip={"model": "terramechanics", "soil": ...}``: the wheels' slip comes from the soil.
    At top speed on flat toyoura sand the measured slip settles at the single-wheel steady
    state (drawbar pull zero, one wheel's share of the rover's lunar weight), and odometry,
    which counts the wheels' travel, runs ahead of the true position."""
    from roversim.rover.urdf import RoverGeometry
    from roversim.terramechanics import WheelSoilModel, soil_preset, steady_state

    env = gym.make(V0, slip={"model": "terramechanics", "soil": "toyoura_sand"},
                   goal_distance_m=8.0, terrain={"min_diameter_m": 1.95})
    try:
        env.reset(seed=5, options=ALONG_X)
        rover = env.unwrapped.physics.rover
        for _ in range(30):
            obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
            assert not (term or trunc)
        g = RoverGeometry()
        model = WheelSoilModel(soil_preset("toyoura_sand"), g.wheel_radius, g.wheel_width)
        s_ss, _ = steady_state(model, g.total_mass * 1.62 / 6, 0.0)
        assert 0.0 < rover.slip_applied == pytest.approx(s_ss, abs=0.03)
        d_true = float(np.hypot(*(info["true_xy_yaw"][:2] - (6.0, 8.0))))
        assert d_true > 1.0 and info["localization_error_m"] > 0.1 * d_true
    finally:
        env.close()


def test_action_scaling_follows_the_rover_limits():
    """[1, 0]: speed ramps at 0.2 m/s^2 to 0.3 m/s (v_k = min(0.04 k, 0.3) per 0.2 s step);
    [0, 1]: yaw rate ramps at 0.4 rad/s^2 to 20 deg/s."""
    kw = dict(slip={"model": "none"}, goal_distance_m=8.0, terrain={"min_diameter_m": 1.95},
              pose="true")
    env = gym.make(V0, **kw)
    try:
        env.reset(seed=1, options=ALONG_X)
        for _ in range(20):
            obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        expected = 0.2 * sum(min(0.04 * k, 0.3) for k in range(1, 21))
        assert info["true_xy_yaw"][0] - 6.0 == pytest.approx(expected, rel=0.03)
        env.reset(seed=1, options=ALONG_X)
        for _ in range(20):
            obs, r, term, trunc, info = env.step(np.array([0.0, 1.0], np.float32))
        wmax, dw = math.radians(20.0), 0.2 / 0.5 * 0.2  # accel / half track * dt
        turned = 0.2 * sum(min(dw * k, wmax) for k in range(1, 21))
        assert info["true_xy_yaw"][2] == pytest.approx(turned, rel=0.03)
        assert obs["yaw_rate"][0] == pytest.approx(wmax, rel=0.03)
    finally:
        env.close()


def test_elevation_patch_shows_a_rock_where_it_stands(tmp_path):
    """A 0.8 m cylinder, 0.4 m high, 3.5 m ahead: its cells read 0.4 m, the ground about 0."""
    csv = rocks_csv(tmp_path, [dict(x=9.5, y=8.0, d=0.8, h=0.4, shape="cylinder")])
    env = gym.make(V0, goal_distance_m=8.0, terrain={"rocks_csv": csv}, pose="true",
                   slip={"model": "none"})
    try:
        obs, _ = env.reset(seed=0, options=ALONG_X)
        from roversim.envs.observations import decode_image_heights

        h, known = decode_image_heights(obs["elevation"])
        rr, cc = np.mgrid[0:64, 0:64]
        fwd, left = 4.8 - 0.1 * (rr + 0.5), 3.2 - 0.1 * (cc + 0.5)
        r = np.hypot(fwd - 3.5, left)
        top = (r < 0.25) & (known > 0)
        assert top.sum() >= 10
        assert np.median(h[top]) == pytest.approx(0.4, abs=0.03)
        ground = (r > 0.8) & (known > 0) & (fwd > 2.0)
        assert abs(np.median(h[ground])) < 0.03 and np.percentile(np.abs(h[ground]), 99) < 0.1
    finally:
        env.close()


def test_rock_strike_is_penalised_and_low_rocks_are_not(tmp_path):
    """Driving into a 1 m box: a collision with the per-step penalty; a wheel over a 5 cm
    rock: none. The reward is the progress less the time and contact penalties."""
    from roversim.envs.config import RewardConfig

    w = RewardConfig()
    csv = rocks_csv(tmp_path, [dict(x=8.8, y=8.0, d=1.2, h=1.0, shape="prism4"),
                               dict(x=8.8, y=5.0, d=0.3, h=0.05, shape="cylinder")])
    env = gym.make(V0, goal_distance_m=8.0, terrain={"rocks_csv": csv}, pose="true",
                   slip={"model": "none"})
    try:
        for y, hit in ((8.0, True), (4.5, False)):
            env.reset(seed=0, options={"start_xy": (6.0, y), "start_yaw": 0.0,
                                       "goal_xy": (14.0, y)})
            d0 = env.unwrapped.task.d_prev
            hits, total, elapsed = 0, 0.0, 0.0
            for _ in range(40):
                obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
                total += r
                elapsed += env.unwrapped.physics.rover.dt
                hits += info["collision"]
                if term or trunc:
                    break
            assert (hits > 0) == hit and (info["collisions"] > 0) == hit
            progress = d0 - info["distance_to_goal_m"]
            ends = {"goal": w.goal, "tip_over": -w.tip_over, "stuck": -w.stuck,
                    "out_of_field": -w.out_of_field}
            expected = (progress - w.time_per_s * elapsed
                        - w.collision_per_step * info["contact_steps"]
                        + ends.get(info["end"], 0.0))
            assert total == pytest.approx(expected, abs=1e-9)
    finally:
        env.close()


def test_same_seed_and_actions_give_identical_observations():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (25, 2)).astype(np.float32)

    def rollout(env, seed):
        out = [env.reset(seed=seed)[0]]
        for a in actions:
            out.append(env.step(a)[0])
        return out

    a, b = gym.make(V0, **SMALL), gym.make(V0, **SMALL)
    _identical_rollouts(a, b, rollout)


THREADS_CHECK = r'''
import json, sys, numpy as np, gymnasium as gym, roversim
from threadpoolctl import threadpool_info
from gymnasium.utils.env_checker import data_equivalence
small = json.loads(sys.argv[1])
acts = np.random.default_rng(0).uniform(-1, 1, (12, 2)).astype(np.float32)
def rollout(threads):
    env = gym.make("roversim/LunarNav-v0", threads=threads, **small)
    try:
        out = [env.reset(seed=5)[0]] + [env.step(a)[0] for a in acts]
        return out, env.unwrapped.physics.camera.caster.nthreads
    finally:
        env.close()
blas = lambda: sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})
many, n0 = rollout(0)
before = blas()
one, n1 = rollout(1)
same = all(data_equivalence(a, b, exact=True) for a, b in zip(many, one))
print(json.dumps([same, n0, n1, before, blas()]))
'''


def test_threads_1_casts_on_one_thread_limits_blas_and_changes_no_result():
    import json

    r = subprocess.run([sys.executable, "-c", THREADS_CHECK, json.dumps(SMALL)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    same, n0, n1, blas_before, blas_after = json.loads(r.stdout.strip().splitlines()[-1])
    assert same, "observations differ between threads=0 and threads=1"
    assert (n0, n1) == (0, 1)  # Embree: every core, then one thread
    assert blas_after == [1], (blas_before, blas_after)


def _identical_rollouts(a, b, rollout) -> None:
    try:
        first = rollout(a, 11)
        assert all(data_equivalence(x, y, exact=True) for x, y in zip(first, rollout(b, 11)))
        rollout(b, 12)  # another episode in between (the world and the rover are reused)
        assert all(data_equivalence(x, y, exact=True) for x, y in zip(first, rollout(b, 11)))
        other = rollout(b, 13)
        assert not data_equivalence(first[0], other[0])
    finally:
        a.close()
        b.close()


@pytest.mark.skipif(MAPPED not in IDS, reason="mapped variant not importable")
def test_mapped_variant_is_deterministic_and_registers_maps():
    """Same seed and actions: identical observations; maps are made and registered."""
    actions = np.tile(np.array([[1.0, 0.1]], np.float32), (40, 1))

    def rollout(env, seed):
        out = [env.reset(seed=seed)[0]]
        for a in actions:
            obs, r, term, trunc, info = env.step(a)
            out.append(obs)
        assert info["maps"] >= 2 and info["registrations_accepted"] >= 1
        return out

    _identical_rollouts(gym.make(MAPPED, **SMALL), gym.make(MAPPED, **SMALL), rollout)


@pytest.mark.parametrize("kw", [
    dict(terrain={"site": "surveyor_i", "shapes": ["prism3", "cylinder"]}),
    dict(camera_decimation=8, camera={"sigma_disparity_px": 0.5},
         odometry={"heading_source": "wheels"}),
    dict(slip={"model": "slope"}, pose="true", patch_cells=32),
])
def test_keyword_variants_make_and_step(kw):
    env = gym.make(V0, **SMALL, **kw)
    try:
        obs, info = env.reset(seed=4)
        for _ in range(3):
            obs, r, term, trunc, info = env.step(np.array([1.0, 0.2], np.float32))
        assert env.observation_space.contains(obs)
        n = kw.get("patch_cells", 64)
        assert obs["elevation"].shape == (2, n, n)
        cam = env.unwrapped.physics.camera.model
        k = kw.get("camera_decimation", 4)
        assert (cam.width, cam.height) == (640 // k, 480 // k)
        if "terrain" in kw:
            f = env.unwrapped.physics.field
            assert set(f.shape) <= {"prism3", "cylinder"} and f.law.name == "surveyor_i"
    finally:
        env.close()


def test_bad_keywords_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="goal_distanse_m"):
        gym.make(V0, goal_distanse_m=10)
    with pytest.raises(ConfigError, match="slip.ratio"):
        gym.make(V0, slip=3.0)
    with pytest.raises(ConfigError, match="goal_distance_m"):
        gym.make(V0, goal_distance_m=(30, 20))
    with pytest.raises(ConfigError, match="threads"):
        gym.make(V0, threads=-1)
    with pytest.raises(ConfigError, match="terrain.area_m"):
        gym.make(V0, terrain={"area_m": [10, 10]})
    with pytest.raises(ConfigError, match="terrain.site"):
        gym.make(V0, terrain={"site": "atlantis"})
    with pytest.raises(ConfigError, match="unknown"):  # one place for the site: terrain.site
        gym.make(V0, site="surveyor_i")
    with pytest.raises(ConfigError, match="camera.backend: the environment casts its frames "
                       "with Embree"):  # it used to be taken and ignored
        gym.make(V0, camera={"backend": "bullet"})
    env = gym.make(V0, **SMALL)
    try:
        with pytest.raises(ConfigError, match="options.start_xy"):
            env.reset(seed=0, options={"start_xy": (-5.0, 1.0)})
    finally:
        env.close()


@pytest.mark.parametrize("window_s", [None, 20.0])
def test_the_stuck_window_is_the_rovers(window_s):
    """At 95 % slip the wheel centres make 5 % of the encoders' travel, under the 10 % stuck
    fraction: the episode ends stuck one ``rover.stuck_window_s`` after the start (10 s by
    default; the key used to be taken and ignored), 5 control steps a second."""
    kw = {} if window_s is None else {"rover": {"stuck_window_s": window_s}}
    env = gym.make(V0, goal_distance_m=15.0, field_size_m=30.0, panorama_views=1,
                   observation="state", slip=0.95, **kw)
    try:
        env.reset(seed=0)
        for steps in range(1, 200):  # noqa: B007 -- the step it ended on is checked
            _, _, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
            if term or trunc:
                break
        assert info["end"] == "stuck" and steps == 5 * (window_s or 10.0)
    finally:
        env.close()


def test_render_draws_goal_and_rover_where_they_are():
    env = gym.make(V0, render_mode="rgb_array", **SMALL)
    try:
        env.reset(seed=2)
        img = env.render()
        ax, ay = env.unwrapped.cfg.field_area_m
        assert img.shape == (int(math.ceil(ay * 10)), int(math.ceil(ax * 10)), 3)
        assert img.dtype == np.uint8
        gx, gy = env.unwrapped.task.goal
        assert tuple(img[int((ay - gy) * 10), int(gx * 10)]) == (40, 170, 60)
        x, y, _ = env.unwrapped.task.info(env.unwrapped.physics)["true_xy_yaw"]
        assert tuple(img[int((ay - y) * 10), int(x * 10)]) == (215, 30, 30)
    finally:
        env.close()


# --- acceptance 2 ------------------------------------------------------------------------------

def test_two_envs_in_async_vector_env():
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make(V0, **SMALL) for _ in range(2)])
    try:
        obs, info = envs.reset(seed=[0, 1])
        assert obs["elevation"].shape == (2, 2, 64, 64)
        assert not np.array_equal(obs["goal"][0], obs["goal"][1])
        for _ in range(5):
            obs, r, term, trunc, info = envs.step(np.tile([[1.0, 0.0]], (2, 1)).astype(np.float32))
        assert r.shape == (2,) and np.all(np.isfinite(r)) and obs["speed"].shape == (2, 1)
        assert np.all(obs["speed"][:, 0] > 0.05)
    finally:
        envs.close()


# --- acceptance 4 ------------------------------------------------------------------------------

def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


def _resets_keep_memory_and_clients_flat(n: int, fields: int = 1, **kw) -> None:
    before = set(connected_clients())
    env = gym.make(V0, fields=fields, **kw)
    try:
        env.reset(seed=0)
        for _ in range(10 * fields):
            env.reset()
        assert env.unwrapped.physics.worlds_built == fields
        rss0 = _rss_mb()
        for _ in range(n):
            env.reset()
            env.step(env.action_space.sample())
        growth = _rss_mb() - rss0
        mine = set(connected_clients()) - before
        assert len(mine) == fields, mine
        assert growth < 10.0, f"RSS grew {growth:.1f} MB over {n} resets"
        clients = [lf.world.client for lf in env.unwrapped.physics._pool.values()]
    finally:
        env.close()
    assert not any(p.getConnectionInfo(physicsClientId=c)["isConnected"] for c in clients)
    assert set(connected_clients()) - before == set()
    env.close()  # idempotent


def test_resets_do_not_grow_memory_or_clients_and_close_disconnects():
    """100 resets (the rover reset in place, the world kept): RSS and PyBullet clients stay
    flat; close() disconnects. A small field keeps the test fast (the heavy suite repeats it
    on the default one)."""
    _resets_keep_memory_and_clients_flat(100, goal_distance_m=(5.0, 10.0), panorama_views=1,
                                         )


def test_several_fields_are_built_once_each():
    _resets_keep_memory_and_clients_flat(12, fields=3, goal_distance_m=(3.0, 5.0),
                                         panorama_views=1)


# --- roversim nav ------------------------------------------------------------------------------

def test_nav_command_writes_its_files(tmp_path, capsys):
    import json

    from roversim.cli import main

    out = tmp_path / "nav"
    assert main(["nav", "--episodes", "2", "--goal-distance", "5", "--out", str(out),
                 "--seed", "3"]) == 0
    data = json.loads((out / "nav.json").read_text())
    assert data["episodes"] == 2 and data["agent"] == "heuristic"
    assert [e["seed"] for e in data["per_episode"]] == [3, 4]
    assert data["success_rate"] == sum(e["success"] for e in data["per_episode"]) / 2
    assert data["collisions_total"] == sum(e["collisions"] for e in data["per_episode"])
    for e in data["per_episode"]:  # a path is at least the straight line to the goal circle
        if e["success"]:
            assert e["path_length_m"] >= e["goal_distance_m"] - 2.0 - 0.05
    assert (out / "paths.png").stat().st_size > 1000 and (out / "episodes.png").is_file()
    assert len((out / "episodes.csv").read_text().splitlines()) == 3
    assert "success" in capsys.readouterr().out


@pytest.mark.parametrize("argv, needle", [
    (["--agent", "clever"], "--agent"),
    (["--episodes", "0"], "--episodes"),
    (["--episodes", "100000000"], "1 to 100,000"),
    (["--env", "roversim/Nope-v0"], "--env"),
    (["--slip", "2"], "--slip"),
    (["--site", "atlantis"], "--site: unknown site"),
    (["--pose", "fake"], "--pose"),
    (["--goal-distance", "-10"], "--goal-distance"),
    (["--goal-distance", "nan"], "--goal-distance"),
    (["--seed", "-1"], "--seed: out of range"),
    (["--seed", str(2 ** 64)], "(seeds are below 2^63)"),
])
def test_nav_command_bad_flags_are_one_line_errors(tmp_path, capsys, argv, needle):
    from roversim.cli import main

    assert main(["nav", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0]


def test_mapped_registration_keys_change_the_study_method_and_impossible_ones_are_refused():
    """One key given changes that key of the default (the study's method on 3 cm rock points);
    it used to swap the whole method for RegistrationConfig()'s (grid initialiser, two
    thresholds, stereo weighting). Settings the environment's maps cannot use are refused:
    with dof 2d every registration raised and the env fell back to odometry without a word."""
    from roversim.mapping.registration import preset

    env = gym.make(MAPPED, registration={"obstacles": {"min_height_m": 0.05}})
    try:
        got = env.unwrapped.cfg.registration
    finally:
        env.close()
    assert got == preset("study", obstacles={"min_height_m": 0.05})
    for bad, needle in (({"dof": "2d"}, "planar scans"), ({"weighting": "stereo"}, "panorama")):
        with pytest.raises(ConfigError, match=needle):
            gym.make(MAPPED, registration=bad)


def test_the_mapped_slip_prior_starts_at_the_slip_models_nominal_slip():
    """As a drive's planner does (it started at 0 in the environment)."""
    from roversim.envs.config import nav_config
    from roversim.envs.mapped import MappedLocalizer, MappedNavConfig

    cfg = nav_config(MappedNavConfig, slip=0.1, mapping={"slip_prior": "online"})
    assert MappedLocalizer(cfg, 0).pipeline.slip_estimate == pytest.approx(0.1)
