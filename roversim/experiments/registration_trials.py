"""Registration trials: the study's Monte Carlo unit (NOTES.md sections 3-4).

A task is one (shape, terrain, station): a Surveyor field drawn for terrain k (the same rock
positions and sizes for every shape, only the shape changes), a station drawn uniformly in the
field less a margin with a random heading, and a second station straight ahead at the spacing
that gives the study's overlap (70 %). The pair of local maps is captured once (3D: the mast
stereo camera; 2D: a planar range scan) and registered from every initial error by every
method. Each initial error is a yaw drawn from the study's list and a translation uniform in
+/-D per horizontal axis, applied to the second map's true pose as odometry would be wrong;
registration starts there and is scored against the truth (``roversim.mapping.metrics``).

Method names in ``study.methods`` are the registration presets
(``roversim.mapping.registration.presets``) on the scenario's ``registration`` section:
``study`` (the study's own method exactly), ``default`` (the section as it is), or a method of
``roversim.mapping.registration.METHODS`` started from odometry, optionally with a global
initialiser: ``gicp``, ``overlap_icp+grid``, ``open3d_icp+fpfh_fgr``; or a user's plugin,
``package.module:function`` (optionally ``+grid``) or an entry point's name. A trial whose
registration raises (a plugin's :class:`roversim.errors.PluginError` too) is recorded as an error
row and the study goes on.

A condition matrix (``study.conditions``) crosses all of this with named conditions, each the
scenario's terrain and camera changed by a few keys (site, ground, craters, rock sizes and
heights, resolution, range, noise ...), the study's per-trial keys (map kind, initial error,
overlap, attitude, rocks in view) and optionally its own method: the condition is the outermost
index, and condition c's terrain k is drawn from the same seed as every other condition's (only
the condition's keys change it), so conditions are compared on paired draws. With
``study.rocks_in_view: N`` the field is N rocks placed uniformly over the cells both stations'
flat-ground footprints cover (the same for every shape), on the terrain's ground. Every row
carries the registration's confidence verdict and its evidence
(``roversim.mapping.registration.verdict``), what the scene offered (3D: ``rocks_in_both``, the
rocks both maps see, ``roversim.experiments.pairs.rocks_in_both``), and two outcomes:
``success`` (under 5 cm and 0.5 deg) and ``success_translation`` (under 5 cm, the study's own criterion).
"""

from __future__ import annotations

import math
import time
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from roversim.config import (
    CameraConfig,
    ConditionConfig,
    RegistrationConfig,
    Scenario,
    StudyConfig,
    TerrainConfig,
    first_error,
)
from roversim.errors import ConfigError
from roversim.experiments.pairs import BASE_HEIGHT_M, make_pair, pair_spacing, rocks_in_both
from roversim.experiments.trials import Task, TrialSpec
from roversim.geometry import invert, pose
from roversim.io import write_json
from roversim.mapping.ground_filter import above_ground
from roversim.mapping.metrics import SUCCESS_ERROR_M, is_success, pose_error
from roversim.mapping.registration import preset, register
from roversim.mapping.registration.correspondences import as_points, voxel_sample
from roversim.mapping.stations import cell_corners, flat_ground_points, observed_cells
from roversim.report.registration_study import write_registration_report
from roversim.report.trial_figs import plot_trial
from roversim.rng import derive_seed, generator
from roversim.sensors.camera import CameraModel
from roversim.sensors.embree import EmbreeCaster
from roversim.sensors.planar_scan import PlanarScanner, disc_overlap, spacing_for_disc_overlap
from roversim.terrain.field import RockField, field_with_rocks_at, generate_field

COLUMNS = ["trial_id", "condition", "shape", "terrain_id", "station_id", "error_id", "method", "seed",
           "station_x_m", "station_y_m", "heading_rad", "spacing_m", "init_dx_m", "init_dy_m",
           "init_dyaw_deg", "init_error_m", "final_error_m", "final_yaw_error_deg", "success",
           "success_translation",
           "converged", "iterations", "overlap_estimated", "overlap_true", "rmse_m", "n_source",
           "n_target", "seconds", "verdict", "verdict_std_x_m", "verdict_std_y_m",
           "verdict_std_yaw_deg", "verdict_peak_ratio", "verdict_inlier_fraction", "rocks_in_both",
           "error"]


