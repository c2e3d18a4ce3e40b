"""The mapping pipeline: register each new local map to the previous one, chain the corrected
poses, fuse the global elevation map.

Frames. Every local map is registered in its **level frame** (``LocalMap.points_level``: origin
at the base, x along the heading, roll and pitch removed with the rover's attitude sensor), so the
registration solves x, y, z and yaw (``RegistrationConfig.dof``). The level frame of map k in the
world is ``L_k = T_world_base_k @ inv(T_level_base_k)``. Map k is registered onto map k-1
(or, with ``mapping.registration_target: window``, onto the last ``window_maps`` maps placed in
map k-1's level frame by their corrected poses: scan-to-map over a local window) starting from
odometry's ``inv(L_{k-1}) @ L_k``; the corrected ``L_k`` is the corrected ``L_{k-1}`` times
the estimate. The first map anchors the map frame at its odometry pose (the start of the drive,
where odometry is exact).

The pipeline only estimates (:class:`PairEstimate`); scoring against the ground truth is
``roversim.mapping.metrics.score_pairs(pipe.maps, pipe.estimates)``. A
pair's errors are those of the *relative* pose between map k and the map it is registered to
(``roversim.mapping.metrics.pose_error``), so they do not accumulate along the drive.

Which points are registered is the registration's ground filter (``registration.obstacles``):
with ``min_height_m`` > 0 a map pair with too few rock points keeps odometry.

Slip prior (``mapping.slip_prior: online``): the registration starts from odometry's increment
with its horizontal translation scaled by (1 - s_hat); s_hat starts at the planner's slip and
moves by ``SLIP_PRIOR_GAIN`` towards the slip each accepted registration implies; a
registration whose implied along-track slip lies outside ``PLAUSIBLE_SLIP`` is rejected, and
the ``max_correction_m`` gate applies to the across-track correction only.

A registration the pipeline cannot trust is rejected and the pair keeps its start (odometry's
increment, scaled by (1 - s_hat) under the slip prior: the prior is part of the estimator, so a
drive's corrected error includes it even where no pair is used): too little
overlap at the result, or a correction larger than odometry can plausibly be wrong
(``max_correction_m`` / ``max_correction_deg``: over one station spacing of about a metre,
odometry is off by about slip x spacing, 11 cm at 10 % slip, and its gyro heading by hundredths
of a degree).

The registration's confidence verdict (``roversim.mapping.registration.verdict``) decides too:
a pair marked ``ok`` is used; a ``degenerate`` one is used when its predicted x and y errors
(1 sigma) are under ``USABLE_STD_XY_M``, about what odometry drifts over one station,
and its yaw comes from the gyro (the heading fusion below) whenever the yaw is unconstrained
(e.g. a single rock); ``failed`` or worse keeps odometry's increment (the pair is not accepted).

Heading fusion (``heading_from_odometry``, on by default): the gyro's heading increment over one
station (bias ~1e-5 rad/s, docs/rover.md) is far better than a map-to-map yaw (tenths of a degree
on lunar ground), while the translation is where wheel slip hurts and registration helps. The
accepted increment therefore keeps odometry's rotation and takes the registration's translation,
the loosely coupled fusion of an IMU with scan matching. The registration's translation is
taken where the registration is best determined, at the centroid of its matched points (the
verdict's information matrix is about that point): the source is placed so that this point lands
where the registration put it, turned by odometry's rotation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from roversim.config import GridMapConfig, MappingConfig, RegistrationConfig
from roversim.geometry import invert, transform_points
from roversim.mapping.gridmap import GridMap, extent_of
from roversim.mapping.localmap import LocalMap
from roversim.mapping.metrics import PairRecord, level_pose
from roversim.mapping.registration import RegistrationResult, register
from roversim.mapping.registration.api import MIN_OBSTACLE_POINTS
from roversim.mapping.stations import cell_keys
from roversim.sensors.camera import View
from roversim.sensors.stereo import PointSigma

# Former ``mapping`` keys that no scenario or test set (docs/traversal_sweeps.md):
MIN_POINTS = MIN_OBSTACLE_POINTS  # fewer points in a map (or its rocks): keep odometry
SLIP_PRIOR_GAIN = 0.5  # the slip estimate moves half-way to each accepted registration's
PLAUSIBLE_SLIP = (-0.2, 0.9)  # slip shortens the path: -0.2 (skid) .. 0.9 (nearly stuck)
# a degenerate registration still beats odometry where its predicted x / y error (1 sigma) is
# under what odometry drifts over one station (about slip x spacing, 11 cm at 10 % slip)
USABLE_STD_XY_M = 0.10

__all__ = ["MappingPipeline", "PairEstimate", "PairRecord", "level_pose"]


@dataclass(frozen=True)
class PairEstimate:
    """What the pipeline decided for map ``index`` registered onto the previous map:
    odometry's increment, the increment used, and the registration's own figures (NaN / 0
    when no registration ran)."""

    index: int
    T_odometry: np.ndarray
    T_used: np.ndarray
    accepted: bool
    converged: bool
    overlap_estimated: float
    iterations: int
    rmse_m: float
    seconds: float
    verdict: str = ""  # the registration's verdict label ("" when none ran)


WINDOW_CELL_M = 0.1  # a window's older map adds only its points in cells the newer ones miss


def usable(verdict: Any, heading_from_odometry: bool) -> bool:
    """Whether a registration's verdict lets the pipeline use it (see the module docstring);
    a method that gives no verdict (a plugin without one) is used as before."""
    if verdict is None or verdict.status == "ok":
        return True
    if verdict.status != "degenerate":
        return False
    xy = max(verdict.std_x_m, verdict.std_y_m)
    yaw_free = "yaw" in verdict.axes
    return bool(xy <= USABLE_STD_XY_M and (heading_from_odometry or not yaw_free))


@dataclass
class MappingPipeline:
    """Feed local maps in drive order with :meth:`add`; read corrected poses and the map."""

    reg_cfg: RegistrationConfig | None
    seed: int = 0
    mapping: MappingConfig = field(default_factory=MappingConfig)
    slip_estimate: float = 0.0
    sigma: Any = None  # the maps' error model (roversim.sensors.PointSigma) or None
    maps: list[LocalMap] = field(default_factory=list)
    corrected_level: list[np.ndarray] = field(default_factory=list)
    estimates: list[PairEstimate] = field(default_factory=list)
    _reg_points: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def from_config(cls, reg_cfg: RegistrationConfig, mapping_cfg: MappingConfig,
                    seed: int = 0, expected_slip: float = 0.0,
                    camera_cfg: Any = None) -> "MappingPipeline":
        """From the scenario's ``registration`` and ``mapping`` sections; ``expected_slip`` is
        the planner's slip (the slip prior's start); ``camera_cfg`` gives the stereo error
        model the registration weights its pairs by (none: unweighted)."""

        sigma = None if camera_cfg is None else PointSigma.from_config(camera_cfg)
        return cls(reg_cfg, seed, mapping_cfg, float(expected_slip), sigma)

    @property
    def slip_prior(self) -> str:
        """``online`` or ``none`` (``mapping.slip_prior``)."""
        return self.mapping.slip_prior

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
        rocks itself); kept for the maps the next registration's target is made of (the
        previous one, or the window's)."""
        cached = self._reg_points.get(id(lm))
        if cached is not None:
            return cached
        pts = lm.points_level()
        keep = {id(m) for m in self.maps[-self._window():]}
        self._reg_points = {k: v for k, v in self._reg_points.items() if k in keep}
        self._reg_points[id(lm)] = pts
        return pts

    def _window(self) -> int:
        """How many of the latest maps make the registration target."""
        m = self.mapping
        return m.window_maps if m.registration_target == "window" else 1

    def target_points(self) -> np.ndarray:
        """The next registration's target in the previous map's level frame: that map's
        points, or (``registration_target: window``) with the points of the maps before it
        (up to ``window_maps`` in all, placed by their corrected level poses) in the cells the
        newer maps did not observe: the newest view of a cell is the nearest (the stereo error
        grows with range), and two copies of one surface would blur the target."""
        prev = self.maps[-1]
        if self._window() == 1:
            return self.registration_points(prev)
        k = len(self.maps) - 1
        L_prev_inv = invert(self.corrected_level[k])
        parts = [self.registration_points(prev)]
        seen = cell_keys(parts[0], WINDOW_CELL_M)
        for j in range(k - 1, max(0, k - self._window() + 1) - 1, -1):  # newest first
            pts = transform_points(L_prev_inv @ self.corrected_level[j],
                                   self.registration_points(self.maps[j]))
            keys = cell_keys(pts, WINDOW_CELL_M)
            new = ~np.isin(keys, seen)
            parts.append(pts[new])
            seen = np.union1d(seen, keys[new])
        return np.vstack(parts)

    def add(self, lm: LocalMap) -> PairEstimate | None:
        """Register ``lm`` to the previous map (none for the first) and store its pose."""
        if not self.maps:
            self.maps.append(lm)
            self.corrected_level.append(level_pose(lm, "odom"))
            return None
        prev = self.maps[-1]
        odom_inc = invert(level_pose(prev, "odom")) @ level_pose(lm, "odom")
        init = self.prior_increment(odom_inc)
        res = self._register(self.registration_points(lm), self.target_points(), init,
                             prev.view if self._window() == 1 else None)
        T = init if res is None else res.transform
        accepted, slip_measured = self._gate(res, odom_inc, init, T)
        if accepted and math.isfinite(slip_measured):
            self.slip_estimate += SLIP_PRIOR_GAIN * (slip_measured - self.slip_estimate)
        T_used = T if accepted else init
        if accepted and self.mapping.heading_from_odometry:
            T_used = T.copy()
            T_used[:3, :3] = init[:3, :3]
            anchor = None if res is None or res.verdict is None else res.verdict.centroid
            if anchor is not None:  # keep the matched points' centroid where registration put it
                c_t = np.asarray(anchor, float)
                c_s = T[:3, :3].T @ (c_t - T[:3, 3])
                T_used[:3, 3] = c_t - init[:3, :3] @ c_s
        nan = float("nan")
        est = PairEstimate(lm.index, odom_inc, T_used, bool(accepted),
                           res is not None and bool(res.converged),
                           nan if res is None else float(res.overlap_ratio),
                           0 if res is None else int(res.iterations),
                           nan if res is None else float(res.rmse_m),
                           0.0 if res is None else float(res.time_s),
                           "" if res is None or res.verdict is None else res.verdict.label())
        self.maps.append(lm)
        self.corrected_level.append(self.corrected_level[-1] @ T_used)
        self.estimates.append(est)
        return est

    def _register(self, src: np.ndarray, tgt: np.ndarray, init: np.ndarray,
                  view: View | None = None) -> RegistrationResult | None:
        """The registration of the pair, or None when it cannot be trusted to run: too few
        points, or too few rocks when the ground filter is on. ``view``: what the target's
        camera could have seen (one previous map as the target; a window's target reaches
        beyond it, so there it is None)."""
        if self.reg_cfg is None or min(len(src), len(tgt)) < MIN_POINTS:
            return None
        res = register(src, tgt, init, self.reg_cfg, seed=self.seed + len(self.maps),
                       sigma=self.sigma, target_view=view)
        if self.reg_cfg.obstacles.min_height_m > 0 and (
                res.refined_on != "obstacles" or min(res.refine_points) < MIN_POINTS):
            return None  # too few rocks to register on: keep odometry
        return res

    def _gate(self, res: RegistrationResult | None, odom_inc: np.ndarray, init: np.ndarray,
              T: np.ndarray) -> tuple[bool, float]:
        """(accepted, the slip the result implies or NaN): overlap, correction size and, with
        the slip prior, a plausible along-track slip."""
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
                lo, hi = PLAUSIBLE_SLIP
                if not lo <= slip_measured <= hi:
                    jump = math.inf
        m = self.mapping
        accepted = (res is not None and bool(np.all(np.isfinite(T)))
                    and usable(res.verdict, m.heading_from_odometry)
                    and res.overlap_ratio >= m.min_overlap
                    and jump <= m.max_correction_m and turn <= m.max_correction_deg)
        return accepted, slip_measured

    def corrected_base_pose(self, k: int) -> np.ndarray:
        """The corrected ``T_world_base`` of map ``k``."""
        return self.corrected_level[k] @ self.maps[k].T_level_base

    def poses(self, which: str) -> list[np.ndarray]:
        """Base poses of all maps: ``true``, ``odom`` or ``corrected``."""
        if which == "corrected":
            return [self.corrected_base_pose(k) for k in range(len(self.maps))]
        return [m.T_world_base(which) for m in self.maps]

    def global_map(self, gridmap_cfg: GridMapConfig, which: str = "corrected") -> GridMap:
        """Fuse every map placed by the ``which`` poses into one elevation grid."""
        pts = [m.points for m in self.maps]
        poses = self.poses(which)
        grid = GridMap.from_config(gridmap_cfg, extent_of(pts, poses, margin=0.5))
        grid.fuse_maps(pts, poses)
        return grid
