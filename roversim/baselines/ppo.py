"""PPO on a rung of the navigation curriculum: train, record the learning curve, evaluate.

The recipe (Stable-Baselines3's PPO, Schulman et al. 2017, with its default hyperparameters:
2,048 steps per update, minibatches of 64, 10 epochs, learning rate 3e-4, gamma 0.99, GAE
lambda 0.95, clip 0.2; a 64-64 tanh MLP, or Nature-CNN features for the ``image`` mode's
patch):

- one environment (``threads=1``) and PyTorch on one thread: a run uses one core, so two runs
  (two training seeds) share a 2-core machine;
- ``VecNormalize`` over the observation's vectors and the reward, never over the elevation
  patch: its unknown cells (mostly zeros) make running statistics useless and the usual
  recipe of normalising every key learned nothing;
- observation ``compact`` by default (:mod:`roversim.envs.observations`: goal, odometry,
  attitude, time left and the nearest rock in 16 sectors from the elevation map).

The learning curve comes from the training episodes themselves (the stochastic policy, every
episode counted, no extra simulation); the trained policy is then judged on seeded evaluation
episodes that no training episode used (seeds from ``EVAL_SEED0``), beside the heuristic and
random agents on the same seeds: stochastic by default (PPO's own Gaussian policy, its samples
drawn from a generator seeded by the episode's seed, so an evaluation repeats exactly), or
deterministic (the Gaussian's mean). Stochastic was chosen on the default task's three
policies and evaluation seeds 1,000,000-049, where the mean action stalled in front of rocks
(113 of 150 goals deterministic, 126 stochastic). A run can start from an earlier run's policy
and observation statistics (``init``): the curriculum's rungs one after the other; or from a
policy cloned from the heuristic agent's demonstrations (``demos``,
:mod:`roversim.baselines.imitation`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from roversim.baselines.envs import make_env
from roversim.envs.agents import EpisodeResult, HeuristicAgent, RandomAgent, run_episode
from roversim.errors import ConfigError
from roversim.rng import derive_seed

EVAL_SEED0 = 1_000_000
CURVE_WINDOW = 50


def require_sb3() -> None:
    """Stable-Baselines3 (and PyTorch) or one clear line."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        raise ConfigError("needs Stable-Baselines3 and PyTorch", key="roversim train",
                          allowed="pip install -e '.[rl]'") from None


def learner_versions() -> dict[str, str | None]:
    """The versions of the learning libraries (recorded with every training run)."""
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {}
    for name in ("stable_baselines3", "torch"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _norm_keys(space: gym.Space) -> list[str] | None:
    if isinstance(space, gym.spaces.Dict):
        return [k for k in space.spaces if k != "elevation"]
    return None


@dataclass
class TrainingRun:
    """What a training run produced."""

    model: Any
    vecnorm: Any
    episodes: list[dict] = field(default_factory=list)
    wall_s: float = 0.0
    steps: int = 0
    clone: dict | None = None


def check_init(init: Path, observation: str) -> None:
    """An earlier run to start from: its policy, its statistics, the same observation mode."""
    import json

    missing = [n for n in ("model.zip", "vecnormalize.pkl", "train.json")
               if not (init / n).is_file()]
    if missing:
        raise ConfigError(f"not a `roversim train` folder (no {', '.join(missing)})",
                          key="--init", value=str(init))
    try:
        earlier = json.loads((init / "train.json").read_text())["observation"]
    except (ValueError, KeyError, TypeError):
        raise ConfigError("unreadable train.json", key="--init", value=str(init)) from None
    if earlier != observation:
        raise ConfigError(f"that run's observation is {earlier!r}, not {observation!r}",
                          key="--init", value=str(init), allowed=f"a run with {observation!r}")


def train(rung: str, observation: str, steps: int, seed: int,
          progress: Callable[[int, list[dict]], None] | None = None,
          init: Path | None = None, demos: Any = None, **overrides: Any) -> TrainingRun:
    """Train PPO for ``steps`` environment steps; training episodes are reset with seeds
    derived from ``seed`` (Gymnasium's generator after ``reset(seed=seed)``). With ``init`` (a
    folder of :func:`save`) the policy, its optimiser state and the observation statistics
    continue from that run, on this rung; with ``demos``
    (:class:`roversim.baselines.imitation.Demonstrations`) a new policy is first cloned from
    them (:func:`roversim.baselines.imitation.clone`)."""
    require_sb3()
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)
    clone_record = None
    env = Monitor(make_env(rung, observation, **overrides),
                  info_keywords=("is_success", "contact_steps", "collisions", "end"))
    venv = DummyVecEnv([lambda: env])
    venv.seed(seed)
    if init is None:
        vecnorm = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=0.99,
                               norm_obs_keys=_norm_keys(env.observation_space))
        policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) \
            else "MlpPolicy"
        model = PPO(policy, vecnorm, seed=seed, verbose=0, device="cpu")
        if demos is not None:
            from roversim.baselines.imitation import clone

            clone_record = clone(model, vecnorm, demos, observation, seed)
    else:
        check_init(init, observation)
        vecnorm = VecNormalize.load(str(init / "vecnormalize.pkl"), venv)
        vecnorm.training = True
        model = PPO.load(init / "model.zip", env=vecnorm, device="cpu")
        model.set_random_seed(seed)
    run = TrainingRun(model, vecnorm, clone=clone_record)

    class _Episodes(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                ep = info.get("episode")
                if ep is not None:
                    run.episodes.append({
                        "steps": int(self.num_timesteps), "return": float(ep["r"]),
                        "length": int(ep["l"]), "success": bool(info["is_success"]),
                        "contact_steps": int(info["contact_steps"]),
                        "collisions": int(info["collisions"]), "end": str(info["end"])})
            if progress is not None and self.num_timesteps % 10_000 == 0:
                progress(int(self.num_timesteps), run.episodes)
            return True

    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=int(steps), callback=_Episodes())
    finally:
        run.wall_s = time.perf_counter() - t0
        run.steps = int(model.num_timesteps)
        venv.close()
    return run