# --------------------------------------------------------------------------------------------
# enumeration (the protocol of roversim.experiments.study): condition x shape x terrain x
# station x initial error x method, method innermost

def columns(scen: Scenario) -> list[str]:
    return list(COLUMNS)


def _conditions(scen: Scenario) -> list[str]:
    return [c.name for c in scen.study.conditions] or [""]


def trial_count(scen: Scenario) -> int:
    s = scen.study
    return (len(_conditions(scen)) * len(s.shapes) * s.terrains * s.stations_per_terrain
            * s.errors_per_station * len(s.methods))


def trial_spec(scen: Scenario, trial_id: int) -> TrialSpec:
    """Decode a trial id (range-checked by ``study.trial_spec``)."""
    s = scen.study
    rest, m = divmod(trial_id, len(s.methods))
    rest, e = divmod(rest, s.errors_per_station)
    rest, st = divmod(rest, s.stations_per_terrain)
    rest, te = divmod(rest, s.terrains)
    c, sh = divmod(rest, len(s.shapes))
    cond = _conditions(scen)[c]
    shape, method = s.shapes[sh], s.methods[m]
    if cond:  # a condition's one rock shape / method replaces the study's (single) one
        cc = next(x for x in s.conditions if x.name == cond)
        shape = cc.terrain.get("shapes", [shape])[0]
        method = cc.method or method
    return TrialSpec(trial_id, shape, te, st, e, method, cond)


def run_order(scen: Scenario) -> list[int]:
    """(terrain, station) blocks in id order; within a block each initial error in turn for
    every condition, shape and method (see ``roversim.experiments.study``): a study cut short
    has the same stations in every condition."""
    s = scen.study
    C, S, T, ST, E, M = (len(_conditions(scen)), len(s.shapes), s.terrains,
                         s.stations_per_terrain, s.errors_per_station, len(s.methods))
    return [((((c * S + sh) * T + te) * ST + st) * E + e) * M + m
            for te in range(T) for st in range(ST) for e in range(E)
            for c in range(C) for sh in range(S) for m in range(M)]


def task_key(spec: TrialSpec) -> tuple[str, str, int, int]:
    """Trials of one (condition, shape, terrain, station) share a captured pair of maps."""
    return (spec.condition, spec.shape, spec.terrain_id, spec.station_id)


def make_task(scenario: dict[str, Any], spec: TrialSpec) -> Task:
    return Task(scenario, spec.shape, spec.terrain_id, spec.station_id,
                condition=spec.condition)


