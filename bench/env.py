"""``roversim/LunarNav-v0`` speed: one environment in one process, default observation.

Metrics:
- ``steps_per_s``: environment steps per wall-clock second (``env.step`` only; the heuristic
  agent's own time is excluded), over 600 steps (120 s simulated) of a seeded episode: 12
  physics steps at 60 Hz per step, a 160 x 120 depth frame every second step, the 64 x 64
  elevation patch every step;
- ``steps_per_cpu_s``: the same per CPU second of this process (less sensitive to other load
  on the machine; the depth camera's Embree threads count too);
- ``realtime_factor``: simulated seconds per wall-clock second of stepping;
- ``floor_fraction``: the share of the stepping's wall time spent in PyBullet's step
  (``World.step``: ``p.stepSimulation`` in a loop) and in Embree's own ray calls (the scene's
  ``cast_rays`` and ``test_occlusions``, without the caster's array handling around them),
  each call timed, in a second pass over the same steps; ``1 - floor_fraction`` is the Python
  around physics and rays (target: under a third);
- ``reset_first_s``: the first reset (rock meshes, PyBullet world, Embree scene, rover,
  settling, 8-frame panorama);
- ``reset_s``: mean wall time of the following resets (the world is kept: the rover is reset
  in place, settles 1 s and pans its mast once around), over 10 resets;
- ``mapped_steps_per_s``: ``steps_per_s`` of ``roversim/LunarNavMapped-v0`` (when it exists);
- ``vector_steps_per_s``: environment steps per second of Gymnasium's ``AsyncVectorEnv`` of 2
  environments made with ``threads=1`` (one core each, spawn-started workers), seeded random actions, over
  ``VECTOR_STEPS`` vector steps;
- ``single_thread_steps_per_s``: one such environment alone in this process, the same
  actions (what the vector's workers each run);
- ``vector_scaling_2`` = ``vector_steps_per_s / single_thread_steps_per_s`` (target: at least
  1.8 on 2 cores);
- ``vector_vs_default_env``: ``vector_steps_per_s`` over one default environment (all cores
  to itself) on the same actions;
- where the vector's time goes (each worker's ``env.step`` timed inside the worker, on the
  monotonic clock every process shares): ``vector_worker_step_ms``, a worker's step, mean over
  the workers; ``vector_slowest_step_ms``, the slower worker's step, which each lock-step vector
  step waits for; ``vector_sync_ms``, the rest of a vector step (the actions to the workers, the
  answers back, Gymnasium's stacking); ``vector_contention``, ``vector_worker_step_ms`` over the
  same step alone (``1000 / single_thread_steps_per_s``);
- ``vector_lockstep_ceiling``: the scaling the lock-step would allow if each worker stepped as
  fast as alone: ``n * single / (single + (slowest - mean) + sync)``; what is lost below it is
  the workers' contention, what is lost above it the waiting for the slower worker and the
  round trip.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from unittest import mock

import gymnasium as gym
import numpy as np

import roversim  # noqa: F401  (registers the ids)
from roversim.envs.agents import HeuristicAgent
from roversim.sensors.embree import EmbreeCaster
from roversim.world import World

STEPS = 600
VECTOR_STEPS = 300
ENV_ID = "roversim/LunarNav-v0"


def _timed(spent: list[float], fn: Callable) -> Callable:
    """``fn`` adding its wall time to ``spent[0]``."""
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t0
    return wrapper


class _TimedScene:
    """An Embree scene whose ray calls add their wall time to ``spent[0]``."""

    def __init__(self, scene: object, spent: list[float]) -> None:
        self._scene, self._spent = scene, spent

    def __getattr__(self, name: str) -> object:
        attr = getattr(self._scene, name)
        return _timed(self._spent, attr) if name in ("cast_rays", "test_occlusions") else attr


def _with_timed_scene(spent: list[float], method: Callable) -> Callable:
    """``EmbreeCaster.method`` running on a :class:`_TimedScene` of its scene."""
    def wrapper(self, *args, **kwargs):
        scene = self.scene
        self.scene = _TimedScene(scene, spent)
        try:
            return method(self, *args, **kwargs)
        finally:
            self.scene = scene
    return wrapper


def _floor_fraction(env_id: str) -> float:
    """Share of ``_stepping``'s wall time in PyBullet's step and Embree's ray calls."""
    spent = [0.0]
    with mock.patch.object(World, "step", _timed(spent, World.step)), \
            mock.patch.object(EmbreeCaster, "_first_hits",     # every cast goes through these
                              _with_timed_scene(spent, EmbreeCaster._first_hits)), \
            mock.patch.object(EmbreeCaster, "_occluded",
                              _with_timed_scene(spent, EmbreeCaster._occluded)):
        sps, _, _ = _stepping(env_id, spent=spent)
    return spent[0] * sps / STEPS


