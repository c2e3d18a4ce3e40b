"""Traversal trials: whole drives in the sweep machinery (``study.kind: traversal``).

A trial is one (axis combination, seed, method). The combinations are the cross product of
``traversal_study.axes`` (first axis outermost); trials are numbered combination x seed x method,
method innermost. Trials sharing (combination, seed) form one task: the field is built, the
rover drives with physics and slip and captures its local maps once (``roversim.experiments.
traversal.drive``), and every method places the same maps: ``none`` with odometry alone, the
others by registering each map onto the previous one (``register_maps``). So the comparison with
and without registration is paired, one row per (drive, method).

Run order (``run_order``; ``--trials N`` runs its first N): seed 0 of every combination, then
seed 1 of every combination, and so on, each drive's methods together. So the first
``combinations x methods`` trials hold every combination and every method, one drive each.

Random inputs: the trial's scenario takes the seed ``derive_seed(study seed, "traversal",
seed_id)``, from which the field, the start pose, the slip and gyro streams and the camera noise
derive (``roversim.rng``). The seed depends on the seed index only, so seed k is the same field
and noise for every axis value (common random numbers: the curves against an axis differ by the
axis, not by the draw), and no result depends on the worker count or the executor.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from functools import reduce
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from roversim.config import RegistrationConfig, Scenario, set_dotted
from roversim.errors import ConfigError
from roversim.experiments.registration_trials import method_config as reg_method
from roversim.experiments.traversal import (
    drive,
    final_errors,
    map_rmse,
    odometry_only,
    register_maps,
    score_frame,
    scored_map,
)
from roversim.experiments.trials import StudyTask
from roversim.io import write_json
from roversim.mapping.metrics import PairRecord, score_pairs
from roversim.report.run_figs import plot_global_map
from roversim.report.traversal_study import write_traversal_report
from roversim.rng import derive_seed
from roversim.rover.drive import scenario_stations
from roversim.rover.odometry import keys_read as odometry_keys_read
from roversim.rover.slip import keys_read as slip_keys_read
from roversim.rover.start import ROVER_HALF_LENGTH_M, START_MARGIN_M
from roversim.sim.builder import plan_start

AXIS_SECTIONS = ("slip", "odometry")   # any field, nested ones too (``slip.soil.preset``)
AXIS_TERRAIN = ("terrain.site", "terrain.shape", "terrain.ground.incline_deg")
AXIS_ROVER = ("rover.payload_kg",)
# the map score (roversim.mapping.map_score) of the method's map, odometry's and the true poses'
MAP_SCORE_FIELDS = ("cells_within_tolerance", "rock_precision", "rock_recall", "rock_f1")
MAP_SCORE_COLUMNS = [f"map_{f}{suffix}" for suffix in ("", "_odometry", "_true_poses")
                     for f in MAP_SCORE_FIELDS]
# the registration verdicts counted per trial (roversim.mapping.registration.verdict)
VERDICTS = ("ok", "degenerate", "failed")
BASE_COLUMNS = ["trial_id", "combo_id", "seed_id", "method", "seed"]
METRIC_COLUMNS = [
    "end_reason", "distance_odometry_m", "distance_true_m", "measured_slip", "local_maps",
    "pairs", "converged_fraction", "accepted_fraction", "success_fraction",
    *(f"pairs_{v}" for v in VERDICTS), "slip_estimate",
    "final_position_error_odometry_m", "final_heading_error_odometry_deg",
    "final_position_error_m", "final_heading_error_deg", "map_rmse_m", "map_rmse_odometry_m",
    *MAP_SCORE_COLUMNS, "drive_seconds", "registration_seconds", "map_seconds", "seconds", "error"]
TIMING_COLUMNS = ("drive_seconds", "registration_seconds", "map_seconds", "seconds")
COLUMNS = BASE_COLUMNS + METRIC_COLUMNS  # plus one column per axis (``columns``)
NO_REGISTRATION = "none"


@dataclass(frozen=True)
class TraversalSpec:
    """One trial's indices; ``values`` are its axis values in axis order."""

    trial_id: int
    combo_id: int
    seed_id: int
    method: str
    values: tuple[tuple[str, Any], ...]


