"""``roversim/LunarNavMapped-v0``: the pose estimate corrected by map registration as it drives.

The rover keeps a chain of local maps (:class:`roversim.mapping.localmap.LocalMap`, points in
the base frame, placed by raw odometry) and hands each new one to the mapping pipeline
(:class:`roversim.mapping.pipeline.MappingPipeline`), which registers it onto the previous map
starting from odometry's relative pose and chains the corrected poses; registrations it cannot
trust (too little overlap, an implausibly large correction) keep odometry's increment.

- The first map is the start panorama (all ``panorama_views`` frames, 360 degrees), taken where
  odometry is exact, so it anchors the chain.
- Then a map is made from the current depth frame whenever odometry says the rover has driven
  ``map_every_m`` (1 m: about the spacing that gives consecutive maps the study's 70 % overlap
  with this camera, 1.02 m on flat ground, ``docs/sensors.md``) or turned ``map_turn_deg``
  (15 degrees) since the last map.
- Registration is the study's method (the ``study`` preset of
  ``roversim.mapping.registration.presets``, the one Table 1 runs) on only the points standing
  above the local ground (``registration.obstacles.min_height_m``, 3 cm here,
  ``roversim.mapping.ground_filter``): the rocks. (``scenarios/default.yaml`` pins 5 cm; the decimated
  depth image has a sixteenth of the full camera's points, and at 5 cm the final errors of
  seeds 0-2 were 0.27, 0.11, 0.58 m against 0.04, 0.10, 0.20 m at 3 cm; these and the figures
  below were measured with the env's earlier registration, overlap ICP with thresholds
  0.1/0.05 m and no first full-map registration.) Flat ground
  constrains nothing horizontally but holds most points, and its correspondences pin ICP to
  its starting pose: on 21 consecutive 1 m pairs of a default episode (decimated camera),
  whole maps left 2.3 cm of odometry's 4.4 cm mean along-track error per pair, points 3 cm or
  more above the ground -0.1 cm, in a tenth of the time. Accepted corrections keep the gyro's
  heading increment and take the registration's translation (``heading_from_odometry``);
  corrections over ``max_correction_m`` (0.3 m) or ``max_correction_deg`` (3 deg) or with an
  overlap under ``min_overlap`` (0.3) are rejected.
- Between maps the estimate is the last map's corrected pose moved by odometry's increment
  since then: ``T = C_k inv(O_k) O_now``. It jumps when a registration corrects it, and the
  elevation memory, placed by the estimate, keeps what earlier frames put where they believed.

Everything else is :class:`roversim.envs.lunar_nav.LunarNavEnv`; ``info`` adds ``maps``,
``registrations_accepted`` and ``odometry_error_m`` (the uncorrected dead-reckoning error, to
compare with ``localization_error_m``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field, field_validator

from roversim.config import MappingConfig, RegistrationConfig
from roversim.envs.config import PATCH_RESOLUTION_M, NavConfig
from roversim.envs.localization import OdometryLocalizer, TrueLocalizer
from roversim.envs.lunar_nav import LunarNavEnv
from roversim.envs.physics import NavPhysics
from roversim.geometry import invert, yaw_of
from roversim.mapping.capture import nominal_slip
from roversim.mapping.localmap import LocalMap
from roversim.mapping.pipeline import MappingPipeline
from roversim.mapping.registration import TooFewPoints, preset, resolve_config

ENV_MIN_HEIGHT_M = 0.03  # the rock cut on the decimated depth image (see the module)


def _study_registration() -> RegistrationConfig:
    """The study's method (``preset("study")``) on the rock points 3 cm above the ground."""
    return preset("study", obstacles={"min_height_m": ENV_MIN_HEIGHT_M})


class MappedNavConfig(NavConfig):
    """:class:`NavConfig` plus when to make local maps and how to register them."""

    map_every_m: float = Field(1.0, gt=0.0, le=100.0)
    map_turn_deg: float = Field(15.0, gt=0.0, le=360.0)
    registration: RegistrationConfig = Field(default_factory=_study_registration)
    mapping: MappingConfig = Field(default_factory=MappingConfig)

    @field_validator("registration", mode="before")
    @classmethod
    def _on_the_study(cls, v: Any) -> Any:
        """Keys given as a dict change the default (the study's method on 3 cm rock points),
        not ``RegistrationConfig()``'s defaults: ``{"obstacles": {"min_height_m": 0.05}}``
        keeps the study's method."""
        return resolve_config(_study_registration(), v) if isinstance(v, dict) else v

    @field_validator("registration")
    @classmethod
    def _for_these_maps(cls, v: RegistrationConfig) -> RegistrationConfig:
        if v.dof == "2d":
            raise ValueError("dof 2d registers planar scans; the environment's maps are 3-D")
        if v.weighting == "stereo":
            raise ValueError("weighting stereo needs each map seen from one camera pose; the "
                             "environment's first map joins a panorama of mast headings "
                             "(weighting: none)")
        return v


