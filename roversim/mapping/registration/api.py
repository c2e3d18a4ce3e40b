"""One entry point for every registration method: :func:`register`.

Frames: ``source`` and ``target`` are point arrays, each in its own frame (for local maps: the base
frame at capture, levelled); ``init`` is the initial guess of ``T_target_source`` (for local maps:
odometry's relative pose). The result's ``transform`` maps source points into the target frame.
Preprocessing thins both maps to one random point per ``voxel_m`` voxel (seeded: the same inputs
give the same numbers), builds one k-d tree per map and the target normals once. The method is
chosen once (:func:`refiner`, the one factory from a method name to code) and refines from every
start the initialiser gives (:class:`Refinement`).

Every method reports the same fields (:class:`RegistrationResult`). ``overlap_ratio`` is the
method's own estimate where it has one (overlap_icp: the kept fraction; trimmed_icp: ``xi``),
otherwise the fraction of source points with a target point within ``OVERLAP_RADIUS_M`` (0.1 m) at
the final pose; ``overlap_cells`` is the same estimate counted in 10 cm cells, the unit of the true
overlap of ``roversim.mapping.stations``. ``rmse_m`` is the RMS nearest-neighbour distance of the
overlapping source points at the final pose. ``converged`` is the method's own stopping test (it
says the optimiser settled, not that the answer is right).

A method that is not built in is a user's plugin (``package.module:function`` or an entry
point, :mod:`roversim.mapping.registration.plugins`): it gets the same thinned maps and starts
as a built-in refinement, its pose is projected onto ``dof`` and scored like theirs (overlap
and RMSE as above), ``iterations`` is what it reported (else 0), ``converged`` is True and
``verdict`` is its own verdict when it gave one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from pydantic import ValidationError

from roversim import plugins
from roversim.arrays import col_max, col_min
from roversim.config import REGISTRATION_METHODS, RegistrationConfig
from roversim.errors import ConfigError
from roversim.geometry import rigid_pose
from roversim.mapping.ground_filter import LEVEL_TILT_DEG, above_ground, ground_shape
from roversim.mapping.metrics import pose_error
from roversim.mapping.registration.constellation import candidates as constellation_candidates
from roversim.mapping.registration.correspondences import (
    NNTree,
    as_points,
    build_tree,
    estimate_normals,
    nearest,
    voxel_sample,
)
from roversim.mapping.registration.gicp import gicp_schedule, project_dof
from roversim.mapping.registration.global_init import fpfh_fgr, grid_search
from roversim.mapping.registration.icp import CleanerNormals, PairWeights, iterate
from roversim.mapping.registration.open3d_icp import open3d_icp
from roversim.mapping.registration.overlap_icp import Stopping, overlap_icp
from roversim.mapping.registration.plugins import PluginOptions
from roversim.mapping.registration.plugins import call as call_plugin
from roversim.mapping.registration.surface_match import surface_match
from roversim.mapping.registration.trimmed_icp import trimmed_icp
from roversim.mapping.registration.verdict import AXES, Verdict, decide, observability
from roversim.rng import check_seed
from roversim.sensors.camera import View

METHODS = ("icp", "overlap_icp", "trimmed_icp", "open3d_icp", "gicp")
if METHODS != REGISTRATION_METHODS:  # the config validates the names this module runs
    raise ImportError("roversim.config.REGISTRATION_METHODS differs from the methods of "
                      "roversim.mapping.registration.api")

# Former scenario keys that no scenario or test set (they served the parameter searches of
# docs/registration.md); their values are the defaults those searches kept.
NORMALS_K = 20  # PCA neighbours per normal; with the cleaner-normal choice 18/20 pairs held
CLEANER_NORMALS = True  # per pair, the normal of the flatter map (stereo noise grows with range)
OPEN3D_ESTIMATION = "point_to_plane"  # open3d_icp's step (the synthetic test's 90/90 form)
SCHEDULE_M = (1.0, 0.5, 0.2, 0.1)  # open3d_icp / gicp correspondence distances, coarse to fine
MAX_CORRESPONDENCE_M = np.inf  # icp / trimmed_icp: uncapped, the study's Besl-McKay form
OVERLAP_RADIUS_M = 0.1  # reported overlap and RMSE: the 10 cm cell of the true overlap
TRIMMED_MIN_OVERLAP = 0.4  # Trimmed ICP's least xi (the study's pairs overlap 70 %)
TRIMMED_LAMBDA = 2.0  # Trimmed ICP's lambda, as in Chetverikov et al. 2002/2005
GRID_RESOLUTION_M = 0.05  # grid search, fine level: 5 cm cells ...
GRID_YAW_STEP_DEG = 0.25  # ... and 0.25 deg yaw steps
GRID_COARSE_RESOLUTION_M = 0.1  # coarse level: 10 cm cells ...
GRID_COARSE_STEP_DEG = 1.0  # ... and 1 deg steps (a 3-level pyramid lost 3/30 pairs, 15 % faster)
GRID_MIN_OVERLAP = 0.55  # least common fraction of the source's cells for a grid answer ...
GRID_OVERLAP_FACTOR = 0.8  # ... or, on a low-overlap pair (the spacing predicts under
GRID_LOW_OVERLAP = 0.6  # GRID_LOW_OVERLAP), this fraction of the predicted overlap
CANDIDATE_RADIUS_M = 0.05  # inlier radius that tells several grid candidates apart
WEIGHT_FLOOR_M = 0.005  # stereo weighting floor: chosen between 5 and 10 mm, held-out checked
# rolling ground: the verdict judges the relief refinement on voxels of this size
RELIEF_VOXEL_M = 0.1
# fewer rock points than this (either map): a sparse field, refined from SPARSE_CANDIDATES grid
# candidates (tuning pairs, Chang'e-3 and Surveyor III flat: 14 -> 17 of 40; at 500 or 800 the
# denser Surveyor VII pairs started to lose as many as the sparse ones gained)
SPARSE_ROCK_POINTS = 300
SPARSE_CANDIDATES = 3
# rock-pair poses added to the grid's starts on level ground (constellation.py); tuning pairs
# (matrix conditions, seed 2027, 30 stations x 2 errors, five level conditions): 192 -> 198 of
# 300 with one (50 % overlap 39 -> 43, Chang'e-3 21 -> 23, Surveyor VII 60 -> 60), 197 with 3
CONSTELLATION_CANDIDATES = 1
# a candidate replaces the first start's answer only from another basin: refined poses closer
# than this differ by a few inliers at 5 cm, not by being right (known-transform pairs at
# 30 deg: the rock-pair start won four of them 5-7 cm / 0.7 deg off where the grid's was right)
SAME_BASIN_DEG = 2.0
SAME_BASIN_M = 0.2
# boundary: target_view cuts at the start pose and again at the refined pose: odometry's start
# is off by the slip (13 cm a pair on the default drive), and a cut placed there left the
# drive's pairs 2.5-3.5 mm forward each; the second pass 0.4-0.9 mm (docs/registration.md)
VIEW_PASSES = 2
MIN_OBSTACLE_POINTS = 30  # fewer obstacle points than this: keep the initialiser's pose ...
MIN_VERDICT_POINTS = 6  # ... and judge it on the rock points if at least this many


@dataclass(frozen=True)
class Timings:
    """Where a call's time went (s, from the start of the call; ``normals_s`` on its own)."""

    thin_s: float
    init_s: float
    normals_s: float
    refine_s: float