@dataclass
class TraversalTask(StudyTask):
    """Trials sharing one drive (combination, seed): one unit of work for a worker."""

    scenario: dict[str, Any]
    combo_id: int
    seed_id: int
    trials: list[TraversalSpec] = field(default_factory=list)

    def trial_seed(self, spec: TraversalSpec | None = None) -> int:
        """The drive's scenario seed (shared by the task's methods)."""
        return derive_seed(self.study_seed, "traversal", self.seed_id) % (2 ** 31)


# ---------------------------------------------------------------------------------------------
# enumeration (the protocol of roversim.experiments.study)


def _axes(scen: Scenario) -> list[tuple[str, list[Any]]]:
    return list(scen.traversal_study.axes.items())


def combo_count(scen: Scenario) -> int:
    return reduce(lambda a, b: a * b, (len(v) for _, v in _axes(scen)), 1)


def trial_count(scen: Scenario) -> int:
    ts = scen.traversal_study
    return combo_count(scen) * ts.seeds * len(ts.methods)


def combo_values(scen: Scenario, combo_id: int) -> tuple[tuple[str, Any], ...]:
    """The axis values of combination ``combo_id`` (first axis outermost)."""
    out = []
    rest = combo_id
    for key, vals in reversed(_axes(scen)):
        rest, i = divmod(rest, len(vals))
        out.append((key, vals[i]))
    return tuple(reversed(out))


def trial_spec(scen: Scenario, trial_id: int) -> TraversalSpec:
    """Decode a trial id (range-checked by ``study.trial_spec``)."""
    ts = scen.traversal_study
    rest, m = divmod(trial_id, len(ts.methods))
    combo, seed_id = divmod(rest, ts.seeds)
    return TraversalSpec(trial_id, combo, seed_id, ts.methods[m], combo_values(scen, combo))


def run_order(scen: Scenario) -> list[int]:
    """Every trial id once, seed-major: all combinations' drives of seed k before seed k+1."""
    ts = scen.traversal_study
    M = len(ts.methods)
    return [(combo * ts.seeds + seed) * M + m
            for seed in range(ts.seeds) for combo in range(combo_count(scen)) for m in range(M)]


def task_key(spec: TraversalSpec) -> tuple[int, int]:
    return (spec.combo_id, spec.seed_id)


def make_task(scenario: dict[str, Any], spec: TraversalSpec) -> TraversalTask:
    return TraversalTask(scenario, spec.combo_id, spec.seed_id)


def columns(scen: Scenario) -> list[str]:
    """trials.csv header: indices, one column per axis (named by its key), metrics."""
    return BASE_COLUMNS + [k for k, _ in _axes(scen)] + METRIC_COLUMNS


# ---------------------------------------------------------------------------------------------
# the trial's scenario


def strip_area(scen: Scenario, distance_m: float) -> tuple[float, float]:
    """A strip along +x holding the drive, its start margins and the view past its end."""

    lo = START_MARGIN_M + ROVER_HALF_LENGTH_M
    return (distance_m + 2.0 * lo + 1.5 * scen.camera.max_range_m,
            float(scen.traversal_study.strip_width_m))


def drive_scenario(scen: Scenario, values: tuple[tuple[str, Any], ...], seed: int) -> Scenario:
    """The scenario one drive runs: the study's, with the axis values, the sweep's distance and
    strip field, and the drive's seed."""
    ts = scen.traversal_study
    data = scen.model_dump(mode="json")
    for key, value in values:
        if key == "terrain.shape":
            data["terrain"]["shapes"] = [value]
        else:
            set_dotted(data, key, value)
    d = ts.distance_m if ts.distance_m is not None else scen.drive.distance_m
    scenario_stations(scen, d)  # a station past the sweep's drive is refused
    data["drive"]["distance_m"] = d
    if ts.strip_width_m is not None:
        if data["drive"]["start_yaw_deg"] not in (None, 0.0):
            raise ConfigError("a strip field runs along +x, and so does its drive",
                              key="drive.start_yaw_deg", value=data["drive"]["start_yaw_deg"],
                              allowed="null or 0 with traversal_study.strip_width_m")
        data["terrain"]["area_m"] = list(strip_area(scen, d))
        if data["drive"]["start_yaw_deg"] is None:
            data["drive"]["start_yaw_deg"] = 0.0
    data["seed"] = int(seed)
    data["name"] = f"{scen.name}/" + ",".join(f"{k}={v}" for k, v in values)
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ()))
        axis = next((k for k, _ in values if loc.startswith(k.replace("terrain.shape", "terrain.shapes"))),
                    None)
        raise ConfigError(err.get("msg", "invalid value").removeprefix("Value error, "),
                          key=f"traversal_study.axes.{axis}" if axis else loc,
                          value=dict(values).get(axis) if axis else err.get("input")) from None


