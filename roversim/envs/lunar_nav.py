"""``roversim/LunarNav-v0``: drive a rover to a goal across a Surveyor VII rock field."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from roversim.envs.config import CLEAR_ROCK_HEIGHT_M, CONTROL_HZ, NavConfig, nav_config
from roversim.envs.physics import NavPhysics
from roversim.envs.task import NavTask, apply_options, sample_episode
from roversim.errors import ConfigError
from roversim.geometry import yaw_of
from roversim.rng import generator

SEED_HIGH = 2**63 - 1


class LunarNavEnv(gym.Env):
    """
    ## Description

    A six-wheeled, all-steer lunar rover (``assets/rover/rover.urdf``, PyBullet, Moon gravity)
    starts in a rock field drawn from the Surveyor VII size-frequency law (Tycho ejecta, the
    rockiest lunar site measured; 1.05 rocks/m^2 of at least 0.1 m, Li et al. 2017 [S]) and must
    reach a goal 20-50 m away. It sees the terrain only through a mast-mounted stereo depth
    camera and knows where it is only from dead reckoning (wheel encoders and a gyro), which
    drifts as the wheels slip. The field is a square just large enough for the goal distance
    plus a margin (60 m x 60 m: 3,800 rocks, 0.4 M triangles, 1.5 s to build), built once
    and reused by every episode: a 100 m x 100 m field holds 1.1 M triangles and takes seconds
    to build, and PyBullet never frees a triangle mesh (bullet3 issue 2898), so rebuilding
    worlds per episode would also grow the process. ``fields`` > 1 cycles through more fields
    (each built once, drawn per episode); ``field_seed`` picks them.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: ``[speed, yaw_rate]`` as fractions of the rover's limits
    (``rover.max_speed_mps`` = 0.3 m/s, ``roversim.rover.rover.MAX_YAW_RATE_DEG_S`` = 20 deg/s); negative
    speed reverses. The rover's acceleration limits ramp toward the command. One step lasts
    1 / ``CONTROL_HZ`` = 0.2 s (12 physics steps at 60 Hz).

    ## Observation Space

    The keyword ``observation`` picks one of seven modes of the same readings
    (``roversim.envs.observations`` gives each exactly; fresh arrays every call):
    - ``"image"`` (default), ``Dict``: ``elevation`` ``uint8`` (2, 64, 64), channel 0 the height
      of 10 cm cells of the rover's local elevation map above its believed wheel plane as
      128 + height / 1 cm (clipped to 0-255; 128 where unknown), channel 1 255 where the cell
      is known, 0 where not; row 0 is 4.8 m ahead, the last row 1.6 m behind the base, column
      0 is 3.2 m to the left, the axes follow the believed heading. ``float32`` vectors:
      ``goal`` (2,) the goal in the rover frame (x forward, y left, m) from the *believed*
      pose; ``speed`` (1,) forward speed from the wheel odometry over the last step (m/s);
      ``yaw_rate`` (1,) from the gyro (rad/s); ``attitude`` (2,) roll and pitch from the
      inclinometer (rad); ``time_left`` (1,) the fraction of the time limit left (1 to 0).
    - ``"metric"``, ``Dict``: the same, ``elevation`` ``float32`` in metres (heights, 0 where
      unknown, then the 0/1 mask) flattened to (8192,): ``reshape(2, 64, 64)``.
    - ``"compact"``, ``Box`` (26,): ``[goal_x, goal_y, goal_distance, cos(bearing),
      sin(bearing), speed, yaw_rate, roll, pitch, time_left]`` and, for 16 sectors of 22.5 deg
      (sector 0 dead ahead, counter-clockwise), the distance (m) to the nearest known cell
      higher than 0.15 m above the wheel plane, 3 m if none is nearer.
    - ``"clearance"``, ``Box`` (26,): ``compact`` with the sector numbers measured from the
      rover's footprint (the rectangle over the wheels' outer edges) instead of its centre.
    - ``"corridor"``, ``Box`` (26,): ``compact`` with each sector number the free length (m) of
      a straight corridor along the sector's centre heading, 0.2 m wider than the footprint
      on each side: how far the rover could drive that way after turning to it on the spot.
    - ``"steering"``, ``Box`` (29,): ``corridor`` and the map's steering suggestion,
      ``[cos(delta), sin(delta), free length]``: of 48 corridors every 7.5 deg, the clear one
      nearest the goal's bearing (else the one free the longest).
    - ``"state"``, ``Box`` (10,): the first ten of ``compact``, without the map.

    The elevation map is fused from depth frames (the 640 x 480 stereo pair, depth decimated to
    160 x 120, one frame every second step) placed by the believed pose, so it drifts with it.

    ## Rewards

    Per step: +1 per metre the true distance to the goal shrinks, -0.05 per second, -0.1 while a
    rock touches the chassis or blocks a wheel (a face steeper than 60 degrees); +10 on reaching
    the goal; -10 on tipping over, getting stuck, leaving the field or using up the contact
    budget. The weights are the keyword ``reward`` (``roversim.envs.config.RewardConfig``; also
    a cost per new contact and per step within ``clearance_m`` of a tall rock, 0 by default).

    ## Starting State

    One of the environment's ``fields`` fields (drawn per episode when there are several); a
    start and a goal inside the field less its 5 m margin, with no rock taller than 10 cm within
    1.2 m of the start and none on the goal; the goal distance uniform in ``goal_distance_m``,
    its direction and the rover's heading uniform. The rover settles for 1 s and pans its mast
    once around (8 frames) before the first observation.
    ``reset(options={"start_xy": (x, y), "start_yaw": rad, "goal_xy": (x, y)})`` fixes any of
    them (field coordinates: x and y from 0 to the field's side).

    ## Episode End

    Terminated: the rover's true centre within ``goal_radius_m`` (2 m) of the goal (success,
    ``info["is_success"]``), roll or pitch beyond ``rover.tip_over_deg`` (45 deg), stuck (the
    wheels turn but the rover moves less than 10 % of it over 10 s), out of the field, or
    rocks touching the rover for more than ``contact_budget_s`` in all (no budget by default).
    Truncated: after 3 x distance / top speed + 30 s of simulated time (``TIME_LIMIT_*``; the
    observation's ``time_left`` shows what remains). ``step()`` after either raises
    ``RuntimeError`` until ``reset()``. Forced starts and goals (``reset`` options) are
    refused (``ConfigError``) on a rock, like drawn ones.

    ## Arguments

    ``gymnasium.make("roversim/LunarNav-v0", render_mode="rgb_array", **kwargs)``; keywords
    (``roversim.envs.config.NavConfig``, every one validated, mistakes raise ``ConfigError``):
    - ``terrain`` (``TerrainConfig`` keys: ``site``, default ``"surveyor_vii"``; ``shapes``,
      default ``["irregular"]``, e.g. ``["prism3"]``; sizes, heights, ground roughness,
      craters; the area is the environment's);
    - ``goal_distance_m`` ((20, 50) or one number), ``goal_radius_m`` (2), ``field_size_m``
      (longest goal distance + 2 margins of 5 m), ``field_seed`` (0),
      ``fields`` (1);
    - ``slip`` (``SlipConfig`` keys or a number for constant slip; default stochastic uniform
      0-5 %), ``odometry`` (``OdometryConfig`` keys: encoder scale error, heading source, gyro
      bias and noise), ``pose`` (``"estimated"`` or ``"true"``: which pose the observation and
      the map use), ``rover`` (``RoverConfig`` keys);
    - ``camera`` (``CameraConfig`` keys), ``camera_decimation`` (4: the sensor resolution is
      ``camera.width_px / 4`` x ``camera.height_px / 4``), ``patch_cells`` (64),
      ``panorama_views`` (8), ``observation`` (``"image"``; ``"metric"``, ``"compact"``,
      ``"clearance"``, ``"corridor"``, ``"steering"``, ``"state"``);
    - ``reward`` (``RewardConfig`` keys), ``contact_budget_s`` (None);
    - ``threads`` (0): 0 leaves the libraries their defaults (Embree casts on every core, BLAS
      its own threads); ``n`` > 0 casts on ``n`` threads and limits this process's BLAS to
      ``n`` (``threadpoolctl``; a process-wide setting). ``threads=1`` makes one environment
      use one core: the setting for vectorised environments, one per core. Results do not
      depend on it. The 1 s settling at the start, the rates (5 Hz control, 60 Hz physics), the
      patch's cell size and the sectors are constants (``roversim.envs.config``,
      ``roversim.envs.observations``).

    ``info``: ``distance_to_goal_m``, ``is_success``, ``end`` (goal, tip_over, stuck,
    out_of_field, contact_budget, time_limit or None), ``collisions`` (contact episodes),
    ``contact_steps``, ``near_miss_steps``, ``path_length_m`` (true), ``true_xy_yaw``,
    ``estimated_xy_yaw``, ``localization_error_m``, ``goal_xy``.

    The curriculum's ids ``roversim/LunarNav-Easy-v0``, ``-Medium-v0`` and ``-Dense-v0`` are
    this environment with a rung's keywords (``roversim.envs.curriculum``).

    ## Version History

    - v0: initial version; observation modes (default ``image``), ``time_left``, reward
      weights, contact budget and the step-after-end error added before the first release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}
    config_model = NavConfig

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("unsupported render mode", key="render_mode", value=render_mode,
                              allowed=", ".join(self.metadata["render_modes"]))
        self.cfg = nav_config(self.config_model, **kwargs)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": CONTROL_HZ}
        self.task = NavTask(self.cfg)
        self.physics = self._make_physics()
        self.observation_space = self.task.observation_space
        self.action_space = self.task.action_space
        self._renderer = None
        self._renderer_seed: int | None = None

    def _make_physics(self) -> NavPhysics:
        return NavPhysics(self.cfg)

    # --- Gymnasium API -----------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        index = int(rng.integers(0, self.cfg.fields))
        episode_seed = int(rng.integers(0, SEED_HIGH))
        ph = self.physics
        ph.load_field(index)
        ep = sample_episode(self.cfg, ph.field, generator(episode_seed, "start"),
                            ph.field_seed, episode_seed, self.cfg.rover.max_speed_mps)
        if options:
            ep = apply_options(self.cfg, ep, options, self.cfg.rover.max_speed_mps, ph.field)
        ph.spawn(ep.start_xy[0], ep.start_xy[1], ep.start_yaw, episode_seed)
        ph.panorama()
        self.task.begin(ph, ep)
        return self.task.observation(ph), self.task.info(ph)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        if self.task.episode is None:
            raise RuntimeError("call reset() before step()")
        if self.task.done:
            raise RuntimeError(f"the episode has ended ({self.task.end}); call reset() before "
                               "step()")
        v, w = self.task.action_to_twist(action)
        ph = self.physics
        ph.step(v, w)
        reward, terminated, truncated = self.task.after_step(ph, ph.rover.dt)
        return self.task.observation(ph), reward, terminated, truncated, self.task.info(ph)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self.task.episode is None:
            raise RuntimeError("call reset() before render()")
        ph = self.physics
        if self._renderer is None or self._renderer_seed != ph.field_seed:
            # only for render_mode="rgb_array": a training loop never loads Matplotlib
            from roversim.envs.render import TopDownRenderer

            self._renderer = TopDownRenderer(ph.field, self.cfg.field_area_m,
                                             tall_m=CLEAR_ROCK_HEIGHT_M)
            self._renderer_seed = ph.field_seed

        T = ph.true_pose()
        return self._renderer.draw(self.task.goal, self.cfg.goal_radius_m,
                                   np.asarray(self.task.trace), np.asarray(self.task.est_trace),
                                   (float(T[0, 3]), float(T[1, 3]), yaw_of(T)))

    def close(self) -> None:
        """Disconnect the PyBullet client; the env can be reset again afterwards."""
        self.physics.close()
        self.task.episode = None
        self._renderer = None