@dataclass
class RegistrationResult:
    """What every method returns (see the module docstring).

    ``refined_on`` is ``obstacles`` when the refinement used the rock points, ``all`` when it
    used the whole thinned maps, ``relief`` when rolling ground had the elevation models matched,
    ``init`` when too few rocks left the initialiser's pose standing; ``refine_points`` counts
    the (source, target) points it used. ``verdict``: whether the answer is known
    (``roversim.mapping.registration.verdict``).
    """

    transform: np.ndarray  # 4x4 T_target_source
    overlap_ratio: float
    overlap_cells: float
    iterations: int
    rmse_m: float
    converged: bool
    method: str
    initializer: str
    T_initial: np.ndarray  # the pose after the global initialiser (== init without one)
    time_s: float
    refined_on: str = "all"
    refine_points: tuple[int, int] = (0, 0)
    points: tuple[int, int] = (0, 0)  # (source, target) after thinning
    init_score: float | None = None
    candidate: int = 0  # which initialiser candidate won
    rounds: int = 0  # overlap_icp's deletion rounds
    timings: Timings | None = None
    verdict: Verdict | None = None  # the confidence verdict (roversim.mapping.registration.verdict)


@dataclass(frozen=True)
class Refinement:
    """One method's answer from one start: pose, iterations, its own stopping test, its own
    overlap estimate (None: the method has none), overlap_icp's deletion rounds and a
    plugin's own verdict (None: it gave none; the built-in methods give none)."""

    T: np.ndarray
    iterations: int
    converged: bool
    own_overlap: float | None = None
    rounds: int = 0
    verdict: Verdict | None = None


