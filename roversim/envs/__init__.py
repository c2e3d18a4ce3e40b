"""Gymnasium environments: rover navigation over a lunar rock field.

``import roversim`` registers the ids below (``register_envs`` is also the package's
``gymnasium.envs`` entry point). Registration is lazy: the entry points are strings, so nothing
heavier than Gymnasium's registry is imported until ``gymnasium.make``.

- ``roversim/LunarNav-v0``: :class:`roversim.envs.lunar_nav.LunarNavEnv`, dead reckoning.
- ``roversim/LunarNavMapped-v0``: :class:`roversim.envs.mapped.LunarNavMappedEnv`, the pose
  estimate corrected by registering local maps as the rover goes.
- ``roversim/LunarNav-Easy-v0``, ``-Medium-v0``, ``-Dense-v0``: rungs of the curriculum
  (:mod:`roversim.envs.curriculum`), ``LunarNav-v0`` with the rung's keywords.

Layout (dm_control's physics / task split): ``physics`` (field, world, rover, camera, local
elevation map, pose estimate) <- ``task`` (start, goal, observation, reward, episode end) <-
``lunar_nav`` (the ``gymnasium.Env``); ``agents`` holds a heuristic and a random agent and the
episode runner used by ``roversim nav``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from roversim.envs.curriculum import RUNG_IDS, RUNGS

ENV_IDS = {
    "roversim/LunarNav-v0": "roversim.envs.lunar_nav:LunarNavEnv",
    "roversim/LunarNavMapped-v0": "roversim.envs.mapped:LunarNavMappedEnv",
}


CURRICULUM_IDS = {env_id: rung for rung, env_id in RUNG_IDS.items() if RUNGS[rung]}


def register_envs() -> None:
    """Register every roversim environment id with Gymnasium (idempotent)."""

    for env_id, entry_point in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, nondeterministic=False)
    for env_id, rung in CURRICULUM_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point="roversim.envs.curriculum:make_rung_env",
                     nondeterministic=False, kwargs={"rung": rung})


__all__ = ["CURRICULUM_IDS", "ENV_IDS", "register_envs"]
