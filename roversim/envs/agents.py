"""Reference agents for the navigation environments, and an episode runner.

- :class:`HeuristicAgent`: go to the goal, steer around rocks seen in the elevation patch. For
  each candidate heading from -90 to +90 degrees (rover frame) it looks down a straight
  corridor as wide as the rover plus a margin and ``lookahead_m`` long (shorter when the goal is
  nearer); a known cell higher than ``obstacle_m`` above the wheel plane blocks the corridor
  from its distance on. It takes the heading closest to the goal's bearing whose corridor is
  clear (or, if none is, the one that stays clear longest), turns toward it at a yaw rate
  proportional to the error and slows down in sharp turns and near rocks. A goal more than 100 degrees
  off the bow is turned to on the spot, always the same way, until it is within 45 degrees
  (the hysteresis keeps rocks on one side from making it dither). ``obstacle_m`` defaults to the
  task's ``HIT_ROCK_HEIGHT_M`` (0.15 m, half the chassis clearance): rocks lower than that are driven over.
- :class:`RandomAgent`: uniform actions from its own seeded Generator.

:func:`run_episode` plays one seeded episode and returns an :class:`EpisodeResult`.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from roversim.envs.config import HIT_ROCK_HEIGHT_M, PATCH_BEHIND_M, PATCH_RESOLUTION_M
from roversim.envs.observations import patch_from_observation
from roversim.errors import ConfigError
from roversim.rover.rover import MAX_YAW_RATE_DEG_S


class HeuristicAgent:
    """Goal seeking with corridor obstacle checks on the elevation patch (see module docstring)."""

    name = "heuristic"

    def __init__(self, env, *, obstacle_m: float | None = None,  # noqa: ANN001
                 lookahead_m: float = 3.0, margin_m: float = 0.2, half_width_m: float = 0.6,
                 yaw_gain: float = 2.0, headings_deg: np.ndarray | None = None) -> None:
        cfg = env.unwrapped.cfg
        if cfg.observation not in ("image", "metric"):
            raise ConfigError("the heuristic agent reads the elevation patch", key="observation",
                              value=cfg.observation, allowed="image, metric")
        self.cells = cfg.patch_cells
        self.vmax = cfg.rover.max_speed_mps
        self.wmax = math.radians(MAX_YAW_RATE_DEG_S)
        self.obstacle_m = float(HIT_ROCK_HEIGHT_M if obstacle_m is None else obstacle_m)
        self.lookahead_m = float(lookahead_m)
        self.yaw_gain = float(yaw_gain)
        n, res, behind = cfg.patch_cells, PATCH_RESOLUTION_M, PATCH_BEHIND_M
        fwd = -behind + res * (n - 1 - np.arange(n) + 0.5)
        left = res * (0.5 * n - np.arange(n) - 0.5)
        X, Y = np.meshgrid(fwd, left, indexing="ij")
        th = np.radians(np.arange(-90.0, 90.1, 7.5) if headings_deg is None else headings_deg)
        self.headings = th
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        along = c * X.ravel()[None, :] + s * Y.ravel()[None, :]
        lateral = -s * X.ravel()[None, :] + c * Y.ravel()[None, :]
        inside = (np.abs(lateral) <= half_width_m + margin_m) & (along >= 0.2)
        self.along = np.where(inside, along, np.inf)  # (headings, cells)
        self._rotating = 0.0

    def reset(self, seed: int | None = None) -> None:
        self._rotating = 0.0

    def act(self, obs: dict) -> np.ndarray:
        gx, gy = (float(v) for v in obs["goal"])
        bearing = math.atan2(gy, gx)
        dist = math.hypot(gx, gy)
        # goal behind: turn on the spot, the same way, until it is within 45 degrees ahead
        if not getattr(self, "_rotating", 0.0) and abs(bearing) > math.radians(100.0):
            self._rotating = math.copysign(1.0, bearing)
        if self._rotating and abs(bearing) < math.radians(45.0):
            self._rotating = 0.0
        if self._rotating:
            return np.array([0.0, self._rotating], np.float32)
        heights, known = patch_from_observation(obs, self.cells)
        obstacles = (known & (heights > self.obstacle_m)).ravel()
        reach = min(self.lookahead_m, dist + 0.5)
        if obstacles.any():
            free = self.along[:, obstacles].min(axis=1)  # distance to the first rock per heading
        else:
            free = np.full(len(self.headings), np.inf)
        clear = free >= reach
        err = np.abs(self.headings - bearing)
        if clear.any():
            k = int(np.argmin(np.where(clear, err, np.inf)))
        else:  # everything blocked: the heading that stays clear longest, then nearest the goal
            k = int(np.lexsort((err, -free))[0])
        heading = float(self.headings[k])
        if not clear.any() and free[k] < 1.0:
            heading = math.copysign(math.pi / 2, heading if heading else 1.0)
        w = float(np.clip(self.yaw_gain * heading / self.wmax, -1.0, 1.0))
        slow_turn = max(0.0, 1.0 - abs(heading) / math.radians(60.0))
        slow_rock = min(1.0, free[k] / 2.0) if np.isfinite(free[k]) else 1.0
        v = float(np.clip(min(slow_turn, slow_rock), 0.0, 1.0))
        if not clear.any() and free[k] < 1.0:
            v = 0.0
        return np.array([v, w], np.float32)


class RandomAgent:
    """Uniform random actions in [-1, 1]^2 from a seeded Generator."""

    name = "random"

    def __init__(self, env, seed: int = 0) -> None:  # noqa: ANN001
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def act(self, obs: dict) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, 2).astype(np.float32)


AGENTS = {"heuristic": HeuristicAgent, "random": RandomAgent}


def make_agent(name: str, env, seed: int = 0):  # noqa: ANN001, ANN201

    if name not in AGENTS:
        raise ConfigError("unknown agent", key="--agent", value=name, allowed=", ".join(AGENTS))
    return AGENTS[name](env, seed=seed) if name == "random" else AGENTS[name](env)


@dataclass
class EpisodeResult:
    """What one episode did (truth unless said otherwise)."""

    seed: int
    success: bool
    end: str
    steps: int
    sim_time_s: float
    wall_s: float
    goal_distance_m: float
    final_distance_m: float
    path_length_m: float
    collisions: int
    contact_steps: int
    localization_error_m: float
    reward: float
    start_xy: tuple[float, float] = (0.0, 0.0)
    goal_xy: tuple[float, float] = (0.0, 0.0)
    true_path: list = field(default_factory=list, repr=False)
    estimated_path: list = field(default_factory=list, repr=False)

    def summary(self) -> dict:
        d = asdict(self)
        d.pop("true_path")
        d.pop("estimated_path")
        return d


def run_episode(env, agent, seed: int,  # noqa: ANN001
                max_steps: int | None = None) -> EpisodeResult:
    """Reset ``env`` with ``seed`` and let ``agent`` act until the episode ends."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    agent.reset(seed)
    total = 0.0
    steps = 0
    while True:
        obs, r, terminated, truncated, info = env.step(agent.act(obs))
        total += r
        steps += 1
        if terminated or truncated or (max_steps is not None and steps >= max_steps):
            break
    task = env.unwrapped.task
    ep = task.episode
    return EpisodeResult(
        seed=seed, success=bool(info["is_success"]), end=str(info["end"] or "max_steps"),
        steps=steps, sim_time_s=float(info["t_s"]), wall_s=time.perf_counter() - t0,
        goal_distance_m=float(ep.goal_distance_m),
        final_distance_m=float(info["distance_to_goal_m"]),
        path_length_m=float(info["path_length_m"]), collisions=int(info["collisions"]),
        contact_steps=int(info["contact_steps"]),
        localization_error_m=float(info["localization_error_m"]), reward=float(total),
        start_xy=tuple(ep.start_xy), goal_xy=tuple(ep.goal_xy),
        true_path=[list(p) for p in task.trace], estimated_path=[list(p) for p in task.est_trace])
