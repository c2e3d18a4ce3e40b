"""The navigation task: where the rover starts, where the goal is, what it sees, how it scores.

:class:`NavTask` reads a :class:`roversim.envs.physics.NavPhysics` and never changes it except
through the episode's start (dm_control's task/physics split).

Start and goal: the field is a square of ``field_size_m`` (by default the longest goal distance
plus ``FIELD_MARGIN_M`` at each end: 60 m). Each episode draws the goal distance d uniformly in
``goal_distance_m`` (once, so that rejections do not bias it), then the start uniformly in the
square shrunk by the margin, the direction to the goal uniformly, and the rover's heading
uniformly in [-pi, pi) (it must first find the goal), redrawing these until the goal also lies
inside the shrunk square, no rock taller than ``CLEAR_ROCK_HEIGHT_M`` (above the ground)
reaches within ``START_CLEAR_RADIUS_M`` of the start (the rover must not start on a rock) and
none covers the goal point (plus 0.5 m).

Reward per step (the weights of ``cfg.reward``, :class:`roversim.envs.config.RewardConfig`):
``progress_per_m`` x the decrease of the true distance to the goal, minus ``time_per_s`` x the
step's duration, minus ``collision_per_step`` while a rock touches the chassis or blocks a
wheel and ``collision`` once when such a contact begins, minus ``near_miss_per_step`` while
no rock touches but a rock taller than ``HIT_ROCK_HEIGHT_M`` stands within ``clearance_m`` of
the rover's footprint; plus ``goal`` on arrival, minus ``tip_over``, ``stuck`` or
``out_of_field`` at those ends, and ``contact_budget`` when rocks have touched the rover
for more than ``contact_budget_s`` seconds in all (end ``contact_budget``). Success is judged
on the truth, the agent steers on its estimate: a drifting estimate can make the rover miss.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from roversim.envs.config import (
    CLEAR_ROCK_HEIGHT_M,
    FIELD_MARGIN_M,
    START_CLEAR_RADIUS_M,
    TIME_LIMIT_EXTRA_S,
    TIME_LIMIT_FACTOR,
    NavConfig,
)
from roversim.envs.observations import Observer, Readings
from roversim.envs.physics import make_patch_sampler
from roversim.errors import ConfigError
from roversim.geometry import rpy_from_matrix, yaw_of
from roversim.rover.rover import MAX_YAW_RATE_DEG_S
from roversim.rover.start import exposed_height

MAX_TRIES = 10_000


@dataclass
class Episode:
    """One episode's start, goal and limits (world frame, metres, radians)."""

    start_xy: tuple[float, float]
    start_yaw: float
    goal_xy: tuple[float, float]
    goal_distance_m: float
    time_limit_s: float
    field_seed: int
    episode_seed: int


def sample_episode(cfg: NavConfig, field, rng: np.random.Generator, field_seed: int,  # noqa: ANN001
                   episode_seed: int, max_speed_mps: float) -> Episode:
    """Draw a start and a goal on ``field`` (see the module docstring)."""

    side = cfg.field_side_m
    lo, hi = cfg.goal_distance_m
    tall = _tall_rocks(field)
    m = FIELD_MARGIN_M
    d = float(rng.uniform(lo, hi))  # drawn once: rejections below must not bias the distance
    for _ in range(MAX_TRIES):
        sx, sy = (float(v) for v in rng.uniform(m, side - m, 2))
        phi = float(rng.uniform(-math.pi, math.pi))
        yaw = float(rng.uniform(-math.pi, math.pi))
        gx, gy = sx + d * math.cos(phi), sy + d * math.sin(phi)
        if not (m <= gx <= side - m and m <= gy <= side - m):
            continue
        if not _clear(tall, sx, sy, START_CLEAR_RADIUS_M) or not _clear(tall, gx, gy, 0.5):
            continue
        limit = TIME_LIMIT_FACTOR * d / max_speed_mps + TIME_LIMIT_EXTRA_S
        return Episode((sx, sy), yaw, (gx, gy), math.hypot(gx - sx, gy - sy), limit,
                       field_seed, episode_seed)
    raise ConfigError("found no start clear of rocks", key="terrain.site", value=cfg.terrain.site,
                      allowed=f"a sparser site (no rock above {CLEAR_ROCK_HEIGHT_M:g} m within "
                      f"{START_CLEAR_RADIUS_M:g} m of the start)")