class MappedLocalizer(OdometryLocalizer):
    """Odometry corrected by registering each new local map onto the previous one."""

    name = "mapped"

    def __init__(self, cfg: MappedNavConfig, episode_seed: int) -> None:
        self.cfg = cfg
        # the slip prior starts where a planner would: at the slip model's nominal slip
        self.pipeline = MappingPipeline.from_config(cfg.registration, cfg.mapping,
                                                    seed=int(episode_seed % (2**31)),
                                                    expected_slip=nominal_slip(cfg.slip))
        self._panorama: list[np.ndarray] = []
        self._last_odom: np.ndarray | None = None
        self._last_distance = 0.0
        self._C = np.eye(4)          # corrected pose of the last map
        self._O_inv = np.eye(4)      # inverse odometry pose of the last map
        self.accepted = 0

    def reset(self, T_start: np.ndarray) -> None:
        self._panorama = []
        self._last_odom = None

    def on_frame(self, physics, points_base: np.ndarray, T_true: np.ndarray,  # noqa: ANN001
                 T_est: np.ndarray) -> None:
        if physics.steps == 0:  # the start panorama: one map of all its frames
            self._panorama.append(points_base)
            return
        self._flush_panorama(physics)
        O = physics.odom_pose()
        moved = physics.rover.odom_distance_m - self._last_distance
        turned = abs(math.remainder(yaw_of(O) - yaw_of(self._last_odom), 2 * math.pi))
        if moved >= self.cfg.map_every_m or turned >= math.radians(self.cfg.map_turn_deg):
            self._add(physics, points_base, T_true, O)

    def on_start(self, physics) -> None:  # noqa: ANN001
        self._flush_panorama(physics)

    def _flush_panorama(self, physics) -> None:  # noqa: ANN001
        if self._panorama:
            pts = np.concatenate(self._panorama)
            self._panorama = []
            # the rover has not moved since the panorama: its poses are the start's
            self._add(physics, pts, physics.true_pose(), physics.odom_pose(), start=True)

    def _add(self, physics, points_base: np.ndarray, T_true: np.ndarray,  # noqa: ANN001
             T_odom: np.ndarray, start: bool = False) -> None:
        k = len(self.pipeline.maps)
        lm = LocalMap(points_base, T_true.copy(), T_odom.copy(), index=k, depth=None,
                      grid_resolution_m=PATCH_RESOLUTION_M)
        try:
            rec = self.pipeline.add(lm)
        except TooFewPoints:  # keep odometry, skip the map
            return
        if rec is not None and rec.accepted:
            self.accepted += 1
        self._C = self.pipeline.corrected_base_pose(k)
        self._O_inv = invert(T_odom)
        self._last_odom = T_odom.copy()
        self._last_distance = physics.rover.odom_distance_m

    def pose(self, physics) -> np.ndarray:  # noqa: ANN001
        O = physics.odom_pose()
        if self._last_odom is None:
            return O
        return self._C @ self._O_inv @ O

    def info(self) -> dict:
        return {"maps": len(self.pipeline.maps), "registrations_accepted": self.accepted}


def _mapped_localizer(cfg, physics, episode_seed: int):  # noqa: ANN001, ANN202
    return TrueLocalizer() if cfg.pose == "true" else MappedLocalizer(cfg, episode_seed)


class LunarNavMappedEnv(LunarNavEnv):
    __doc__ = (LunarNavEnv.__doc__ or "").replace(
        "## Description",
        "## Description\n\n    ``roversim/LunarNavMapped-v0``: as ``roversim/LunarNav-v0``, but "
        "the pose estimate is odometry\n    corrected by registering local maps as the rover "
        "drives (``roversim.envs.mapped``):\n    extra keywords ``map_every_m`` (1), "
        "``map_turn_deg`` (15), ``registration``\n    (``RegistrationConfig`` keys; default the "
        "study's method, ``preset(\"study\")``, on the\n    rock points 3 cm above the ground) "
        "and ``mapping`` (``MappingConfig`` keys: the\n    gates).\n", 1)

    config_model = MappedNavConfig

    def _make_physics(self) -> NavPhysics:
        return NavPhysics(self.cfg, localizer_factory=_mapped_localizer)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, reward, terminated, truncated, self._more_info(info)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        return obs, self._more_info(info)

    def _more_info(self, info: dict) -> dict:
        ph = self.physics
        info.update(ph.localizer.info())
        T, O = ph.true_pose(), ph.odom_pose()
        info["odometry_error_m"] = float(np.hypot(*(O[:2, 3] - T[:2, 3])))
        return info
