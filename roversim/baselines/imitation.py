"""Demonstrations of the heuristic agent, and PPO's policy cloned from them before it learns.

Reinforcement learning from scratch has to find by trial what the heuristic agent
(:class:`roversim.envs.agents.HeuristicAgent`) already does with the map: steer into the free
corridor nearest the goal. Starting the policy from demonstrations (behaviour cloning,
Pomerleau 1989; the pretraining of Silver et al. 2016) and then letting PPO improve on it
gives every observation mode the same start, from which the one with the map can follow the
teacher and the blind one cannot.

- :func:`collect` plays the heuristic (on the ``image`` observation) on a rung's episodes,
  drawn like training episodes (``reset(seed=seed)``, then ``reset()``), and records at every
  step the observation of each vector mode (one set of readings, :meth:`NavTask.observations`),
  the action, the reward and how the episode ended.
- :func:`clone` sets the run's ``VecNormalize`` statistics from the demonstrations (the
  observation's mean and variance; the discounted return's variance as ``VecNormalize``
  accumulates it) and fits the PPO policy by maximum likelihood of the teacher's actions under
  its Gaussian: the mean network by least squares (Adam on minibatches, ``CLONE_UPDATES``
  steps), then the state-independent standard deviation in closed form, the root mean square
  of the residuals per action; the value network at the same time by least squares on the
  normalised discounted returns (gamma 0.99, no bootstrap at a time limit). A tenth of the
  episodes is held out and its fit reported.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from roversim.envs.observations import MODES
from roversim.errors import ConfigError
from roversim.rng import generator

VECTOR_MODES = tuple(m for m in MODES if m not in ("image", "metric"))
GAMMA = 0.99
CLONE_UPDATES = 5000
CLONE_BATCH = 256
CLONE_LR = 1e-3
HELD_OUT_FRACTION = 0.1


@dataclass
class Demonstrations:
    """Steps of heuristic episodes: ``obs[mode]`` (steps, size), ``actions`` (steps, 2),
    ``rewards``, ``episode`` (index per step), ``last`` (the episode's last step) and per
    episode ``success`` and ``end``."""

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    episode: np.ndarray
    last: np.ndarray
    success: np.ndarray
    end: list[str]
    rung: str
    seed: int

    @property
    def episodes(self) -> int:
        return len(self.success)


def collect(rung: str, episodes: int, seed: int,
            progress: Callable[[int, int, int], None] | None = None) -> Demonstrations:
    """Play the heuristic agent on ``episodes`` episodes of ``rung`` (see module docstring)."""
    from roversim.baselines.envs import make_env
    from roversim.envs.agents import HeuristicAgent

    env = make_env(rung, "image")
    agent = HeuristicAgent(env)
    task, physics = env.unwrapped.task, env.unwrapped.physics
    obs_rows: dict[str, list[np.ndarray]] = {m: [] for m in VECTOR_MODES}
    actions, rewards, index, last, success, ends = [], [], [], [], [], []
    try:
        for i in range(episodes):
            obs, info = env.reset(seed=seed if i == 0 else None)
            agent.reset()
            while True:
                for m, o in task.observations(physics, VECTOR_MODES).items():
                    obs_rows[m].append(o)
                a = np.clip(agent.act(obs), -1.0, 1.0).astype(np.float32)
                obs, r, terminated, truncated, info = env.step(a)
                actions.append(a)
                rewards.append(r)
                index.append(i)
                done = terminated or truncated
                last.append(done)
                if done:
                    break
            success.append(bool(info["is_success"]))
            ends.append(str(info["end"]))
            if progress is not None:
                progress(i + 1, len(actions), sum(success))
    finally:
        env.close()
    return Demonstrations({m: np.asarray(v, np.float32) for m, v in obs_rows.items()},
                          np.asarray(actions, np.float32), np.asarray(rewards, np.float64),
                          np.asarray(index, np.int64), np.asarray(last, bool),
                          np.asarray(success, bool), ends, rung, int(seed))


def save(d: Demonstrations, path: Path) -> None:
    """``demos.npz``: the arrays, with the rung, seed and ends as a JSON string."""
    meta = json.dumps({"rung": d.rung, "seed": d.seed, "end": d.end})
    with open(path, "wb") as f:
        np.savez_compressed(f, actions=d.actions, rewards=d.rewards, episode=d.episode,
                            last=d.last, success=d.success, meta=np.array(meta),
                            **{f"obs_{m}": v for m, v in d.obs.items()})


def load(path: Path) -> Demonstrations:
    """Demonstrations written by :func:`save`, or one clear line."""
    try:
        with np.load(path) as z:
            meta = json.loads(str(z["meta"]))
            return Demonstrations({m: z[f"obs_{m}"] for m in VECTOR_MODES}, z["actions"],
                                  z["rewards"], z["episode"], z["last"], z["success"],
                                  list(meta["end"]), str(meta["rung"]), int(meta["seed"]))
    except FileNotFoundError:
        raise ConfigError("no such file", key="--demos", value=str(path)) from None
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError("not a demonstrations file of `roversim train-demos`", key="--demos",
                          value=str(path)) from None


def discounted_returns(rewards: np.ndarray, last: np.ndarray, gamma: float = GAMMA
                       ) -> np.ndarray:
    """Sum of ``gamma^k r_{t+k}`` to each step's episode end."""
    out = np.empty(len(rewards))
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        if last[t]:
            g = 0.0
        g = rewards[t] + gamma * g
        out[t] = g
    return out


def running_returns(rewards: np.ndarray, last: np.ndarray, gamma: float = GAMMA) -> np.ndarray:
    """The discounted return accumulated forward, reset after each episode: what
    ``VecNormalize`` feeds its return statistics."""
    out = np.empty(len(rewards))
    g = 0.0
    for t in range(len(rewards)):
        g = g * gamma + rewards[t]
        out[t] = g
        if last[t]:
            g = 0.0
    return out


def clone(model: Any, vecnorm: Any, demos: Demonstrations, mode: str, seed: int,
          updates: int = CLONE_UPDATES) -> dict:
    """Fit ``model``'s policy and value to ``demos`` in observation ``mode`` and set
    ``vecnorm``'s statistics (see module docstring); returns the fit's record."""
    import torch

    if mode not in VECTOR_MODES:
        raise ConfigError("cloning takes a vector observation", key="--observation",
                          value=mode, allowed=", ".join(VECTOR_MODES))
    t0 = time.perf_counter()
    x = demos.obs[mode].astype(np.float64)
    vecnorm.obs_rms.mean = x.mean(axis=0)
    vecnorm.obs_rms.var = x.var(axis=0)
    vecnorm.obs_rms.count = float(len(x))
    ret = running_returns(demos.rewards, demos.last)
    vecnorm.ret_rms.mean = float(ret.mean())
    vecnorm.ret_rms.var = float(ret.var())
    vecnorm.ret_rms.count = float(len(ret))
    scale = math.sqrt(vecnorm.ret_rms.var + vecnorm.epsilon)
    norm_r = np.clip(demos.rewards / scale, -vecnorm.clip_reward, vecnorm.clip_reward)
    target = discounted_returns(norm_r, demos.last)
    obs = vecnorm.normalize_obs(demos.obs[mode]).astype(np.float32)

    rng = generator(seed, "clone")
    held = rng.random(demos.episodes) < HELD_OUT_FRACTION
    val = held[demos.episode]
    tr_idx, val_idx = np.flatnonzero(~val), np.flatnonzero(val)
    policy = model.policy
    dev = policy.device
    O = torch.as_tensor(obs, device=dev)
    A = torch.as_tensor(demos.actions, device=dev)
    V = torch.as_tensor(target.astype(np.float32), device=dev)
    opt = torch.optim.Adam(policy.parameters(), lr=CLONE_LR)
    torch.manual_seed(int(rng.integers(0, 2**31)))

    def residuals(idx: np.ndarray) -> tuple[Any, Any]:
        i = torch.as_tensor(idx, device=dev)
        mean = policy.get_distribution(O[i]).distribution.mean
        return mean - A[i], policy.predict_values(O[i]).flatten() - V[i]

    policy.set_training_mode(True)
    batches = max(1, len(tr_idx) // CLONE_BATCH)
    done = 0
    while done < int(updates):
        for b in np.array_split(rng.permutation(tr_idx), batches)[: int(updates) - done]:
            da, dv = residuals(b)
            opt.zero_grad()
            (torch.mean(da ** 2) + 0.5 * torch.mean(dv ** 2)).backward()
            opt.step()
            done += 1
    policy.set_training_mode(False)
    with torch.no_grad():
        da, _ = residuals(tr_idx)
        policy.log_std.copy_(torch.log(torch.sqrt(torch.mean(da ** 2, dim=0)).clamp_min(1e-3)))
        fit = {}
        for name, idx in (("train", tr_idx), ("held_out", val_idx)):
            if idx.size == 0:
                continue
            da, dv = residuals(idx)
            _, log_prob, _ = policy.evaluate_actions(O[torch.as_tensor(idx)],
                                                     A[torch.as_tensor(idx)])
            fit[name] = {"steps": int(idx.size), "nll": float(-log_prob.mean()),
                         "value_mse": float(torch.mean(dv ** 2)),
                         "action_rmse": [float(v) for v in torch.sqrt(torch.mean(da ** 2, 0))]}
        std = [float(v) for v in torch.exp(policy.log_std)]
    return {"demos_rung": demos.rung, "demos_seed": demos.seed, "episodes": demos.episodes,
            "steps": int(len(demos.actions)), "teacher_successes": int(demos.success.sum()),
            "updates": int(updates), "batch": CLONE_BATCH, "lr": CLONE_LR,
            "held_out_episodes": int(held.sum()), "fit": fit, "policy_std": std,
            "wall_s": round(time.perf_counter() - t0, 1)}
