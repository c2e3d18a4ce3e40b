"""Observation modes, the curriculum's rungs, the reward weights and the episode conventions.

Expectations from outside the code under test: Gymnasium's checker, the documented image scale
(1 cm per level), hand-placed obstacle cells and rocks from a CSV (sector and distance by
plane geometry), the signed distance of a point to a rectangle worked by hand, the rock law's
expected count (area x density x (N(d_min) - N(d_max))), and the reward's definition from the
counts the environment reports.
"""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_helpers import rocks_csv
from gymnasium.utils.env_checker import check_env, data_equivalence

import roversim  # noqa: F401  (registers the ids)
from roversim.envs.curriculum import RUNG_IDS, RUNGS, rung_kwargs
from roversim.envs.observations import (
    MODES,
    SECTOR_RANGE_M,
    SECTORS,
    STATE_SIZE,
    SectorRanges,
    decode_image_heights,
    encode_image_heights,
)
from roversim.errors import ConfigError

V0 = "roversim/LunarNav-v0"
SMALL = dict(goal_distance_m=(6.0, 8.0))
ALONG_X = {"start_xy": (6.0, 8.0), "start_yaw": 0.0, "goal_xy": (14.0, 8.0)}




@pytest.mark.parametrize("mode", MODES)
def test_every_mode_passes_gymnasium_check_env_without_warnings(mode):
    env = gym.make(V0, observation=mode, **SMALL)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=2)
        assert env.observation_space.contains(obs)
    finally:
        env.close()


@pytest.mark.heavy
@pytest.mark.parametrize("mode", MODES)
def test_every_mode_passes_stable_baselines3_check_env_without_warnings(mode):
    """SB3 takes a uint8 channel-first Box with bounds 0-255 as an image and warns on any
    other array that is not 1-D; every mode must pass with no warning (needs the rl extra,
    installed by .ci/run for the heavy tests)."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(V0, observation=mode, **SMALL)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sb3_check_env(env.unwrapped, warn=True)
        assert [str(w.message) for w in caught] == []
    finally:
        env.close()


def test_image_codes_heights_at_one_centimetre_per_level():
    h = np.array([[0.0, 0.15, -0.034, 2.0], [-5.0, 0.004, 0.3, 0.0]], np.float32)
    known = np.array([[True, True, True, True], [True, True, True, False]])
    img = encode_image_heights(h, known)
    assert img.dtype == np.uint8 and img.shape == (2, 2, 4)
    assert img[0].tolist() == [[128, 143, 125, 255], [0, 128, 158, 128]]
    assert img[1].tolist() == [[255] * 4, [255, 255, 255, 0]]
    back, k = decode_image_heights(img)
    assert np.array_equal(k, known)
    assert np.allclose(back[0, :3], [0.0, 0.15, -0.03], atol=1e-6) and back[1, 3] == 0.0


def test_modes_show_the_same_readings(tmp_path):
    """One episode, every mode: the image decodes to the metric patch within half a level,
    the state vector is the head of the compact one and matches the dict's vectors; the task's
    observations in all modes at once (one env) equal each mode's own env."""
    csv = rocks_csv(tmp_path, [dict(x=9.5, y=8.0, d=0.8, h=0.4, shape="cylinder")])
    kw = dict(goal_distance_m=8.0, terrain={"rocks_csv": csv}, slip={"model": "none"})
    obs, together = {}, {}
    for mode in MODES:
        env = gym.make(V0, observation=mode, **kw)
        try:
            env.reset(seed=0, options=ALONG_X)
            for _ in range(3):
                o, *_ = env.step(np.array([0.5, 0.1], np.float32))
            obs[mode] = o
            if mode == "state":  # the one mode whose own readings leave out the patch
                together = env.unwrapped.task.observations(env.unwrapped.physics, MODES)
        finally:
            env.close()
    for mode in MODES:
        a, b = obs[mode], together[mode]
        if isinstance(a, dict):
            assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
        else:
            assert a.dtype == b.dtype and np.array_equal(a, b)
    m = obs["metric"]["elevation"].reshape(2, 64, 64)
    h, known = decode_image_heights(obs["image"]["elevation"])
    assert np.array_equal(known, m[1] > 0.5)
    assert np.abs(h - m[0]).max() <= 0.005 + 1e-6
    for k in ("goal", "speed", "yaw_rate", "attitude", "time_left"):
        assert np.array_equal(obs["image"][k], obs["metric"][k])
    st = obs["state"]
    assert st.shape == (STATE_SIZE,) and np.array_equal(obs["compact"][:STATE_SIZE], st)
    gx, gy = obs["metric"]["goal"]
    assert np.allclose(st[:5], [gx, gy, math.hypot(gx, gy), gx / math.hypot(gx, gy),
                                gy / math.hypot(gx, gy)], atol=1e-5)
    assert st[5] == obs["metric"]["speed"][0] and st[9] == obs["metric"]["time_left"][0]