def _stepping(env_id: str, spent: list[float] | None = None, **kwargs
              ) -> tuple[float, float, float]:
    """(steps/s, steps per CPU s, real-time factor) over ``STEPS`` steps; ``spent``: a timer
    the calls outside the stepping (warm-up, resets) are taken back from."""
    env = gym.make(env_id, **kwargs)
    try:
        agent = HeuristicAgent(env)
        obs, _ = env.reset(seed=0)
        for _ in range(10):  # warm caches
            obs, *_ = env.step(agent.act(obs))
        wall = cpu = 0.0
        n = 0
        if spent is not None:
            spent[0] = 0.0
        while n < STEPS:
            a = agent.act(obs)
            w0, c0 = time.perf_counter(), time.process_time()
            obs, _, term, trunc, _ = env.step(a)
            wall += time.perf_counter() - w0
            cpu += time.process_time() - c0
            n += 1
            if term or trunc:
                before = spent[0] if spent is not None else 0.0
                obs, _ = env.reset()
                if spent is not None:
                    spent[0] = before
        sim = n * env.unwrapped.cfg.control_dt_s
        return n / wall, n / cpu, sim / wall
    finally:
        env.close()


def _resets() -> tuple[float, float]:
    env = gym.make(ENV_ID)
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


def _actions(space: gym.spaces.Box, n: int, envs: int) -> np.ndarray:
    """Seeded uniform actions, (n, envs, dim): the same stream for every measurement."""
    rng = np.random.default_rng(20)
    return rng.uniform(space.low, space.high, (n, envs, *space.shape)).astype(space.dtype)


def _single(actions: np.ndarray, threads: int) -> float:
    """Steps per second of one environment in this process on ``actions[:, 0]``."""
    env = gym.make(ENV_ID, threads=threads)
    try:
        env.reset(seed=0)
        for a in actions[:10, 0]:  # warm caches
            env.step(a)
        wall = 0.0
        for a in actions[:, 0]:
            t0 = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            wall += time.perf_counter() - t0
            if term or trunc:
                env.reset()
        return len(actions) / wall
    finally:
        env.close()


class _StepClock(gym.Wrapper):
    """An environment that keeps the wall time of each of its ``step`` and ``reset`` calls
    (an autoreset step of the vector is a ``reset``), one per vector step."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.call_seconds: list[float] = []

    def step(self, action):
        t0 = time.perf_counter()
        try:
            return self.env.step(action)
        finally:
            self.call_seconds.append(time.perf_counter() - t0)

    def reset(self, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.env.reset(**kwargs)
        finally:
            self.call_seconds.append(time.perf_counter() - t0)


def _clocked_env(**kwargs) -> gym.Env:
    """A vector worker's environment (the spawned process imports this module, so roversim)."""
    return _StepClock(gym.make(ENV_ID, **kwargs))


def _vector(actions: np.ndarray) -> tuple[float, dict[str, float]]:
    """Environment steps per second of an ``AsyncVectorEnv`` of ``actions.shape[1]``
    single-thread environments (start-up and the first resets excluded), and where a vector
    step's time goes (milliseconds): the workers' own steps (mean and slowest) and the rest."""
    n = actions.shape[1]
    make = functools.partial(_clocked_env, threads=1)
    envs = gym.vector.AsyncVectorEnv([make] * n, context="spawn")  # fresh processes
    try:
        envs.reset(seed=0)
        for a in actions[:10]:
            envs.step(a)
        walls = []
        t0 = time.perf_counter()
        for a in actions:
            t = time.perf_counter()
            envs.step(a)
            walls.append(time.perf_counter() - t)
        sps = n * len(actions) / (time.perf_counter() - t0)
        own = np.array([c[-len(actions):] for c in envs.get_attr("call_seconds")]) * 1e3
    finally:
        envs.close()
    vector_ms = 1e3 * float(np.mean(walls))
    slowest = float(own.max(axis=0).mean())
    return sps, {"vector_worker_step_ms": float(own.mean()), "vector_slowest_step_ms": slowest,
                 "vector_sync_ms": vector_ms - slowest}


def run() -> dict[str, float]:
    sps, sps_cpu, rtf = _stepping("roversim/LunarNav-v0")
    out = {
        "steps_per_s": sps,
        "steps_per_cpu_s": sps_cpu,
        "realtime_factor": rtf,
        "floor_fraction": _floor_fraction("roversim/LunarNav-v0"),
    }
    out["reset_first_s"], out["reset_s"] = _resets()
    space = gym.make(ENV_ID).action_space
    acts = _actions(space, VECTOR_STEPS, 2)
    out["vector_steps_per_s"], parts = _vector(acts)
    out["single_thread_steps_per_s"] = _single(acts, threads=1)
    out["vector_scaling_2"] = out["vector_steps_per_s"] / out["single_thread_steps_per_s"]
    single_ms = 1e3 / out["single_thread_steps_per_s"]
    out.update(parts)
    out["vector_contention"] = parts["vector_worker_step_ms"] / single_ms
    wait = parts["vector_slowest_step_ms"] - parts["vector_worker_step_ms"]
    out["vector_lockstep_ceiling"] = acts.shape[1] * single_ms / (single_ms + wait
                                                                   + parts["vector_sync_ms"])
    out["vector_vs_default_env"] = out["vector_steps_per_s"] / _single(acts, threads=0)
    try:
        gym.spec("roversim/LunarNavMapped-v0")
        import importlib

        importlib.import_module("roversim.envs.mapped")
    except Exception:  # noqa: BLE001 (the mapped variant is optional here)
        return out
    out["mapped_steps_per_s"] = _stepping("roversim/LunarNavMapped-v0")[0]
    return out