WINDOW_SUFFIX = "@window"  # a method that registers each map onto a window of the map so far


def split_target(name: str) -> tuple[str, str]:
    """(method, registration target) of a method name: ``default@window`` registers with the
    ``default`` method onto the last ``mapping.window_maps`` maps (scan-to-map), any other name
    onto the previous map."""
    if name.endswith(WINDOW_SUFFIX):
        return name[:-len(WINDOW_SUFFIX)], "window"
    return name, "previous"


def method_config(scen: Scenario, name: str) -> RegistrationConfig | None:
    """The registration configuration of a method name (None for ``none``): the preset
    (``roversim.mapping.registration.presets``) with the scenario's ground filter
    (``registration.obstacles``), since every method registers the same drive's maps. A
    ``@window`` suffix (:func:`split_target`) names the registration target, not the method."""
    name, target = split_target(name)
    if name == NO_REGISTRATION:
        if target != "previous":
            raise ConfigError("odometry alone registers nothing", key="traversal_study.methods",
                              value=name + WINDOW_SUFFIX, allowed="none, or METHOD@window")
        return None
    try:
        cfg = reg_method(scen, name)
    except ConfigError as e:
        if e.key != "study.methods":  # a bad registration section: its own message
            raise
        unknown = e.message == "unknown method"
        raise ConfigError(e.message, key="traversal_study.methods", value=name,
                          allowed="none, " + (e.allowed or "") if unknown else e.allowed) from None
    return cfg.model_copy(update={"obstacles": scen.registration.obstacles})


def _keys_read(section: str, scen: Scenario) -> set[str]:
    """The keys of ``slip`` or ``odometry`` a drive of ``scen`` reads."""
    return slip_keys_read(scen.slip) if section == "slip" else odometry_keys_read(scen.odometry)


def _is_field(model: BaseModel, dotted: str) -> bool:
    """Whether ``dotted`` names a field of ``model``, through nested sections
    (``soil.preset`` of a SlipConfig)."""
    obj: Any = model
    for part in dotted.split("."):
        if not isinstance(obj, BaseModel) or part not in type(obj).model_fields:
            return False
        obj = getattr(obj, part)
    return True


def _axis_keys(scen: Scenario) -> list[str]:
    """The keys an axis may name (for the error message)."""
    keys = []
    for section in AXIS_SECTIONS:
        sub = getattr(scen, section)
        for k in type(sub).model_fields:
            v = getattr(sub, k)
            keys += ([f"{section}.{k}.{j}" for j in type(v).model_fields]
                     if isinstance(v, BaseModel) else [f"{section}.{k}"])
    return keys + list(AXIS_TERRAIN) + list(AXIS_ROVER)


def validate(scen: Scenario) -> None:
    """Fail early, with one line, on a sweep the trials cannot run."""
    for key, _ in _axes(scen):
        section, _, name = key.partition(".")
        ok = key in AXIS_TERRAIN or key in AXIS_ROVER or (
            section in AXIS_SECTIONS and _is_field(getattr(scen, section), name))
        if not ok:
            raise ConfigError("unknown axis", key="traversal_study.axes", value=key,
                              allowed=", ".join(_axis_keys(scen)))
        if key == "terrain.ground.incline_deg" and scen.terrain.ground.type != "incline":
            raise ConfigError("an incline axis needs terrain.ground.type: incline",
                              key="traversal_study.axes", value=key,
                              allowed=f"terrain.ground.type incline (it is {scen.terrain.ground.type})")
    drives = [drive_scenario(scen, combo_values(scen, c), 0) for c in range(combo_count(scen))]
    for key, _ in _axes(scen):
        section, _, name = key.partition(".")
        top = name.split(".")[0]
        if section in AXIS_SECTIONS and top not in ("model", "heading_source") and not any(
                top in _keys_read(section, d) for d in drives):
            chosen = sorted({d.slip.model if section == "slip" else
                             d.odometry.heading_source for d in drives})
            raise ConfigError(f"no drive of the sweep reads it ({section} "
                              f"{'model' if section == 'slip' else 'heading_source'} "
                              f"{', '.join(chosen)}): every value would drive the same drive",
                              key="traversal_study.axes", value=key,
                              allowed=", ".join(f"{section}.{k}" for k in sorted(
                                  set().union(*(_keys_read(section, d) for d in drives)))))
    for m in scen.traversal_study.methods:
        method_config(scen, m)
    # every combination's first drive can start (a corridor clear of tall rocks): a drive that
    # cannot would fail in every trial, after the sweep had begun
    seed0 = TraversalTask(scen.model_dump(mode="json"), 0, 0).trial_seed()
    for c in range(combo_count(scen)):
        values = combo_values(scen, c)
        try:
            plan_start(drive_scenario(scen, values, seed0))
        except ConfigError as e:
            where = ", ".join(f"{k}={v}" for k, v in values) or "the drive"
            raise ConfigError(f"{e.message} ({where}, seed 0)", key=(
                "traversal_study.distance_m" if scen.traversal_study.distance_m is not None
                and e.key == "drive.distance_m" else e.key), value=e.value,
                allowed=e.allowed) from None


