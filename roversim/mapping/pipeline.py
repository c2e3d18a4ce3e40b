"""The mapping pipeline: register each new local map to the previous one, chain the corrected
poses, fuse the global elevation map.

Frames. Every local map is registered in its **level frame** (``LocalMap.points_level``: origin
at the base, x along the heading, roll and pitch removed with the rover's attitude sensor), so the
registration solves x, y, z and yaw (``RegistrationConfig.dof``). The level frame of map k in the
world is ``L_k = T_world_base_k @ inv(T_level_base_k)``. Map k is registered onto map k-1 starting
from odometry's ``inv(L_{k-1}) @ L_k``; the corrected ``L_k`` is the corrected ``L_{k-1}`` times
the estimate. The first map anchors the map frame at its odometry pose (the start of the drive,
where odometry is exact).

A pair's errors are those of the *relative* pose between map k and the map it is registered to
(``roversim.mapping.metrics.pose_error``), so they do not accumulate along the drive.

A registration the pipeline cannot trust is rejected and odometry's increment kept: too little
overlap at the result, or a correction larger than odometry can plausibly be wrong
(``max_correction_m`` / ``max_correction_deg``: over one station spacing of about a metre,
odometry is off by about slip x spacing, 11 cm at 10 % slip, and its gyro heading by hundredths
of a degree).

Heading fusion (``heading_from_odometry``, on by default): the gyro's heading increment over one
station (bias ~1e-5 rad/s, docs/rover.md) is far better than a map-to-map yaw (tenths of a degree
on lunar ground), while the translation is where wheel slip hurts and registration helps. The
accepted increment therefore keeps odometry's rotation and takes the registration's translation,
the loosely coupled fusion of an IMU with scan matching.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from roversim.geometry import invert
from roversim.mapping.gridmap import GridMap, extent_of
from roversim.mapping.localmap import LocalMap
from roversim.mapping.metrics import is_success, pose_error
from roversim.mapping.registration import register


def level_pose(lm: LocalMap, which: str = "odom") -> np.ndarray:
    """``L = T_world_base @ inv(T_level_base)``: the map's level frame in the world."""
    return lm.T_world_base(which) @ invert(lm.T_level_base)


