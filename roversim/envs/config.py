"""The navigation environment's parameters: one validated pydantic model built from the kwargs.

Every keyword argument of :class:`roversim.envs.lunar_nav.LunarNavEnv` is a field here; the sections that
the rest of roversim already defines (terrain, slip, odometry, rover, camera) are reused as they
are, so a value means the same thing in a scenario file and in ``gymnasium.make``. A bad value
raises :class:`roversim.errors.ConfigError` naming the keyword, the value and what is allowed.

Defaults that differ from a scenario's, and why (see ``docs/envs.md``):

- ``slip``: stochastic, uniform in [0, 0.05], redrawn every metre of wheel travel: firm flat
  regolith, 0-5 % (a commonly quoted engineering figure [E]), consistent with Opportunity's
  flat-plains maximum of 2.5 % (a MER flight value [P]). The scenario default (constant 0.1, loose
  regolith) makes dead reckoning overestimate the distance driven by 11 %, i.e. 2-6 m over
  the 20-50 m to the goal, more than the goal radius; pass ``slip=0.1`` for that harder task.
- physics at 60 Hz (a scenario's default step is 1/120 s) and control at 5 Hz (``PHYSICS_HZ``,
  ``CONTROL_HZ``, constants since no user set them): against 240 Hz
  physics the rover's measured slip (0.114 against 0.112 over 30 m at slip 0.1) and its deepest
  penetration into rocks (3.2 mm against 2.6 mm) barely change, and a step needs 2x fewer
  physics steps than at 120 Hz, 4x fewer than at 240 Hz.
- ``goal_radius_m`` 2 m: the order of the default dead-reckoning drift (about 4 % of the
  distance driven) at the far end of the 20-50 m goal range.
- the depth camera is the scenario's 640 x 480 pair with its depth image decimated 4x to
  160 x 120 (``camera_decimation``): the same field of view and, since stereo matching runs at
  full resolution, the same depth noise (disparity noise and step scaled by 1/4 in decimated
  pixels); a frame every ``CAMERA_EVERY`` = 2 steps (2.5 Hz).
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Literal, Optional

import numpy as np
from pydantic import Field, ValidationError, field_validator, model_validator

from roversim.config import CameraConfig, OdometryConfig, RoverConfig, SlipConfig, Strict, TerrainConfig
from roversim.errors import ConfigError
from roversim.rng import derive_seed


def _default_slip() -> SlipConfig:
    return SlipConfig(model="stochastic", distribution="uniform", low=0.0, high=0.05,
                      segment_m=1.0)


# Fixed design values of the environment (formerly keyword arguments that nobody set; the
# reward weights are constants of ``roversim.envs.task``).
# physics at 60 Hz and control at 5 Hz: see the module docstring for the measurements
PHYSICS_HZ = 60.0
CONTROL_HZ = 5.0
# the start and the goal stay this far inside the field (its default side is the longest goal
# distance plus this margin at each end: 60 m); 5 m keeps the rover's 6 m camera footprint
# mostly on the field
FIELD_MARGIN_M = 5.0
# seconds the rover settles, braked, after it is placed at an episode's start, before the first
# observation (formerly the keyword ``settle_s``, set only by tests to save time): one second
# brings the spawn drop's vertical speed under 1 mm/s on the Moon (``docs/envs.md``)
SETTLE_S = 1.0
# rocks whose top stands higher than this above the ground count: a collision when one touches
# the chassis or blocks a wheel (0.15 m, half the 0.30 m ground clearance), and the heuristic
# agent's obstacles
HIT_ROCK_HEIGHT_M = 0.15
# a start needs no rock taller than ``CLEAR_ROCK_HEIGHT_M`` within ``START_CLEAR_RADIUS_M`` of
# it (the rover's 0.8 m half length plus 0.4 m), so no episode starts on a rock
CLEAR_ROCK_HEIGHT_M = 0.1
START_CLEAR_RADIUS_M = 1.2
# the time limit: 3 times the straight-line time at the rover's top speed, plus 30 s to turn
# towards the goal first
TIME_LIMIT_FACTOR = 3.0
TIME_LIMIT_EXTRA_S = 30.0
# the elevation patch: 10 cm cells (the local maps' resolution), 1.6 m of it behind the rover
# (its half length plus a margin), heights clipped to +/-3 m; the memory keeps each cell's
# highest point (obstacles win)
PATCH_RESOLUTION_M = 0.1
PATCH_BEHIND_M = 1.6
PATCH_HEIGHT_CLIP_M = 3.0
MAP_REDUCER = "max"
# a depth frame every 2nd control step (2.5 Hz at 5 Hz control)
CAMERA_EVERY = 2


class RewardConfig(Strict):
    """Reward weights (per metre, per step, per second or per event; see ``roversim.envs.task``).

    The defaults make rock contact cheap (0.1 per step, a fifth of the progress made meanwhile
    at top speed is lost); the curriculum's rock-dense rung raises ``collision_per_step``,
    adds ``collision`` per new contact and a ``near_miss_per_step`` cost for passing within
    ``clearance_m`` of a tall rock, so that driving blind costs clearly more than driving with
    the map."""

    progress_per_m: float = Field(1.0, ge=0.0, le=1000.0)
    goal: float = Field(10.0, ge=0.0, le=1e6)
    time_per_s: float = Field(0.05, ge=0.0, le=1000.0)
    collision_per_step: float = Field(0.1, ge=0.0, le=1000.0)
    collision: float = Field(0.0, ge=0.0, le=1e6)
    near_miss_per_step: float = Field(0.0, ge=0.0, le=1000.0)
    clearance_m: float = Field(0.3, ge=0.0, le=5.0)
    tip_over: float = Field(10.0, ge=0.0, le=1e6)
    stuck: float = Field(10.0, ge=0.0, le=1e6)
    out_of_field: float = Field(10.0, ge=0.0, le=1e6)
    contact_budget: float = Field(10.0, ge=0.0, le=1e6)


class NavConfig(Strict):
    """All parameters of a navigation environment (the constructor's keyword arguments)."""

    # terrain
    terrain: TerrainConfig = Field(default_factory=TerrainConfig)
    # the task
    goal_distance_m: tuple[float, float] = (20.0, 50.0)
    goal_radius_m: float = Field(2.0, gt=0.0, le=20.0)
    field_size_m: Optional[float] = Field(None, gt=0.0, le=10000.0)
    field_seed: int = Field(0, ge=0, lt=2**63)
    fields: int = Field(1, ge=1, le=64)
    # the rover and its localization
    rover: RoverConfig = Field(default_factory=RoverConfig)
    slip: SlipConfig = Field(default_factory=_default_slip)
    odometry: OdometryConfig = Field(default_factory=OdometryConfig)
    pose: Literal["estimated", "true"] = "estimated"
    # the sensor and the observation
    camera: CameraConfig = Field(default_factory=CameraConfig)
    camera_decimation: int = Field(4, ge=1, le=64)
    panorama_views: int = Field(8, ge=0, le=64)
    patch_cells: int = Field(64, ge=8, le=1024)
    observation: Literal["image", "metric", "compact", "clearance", "corridor", "steering",
                         "state"] = "image"
    # the task's reward weights, and the rock contact an episode tolerates in all (seconds;
    # None: no limit) before it ends as failed (a traverse's hazard rule)
    reward: RewardConfig = Field(default_factory=RewardConfig)
    contact_budget_s: Optional[float] = Field(None, gt=0.0, le=1e5)
    # compute
    threads: int = Field(0, ge=0, le=1024)

    @field_validator("slip", mode="before")
    @classmethod
    def _slip_number(cls, v: Any) -> Any:
        """A bare number (a NumPy one too) means constant slip."""
        if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)):
            return {"model": "constant", "ratio": float(v)}
        return v

    @field_validator("goal_distance_m", mode="before")
    @classmethod
    def _distance_number(cls, v: Any) -> Any:
        if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)):
            return (float(v), float(v))
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "NavConfig":
        lo, hi = self.goal_distance_m
        if not (0.0 < lo <= hi <= 1000.0) or math.isnan(lo) or math.isnan(hi):
            raise ValueError("goal_distance_m must be (min, max) with 0 < min <= max <= 1000 m")
        inner = self.field_side_m - 2.0 * FIELD_MARGIN_M
        if inner <= 0.0 or inner * math.sqrt(2.0) <= hi:
            raise ValueError(f"field_size_m less twice the {FIELD_MARGIN_M:g} m margin must hold "
                             "the longest goal distance along its diagonal")
        if self.camera.width_px // self.camera_decimation < 8 or \
                self.camera.height_px // self.camera_decimation < 8:
            raise ValueError("camera_decimation leaves fewer than 8 pixels across the image")
        return self

    # --- derived ---------------------------------------------------------------------------

    @property
    def field_side_m(self) -> float:
        """Side of the square field: ``field_size_m``, by default the longest goal distance plus
        a margin at each end (60 m for goals up to 50 m)."""
        if self.field_size_m is not None:
            return float(self.field_size_m)
        return float(self.goal_distance_m[1] + 2.0 * FIELD_MARGIN_M)

    @property
    def field_area_m(self) -> tuple[float, float]:
        return (self.field_side_m, self.field_side_m)

    def field_seeds(self) -> list[int]:
        """The seeds of the environment's ``fields`` fields (field 0 is ``field_seed`` itself)."""

        return [self.field_seed] + [derive_seed(self.field_seed, "nav_field", k)
                                    for k in range(1, self.fields)]

    def terrain_config(self) -> TerrainConfig:
        """The terrain section (site, shapes, ...) with the field area of this environment."""
        return self.terrain.model_copy(update={"area_m": self.field_area_m})

    def camera_config(self) -> CameraConfig:
        """The decimated depth image: 1/k of the pixels each way, noise in decimated pixels."""
        k = self.camera_decimation
        c = self.camera
        return c.model_copy(update={"width_px": c.width_px // k, "height_px": c.height_px // k,
                                    "sigma_disparity_px": c.sigma_disparity_px / k,
                                    "disparity_step_px": c.disparity_step_px / k})

    @property
    def control_dt_s(self) -> float:
        return self.physics_steps_per_control / PHYSICS_HZ

    @property
    def physics_steps_per_control(self) -> int:
        return max(1, int(round(PHYSICS_HZ / CONTROL_HZ)))


def nav_config(model: type[NavConfig] = NavConfig, **kwargs: Any) -> NavConfig:
    """Validate keyword arguments into a :class:`NavConfig` (or a subclass); mistakes become
    ConfigError."""
    terrain = kwargs.get("terrain")
    if isinstance(terrain, dict) and "area_m" in terrain:
        raise ConfigError("the field area is set by the environment", key="terrain.area_m",
                          value=terrain["area_m"],
                          allowed="goal_distance_m and field_size_m instead")
    camera = kwargs.get("camera")
    if isinstance(camera, dict) and camera.get("backend", "embree") != "embree":
        raise ConfigError("the environment casts its frames with Embree", key="camera.backend",
                          value=camera["backend"], allowed="embree")
    try:
        return model.model_validate(kwargs)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ())) or "(keyword arguments)"
        if err["type"] == "extra_forbidden":
            top = len(err.get("loc", ())) == 1
            raise ConfigError("unknown keyword argument" if top else "unknown key", key=loc,
                              allowed=", ".join(model.model_fields) if top else None) from None
        value = err.get("input")
        if isinstance(value, dict):
            value = None
        raise ConfigError(err.get("msg", "invalid value").removeprefix("Value error, "),
                          key=loc, value=value) from None