@dataclass(frozen=True)
class RefineInput:
    """The maps a method refines on: thinned (or obstacle) points, the target's k-d tree and
    the optional per-point error weights."""

    source: np.ndarray
    target: np.ndarray
    tree: NNTree
    dims: int
    weights: PairWeights | None = None


def resolve_config(cfg: RegistrationConfig | None, overrides: dict[str, Any]) -> RegistrationConfig:
    """``cfg`` (default: the pipeline default) with keyword overrides, validated; a nested
    section given as a dict (``stopping={"max_iterations": 50}``) updates that section."""
    if cfg is not None and not isinstance(cfg, RegistrationConfig):
        raise ConfigError("must be a RegistrationConfig (a name: registration.presets.preset; "
                          "single keys: keyword overrides)", key="cfg",
                          value=type(cfg).__name__)
    data = (cfg or RegistrationConfig()).model_dump()
    for k, v in overrides.items():
        if isinstance(v, dict) and isinstance(data.get(k), dict):
            data[k] = {**data[k], **v}
        else:
            data[k] = v
    try:
        return RegistrationConfig.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        key = "registration." + ".".join(str(p) for p in err.get("loc", ()))
        if err["type"] == "extra_forbidden":
            section: Any = RegistrationConfig
            for part in err.get("loc", ())[:-1]:
                section = section.model_fields[part].annotation
            raise ConfigError("unknown key", key=key,
                              allowed=", ".join(section.model_fields)) from None
        raise ConfigError(err.get("msg", "invalid value").removeprefix("Value error, "),
                          key=key, value=err.get("input")) from None


def _same_basin(a: np.ndarray, b: np.ndarray) -> bool:
    """Two refined poses within ``SAME_BASIN_DEG`` and ``SAME_BASIN_M`` of each other."""
    d = pose_error(a, b)
    return d.yaw_error_deg < SAME_BASIN_DEG and d.error_m < SAME_BASIN_M


def _in_view(inp: RefineInput, T: np.ndarray,
             view: View) -> tuple[RefineInput, np.ndarray | None]:
    """The refinement's maps with the source points that pose ``T`` puts outside the target's
    view left out, and the mask of those kept; the maps as they are (mask None) when all
    would stay or fewer than ``MIN_OBSTACLE_POINTS``."""
    keep = view.contains(inp.source @ T[:3, :3].T + T[:3, 3])
    if keep.all() or keep.sum() < MIN_OBSTACLE_POINTS:
        return inp, None
    weights = None if inp.weights is None else inp.weights.source_rows(keep)
    return RefineInput(inp.source[keep], inp.target, inp.tree, inp.dims, weights), keep


def _refine_in_view(refine: Refiner, inp: RefineInput, T_s: np.ndarray,
                    view: View) -> tuple[Refinement, RefineInput]:
    """Refine on the source's points inside the target's view: cut at the start pose,
    refined, then cut again where that answer puts them and refined from it (``VIEW_PASSES``
    in all, or until the cut keeps the same points). Returns the answer and the points it
    refined on."""
    cut, keep = _in_view(inp, T_s, view)
    r = refine(cut, T_s)
    iterations = r.iterations
    for _ in range(VIEW_PASSES - 1):
        again, kept = _in_view(inp, r.T, view)
        if (kept is None) == (keep is None) and (keep is None or np.array_equal(kept, keep)):
            break  # the same points: refining them again only restarts the same loop
        cut, keep = again, kept
        r = refine(cut, r.T)
        iterations += r.iterations
    return dataclasses.replace(r, iterations=iterations), cut


def _common_fraction(moved: np.ndarray, target: np.ndarray, res: float = 0.1) -> float:
    """The fraction of the source's ``res`` cells the target also observes."""
    s, t = _cells(moved, res), _cells(target, res)
    return float(np.isin(s, t).sum() / max(len(s), 1))


def _cells(points: np.ndarray, res: float = 0.1) -> np.ndarray:
    ij = np.floor(points[:, :2] / res).astype(np.int64)
    return np.unique((ij[:, 0] << 32) + (ij[:, 1] & 0xFFFFFFFF))