def _tall_rocks(field) -> np.ndarray:  # noqa: ANN001
    """(K, 3) centres and radii of the rocks standing more than ``CLEAR_ROCK_HEIGHT_M`` above
    the ground: a start keeps clear of them."""
    if not len(field):
        return np.zeros((0, 3))
    tall = exposed_height(field) > CLEAR_ROCK_HEIGHT_M
    return np.column_stack([field.x[tall], field.y[tall], 0.5 * field.diameter[tall]])


def _clear(tall: np.ndarray, x: float, y: float, radius_m: float) -> bool:
    """No rock of ``tall`` reaches within ``radius_m`` of (x, y)."""
    return not np.any(np.hypot(tall[:, 0] - x, tall[:, 1] - y) < tall[:, 2] + radius_m)


OPTION_KEYS = ("start_xy", "start_yaw", "goal_xy")


def apply_options(cfg: NavConfig, ep: Episode, options: dict, max_speed_mps: float,
                  field) -> Episode:  # noqa: ANN001
    """``reset`` options fixing the start, the heading or the goal (field coordinates).

    A forced start or goal is checked as a drawn one is: inside the field, no rock taller than
    ``CLEAR_ROCK_HEIGHT_M`` within ``START_CLEAR_RADIUS_M`` of the start, none within 0.5 m of
    the goal (the 5 m margin of drawn ones is a preference for the camera, not a rule)."""

    unknown = [k for k in options if k not in OPTION_KEYS]
    if unknown:
        raise ConfigError("unknown reset option", key=f"options.{unknown[0]}",
                          allowed=", ".join(OPTION_KEYS))
    ax, ay = cfg.field_area_m
    pts = {}
    for key in ("start_xy", "goal_xy"):
        v = options.get(key)
        if v is None:
            continue
        try:
            if isinstance(v, (str, bytes)) or any(isinstance(c, (str, bytes, bool)) for c in v):
                raise TypeError("text is not a position")
            x, y = (float(c) for c in v)
        except (TypeError, ValueError):
            raise ConfigError("must be two numbers (x, y)", key=f"options.{key}", value=v) from None
        if not (0.0 <= x <= ax and 0.0 <= y <= ay):
            raise ConfigError("outside the field", key=f"options.{key}", value=[x, y],
                              allowed=f"x in [0, {ax:g}], y in [0, {ay:g}]")
        pts[key] = (x, y)
    tall = _tall_rocks(field)
    if "start_xy" in pts and not _clear(tall, *pts["start_xy"], START_CLEAR_RADIUS_M):
        raise ConfigError("a rock stands at the start", key="options.start_xy",
                          value=list(pts["start_xy"]),
                          allowed=f"a point with no rock taller than {CLEAR_ROCK_HEIGHT_M:g} m "
                          f"within {START_CLEAR_RADIUS_M:g} m")
    if "goal_xy" in pts and not _clear(tall, *pts["goal_xy"], 0.5):
        raise ConfigError("a rock covers the goal", key="options.goal_xy",
                          value=list(pts["goal_xy"]),
                          allowed=f"a point with no rock taller than {CLEAR_ROCK_HEIGHT_M:g} m "
                          "within 0.5 m")
    start = pts.get("start_xy", ep.start_xy)
    goal = pts.get("goal_xy", ep.goal_xy)
    yaw = ep.start_yaw
    if options.get("start_yaw") is not None:
        yaw = options["start_yaw"]
        if isinstance(yaw, bool) or not isinstance(yaw, numbers.Real) or not math.isfinite(yaw):
            raise ConfigError("must be a finite angle in radians", key="options.start_yaw",
                              value=yaw)
        yaw = float(yaw)
    d = math.hypot(goal[0] - start[0], goal[1] - start[1])
    limit = TIME_LIMIT_FACTOR * d / max_speed_mps + TIME_LIMIT_EXTRA_S
    return Episode(tuple(start), yaw, tuple(goal), d, limit, ep.field_seed, ep.episode_seed)


