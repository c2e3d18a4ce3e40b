"""``roversim/LunarNav-v0`` speed: one environment in one process, default observation.

Metrics:
- ``steps_per_s``: environment steps per wall-clock second (``env.step`` only; the heuristic
  agent's own time is excluded), over 600 steps (120 s simulated) of a seeded episode: 12
  physics steps at 60 Hz per step, a 160 x 120 depth frame every second step, the 64 x 64
  elevation patch every step;
- ``steps_per_cpu_s``: the same per CPU second of this process (less sensitive to other load
  on the machine; the depth camera's Embree threads count too);
- ``realtime_factor``: simulated seconds per wall-clock second of stepping;
- ``reset_first_s``: the first reset (rock meshes, PyBullet world, Embree scene, rover,
  settling, 8-frame panorama);
- ``reset_s``: mean wall time of the following resets (the world is kept: the rover is reset
  in place, settles 1 s and pans its mast once around), over 10 resets;
- ``mapped_steps_per_s``: ``steps_per_s`` of ``roversim/LunarNavMapped-v0`` (when it exists).
"""

from __future__ import annotations

import time

import gymnasium as gym

import roversim  # noqa: F401  (registers the ids)
from roversim.envs.agents import HeuristicAgent

STEPS = 600


def _stepping(env_id: str, **kwargs) -> tuple[float, float, float]:
    env = gym.make(env_id, **kwargs)
    try:
        agent = HeuristicAgent(env)
        obs, _ = env.reset(seed=0)
        for _ in range(10):  # warm caches
            obs, *_ = env.step(agent.act(obs))
        wall = cpu = 0.0
        n = 0
        while n < STEPS:
            a = agent.act(obs)
            w0, c0 = time.perf_counter(), time.process_time()
            obs, _, term, trunc, _ = env.step(a)
            wall += time.perf_counter() - w0
            cpu += time.process_time() - c0
            n += 1
            if term or trunc:
                obs, _ = env.reset()
        sim = n * env.unwrapped.cfg.control_dt_s
        return n / wall, n / cpu, sim / wall
    finally:
        env.close()


def _resets() -> tuple[float, float]:
    env = gym.make("roversim/LunarNav-v0")
    try:
        t = time.perf_counter()
        env.reset(seed=1)
        first = time.perf_counter() - t
        t = time.perf_counter()
        for _ in range(10):
            env.reset()
        return first, (time.perf_counter() - t) / 10
    finally:
        env.close()


def run() -> dict[str, float]:
    sps, sps_cpu, rtf = _stepping("roversim/LunarNav-v0")
    out = {
        "steps_per_s": sps,
        "steps_per_cpu_s": sps_cpu,
        "realtime_factor": rtf,
    }
    out["reset_first_s"], out["reset_s"] = _resets()
    try:
        gym.spec("roversim/LunarNavMapped-v0")
        import importlib

        importlib.import_module("roversim.envs.mapped")
    except Exception:  # noqa: BLE001 (the mapped variant is optional here)
        return out
    out["mapped_steps_per_s"] = _stepping("roversim/LunarNavMapped-v0")[0]
    return out