# the largest clouds register() takes: it rasterises the points' extent (ground filter, grid
# initialiser, voxel thinning), so one stray far point would make it allocate for an area it
# never needed; 1e5 m^2 is about a gigabyte of grids (a 316 m square, a 1 km x 100 m strip)
MAX_AREA_M2 = 1e5
MAX_HEIGHT_SPAN_M = 1000.0
# ``dof: 2d`` registers planar scans, whose points share one height; a 3-D map projected onto
# the plane is a featureless disc of ground points, on which the planar problem converges
# anywhere and still looks constrained (its in-plane normals fit the noise)
PLANAR_Z_SPAN_M = 0.01


class TooFewPoints(ValueError):
    """Too few points left to register (after thinning and filtering): the caller keeps
    odometry for the pair. A ValueError, as before it had a name."""


def _check_extent(points: np.ndarray, name: str) -> None:
    if not len(points):
        return
    span = col_max(points) - col_min(points)
    if span[0] * span[1] > MAX_AREA_M2 or span[2] > MAX_HEIGHT_SPAN_M:
        raise ValueError(f"the {name} points span {span[0]:.4g} m x {span[1]:.4g} m and "
                         f"{span[2]:.4g} m in height; registration rasterises their extent and "
                         f"takes at most {MAX_AREA_M2:g} m^2 and {MAX_HEIGHT_SPAN_M:g} m "
                         "(a stray far point?)")


def _check_planar(points: np.ndarray, name: str) -> None:
    """A ValueError unless the (N, 3) ``points`` (finite rows) lie within ``PLANAR_Z_SPAN_M``
    of one height, as ``dof: 2d``'s planar scans do ((N, 2) input always does)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or not len(p):
        return
    z = p[np.isfinite(p).all(axis=1), 2]
    if len(z) and float(z.max() - z.min()) > PLANAR_Z_SPAN_M:
        raise ValueError(f"dof '2d' registers planar scans (one height), but the {name} points "
                         f"span {float(z.max() - z.min()):.3g} m in z: use dof '3d' for 3-D maps")


def _sigmas(sigma: Callable[[np.ndarray], np.ndarray], points: np.ndarray) -> np.ndarray:
    """The error model's per-point standard deviations, or a ValueError saying what it gave."""
    s = np.asarray(sigma(points), float)
    if s.shape != (len(points),) or not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ValueError(f"sigma must give one finite standard deviation >= 0 per point "
                         f"({len(points)}), got shape {s.shape}"
                         + ("" if s.shape != (len(points),) else " with negative or non-finite values"))
    return s


def applied_kernel(cfg: RegistrationConfig) -> str:
    """The robust kernel ``cfg`` registers with: ``cfg.kernel`` where a step uses one
    (``overlap_icp`` with ``inner: point_to_plane``, ``open3d_icp``'s point-to-plane steps, and a
    plugin, which gets it in its options), else ``none`` (point-to-point and GICP steps take
    no kernel), so a record of the method says what ran. Pairs refined on the relief of rolling
    ground (``rough_ground_deg``, :func:`surface_match`) take none either way."""
    if cfg.method not in REGISTRATION_METHODS:  # a plugin
        return cfg.kernel
    uses = ((cfg.method == "overlap_icp" and cfg.inner == "point_to_plane")
            or (cfg.method == "open3d_icp" and OPEN3D_ESTIMATION == "point_to_plane"))
    return cfg.kernel if uses else "none"