def learning_curve(episodes: list[dict], window: int = CURVE_WINDOW) -> list[dict]:
    """Success rate and mean return of the last ``window`` training episodes, at each episode's
    end (environment steps)."""
    out = []
    for i in range(len(episodes)):
        w = episodes[max(0, i + 1 - window): i + 1]
        out.append({"steps": episodes[i]["steps"], "episodes": i + 1,
                    "success_rate": sum(e["success"] for e in w) / len(w),
                    "return_mean": sum(e["return"] for e in w) / len(w)})
    return out


EVAL_POLICIES = ("stochastic", "deterministic")


class PolicyAgent:
    """A trained policy as an agent of :func:`roversim.envs.agents.run_episode`, on the training
    run's observation statistics: ``stochastic`` samples PPO's Gaussian (mean and standard
    deviation from the policy network) with a generator seeded by the episode's seed, clipped to
    the action box as Stable-Baselines3 does; ``deterministic`` takes its mean."""

    name = "ppo"

    def __init__(self, model: Any, vecnorm: Any, policy: str = "stochastic") -> None:
        if policy not in EVAL_POLICIES:
            raise ConfigError("unknown evaluation policy", key="policy", value=policy,
                              allowed=", ".join(EVAL_POLICIES))
        self.model, self.vecnorm, self.policy = model, vecnorm, policy
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(derive_seed(0 if seed is None else seed, "ppo_actions"))

    def act(self, obs: Any) -> np.ndarray:
        o = self.vecnorm.normalize_obs(obs)
        if self.policy == "deterministic":
            a, _ = self.model.predict(o, deterministic=True)
            return np.asarray(a, np.float32).reshape(self.model.action_space.shape)
        import torch

        pol = self.model.policy
        t, _ = pol.obs_to_tensor(o)
        with torch.no_grad():
            d = pol.get_distribution(t).distribution
        mu, sd = d.mean.numpy()[0], d.stddev.numpy()[0]
        a = mu + sd * self.rng.standard_normal(mu.shape)
        space = self.model.action_space
        return np.clip(a, space.low, space.high).astype(np.float32)


def evaluate(agent_name: str, rung: str, observation: str, seeds: list[int], model: Any = None,
             vecnorm: Any = None, policy: str = "stochastic",
             **overrides: Any) -> list[EpisodeResult]:
    """Seeded episodes of the rung for ``ppo`` (the trained policy, ``policy`` as in
    :class:`PolicyAgent`), ``heuristic`` (on the ``image`` observation of the same episodes) or
    ``random``."""
    obs_mode = "image" if agent_name == "heuristic" else observation
    env = make_env(rung, obs_mode, **overrides)
    try:
        if agent_name == "ppo":
            agent = PolicyAgent(model, vecnorm, policy)
        elif agent_name == "heuristic":
            agent = HeuristicAgent(env)
        else:
            agent = RandomAgent(env, seed=0)
        return [run_episode(env, agent, s) for s in seeds]
    finally:
        env.close()


def eval_seeds(n: int, first: int | None = None) -> list[int]:
    """Evaluation episode seeds: ``first`` (default ``EVAL_SEED0``) + i."""
    s0 = EVAL_SEED0 if first is None else int(first)
    return [s0 + i for i in range(n)]


def success_summary(results: list[EpisodeResult]) -> dict:
    """Success rate with its Wilson interval, contacts and returns over episodes."""
    from roversim.stats import wilson_interval

    n = len(results)
    k = sum(r.success for r in results)
    lo, hi = wilson_interval(k, n)
    mean = lambda xs: float(np.mean(xs)) if xs else math.nan  # noqa: E731
    return {"episodes": n, "successes": k, "success_rate": k / n if n else math.nan,
            "success_ci95": [lo, hi],
            "contact_steps_mean": mean([r.contact_steps for r in results]),
            "collisions_mean": mean([r.collisions for r in results]),
            "episodes_with_contact": sum(r.contact_steps > 0 for r in results),
            "return_mean": mean([r.reward for r in results]),
            "ends": {e: sum(r.end == e for r in results) for e in sorted({r.end for r in results})}}


def load(folder: Path, rung: str, observation: str) -> tuple[Any, Any]:
    """A saved policy and its observation statistics (frozen), as :func:`save` wrote them."""
    require_sb3()
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = DummyVecEnv([lambda: make_env(rung, observation)])
    vecnorm = VecNormalize.load(str(folder / "vecnormalize.pkl"), venv)
    vecnorm.training = False
    return PPO.load(folder / "model.zip", device="cpu"), vecnorm


def save(run: TrainingRun, folder: Path) -> None:
    """The policy (``model.zip``) and its observation statistics (``vecnormalize.pkl``)."""
    run.model.save(folder / "model.zip")
    run.vecnorm.save(str(folder / "vecnormalize.pkl"))