class NavTask:
    """Goal, observation, reward and episode end of the navigation task."""

    def __init__(self, cfg: NavConfig) -> None:
        self.cfg = cfg
        ax, ay = cfg.field_area_m
        self.goal_bound = float(2.0 * (ax + ay))
        vmax = cfg.rover.max_speed_mps
        wmax = math.radians(MAX_YAW_RATE_DEG_S)
        self.speed_bound = float(4.0 * vmax)
        self.yaw_rate_bound = float(max(4.0 * wmax, math.pi))
        self._observers: dict[str, Observer] = {}
        self.observer = self._observer(cfg.observation)
        self.observation_space = self.observer.space
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.episode: Episode | None = None
        self.done = False

    # --- episode ------------------------------------------------------------------------------

    def begin(self, physics, episode: Episode) -> None:  # noqa: ANN001
        """Start bookkeeping once the rover stands at the episode's start."""
        self.episode = episode
        self.goal = np.array(episode.goal_xy, float)
        T = physics.true_pose()
        self.d_prev = self.true_distance(physics)
        self.path_m = 0.0
        self.est_path_m = 0.0
        self._xy = T[:2, 3].copy()
        self._odom_prev = physics.odom_pose()
        self._in_contact = False
        self.done = False
        self.collisions = 0
        self.near_miss_steps = 0
        self.contact_steps = 0
        self.end: str | None = None
        self.speed = 0.0
        self.yaw_rate = 0.0
        self.trace = [(float(T[0, 3]), float(T[1, 3]))]
        E = physics.estimated_pose()
        self.est_trace = [(float(E[0, 3]), float(E[1, 3]))]

    def true_distance(self, physics) -> float:  # noqa: ANN001
        x, y = physics.true_pose()[:2, 3]
        return float(math.hypot(self.goal[0] - x, self.goal[1] - y))

    def action_to_twist(self, action: np.ndarray) -> tuple[float, float]:
        """[-1, 1]^2 -> (speed m/s, yaw rate rad/s) at the rover's limits (outside values are
        clipped); an action of another size or with NaN is refused: one NaN reaching PyBullet
        would lose the rover for this and every later episode of the environment."""
        a = np.asarray(action, float)
        if a.size != 2 or np.isnan(a).any():
            raise ValueError(f"the action must be 2 numbers in [-1, 1] (speed, yaw rate), got "
                             f"{np.asarray(action).tolist()!r}")
        a = np.clip(a.reshape(2), -1.0, 1.0)
        return (float(a[0]) * self.cfg.rover.max_speed_mps,
                float(a[1]) * math.radians(MAX_YAW_RATE_DEG_S))

    # --- observation -----------------------------------------------------------------------

    def goal_in_rover_frame(self, T: np.ndarray) -> np.ndarray:
        dx, dy = self.goal[0] - T[0, 3], self.goal[1] - T[1, 3]
        psi = yaw_of(T)
        c, s = math.cos(psi), math.sin(psi)
        return np.array([c * dx + s * dy, -s * dx + c * dy])

    def readings(self, physics, patch: bool | None = None) -> Readings:  # noqa: ANN001
        """This step's readings: patch, goal from the believed pose, odometry, gyro, attitude
        (the patch left empty when not needed: by default in the ``state`` mode)."""
        T = physics.estimated_pose()
        g = np.clip(self.goal_in_rover_frame(T), -self.goal_bound, self.goal_bound)
        roll, pitch, _ = rpy_from_matrix(physics.odom_pose()[:3, :3])
        limit = self.episode.time_limit_s
        if patch is None:
            patch = self.observer.mode != "state"
        return Readings(
            patch=physics.patch() if patch else np.zeros((2, 1, 1)),
            goal=g, speed=float(np.clip(self.speed, -self.speed_bound, self.speed_bound)),
            yaw_rate=float(np.clip(self.yaw_rate, -self.yaw_rate_bound, self.yaw_rate_bound)),
            attitude=np.array([roll, pitch]),
            time_left=float(np.clip((limit - physics.t_s) / limit, 0.0, 1.0)),
            footprint=physics.footprint_half_m())

    def observation(self, physics) -> dict[str, np.ndarray] | np.ndarray:  # noqa: ANN001
        """The observation of the environment's mode (:mod:`roversim.envs.observations`)."""
        return self.observer.observe(self.readings(physics))

    def observations(self, physics, modes: tuple[str, ...]  # noqa: ANN001
                     ) -> dict[str, dict[str, np.ndarray] | np.ndarray]:
        """This step's observation in each of ``modes``, from one set of readings: what an
        environment in that mode would return now (a teacher reading the map while a student
        learns on another mode)."""
        need_patch = any(m != "state" for m in modes)
        r = self.readings(physics, patch=need_patch)
        return {m: self._observer(m).observe(r) for m in modes}

    def _observer(self, mode: str) -> Observer:
        """The observer of ``mode`` (built once per task)."""
        obs = self._observers.get(mode)
        if obs is None:
            obs = self._observers[mode] = Observer(
                mode, self.cfg.patch_cells, make_patch_sampler(self.cfg).local,
                self.goal_bound, self.speed_bound, self.yaw_rate_bound)
        return obs

    # --- after a step ------------------------------------------------------------------------

    def after_step(self, physics, dt: float) -> tuple[float, bool, bool]:  # noqa: ANN001
        """Reward, terminated, truncated for the step just taken (and the bookkeeping)."""
        cfg = self.cfg
        T = physics.true_pose()
        xy = T[:2, 3]
        self.path_m += float(np.hypot(*(xy - self._xy)))
        self._xy = xy.copy()
        self.trace.append((float(xy[0]), float(xy[1])))
        E = physics.estimated_pose()
        self.est_trace.append((float(E[0, 3]), float(E[1, 3])))
        O = physics.odom_pose()
        d_o = O[:2, 3] - self._odom_prev[:2, 3]
        psi = yaw_of(self._odom_prev)
        self.speed = float((math.cos(psi) * d_o[0] + math.sin(psi) * d_o[1]) / dt)
        self.yaw_rate = float(((yaw_of(O) - psi + math.pi) % (2 * math.pi) - math.pi) / dt)
        self.est_path_m += float(np.hypot(*d_o))
        self._odom_prev = O
        d = self.true_distance(physics)
        w = cfg.reward
        reward = w.progress_per_m * (self.d_prev - d) - w.time_per_s * dt
        self.d_prev = d
        touching = physics.contact.any
        if touching:
            reward -= w.collision_per_step
            self.contact_steps += 1
            if not self._in_contact:
                self.collisions += 1
                reward -= w.collision
        elif w.near_miss_per_step and physics.clearance_m() < w.clearance_m:
            reward -= w.near_miss_per_step
            self.near_miss_steps += 1
        self._in_contact = touching
        terminated = True
        if d <= cfg.goal_radius_m:
            reward += w.goal
            self.end = "goal"
        elif physics.tipped:
            reward -= w.tip_over
            self.end = "tip_over"
        elif physics.stuck:
            reward -= w.stuck
            self.end = "stuck"
        elif cfg.contact_budget_s is not None and \
                self.contact_steps * dt > cfg.contact_budget_s + 1e-9:
            reward -= w.contact_budget
            self.end = "contact_budget"
        elif not physics.in_field():
            reward -= w.out_of_field
            self.end = "out_of_field"
        else:
            terminated = False
        truncated = not terminated and physics.t_s >= self.episode.time_limit_s - 1e-9
        if truncated:
            self.end = "time_limit"
        self.done = terminated or truncated
        return float(reward), terminated, truncated

    def info(self, physics) -> dict:  # noqa: ANN001
        """Diagnostics (fresh objects every call): truth, estimate, events, counts."""
        T, E = physics.true_pose(), physics.estimated_pose()
        return {
            "distance_to_goal_m": self.d_prev,
            "is_success": self.end == "goal",
            "end": self.end,
            "t_s": physics.t_s,
            "collision": bool(physics.contact.any),
            "collisions": self.collisions,
            "contact_steps": self.contact_steps,
            "near_miss_steps": self.near_miss_steps,
            "path_length_m": self.path_m,
            "true_xy_yaw": np.array([T[0, 3], T[1, 3], yaw_of(T)]),
            "estimated_xy_yaw": np.array([E[0, 3], E[1, 3], yaw_of(E)]),
            "localization_error_m": float(np.hypot(*(E[:2, 3] - T[:2, 3]))),
            "goal_xy": self.goal.copy(),
            "goal_distance_m": self.episode.goal_distance_m,
        }