def register(source: np.ndarray, target: np.ndarray, init: np.ndarray | None = None,
             cfg: RegistrationConfig | None = None, *, seed: int = 0,
             sigma: Callable[[np.ndarray], np.ndarray] | None = None,
             target_view: View | None = None,
             **overrides: Any) -> RegistrationResult:
    """Register ``source`` onto ``target`` starting from ``init`` (default identity).

    ``cfg`` is a :class:`roversim.config.RegistrationConfig` (default: the pipeline default;
    named ones: ``roversim.mapping.registration.presets``); keyword ``overrides`` change single
    keys, e.g. ``method="icp"`` or ``stopping={"max_iterations": 50}``. ``seed`` drives the
    random per-voxel thinning. ``sigma`` is the maps' error model, points of a map in its own
    frame -> per-point standard deviations (m), e.g. ``roversim.sensors.PointSigma`` of the
    camera; with ``weighting: stereo`` the icp / overlap_icp steps weight each pair by it
    (3D only); a plugin method gets it in its options. ``target_view`` is what the target
    map's camera could have seen, in the target frame (``LocalMap.view``); with ``boundary:
    target_view`` the built-in methods refine on the source's rock points inside it (cut at
    each start pose and again at the refined pose: a rock the target's range window or image
    edge cuts is seen whole by the source only, and its part with no counterpart pulls the
    pose). Bad option values raise ConfigError; a plugin that raises or returns something else
    than a pose raises PluginError.
    """
    c = resolve_config(cfg, overrides)
    seed = check_seed(seed)
    if sigma is not None and not callable(sigma):
        raise ValueError("sigma must be a function of (N, 3) points giving (N,) standard "
                         f"deviations, got {type(sigma).__name__}")
    T_given = None if init is None else rigid_pose(init, "init")
    refine = refiner(c, seed=seed, sigma=sigma)
    t_start = time.perf_counter()
    dims = 2 if c.dof == "2d" else 3
    if dims == 2:
        _check_planar(source, "source")
        _check_planar(target, "target")
    rng = np.random.Generator(np.random.PCG64(seed))
    raw_src, raw_tgt = as_points(source, dims), as_points(target, dims)
    _check_extent(raw_src, "source")
    _check_extent(raw_tgt, "target")
    src = voxel_sample(raw_src, c.voxel_m, rng)
    tgt = voxel_sample(raw_tgt, c.voxel_m, rng)
    if len(src) < 10 or len(tgt) < 10:
        raise TooFewPoints(f"too few points to register (source {len(src)}, target {len(tgt)})")
    T0 = project_dof(np.eye(4) if T_given is None else T_given, c.dof)
    thin_s = time.perf_counter() - t_start

    T_init, starts, init_score, peak_ratio = T0, [T0], None, float("nan")
    if c.initializer == "grid":
        # the least common area a grid answer needs: GRID_MIN_OVERLAP of the source's cells, or
        # less when the stations' spacing predicts less (low-overlap pairs must still score the
        # truth): the source's footprint over itself moved by odometry's translation (two maps
        # of one camera share their footprint; a straight drive keeps the heading), which the
        # yaw error the search is there to find does not change
        predicted = _common_fraction(src + T0[:3, 3], src)
        min_common = (GRID_MIN_OVERLAP if predicted >= GRID_LOW_OVERLAP
                      else min(GRID_MIN_OVERLAP, GRID_OVERLAP_FACTOR * predicted))
        g = grid_search(src, tgt, T0, resolution=GRID_RESOLUTION_M,
                        yaw_range_deg=c.grid.yaw_range_deg, yaw_step_deg=GRID_YAW_STEP_DEG,
                        max_offset_m=c.grid.max_offset_m, min_overlap=min_common,
                        coarse_resolution=GRID_COARSE_RESOLUTION_M,
                        coarse_step_deg=GRID_COARSE_STEP_DEG, dof=c.dof,
                        candidates=max(c.grid.candidates, SPARSE_CANDIDATES))
        T_init, starts, init_score, peak_ratio = g.T, [g.T, *g.alternatives], g.score, g.peak_ratio
    elif c.initializer == "fpfh_fgr":
        g = fpfh_fgr(src, tgt, T0, dof=c.dof)
        T_init, starts, init_score = g.T, [g.T], g.score
    init_s = time.perf_counter() - t_start

    t_mark = time.perf_counter()
    tree = build_tree(tgt)
    src_r, tgt_r, tree_r, refined_on = src, tgt, tree, "all"
    h = c.obstacles.min_height_m
    tilt, rolling = ground_shape(tgt) if h > 0 and dims == 3 else (0.0, 0.0)
    relief = (c.rough_ground_deg is not None and c.method in METHODS
              and rolling > c.rough_ground_deg)
    if relief:  # rolling ground: its relief constrains x, y and yaw; match the elevation models
        refine, refined_on = relief_refiner(c), "relief"
    elif h > 0 and dims == 3:
        # rocks from the raw maps, the ground from the thinned ones
        gm = c.obstacles.ground
        if gm == "auto":
            gm = "plane" if tilt > LEVEL_TILT_DEG else "quantile"
        s_o = voxel_sample(above_ground(raw_src, h, reference=src, method=gm), c.obstacles.voxel_m,
                           rng)
        t_o = voxel_sample(above_ground(raw_tgt, h, reference=tgt, method=gm), c.obstacles.voxel_m,
                           rng)
        if min(len(s_o), len(t_o)) >= MIN_OBSTACLE_POINTS:
            src_r, tgt_r, tree_r, refined_on = s_o, t_o, build_tree(t_o), "obstacles"
        elif c.initializer != "none":
            # too few rocks on level ground: refining on the whole maps slides to the footprint
            # coincidence (docs/registration.md), so the initialiser's answer stands; the
            # verdict is judged on the rocks there are (or the whole maps)
            refined_on = "init"
            if min(len(s_o), len(t_o)) >= MIN_VERDICT_POINTS:
                src_r, tgt_r, tree_r = s_o, t_o, build_tree(t_o)
    weights = None
    if sigma is not None and c.weighting == "stereo" and dims == 3:
        weights = PairWeights(_sigmas(sigma, src_r), _sigmas(sigma, tgt_r), WEIGHT_FLOOR_M)
    inp = RefineInput(src_r, tgt_r, tree_r, dims, weights)
    # a few rocks: a wrong yaw peak wins the grid often; refine from the runners-up too
    sparse = refined_on == "obstacles" and min(len(src_r), len(tgt_r)) < SPARSE_ROCK_POINTS
    starts = starts[:max(c.grid.candidates, SPARSE_CANDIDATES if sparse else 1)]
    if refined_on == "obstacles" and c.initializer == "grid":
        # two rocks seen by both maps fix the heading the grid may miss: the best rock-pair
        # pose joins the starts, and the refined inliers choose (CONSTELLATION_CANDIDATES)
        starts = starts + constellation_candidates(
            src_r, tgt_r, T0, yaw_range_deg=c.grid.yaw_range_deg,
            max_offset_m=c.grid.max_offset_m, count=CONSTELLATION_CANDIDATES)
    inputs = [inp] * len(starts)
    if refined_on == "init":
        refined = [Refinement(starts[0], 0, True)]
    elif (refined_on == "obstacles" and c.method in METHODS and c.boundary == "target_view"
            and target_view is not None):
        pairs = [_refine_in_view(refine, inp, T_s, target_view) for T_s in starts]
        refined, inputs = [p[0] for p in pairs], [p[1] for p in pairs]
    else:
        refined = [refine(inp, T_s) for T_s in starts]
    k = 0
    if len(refined) > 1:  # tell the candidates apart by their inliers after refinement
        inliers = [int(np.isfinite(nearest(tree_r, src_r @ r.T[:3, :3].T + r.T[:3, 3],
                                           CANDIDATE_RADIUS_M)[0]).sum()) for r in refined]
        k = int(np.argmax(inliers))
        if k and _same_basin(refined[k].T, refined[0].T):
            k = 0  # a runner-up that refined into the winner's basin only moved within it
    best = refined[k]
    T = best.T
    # the kept fraction of rock points is not the maps' overlap
    own_overlap = None if src_r is not src else best.own_overlap
    refine_s = time.perf_counter() - t_mark
    moved = src @ T[:3, :3].T + T[:3, 3]
    d, _ = nearest(tree, moved, OVERLAP_RADIUS_M)
    ok = np.isfinite(d)
    rmse = float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else float("inf")
    overlap = float(ok.mean()) if own_overlap is None else float(own_overlap)
    all_cells = _cells(moved)
    kept_cells = _cells(moved[ok]) if ok.any() else np.zeros(0, np.int64)
    normals_s = refine.normals_s
    # the one place the result's verdict is decided: a plugin's own, else roversim's
    judged = (src_r, tgt_r, tree_r)
    if best.verdict is None and refined_on == "relief":  # whole maps: judged on 10 cm voxels
        t_v = voxel_sample(tgt_r, RELIEF_VOXEL_M, rng)
        judged = (voxel_sample(src_r, RELIEF_VOXEL_M, rng), t_v, build_tree(t_v))
    verdict = best.verdict or assess(*judged, T, peak_ratio, dims)
    return RegistrationResult(T, overlap, len(kept_cells) / max(len(all_cells), 1),
                              int(best.iterations), rmse, bool(best.converged), c.method,
                              c.initializer, T_init, time.perf_counter() - t_start,
                              refined_on=refined_on,
                              refine_points=(len(inputs[k].source), len(tgt_r)),
                              points=(len(src), len(tgt)), init_score=init_score, candidate=k,
                              rounds=best.rounds,
                              timings=Timings(thin_s, init_s, normals_s, refine_s),
                              verdict=verdict)


