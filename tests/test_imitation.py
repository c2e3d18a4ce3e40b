"""Demonstrations and cloning (:mod:`roversim.baselines.imitation`): the returns against their
closed forms, the recorded observations against an environment in each mode replaying the
teacher's actions, the flags, and (heavy, rl extra) the fit against a known teacher."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from roversim.baselines.imitation import (
    VECTOR_MODES,
    Demonstrations,
    collect,
    discounted_returns,
    load,
    running_returns,
    save,
)
from roversim.baselines.ppo import make_env
from roversim.cli import main


def test_returns_match_their_sums():
    r = np.array([1.0, 1.0, 1.0, 2.0, 2.0])
    last = np.array([False, False, True, False, True])
    # backward: 1 + 0.5 + 0.25, 1 + 0.5, 1 | 2 + 1, 2
    assert np.allclose(discounted_returns(r, last, 0.5), [1.75, 1.5, 1.0, 3.0, 2.0])
    # forward, as VecNormalize accumulates them: 1, 0.5 + 1, 0.75 + 1 | 2, 1 + 2
    assert np.allclose(running_returns(r, last, 0.5), [1.0, 1.5, 1.75, 2.0, 3.0])


def test_demonstrations_are_what_each_mode_shows_replaying_the_teacher(tmp_path):
    """One easy-rung heuristic episode: replaying its actions in an environment of each vector
    mode, reset with the same seed, shows the recorded observation at every step; the file
    round-trips."""
    d = collect("easy", 1, seed=11)
    n = len(d.actions)
    assert n > 10 and d.last.sum() == 1 and d.last[-1] and d.episodes == 1
    assert np.all(np.abs(d.actions) <= 1.0)
    for mode in ("state", "corridor", "steering"):
        env = make_env("easy", mode)
        try:
            obs, _ = env.reset(seed=11)
            for t in range(n):
                assert np.array_equal(obs, d.obs[mode][t]), (mode, t)
                obs, r, term, trunc, info = env.step(d.actions[t])
                assert r == pytest.approx(d.rewards[t])
            assert term or trunc
            assert bool(info["is_success"]) == bool(d.success[0])
        finally:
            env.close()
    save(d, tmp_path / "demos.npz")
    e = load(tmp_path / "demos.npz")
    assert e.rung == "easy" and e.seed == 11 and e.end == d.end and set(e.obs) == set(VECTOR_MODES)
    assert all(np.array_equal(e.obs[m], d.obs[m]) for m in VECTOR_MODES)


@pytest.mark.parametrize("argv, needle", [
    (["--demos", "/nonexistent/demos.npz"], "--demos: no such file"),
    (["--demos", "x.npz", "--init", "/nonexistent/run"], "--demos: clones a new policy"),
    (["--demos", "x.npz", "--observation", "image"], "--observation: cloning takes a vector"),
])
def test_bad_demos_flags_are_one_line_errors(tmp_path, capsys, argv, needle):
    rc = main(["train", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_a_file_that_is_not_demonstrations_is_refused(tmp_path, capsys):
    bad = tmp_path / "demos.npz"
    bad.write_text("not an npz")
    rc = main(["train", "--observation", "state", "--demos", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "--demos: not a demonstrations file" in err and err.count("\n") == 1


@pytest.mark.parametrize("argv, needle", [
    (["--episodes", "0"], "--episodes: out of range"),
    (["--rung", "hard"], "--rung: unknown rung"),
])
def test_bad_train_demos_flags_are_one_line_errors(tmp_path, capsys, argv, needle):
    rc = main(["train-demos", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


class _Box(gym.Env):
    """A stand-in environment with the state mode's shapes, to build a PPO model on."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (10,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(10, np.float32), {}

    def step(self, action):
        return np.zeros(10, np.float32), 0.0, True, False, {}


@pytest.mark.heavy
def test_cloning_recovers_a_known_teacher_and_its_noise():
    """A teacher a = tanh(W x) + N(0, 0.2^2): the cloned mean is within a fraction of the noise
    on held-out episodes, the fitted standard deviation is the noise's (maximum likelihood),
    the observation statistics are the data's and the value fits the discounted returns."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from roversim.baselines.imitation import clone

    rng = np.random.default_rng(0)
    episodes, length = 60, 100
    x = rng.normal(2.0, 3.0, (episodes * length, 10)).astype(np.float32)
    x[:, 0] = np.tile(np.arange(length), episodes) / 10.0  # the step: the value's input
    W = rng.normal(0.0, 0.4, (2, 10)) / 3.0
    teacher = np.tanh((x[:, 1:] - 2.0) @ W[:, 1:].T)
    a = (teacher + rng.normal(0.0, 0.2, teacher.shape)).astype(np.float32)
    last = np.zeros(len(x), bool)
    last[length - 1::length] = True
    d = Demonstrations({"state": x}, a, np.ones(len(x)), np.repeat(np.arange(episodes), length),
                       last, np.ones(episodes, bool), ["goal"] * episodes, "easy", 0)
    vec = VecNormalize(DummyVecEnv([_Box]), gamma=0.99)
    model = PPO("MlpPolicy", vec, seed=0, device="cpu")
    rec = clone(model, vec, d, "state", seed=0)
    assert np.allclose(vec.obs_rms.mean, x.mean(axis=0)) and vec.obs_rms.count == len(x)
    held = rec["fit"]["held_out"]
    assert rec["held_out_episodes"] > 0 and held["steps"] == 100 * rec["held_out_episodes"]
    assert all(0.18 < s < 0.24 for s in held["action_rmse"])  # the noise, plus a small misfit
    assert all(0.18 < s < 0.24 for s in rec["policy_std"])
    # value: normalised returns of 1 per step over 100 steps; fitted to a twentieth of their variance
    target = discounted_returns(np.ones(length), last[:length]) / np.sqrt(vec.ret_rms.var + 1e-8)
    assert held["value_mse"] < 0.05 * target.var()


@pytest.mark.heavy
def test_train_from_demonstrations_records_the_clone(tmp_path):
    pytest.importorskip("stable_baselines3")
    demos = tmp_path / "demos"
    assert main(["-q", "train-demos", "--rung", "easy", "--episodes", "2", "--seed", "3",
                 "--out", str(demos)]) == 0
    info = json.loads((demos / "demos.json").read_text())
    assert info["episodes"] == 2 and info["steps"] > 0 and set(info["modes"]) == set(VECTOR_MODES)
    out = tmp_path / "run"
    assert main(["-q", "train", "--rung", "easy", "--observation", "corridor", "--steps", "256",
                 "--demos", str(demos / "demos.npz"), "--eval-episodes", "0",
                 "--out", str(out)]) == 0
    s = json.loads((out / "train.json").read_text())
    assert s["demos"]["episodes"] == 2 and s["demos"]["steps"] == info["steps"]
    assert s["demos"]["teacher_successes"] == info["successes"]