# ---------------------------------------------------------------------------------------------
# running


def _pair_fraction(pairs: list[PairRecord], attr: str) -> float:
    return sum(bool(getattr(p, attr)) for p in pairs) / len(pairs) if pairs else math.nan


def _base_row(task: TraversalTask, spec: TraversalSpec) -> dict[str, Any]:
    return {"trial_id": spec.trial_id, "combo_id": spec.combo_id, "seed_id": spec.seed_id,
            "method": spec.method, "seed": task.trial_seed(spec), **dict(spec.values), "error": ""}


def task_drive(scen: Scenario, task: TraversalTask):  # noqa: ANN201
    """The task's drive: :func:`roversim.experiments.traversal.drive` (which builds the
    simulation with :func:`roversim.sim.build_simulation`) of the task's scenario, local maps
    captured; the world is closed."""

    values = task.trials[0].values
    return drive(drive_scenario(scen, values, task.trial_seed()), capture=True)


def _score_columns(sm: Any, suffix: str = "") -> dict[str, float]:
    return {f"map_{f}{suffix}": getattr(sm.score, f) for f in MAP_SCORE_FIELDS}


def _verdict_counts(pipe: Any, registered: bool) -> dict[str, float]:
    """How many of the trial's pairs each verdict marked (NaN without registration; a
    method that gives no verdict counts in none of them)."""
    status = [e.verdict.split("(")[0] for e in pipe.estimates]
    return {f"pairs_{v}": float(status.count(v)) if registered else math.nan for v in VERDICTS}


def score(trav, spec: TraversalSpec, scen: Scenario, odom: dict[str, Any],  # noqa: ANN001
          frame: Any = None) -> tuple[dict[str, Any], Any]:
    """Place the drive's maps with one method and score it (the map score on the drive's
    ``frame``, ``roversim.experiments.traversal.score_frame``); returns (metrics, pipeline)."""

    t0 = time.perf_counter()
    cfg = method_config(trav.scen, spec.method)
    mapping = trav.scen.mapping.model_copy(
        update={"registration_target": split_target(spec.method)[1]})
    pipe = odometry_only(trav) if cfg is None else register_maps(trav, cfg, mapping=mapping)
    t1 = time.perf_counter()
    fe = final_errors(pipe)
    rmse = odom["map_rmse_odometry_m"] if cfg is None else map_rmse(trav, pipe, "corrected")[1]["rmse_m"]
    if cfg is None:
        ms = {k.removesuffix("_odometry"): v for k, v in odom.items()
              if k.startswith("map_") and k.endswith("_odometry") and k != "map_rmse_odometry_m"}
    else:
        ms = _score_columns(scored_map(trav, frame or score_frame(trav, pipe), pipe))
    t2 = time.perf_counter()
    pairs = score_pairs(pipe.maps, pipe.estimates)
    m = {"pairs": len(pairs),
         "converged_fraction": _pair_fraction(pairs, "converged"),
         "accepted_fraction": _pair_fraction(pairs, "accepted"),
         "success_fraction": _pair_fraction(pairs, "success"),
         **_verdict_counts(pipe, cfg is not None),
         "slip_estimate": pipe.slip_estimate if cfg is not None and pipe.slip_prior == "online" else math.nan,
         "final_position_error_m": fe.get("final_position_error_corrected_m", math.nan),
         "final_heading_error_deg": fe.get("final_heading_error_corrected_deg", math.nan),
         "map_rmse_m": rmse, **ms, "registration_seconds": t1 - t0, "map_seconds": t2 - t1}
    return m, pipe