_NORMALS_MEMO: OrderedDict[tuple, np.ndarray] = OrderedDict()
NORMALS_MEMO_SIZE = 8


def _verdict_normals(target: np.ndarray, tree: NNTree, dims: int) -> np.ndarray:
    """The target's normals for the verdict (planar scans: in-plane normals), remembered by
    the points' content for the last few targets: a study registers every initial error of a
    station against the same target map, and the normals were a sixth of such a trial."""
    t = np.ascontiguousarray(target)
    key = (hashlib.blake2b(t.tobytes(), digest_size=16).digest(), t.shape, t.dtype.str, dims)
    hit = _NORMALS_MEMO.get(key)
    if hit is None:
        hit = estimate_normals(target, tree, NORMALS_K, dims)
        hit.setflags(write=False)
        _NORMALS_MEMO[key] = hit
        while len(_NORMALS_MEMO) > NORMALS_MEMO_SIZE:
            _NORMALS_MEMO.popitem(last=False)
    else:
        _NORMALS_MEMO.move_to_end(key)
    return hit


def assess(source: np.ndarray, target: np.ndarray, tree: NNTree, T: np.ndarray,
           peak_ratio: float = float("nan"), dims: int = 3) -> Verdict:
    """The confidence verdict of pose ``T`` on the (N, 3) points it was refined on
    (``roversim.mapping.registration.verdict``): point-to-plane observability over the pairs
    within ``CANDIDATE_RADIUS_M``, the initialiser's peak ratio, the inlier fraction; planar
    scans (``dims`` 2) solve x, y and yaw only."""
    if not np.all(np.isfinite(T)):
        return decide(observability(source[:0], target, np.zeros((0, 3)), np.zeros(0),
                                    np.zeros(0, np.int64), CANDIDATE_RADIUS_M), peak_ratio,
                      finite=False)
    moved = source @ T[:3, :3].T + T[:3, 3]
    d, idx = nearest(tree, moved, CANDIDATE_RADIUS_M)
    normals = _verdict_normals(target, tree, dims)
    return decide(observability(moved, target, normals, d, idx, CANDIDATE_RADIUS_M), peak_ratio,
                  axes=("x", "y", "yaw") if dims == 2 else AXES)