def test_sectors_give_the_nearest_tall_cell_by_plane_geometry():
    """Cells on a 10 cm grid; obstacles hand-placed at known bearings and ranges."""
    xs = np.arange(-16, 48) * 0.1 + 0.05
    ys = np.arange(-32, 32) * 0.1 + 0.05
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    local = np.column_stack([X.ravel(), Y.ravel()])
    sr = SectorRanges(local)
    heights = np.zeros(X.shape)
    known = np.ones(X.shape, bool)
    # dead ahead at 2.05 m, 90 deg left at 1.05 m (sector 4), a low rock (0.1 m) at 0.55 m ahead
    i_ahead, j0 = 16 + 20, 32
    heights[i_ahead, j0] = 0.5
    heights[16 + 0, 32 + 10] = 0.3
    heights[16 + 5, j0] = 0.1
    heights[16 + 8, 32 + 8] = 0.5
    known[16 + 8, 32 + 8] = False  # an unknown cell does not count
    d = sr(heights.ravel() * 1, known.ravel())
    assert d.shape == (SECTORS,)
    assert d[0] == pytest.approx(math.hypot(2.05, 0.05))
    assert d[4] == pytest.approx(math.hypot(0.05, 1.05))
    others = np.delete(d, [0, 4])
    assert np.all(others == SECTOR_RANGE_M)


def test_sectors_measure_from_the_footprint_rectangle():
    """The same grid, a 1.4 x 1.16 m footprint: a cell ahead reads its distance less the half
    length, one at the side less the half width, one off the corner the distance to the corner,
    one over the footprint 0 (plane geometry of a rectangle)."""
    xs = np.arange(-16, 48) * 0.1 + 0.05
    ys = np.arange(-32, 32) * 0.1 + 0.05
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    sr = SectorRanges(np.column_stack([X.ravel(), Y.ravel()]))
    foot = (0.7, 0.58)

    def one(i: int, j: int) -> np.ndarray:
        h = np.zeros(X.shape)
        h[16 + i, 32 + j] = 0.5
        return sr(h.ravel(), np.ones(h.size, bool), foot)

    assert one(20, 0)[0] == pytest.approx(2.05 - 0.7)                    # ahead
    assert one(0, 10)[4] == pytest.approx(1.05 - 0.58)                   # left
    assert one(12, 12)[2] == pytest.approx(math.hypot(1.25 - 0.7, 1.25 - 0.58))  # corner
    assert one(3, 0)[0] == 0.0                                           # under the rover
    assert one(-10, 0)[8] == pytest.approx(0.95 - 0.7)                   # behind
    # a point footprint is the distance from the centre
    h = np.zeros(X.shape)
    h[16 + 20, 32] = 0.5
    assert sr(h.ravel(), np.ones(h.size, bool))[0] == pytest.approx(math.hypot(2.05, 0.05))