@dataclass
class PairRecord:
    """One registration of map ``index`` onto map ``index - 1``."""

    index: int
    error_before_m: float
    error_after_m: float
    yaw_error_before_deg: float
    yaw_error_after_deg: float
    overlap_estimated: float
    overlap_true: float
    converged: bool
    accepted: bool
    success: bool
    iterations: int
    rmse_m: float
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class MappingPipeline:
    """Feed local maps in drive order with :meth:`add`; read corrected poses and the map."""

    reg_cfg: Any  # roversim.config.RegistrationConfig
    seed: int = 0
    min_overlap: float = 0.3
    max_correction_m: float = 0.3
    max_correction_deg: float = 3.0
    heading_from_odometry: bool = True
    obstacle_min_height_m: float = 0.0
    ground_cell_m: float = 1.0
    ground_quantile: float = 0.2
    min_points: int = 30
    slip_prior: str = "none"
    slip_estimate: float = 0.0
    slip_prior_gain: float = 0.5
    plausible_slip: tuple[float, float] = (-0.2, 0.9)
    sigma: Any = None  # the maps' error model (roversim.sensors.PointSigma) or None
    maps: list[LocalMap] = field(default_factory=list)
    corrected_level: list[np.ndarray] = field(default_factory=list)
    pairs: list[PairRecord] = field(default_factory=list)
    _reg_points: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def from_config(cls, reg_cfg, mapping_cfg, seed: int = 0,  # noqa: ANN001
                    expected_slip: float = 0.0, camera_cfg=None) -> "MappingPipeline":  # noqa: ANN001
        """From the scenario's ``registration`` and ``mapping`` sections; ``expected_slip`` is
        the planner's slip (the slip prior's start); ``camera_cfg`` gives the stereo error
        model the registration weights its pairs by (none: unweighted)."""
        from roversim.sensors.stereo import PointSigma

        m = mapping_cfg
        sigma = None if camera_cfg is None else PointSigma.from_config(camera_cfg)
        return cls(reg_cfg, seed, m.min_overlap, m.max_correction_m, m.max_correction_deg,
                   m.heading_from_odometry, m.obstacle_min_height_m, m.ground_cell_m,
                   m.ground_quantile, m.min_points, m.slip_prior, float(expected_slip),
                   m.slip_prior_gain, tuple(m.plausible_slip), sigma)

    def prior_increment(self, odom_inc: np.ndarray) -> np.ndarray:
        """The registration's start: odometry's increment, its horizontal translation scaled
        by (1 - s_hat) with the online slip prior (unchanged without it)."""
        if self.slip_prior != "online":
            return odom_inc
        T = np.array(odom_inc, float)
        T[:2, 3] *= 1.0 - self.slip_estimate
        return T

    def registration_points(self, lm: LocalMap) -> np.ndarray:
        """The level-frame points a map is registered with (all of them: ``register`` keeps the
        rocks itself when ``obstacle_min_height_m`` > 0); kept for the previous map, which is
        the next registration's target."""
        cached = self._reg_points.get(id(lm))
        if cached is not None:
            return cached
        pts = lm.points_level()
        self._reg_points = {id(lm): pts}
        return pts

    def add(self, lm: LocalMap) -> PairRecord | None:
        """Register ``lm`` to the previous map (none for the first) and store its pose."""
        from roversim.mapping.stations import overlap_fraction

        if not self.maps:
            self.maps.append(lm)
            self.corrected_level.append(level_pose(lm, "odom"))
            return None
        prev = self.maps[-1]
        odom_inc = invert(level_pose(prev, "odom")) @ level_pose(lm, "odom")
        init = self.prior_increment(odom_inc)
        truth = invert(level_pose(prev, "true")) @ level_pose(lm, "true")
        tgt, src = self.registration_points(prev), self.registration_points(lm)
        res = None
        if min(len(src), len(tgt)) >= self.min_points:
            cfg = self.reg_cfg
            rocks = self.obstacle_min_height_m > 0
            if rocks:  # refine on the rock points of the raw maps (register's ground filter)
                cfg = cfg.model_copy(update={
                    "refine_on": "obstacles", "obstacle_min_height_m": self.obstacle_min_height_m,
                    "ground_cell_m": self.ground_cell_m, "ground_quantile": self.ground_quantile})
            res = register(src, tgt, init, cfg, seed=self.seed + len(self.maps),
                           sigma=self.sigma)
            if rocks and (res.info["refine_set"] != "obstacles"
                          or min(res.info["refine_points"]) < self.min_points):
                res = None  # too few rocks to register on: keep odometry
        T = init if res is None else res.transform
        corr = invert(init) @ T
        jump = math.hypot(corr[0, 3], corr[1, 3])
        turn = abs(math.degrees(math.atan2(corr[1, 0], corr[0, 0])))
        slip_measured = math.nan
        if self.slip_prior == "online":  # along-track: a plausible slip; across: the gate
            d = odom_inc[:2, 3]
            L = float(np.hypot(*d))
            u = d / L if L > 1e-9 else np.array([1.0, 0.0])
            c = corr[:2, 3] if L <= 1e-9 else T[:2, 3] - init[:2, 3]
            jump = abs(float(u[0] * c[1] - u[1] * c[0]))
            if L > 1e-9:
                slip_measured = 1.0 - float(u @ T[:2, 3]) / L
                lo, hi = self.plausible_slip
                if not lo <= slip_measured <= hi:
                    jump = math.inf
        accepted = (res is not None and np.all(np.isfinite(T))
                    and res.overlap_ratio >= self.min_overlap
                    and jump <= self.max_correction_m and turn <= self.max_correction_deg)
        if accepted and math.isfinite(slip_measured):
            self.slip_estimate += self.slip_prior_gain * (slip_measured - self.slip_estimate)
        T_used = T if accepted else init
        if accepted and self.heading_from_odometry:
            T_used = T.copy()
            T_used[:3, :3] = init[:3, :3]
        before, after = pose_error(odom_inc, truth), pose_error(T_used, truth)
        nan = float("nan")
        rec = PairRecord(lm.index, before.error_m, after.error_m, before.yaw_error_deg,
                         after.yaw_error_deg, nan if res is None else float(res.overlap_ratio),
                         float(overlap_fraction(lm, prev)), res is not None and bool(res.converged),
                         bool(accepted),
                         is_success(after, self.reg_cfg.success_error_m,
                                    self.reg_cfg.success_yaw_deg),
                         0 if res is None else int(res.iterations),
                         nan if res is None else float(res.rmse_m),
                         0.0 if res is None else float(res.time_s))
        self.maps.append(lm)
        self.corrected_level.append(self.corrected_level[-1] @ T_used)
        self.pairs.append(rec)
        return rec

    def corrected_base_pose(self, k: int) -> np.ndarray:
        """The corrected ``T_world_base`` of map ``k``."""
        return self.corrected_level[k] @ self.maps[k].T_level_base

    def poses(self, which: str) -> list[np.ndarray]:
        """Base poses of all maps: ``true``, ``odom`` or ``corrected``."""
        if which == "corrected":
            return [self.corrected_base_pose(k) for k in range(len(self.maps))]
        return [m.T_world_base(which) for m in self.maps]

    def global_map(self, gridmap_cfg, which: str = "corrected") -> GridMap:
        """Fuse every map placed by the ``which`` poses into one elevation grid."""
        pts = [m.points for m in self.maps]
        poses = self.poses(which)
        grid = GridMap.from_config(gridmap_cfg, extent_of(pts, poses, margin=0.5))
        grid.fuse_maps(pts, poses)
        return grid
