"""One environment of a curriculum rung on one core: what the baselines train and play on."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from roversim.envs.curriculum import RUNG_IDS


def make_env(rung: str, observation: str, seed: int | None = None, **overrides: Any) -> gym.Env:
    """The rung's environment in ``observation`` mode with ``threads=1`` (reset with ``seed``
    when given)."""
    env = gym.make(RUNG_IDS[rung], observation=observation, threads=1, **overrides)
    if seed is not None:
        env.reset(seed=seed)
    return env