def test_corridors_give_the_free_length_by_plane_geometry():
    """The same grid, a 1.4 x 1.16 m footprint, corridors 0.2 m wider on each side (half width
    0.78 m): a cell in a corridor reads its distance along the heading less the half length,
    a cell just outside the corridor's edge does not count, a cell beside the footprint
    blocks the corridor (0)."""
    from roversim.envs.observations import CORRIDOR_MARGIN_M, CorridorRanges

    xs = np.arange(-16, 48) * 0.1 + 0.05
    ys = np.arange(-32, 32) * 0.1 + 0.05
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    cr = CorridorRanges(np.column_stack([X.ravel(), Y.ravel()]))
    foot = (0.7, 0.58)
    half = foot[1] + CORRIDOR_MARGIN_M

    def one(i: int, j: int) -> np.ndarray:
        h = np.zeros(X.shape)
        h[16 + i, 32 + j] = 0.5
        return cr(h.ravel(), np.ones(h.size, bool), foot)

    x, y = 2.05, 0.05                                       # 2 m ahead
    d = one(20, 0)
    assert d[0] == pytest.approx(x - 0.7)
    th = math.radians(22.5)                                  # lateral 0.74 m: inside
    assert -math.sin(th) * x + math.cos(th) * y < half
    assert d[1] == pytest.approx(math.cos(th) * x + math.sin(th) * y - 0.7)
    th = math.radians(-22.5)                                 # lateral 0.83 m: outside
    assert abs(-math.sin(th) * x + math.cos(th) * y) > half
    assert d[15] == SECTOR_RANGE_M
    assert np.all(np.delete(d, [0, 1]) == SECTOR_RANGE_M)
    d = one(14, 7)                                           # 1.45 m ahead, 0.75 m left: in
    assert d[0] == pytest.approx(1.45 - 0.7)
    d = one(14, 8)                                           # 0.85 m left: outside
    assert d[0] == SECTOR_RANGE_M
    th = math.radians(22.5)                                  # in the 22.5 deg corridor
    assert d[1] == pytest.approx(math.cos(th) * 1.45 + math.sin(th) * 0.85 - 0.7)
    assert d[4] == SECTOR_RANGE_M                            # 1.45 m off the left one's axis
    d = one(3, 6)                                            # beside the footprint's front
    assert d[0] == 0.0 and d[4] == 0.0
    # the free length is capped at the range; an unknown cell does not count
    h = np.zeros(X.shape)
    h[16 + 20, 32] = 0.5
    known = np.ones(h.size, bool)
    known[(16 + 20) * 64 + 32] = False
    assert np.all(cr(h.ravel(), known, foot) == SECTOR_RANGE_M)


def test_steering_takes_the_clear_corridor_nearest_the_goal():
    """Hand-made free lengths: the goal's own heading when clear, else the clear one nearest
    it (angles wrap at +/-180 deg), a nearer goal needs less room, nothing clear: the longest."""
    from roversim.envs.observations import steering

    th = np.radians(np.arange(-180.0, 180.0, 45.0))  # -180, -135, ..., 135
    free = np.array([3.0, 3.0, 0.5, 1.0, 3.0, 0.2, 0.2, 3.0])  # at -180 ... 135 deg
    assert steering(free, th, 0.0, 10.0) == (0.0, 3.0)                   # ahead is clear
    h, f = steering(free, th, math.radians(50.0), 10.0)                  # 45 blocked -> 0
    assert math.degrees(h) == pytest.approx(0.0) and f == 3.0
    h, _ = steering(free, th, math.radians(100.0), 10.0)                 # 90 blocked -> 135
    assert math.degrees(h) == pytest.approx(135.0)
    h, _ = steering(free, th, math.radians(-100.0), 10.0)                # -90 blocked: -135
    assert math.degrees(h) == pytest.approx(-135.0)
    h, f = steering(free, th, math.radians(-80.0), 0.9)                  # a goal 0.9 m away:
    assert math.degrees(h) == pytest.approx(-45.0) and f == 1.0          # 1 m of room will do
    h, f = steering(np.array([0.5, 0.2, 2.0, 2.0, 0.1, 0.0, 0.0, 0.3]), th, math.radians(60.0), 10.0)
    assert math.degrees(h) == pytest.approx(-45.0) and f == 2.0          # -90 and -45 tie: nearer
    assert steering(np.full(8, 3.0), th, math.radians(179.0), 10.0)[0] == pytest.approx(-math.pi)