class _Normals:
    """The target's normals (and, for the cleaner choice, the source's) of one set of maps,
    estimated on the first call and reused by every start from the same maps."""

    def __init__(self, c: RegistrationConfig) -> None:
        self.cleaner = CLEANER_NORMALS and c.method == "overlap_icp"
        self._inp: RefineInput | None = None  # held, so the identity test below is sound
        self._value: tuple[np.ndarray, CleanerNormals | None] = (np.zeros((0, 3)), None)
        self.seconds = 0.0

    def __call__(self, inp: RefineInput) -> tuple[np.ndarray, CleanerNormals | None]:
        if inp is not self._inp:
            t0 = time.perf_counter()
            normals, t_var = estimate_normals(inp.target, inp.tree, NORMALS_K, inp.dims,
                                              with_variation=True)
            cleaner = None
            if self.cleaner:
                s_n, s_var = estimate_normals(inp.source, build_tree(inp.source), NORMALS_K,
                                              inp.dims, with_variation=True)
                cleaner = CleanerNormals(s_n, s_var, t_var)
            self._inp, self._value = inp, (normals, cleaner)
            self.seconds = time.perf_counter() - t0
        return self._value


class Refiner:
    """A method chosen once from the config (:func:`refiner`): call it with the maps and a
    start pose; ``normals_s`` is the time its normals took (0 when it needs none)."""

    def __init__(self, run: Callable[[RefineInput, np.ndarray], Refinement],
                 normals: _Normals | None = None) -> None:
        self._run, self._normals = run, normals

    def __call__(self, inp: RefineInput, T0: np.ndarray) -> Refinement:
        return self._run(inp, T0)

    @property
    def normals_s(self) -> float:
        return 0.0 if self._normals is None else self._normals.seconds