def _merged(base: dict[str, Any], change: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in change.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def condition_scenario(scen: Scenario, name: str) -> Scenario:
    """The scenario a condition's trials run on: its terrain, camera and study keys merged into
    the scenario's, its overlap, attitude and method in place of the study's ("" = the scenario
    itself). A bad key or value raises ConfigError naming e.g.
    ``study.conditions.<name>.terrain.<key>``."""
    if not name:
        return scen
    c: ConditionConfig = next(c for c in scen.study.conditions if c.name == name)
    pre = f"study.conditions.{name}."
    try:
        terrain = TerrainConfig.model_validate(_merged(scen.terrain.model_dump(), c.terrain))
    except ValidationError as e:
        raise first_error(e, TerrainConfig, prefix=pre + "terrain.") from None
    try:
        camera = CameraConfig.model_validate(_merged(scen.camera.model_dump(), c.camera))
    except ValidationError as e:
        raise first_error(e, CameraConfig, prefix=pre + "camera.") from None
    change = dict(c.study)
    if c.overlap is not None:
        change["overlap"] = c.overlap
    if c.attitude is not None:
        change["attitude"] = c.attitude
    if c.method is not None:
        change["methods"] = [c.method]
    try:
        study = StudyConfig.model_validate(_merged(scen.study.model_dump(), change))
    except ValidationError as e:
        raise first_error(e, StudyConfig, prefix=pre + "study.") from None
    return scen.model_copy(update={"terrain": terrain, "camera": camera, "study": study})


TIMING_COLUMNS = ("seconds",)
# measurement stations are drawn at least this far inside the field (at most 45 % of a side),
# so a 6 m camera footprint or a 10 m scan around them stays on the rock field (formerly the
# key ``study.station_margin_m``, never set by a scenario or test)
STATION_MARGIN_M = 10.0
# range noise of the 2D study's planar scanner: 5 mm, a laser scanner's order of magnitude (the
# study gives none); formerly the key ``study.scan_sigma_m``, set only to this value
SCAN_SIGMA_M = 0.005


def method_config(scen: Scenario, name: str) -> RegistrationConfig:
    """The registration configuration a study method name stands for: the preset ``name`` on
    the scenario's ``registration`` section, planar for ``study.dims: 2d``."""
    try:
        return preset(name, scen.registration, dims=scen.study.dims)
    except ConfigError as e:
        if e.key != "registration.preset":  # a bad registration section: its own message
            raise
        raise ConfigError(e.message, key="study.methods", value=name,
                          allowed=e.allowed) from None


def validate(scen: Scenario) -> None:
    """Fail early, with one line, on a study the trials cannot run (each condition's own
    scenario checked as a whole; keys named under ``study.conditions.<name>``)."""
    for m in scen.study.methods:
        method_config(scen, m)
    pair = scen.study.compare_shapes
    if pair is not None and (pair[0] == pair[1] or not set(pair) <= set(scen.study.shapes)):
        raise ConfigError("the shapes to compare are two different shapes the study runs",
                          key="study.compare_shapes", value=list(pair),
                          allowed="two of study.shapes (" + ", ".join(scen.study.shapes) + ")")
    for c in scen.study.conditions:
        shapes = c.terrain.get("shapes")
        if shapes is not None and (not isinstance(shapes, list) or len(shapes) != 1
                                   or len(scen.study.shapes) != 1):
            raise ConfigError("a condition names one rock shape, in a study of one shape",
                              key=f"study.conditions.{c.name}.terrain.shapes", value=shapes,
                              allowed="a list of one shape, with study.shapes of one")
        if c.method is not None:
            if len(scen.study.methods) != 1:
                raise ConfigError("a condition names one method, in a study of one method",
                                  key=f"study.conditions.{c.name}.method", value=c.method,
                                  allowed="a method, with study.methods of one")
            try:
                method_config(scen, c.method)
            except ConfigError as e:
                raise ConfigError(e.message, key=f"study.conditions.{c.name}.method",
                                  value=c.method, allowed=e.allowed) from None
    for name in _conditions(scen):
        _validate_study(condition_scenario(scen, name).study,
                        f"study.conditions.{name}." if name else "study.")


def _validate_study(s: StudyConfig, prefix: str) -> None:
    """The cross-key rules of one (condition's) study section."""
    at = "study." if prefix == "study." else prefix + "study."
    if s.raw_maps and (s.dims == "2d" or s.obstacle_min_height_m > 0 or s.map_voxel_m is not None):
        raise ConfigError("raw maps go to the registration as captured: no planar scans, no "
                          "study-side ground filter or thinning", key=at + "raw_maps",
                          value=True, allowed="false, or dims: 3d with obstacle_min_height_m: 0 "
                          "and map_voxel_m: null")
    if s.dims == "2d" and s.attitude == "terrain":
        raise ConfigError("a planar scan has no attitude to take from the terrain",
                          key=at + "attitude", value="terrain", allowed="level for dims: 2d")
    if s.dims == "2d" and s.obstacle_min_height_m > 0:
        raise ConfigError("the ground filter needs 3D maps; planar scans have no ground",
                          key=at + "obstacle_min_height_m", value=s.obstacle_min_height_m,
                          allowed="0 for dims: 2d")
    if s.dims == "2d" and s.rocks_in_view is not None:
        raise ConfigError("rocks in view are placed in the camera footprints' overlap (3D)",
                          key=at + "rocks_in_view", value=s.rocks_in_view,
                          allowed="null for dims: 2d")


def _terrain_field(scen: Scenario, shape: str, terrain_id: int):  # noqa: ANN202

    tc = scen.terrain.model_copy(update={"shapes": [shape]})
    return generate_field(tc, derive_seed(scen.seed, "terrain", terrain_id))


def _station(scen: Scenario, terrain_id: int, station_id: int) -> tuple[float, float, float]:
    """The first station (uniform in the field less the margin) and its heading."""
    rng = generator(scen.seed, "station", terrain_id, station_id)
    ax, ay = (float(v) for v in scen.terrain.area_m)
    m = min(STATION_MARGIN_M, 0.45 * ax, 0.45 * ay)
    return float(rng.uniform(m, ax - m)), float(rng.uniform(m, ay - m)), float(rng.uniform(-math.pi, math.pi))


@lru_cache(maxsize=16)
def _spacing_3d(camera_json: str, overlap: float) -> float:
    return pair_spacing(CameraConfig.model_validate_json(camera_json), overlap)


VIEW_CELL_M = 0.1  # the overlap's cells (the study's 10 cm, as ``roversim.mapping.stations``)


@lru_cache(maxsize=16)
def _common_cells(camera_json: str, spacing_m: float) -> np.ndarray:
    """Lower-left corners (base frame of the first station, x ahead) of the 10 cm cells both
    stations' flat-ground footprints cover."""
    model = CameraModel.from_config(CameraConfig.model_validate_json(camera_json))
    pts = flat_ground_points(model, BASE_HEIGHT_M)
    first = observed_cells(pts, VIEW_CELL_M)
    second = observed_cells(pts + [spacing_m, 0.0, 0.0], VIEW_CELL_M)
    return cell_corners(np.intersect1d(first, second, assume_unique=True), VIEW_CELL_M)


def _field_in_view(scen: Scenario, task: Task, station: tuple[float, float, float],
                   spacing_m: float) -> RockField:
    """``study.rocks_in_view`` rocks placed uniformly over the two footprints' overlap (the same
    positions and sizes for every shape), on the terrain's ground, and no other rock."""
    cells = _common_cells(scen.camera.model_dump_json(), spacing_m)
    rng = generator(scen.seed, "rocks_in_view", task.terrain_id, task.station_id)
    n = int(scen.study.rocks_in_view)
    local = cells[rng.integers(0, len(cells), n)] + rng.uniform(0.0, VIEW_CELL_M, (n, 2))
    x0, y0, heading = station
    c, s_ = math.cos(heading), math.sin(heading)
    x = x0 + c * local[:, 0] - s_ * local[:, 1]
    y = y0 + s_ * local[:, 0] + c * local[:, 1]
    tc = scen.terrain.model_copy(update={"shapes": [task.shape]})
    return field_with_rocks_at(tc, derive_seed(scen.seed, "terrain", task.terrain_id), x, y)


def capture_pair(scen: Scenario, task: Task) -> dict[str, Any]:
    """The task's two local maps and their true relative pose ``T_target_source``."""

    x0, y0, heading = _station(scen, task.terrain_id, task.station_id)
    noise_rng = generator(scen.seed, "noise", task.shape, task.terrain_id, task.station_id,
                          *([task.condition] if task.condition else []))
    s = scen.study
    if s.dims == "3d":
        spacing = _spacing_3d(scen.camera.model_dump_json(), s.overlap)
        field = (_terrain_field(scen, task.shape, task.terrain_id) if s.rocks_in_view is None
                 else _field_in_view(scen, task, (x0, y0, heading), spacing))
        pr = make_pair(field, scen.camera, noise_rng, target_overlap=s.overlap, spacing_m=spacing,
                       yaw_error_deg=0.0, offset_m=0.0, station_xy=(x0, y0), heading_rad=heading,
                       attitude=s.attitude)
        return {"source": pr.source_points, "target": pr.target_points, "T_true": pr.T_true,
                "overlap_true": pr.overlap_true, "spacing": spacing, "station": (x0, y0, heading),
                "rocks_in_both": rocks_in_both(field, pr), "target_view": pr.target.view}

    spacing = spacing_for_disc_overlap(s.overlap, s.scan_max_range_m)
    field = _terrain_field(scen, task.shape, task.terrain_id)
    x1, y1 = x0 + spacing * math.cos(heading), y0 + spacing * math.sin(heading)
    local = field.around(0.5 * (x0 + x1), 0.5 * (y0 + y1), s.scan_max_range_m + spacing)
    V, F, _ = local.scene_mesh()
    scanner = PlanarScanner(EmbreeCaster(V, F), s.scan_rays, s.scan_height_m, s.scan_max_range_m,
                            sigma_m=SCAN_SIGMA_M)
    Tt = pose(x0, y0, float(field.ground.height_at(x0, y0)), yaw=heading)
    Ts = pose(x1, y1, float(field.ground.height_at(x1, y1)), yaw=heading)
    return {"source": scanner.scan(Ts, noise_rng), "target": scanner.scan(Tt, noise_rng),
            "T_true": invert(Tt) @ Ts, "overlap_true": disc_overlap(spacing, s.scan_max_range_m),
            "spacing": spacing, "station": (x0, y0, heading)}


def thinned(scen: Scenario, task: Task, pair: dict[str, Any], voxel_m: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """The maps every method of the task registers: the obstacle points only when
    ``study.obstacle_min_height_m`` > 0, thinned to one random point per ``voxel_m`` voxel.

    The study's obstacle maps keep the level-quantile ground of its Table 1 (flat fields), so
    the study's own method stays as it was. Done once per task and voxel size (``register``
    would thin again on every trial, a sixth of a Table 1 trial's time); the draw depends only
    on the task's indices, so every trial, method and worker count sees the same points.
    """

    cache = pair.setdefault("thinned", {})
    if voxel_m not in cache:
        dims = 2 if scen.study.dims == "2d" else 3
        h = scen.study.obstacle_min_height_m
        rng = generator(scen.seed, "thin", task.shape, task.terrain_id, task.station_id,
                        int(round(voxel_m * 1e6)))
        cache[voxel_m] = tuple(
            voxel_sample(above_ground(as_points(pair[k], dims), h, method="quantile") if h > 0 else
                         as_points(pair[k], dims), voxel_m, rng)
            for k in ("source", "target"))
    return cache[voxel_m]


def initial_error(scen: Scenario, spec: TrialSpec) -> tuple[float, float, float]:
    """(yaw rad, dx m, dy m) for this trial's error index (shared by every method and shape)."""
    s = scen.study
    rng = generator(scen.seed, "error", spec.terrain_id, spec.station_id, spec.error_id)
    yaw = math.radians(float(s.yaw_errors_deg[int(rng.integers(0, len(s.yaw_errors_deg)))]))
    dx, dy = (float(v) for v in rng.uniform(-s.translation_error_m, s.translation_error_m, 2))
    return yaw, dx, dy


def perturbed(T_true: np.ndarray, yaw: float, dx: float, dy: float) -> np.ndarray:
    """The initial guess: the source turned about its own vertical axis by ``yaw`` and shifted
    by (dx, dy) in the target frame, as odometry would misplace it."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.array(T_true, float)
    T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ T[:3, :3]
    T[0, 3] += dx
    T[1, 3] += dy
    return T


def _row(scen: Scenario, task: Task, spec: TrialSpec, pair: dict[str, Any] | None,
         err: tuple[float, float, float]) -> dict[str, Any]:
    yaw, dx, dy = err
    st = pair["station"] if pair else (math.nan, math.nan, math.nan)
    return {"trial_id": spec.trial_id, "condition": spec.condition, "shape": spec.shape,
            "terrain_id": spec.terrain_id,
            "station_id": spec.station_id, "error_id": spec.error_id, "method": spec.method,
            "seed": task.trial_seed(spec), "station_x_m": st[0], "station_y_m": st[1],
            "heading_rad": st[2], "spacing_m": pair["spacing"] if pair else math.nan,
            "init_dx_m": dx, "init_dy_m": dy, "init_dyaw_deg": round(math.degrees(yaw), 9),
            "init_error_m": math.hypot(dx, dy), "overlap_true": pair["overlap_true"] if pair else math.nan,
            "n_source": len(pair["source"]) if pair else 0,
            "n_target": len(pair["target"]) if pair else 0, "verdict": "",
            "verdict_std_x_m": math.nan, "verdict_std_y_m": math.nan,
            "verdict_std_yaw_deg": math.nan, "verdict_peak_ratio": math.nan,
            "verdict_inlier_fraction": math.nan,
            "rocks_in_both": pair.get("rocks_in_both", "") if pair else "", "error": ""}


def register_trial(scen: Scenario, task: Task, spec: TrialSpec, pair: dict[str, Any]
                   ) -> tuple[dict[str, Any], Any]:
    """Register one trial; returns its row and the registration result."""
    err = initial_error(scen, spec)
    row = _row(scen, task, spec, pair, err)
    init = perturbed(pair["T_true"], *err)
    t0 = time.perf_counter()
    cfg = method_config(scen, spec.method)
    if scen.study.raw_maps:  # as the pipeline registers: register() thins and filters itself
        source, target = as_points(pair["source"], 3), as_points(pair["target"], 3)
    else:
        voxel = cfg.voxel_m if scen.study.map_voxel_m is None else scen.study.map_voxel_m
        source, target = thinned(scen, task, pair, voxel)
        update: dict[str, Any] = {"voxel_m": 0.0}
        if scen.study.obstacle_min_height_m > 0:  # already obstacle points: do not filter twice
            update["obstacles"] = cfg.obstacles.model_copy(update={"min_height_m": 0.0})
        cfg = cfg.model_copy(update=update)
    res = register(source, target, init, cfg, seed=task.trial_seed(spec) % (2 ** 32),
                   target_view=pair.get("target_view"))
    pe = pose_error(res.transform, pair["T_true"])
    row.update({"final_error_m": pe.error_m, "final_yaw_error_deg": pe.yaw_error_deg,
                "success": is_success(pe),
                "success_translation": pe.error_m < SUCCESS_ERROR_M,
                "converged": bool(res.converged), "iterations": int(res.iterations),
                "overlap_estimated": float(res.overlap_ratio), "rmse_m": float(res.rmse_m),
                "n_source": len(source), "n_target": len(target),
                "seconds": time.perf_counter() - t0})
    v = res.verdict
    if v is not None:
        row.update({"verdict": v.label(), "verdict_std_x_m": v.std_x_m,
                    "verdict_std_y_m": v.std_y_m, "verdict_std_yaw_deg": v.std_yaw_deg,
                    "verdict_peak_ratio": v.peak_ratio,
                    "verdict_inlier_fraction": v.inlier_fraction})
    return row, res


def run_task(scen: Scenario, task: Task) -> list[dict[str, Any]]:
    """Capture the task's pair once, then register every trial of it."""
    t0 = time.perf_counter()
    scen = condition_scenario(scen, task.condition)
    pair = capture_pair(scen, task)
    share = (time.perf_counter() - t0) / max(1, len(task.trials))
    rows = []
    for spec in task.trials:
        try:
            row, _ = register_trial(scen, task, spec, pair)
            row["seconds"] += share
        except Exception as e:  # noqa: BLE001 - one failed trial must not lose the others
            row = failed_row(scen, task, spec, f"{type(e).__name__}: {e}", share, pair)
        rows.append(row)
    return rows


def failed_row(scen: Scenario, task: Task, spec: TrialSpec, message: str, seconds: float,
               pair: dict[str, Any] | None = None) -> dict[str, Any]:
    """A trial that raised: recorded with its error, counted as a failure."""
    row = _row(scen, task, spec, pair, initial_error(scen, spec))
    row.update({"final_error_m": math.nan, "final_yaw_error_deg": math.nan, "success": False,
                "success_translation": False,
                "converged": False, "iterations": 0, "overlap_estimated": math.nan,
                "rmse_m": math.nan, "seconds": seconds, "error": message.replace("\n", " ")[:800]})
    return row


def write_report(scen: Scenario, out: Path, rows: list[dict[str, str]]) -> dict[str, Any]:
    return write_registration_report(scen, out, rows, trial_count(scen))


def rerun_trial(scen: Scenario, spec: TrialSpec, out: Path) -> dict[str, Any]:
    """Rerun one trial alone; write ``trial.json`` and ``trial.png`` (maps before / after)."""

    task = Task(scen.model_dump(mode="json"), spec.shape, spec.terrain_id, spec.station_id, [spec],
                condition=spec.condition)
    scen = condition_scenario(scen, spec.condition)
    pair = capture_pair(scen, task)
    row, res = register_trial(scen, task, spec, pair)
    write_json(out / "trial.json", row)
    plot_trial(pair, perturbed(pair["T_true"], *initial_error(scen, spec)), res.transform,
               out / "trial.png", f"trial {spec.trial_id}: {spec.shape}, {spec.method}: "
               f"error {100 * row['final_error_m']:.1f} cm, {row['final_yaw_error_deg']:.2f} deg")
    return row