@pytest.mark.parametrize("mode", ["compact", "clearance", "corridor", "steering"])
def test_sector_modes_see_csv_rocks_in_their_sectors(tmp_path, mode):
    """A tall box ahead (x = 8.5 m) and one 2 m to the left: the sectors ahead (0) and left (4) read
    the distance to their near faces (within a cell) from the centre (``compact``), from the
    footprint's front and left side (``clearance``) or, along the corridors, less the half
    length the rover would have facing them (``corridor``); the rest read the range."""
    csv = rocks_csv(tmp_path, [dict(x=8.5, y=8.0, d=0.6, h=0.5, shape="prism4"),
                               dict(x=6.0, y=10.0, d=0.6, h=0.5, shape="prism4")])
    env = gym.make(V0, observation=mode, goal_distance_m=8.0, terrain={"rocks_csv": csv},
                   slip={"model": "none"}, pose="true")
    try:
        obs, _ = env.reset(seed=0, options=ALONG_X)
        base_x = env.unwrapped.physics.true_pose()[0, 3]
        hx, hy = env.unwrapped.physics.footprint_half_m() if mode != "compact" else (0, 0)
        if mode in ("corridor", "steering"):  # turned to face the left box: its half length
            hy = hx
        s = obs[STATE_SIZE:STATE_SIZE + SECTORS]
        # the box's near face lies between its inscribed and circumscribed circles
        ahead = 8.5 - base_x - hx
        assert ahead - 0.3 * math.sqrt(2) - 0.1 <= s[0] <= ahead - 0.3 * 0.7 + 0.1
        side = 2.0 - hy
        assert side - 0.3 * math.sqrt(2) - 0.1 <= s[4] <= side - 0.3 * 0.7 + 0.1
        clear = np.delete(s, [0, 1, 3, 4, 5, 15])  # neighbours may catch a box's corner
        assert np.all(clear == SECTOR_RANGE_M)
    finally:
        env.close()


def test_footprint_clearance_is_the_signed_gap_to_a_rectangle():
    from roversim.envs.physics import footprint_clearance

    T = np.eye(4)
    T[:2, 3] = (1.0, 2.0)
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
    T[:2, :2] = [[c, -s], [s, c]]  # heading +y: the 2 x 1 m rectangle's long axis along y
    rocks = np.array([[1.0, 4.0, 0.5]])          # 2 m ahead: gap 2 - 1 - 0.5
    assert footprint_clearance(T, 1.0, 0.5, rocks) == pytest.approx(0.5)
    rocks = np.array([[2.5, 4.0, 0.1]])          # off the corner (1.5, 3): hypot(1, 1) - 0.1
    assert footprint_clearance(T, 1.0, 0.5, rocks) == pytest.approx(math.sqrt(2) - 0.1)
    rocks = np.array([[1.2, 2.0, 0.2], [9.0, 9.0, 1.0]])  # centre inside: -(0.5 - 0.2) - 0.2
    assert footprint_clearance(T, 1.0, 0.5, rocks) == pytest.approx(-0.5)
    assert footprint_clearance(T, 1.0, 0.5, np.zeros((0, 3))) == math.inf