def relief_refiner(c: RegistrationConfig) -> Refiner:
    """Rolling ground, from the initialiser's pose: least-squares matching of the source's cell
    heights to the target's elevation model (``surface_match``; x, y, z and yaw, the maps
    levelled). Tuning pairs (seed 2027, 30 stations x 2 errors per condition): fBm 3 deg 54 ->
    58 of 60, craters 45 -> 56, fBm 8 deg on four sites 229 -> 237 of 240, against GICP on
    10 cm voxels (0.3 then 0.1 m), which the cameras' shared sampling pattern biased in yaw."""

    def relief(inp: RefineInput, T0: np.ndarray) -> Refinement:
        r = surface_match(inp.source, inp.target, project_dof(T0, c.dof))
        return Refinement(project_dof(r.T, c.dof), r.iterations, r.converged)
    return Refiner(relief)


def refiner(c: RegistrationConfig, *, seed: int = 0,
            sigma: Callable[[np.ndarray], np.ndarray] | None = None) -> Refiner:
    """The refinement ``c.method`` stands for: the one place a method name becomes code.
    ``seed`` and ``sigma`` reach a plugin through its :class:`PluginOptions`."""
    s = c.stopping
    if c.method not in METHODS:  # validated by the config: a plugin that loads
        fn = plugins.load(c.method)
        options = PluginOptions(c, int(seed), sigma, c.dof)

        def plugin(inp: RefineInput, T0: np.ndarray) -> Refinement:
            a = call_plugin(fn, c.method, inp.source, inp.target, T0, options)
            return Refinement(project_dof(a.transform, c.dof), a.iterations, True,
                              verdict=a.verdict)
        return Refiner(plugin)
    if c.method == "icp":
        def icp(inp: RefineInput, T0: np.ndarray) -> Refinement:
            r = iterate(inp.source, inp.target, inp.tree, T0, step="point_to_point",
                        max_distance=MAX_CORRESPONDENCE_M, dof=c.dof,
                        max_iterations=s.max_iterations, tol_m=s.tolerance_m,
                        weights=inp.weights)
            return Refinement(r.T, r.iterations, r.converged)
        return Refiner(icp)
    if c.method == "overlap_icp":
        normals = _Normals(c)
        stop = Stopping(s.max_iterations, s.max_rounds, s.tolerance_m)

        def overlap(inp: RefineInput, T0: np.ndarray) -> Refinement:
            n, cleaner = normals(inp) if c.inner == "point_to_plane" else (None, None)
            o = overlap_icp(inp.source, inp.target, T0, thresholds=tuple(c.overlap_thresholds_m),
                            inner=c.inner, kernel=c.kernel, dof=c.dof, stopping=stop,
                            register_full_first=c.register_full_first,
                            target_tree=inp.tree, normals=n, estimate_radius=OVERLAP_RADIUS_M,
                            cleaner=cleaner, weights=inp.weights)
            return Refinement(o.T, o.iterations, o.converged, o.overlap, o.rounds)
        return Refiner(overlap, normals)
    if c.method == "trimmed_icp":
        def trimmed(inp: RefineInput, T0: np.ndarray) -> Refinement:
            r, xi = trimmed_icp(inp.source, inp.target, T0, tree=inp.tree,
                                xi_min=TRIMMED_MIN_OVERLAP, lam=TRIMMED_LAMBDA, dof=c.dof,
                                max_iterations=s.max_iterations, tol_m=s.tolerance_m,
                                max_distance=MAX_CORRESPONDENCE_M)
            return Refinement(r.T, r.iterations, r.converged, xi)
        return Refiner(trimmed)
    if c.method == "open3d_icp":
        normals = _Normals(c)

        def o3d_icp(inp: RefineInput, T0: np.ndarray) -> Refinement:
            n = normals(inp)[0] if OPEN3D_ESTIMATION == "point_to_plane" else None
            r = open3d_icp(inp.source, inp.target, T0, schedule=SCHEDULE_M,
                           estimation=OPEN3D_ESTIMATION, kernel=c.kernel, dof=c.dof,
                           max_iterations=s.max_iterations, normals=n)
            return Refinement(r.T, r.iterations, True)
        return Refiner(o3d_icp, normals)
    if c.method == "gicp":
        def gicp(inp: RefineInput, T0: np.ndarray) -> Refinement:
            r = gicp_schedule(inp.source, inp.target, T0, SCHEDULE_M,
                              max_iterations=s.max_iterations, dof=c.dof, voxel_m=c.voxel_m,
                              tol_m=s.tolerance_m)
            return Refinement(r.T, r.iterations, r.converged)
        return Refiner(gicp)
    # unreachable: the config validates the name
    raise ConfigError("unknown method", key="registration.method", value=c.method,
                      allowed=", ".join(METHODS))