def run_task(scen: Scenario, task: TraversalTask) -> list[dict[str, Any]]:
    """Drive once, then place the maps by every method of the task."""
    return drive_and_score(scen, task)[0]


def drive_and_score(scen: Scenario, task: TraversalTask):  # noqa: ANN201
    """(rows, traversal, pipeline per method) of one task."""

    t0 = time.perf_counter()
    trav = task_drive(scen, task)
    base = odometry_only(trav)
    fe = final_errors(base)
    t1 = time.perf_counter()
    rmse_odom = map_rmse(trav, base, "odom")[1]["rmse_m"]
    frame = score_frame(trav, base)
    scores = {**_score_columns(scored_map(trav, frame, base, "odom"), "_odometry"),
              **_score_columns(scored_map(trav, frame, base, "true"), "_true_poses")}
    map_odom_s = time.perf_counter() - t1
    drive_s = t1 - t0
    d = trav.summary["distance_m"]
    odom = {"end_reason": trav.log.end_reason, "distance_odometry_m": d["odometry"],
            "distance_true_m": d["true_path"], "measured_slip": trav.summary["slip"]["measured"],
            "local_maps": len(trav.capture.maps),
            "final_position_error_odometry_m": fe.get("final_position_error_odometry_m", math.nan),
            "final_heading_error_odometry_deg": fe.get("final_heading_error_odometry_deg", math.nan),
            "map_rmse_odometry_m": rmse_odom, **scores}
    share = drive_s / len(task.trials)
    rows, pipes = [], {}
    for spec in task.trials:
        row = {**_base_row(task, spec), **odom, "drive_seconds": share}
        try:
            m, pipes[spec.method] = score(trav, spec, scen, odom, frame)
            if spec.method == NO_REGISTRATION:
                m["map_seconds"] += map_odom_s
            row.update(m)
            row["seconds"] = share + m["registration_seconds"] + m["map_seconds"]
        except Exception as e:  # noqa: BLE001 - one failed method must not lose the others
            row = {**failed_row(scen, task, spec, f"{type(e).__name__}: {e}", share), **odom}
            row["error"] = f"{type(e).__name__}: {e}".replace("\n", " ")[:800]
        rows.append(row)
    return rows, trav, pipes


def failed_row(scen: Scenario, task: TraversalTask, spec: TraversalSpec, message: str,
               seconds: float) -> dict[str, Any]:
    """A trial that raised: recorded with its error (its metrics NaN)."""
    row = {c: math.nan for c in METRIC_COLUMNS}
    row.update(_base_row(task, spec))
    row.update({"end_reason": "", "local_maps": 0, "pairs": 0, "seconds": seconds,
                "error": message.replace("\n", " ")[:800]})
    return row


def write_report(scen: Scenario, out: Path, rows: list[dict[str, str]]) -> dict[str, Any]:
    return write_traversal_report(scen, out, rows, trial_count(scen))


def rerun_trial(scen: Scenario, spec: TraversalSpec, out: Path) -> dict[str, Any]:
    """Rerun one trial alone: ``trial.json`` (its row and per-pair records) and
    ``global_map.png`` (its global map with the true, odometry and method's poses)."""

    task = make_task(scen.model_dump(mode="json"), spec)
    task.trials.append(spec)
    rows, trav, pipes = drive_and_score(scen, task)
    row = rows[0]
    if spec.method not in pipes:
        raise RuntimeError(f"trial {spec.trial_id} failed: {row['error']}")
    pipe = pipes[spec.method]
    grid, err = map_rmse(trav, pipe, "corrected")
    detail = [p.to_dict() for p in score_pairs(pipe.maps, pipe.estimates)]
    write_json(out / "trial.json", {**row, "pairs_detail": detail, **final_errors(pipe)})
    plot_global_map(grid, trav.log, {"true": pipe.poses("true"), "odom": pipe.poses("odom"),
                                     "corrected": pipe.poses("corrected")},
                    out / "global_map.png",
                    f"trial {spec.trial_id} ({spec.method}, "
                    + json.dumps(dict(spec.values)) + f"): map RMSE {100 * err['rmse_m']:.1f} cm")
    row["final_error_m"] = row["final_position_error_m"]
    return row