def test_time_left_runs_from_one_down_by_the_step_over_the_limit():
    env = gym.make(V0, observation="state", **SMALL)
    try:
        obs, _ = env.reset(seed=1)
        assert obs[-1] == 1.0
        limit = env.unwrapped.task.episode.time_limit_s
        for k in range(1, 6):
            obs, *_ = env.step(np.array([0.5, 0.0], np.float32))
            assert obs[-1] == pytest.approx(1.0 - 0.2 * k / limit, abs=1e-6)
    finally:
        env.close()


def test_step_after_the_end_raises_and_reset_starts_again():
    env = gym.make(V0, goal_distance_m=3.0, observation="state", slip={"model": "none"},
                   terrain={"min_diameter_m": 1.95})
    try:
        env.reset(seed=0, options={"start_xy": (6.0, 8.0), "start_yaw": 0.0,
                                   "goal_xy": (8.5, 8.0)})
        for _ in range(60):
            obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
            if term or trunc:
                break
        assert term and info["end"] == "goal"
        with pytest.raises(RuntimeError, match="episode has ended"):
            env.step(np.array([1.0, 0.0], np.float32))
        env.reset(seed=1)
        env.step(np.array([1.0, 0.0], np.float32))
    finally:
        env.close()


def test_forced_starts_and_goals_on_rocks_are_refused(tmp_path):
    csv = rocks_csv(tmp_path, [dict(x=8.0, y=8.0, d=0.6, h=0.5, shape="prism4")])
    env = gym.make(V0, goal_distance_m=8.0, terrain={"rocks_csv": csv}, observation="state")
    try:
        with pytest.raises(ConfigError) as e:
            env.reset(seed=0, options={"start_xy": (8.5, 8.0)})
        assert str(e.value).startswith("options.start_xy: a rock stands at the start")
        with pytest.raises(ConfigError) as e:
            env.reset(seed=0, options={"start_xy": (3.0, 8.0), "goal_xy": (8.1, 8.2)})
        assert str(e.value).startswith("options.goal_xy: a rock covers the goal")
        env.reset(seed=0, options={"start_xy": (6.0, 3.0), "goal_xy": (12.0, 3.0)})
    finally:
        env.close()


def test_reward_weights_collision_and_near_miss(tmp_path):
    """Passing a tall box 0.15 m beside the footprint costs ``near_miss_per_step`` per step
    and no contact; driving into it costs ``collision`` once and ``collision_per_step`` per
    step; the return is progress less time and these, as defined."""
    w = dict(collision_per_step=1.0, collision=2.0, near_miss_per_step=0.05, clearance_m=0.3)
    csv = rocks_csv(tmp_path, [dict(x=9.0, y=8.0, d=0.6, h=0.6, shape="prism4")])
    env = gym.make(V0, goal_distance_m=8.0, terrain={"rocks_csv": csv}, pose="true",
                   slip={"model": "none"}, observation="state", reward=w)
    try:
        for y, hit in ((8.0, True), (None, False)):
            if y is None:  # the footprint's half width from the wheel layout
                lay = env.unwrapped.physics.rover.body.layout
                hy = float(np.max(np.abs(lay.wheel_xyz[:, 1]))) + 0.5 * lay.wheel_width
                y = 8.0 - 0.3 - hy - 0.15  # the box's footprint circle 0.15 m beside
            env.reset(seed=0, options={"start_xy": (5.0, y), "start_yaw": 0.0,
                                       "goal_xy": (14.0, y)})
            d0 = env.unwrapped.task.d_prev
            total, elapsed = 0.0, 0.0
            for _ in range(70):
                obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
                total += r
                elapsed += 0.2
                if term or trunc:
                    break
            assert (info["collisions"] > 0) == hit
            assert info["near_miss_steps"] > 0  # passing, or approaching before the strike
            expected = (d0 - info["distance_to_goal_m"] - 0.05 * elapsed
                        - 1.0 * info["contact_steps"] - 2.0 * info["collisions"]
                        - 0.05 * info["near_miss_steps"])
            assert total == pytest.approx(expected, abs=1e-9)
    finally:
        env.close()


@pytest.mark.parametrize("mode", MODES)
def test_same_seed_and_actions_give_identical_observations_in_every_mode(mode):
    actions = np.random.default_rng(3).uniform(-1, 1, (15, 2)).astype(np.float32)
    runs = []
    for _ in range(2):
        env = gym.make(V0, observation=mode, **SMALL)
        try:
            out = [env.reset(seed=11)[0]]
            out += [env.step(a)[0] for a in actions]
            runs.append(out)
        finally:
            env.close()
    assert all(data_equivalence(a, b) for a, b in zip(*runs))


def test_curriculum_ids_carry_their_rungs_and_accept_overrides():
    for rung, env_id in RUNG_IDS.items():
        env = gym.make(env_id, observation="state")
        try:
            cfg = env.unwrapped.cfg
            want = rung_kwargs(rung)
            assert tuple(cfg.goal_distance_m) == tuple(want.get("goal_distance_m", (20.0, 50.0)))
            assert cfg.terrain.density_scale == want.get("terrain", {}).get("density_scale", 1.0)
        finally:
            env.close()
    assert rung_kwargs("dense", terrain={"shapes": ["prism3"]})["terrain"] == \
        {"density_scale": 3.0, "shapes": ["prism3"]}
    assert RUNGS["dense"]["reward"]["collision_per_step"] > 0.1
    # through gymnasium.make too: one nested key changes that key of the rung (it used to
    # replace the rung's whole section: the dense rung lost its contact costs)
    env = gym.make(RUNG_IDS["dense"], observation="state", terrain={"shapes": ["prism3"]},
                   reward={"goal": 20.0})
    try:
        cfg = env.unwrapped.cfg
        assert cfg.terrain.density_scale == 3.0 and cfg.terrain.shapes == ["prism3"]
        assert cfg.reward.goal == 20.0
        assert cfg.reward.collision_per_step == RUNGS["dense"]["reward"]["collision_per_step"]
    finally:
        env.close()


def test_density_scale_multiplies_the_laws_count():
    """Expected rocks = area x scale x (N(0.1) - N(2)) for Surveyor VII's law; the Poisson
    counts of a 40 m square at scales 1 and 3 are within 4 sigma of it."""
    from roversim.config import TerrainConfig
    from roversim.terrain.field import generate_field

    for scale in (1.0, 3.0):
        cfg = TerrainConfig(area_m=(40.0, 40.0), density_scale=scale)
        f = generate_field(cfg, 5)
        law = f.law
        mu = 1600.0 * scale * float(law.cumulative(0.1) - law.cumulative(2.0))
        assert abs(len(f) - mu) < 4.0 * math.sqrt(mu)


def test_contact_budget_ends_the_episode_when_used_up(tmp_path):
    """Pushing into a 1 m box: with a 1 s budget the episode ends ``contact_budget`` on the
    step where the contact time first exceeds 1 s (6 contact steps of 0.2 s), with the
    budget's cost; without a budget it goes on (until the stuck rule ends it)."""
    csv = rocks_csv(tmp_path, [dict(x=8.8, y=8.0, d=1.2, h=1.0, shape="prism4")])
    kw = dict(goal_distance_m=8.0, terrain={"rocks_csv": csv}, pose="true",
              slip={"model": "none"}, observation="state")
    for budget in (1.0, None):
        env = gym.make(V0, contact_budget_s=budget, **kw)
        try:
            env.reset(seed=0, options=ALONG_X)
            for _ in range(80):
                obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
                if term or trunc:
                    break
            if budget is None:
                assert info["end"] != "contact_budget" and info["contact_steps"] > 6
            else:
                assert term and info["end"] == "contact_budget" and info["contact_steps"] == 6
        finally:
            env.close()
