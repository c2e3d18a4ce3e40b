"""Slope trials: straight climbs of a uniform incline on deformable soil (``study.kind: slope``).

A trial is one (soil, payload, slope, seed): the rover, under ``slip.model: terramechanics``,
settles on an incline rising along +x (``terrain.ground.type: incline``, small fbm relief drawn
from the seed, no rocks), then drives ``slope_study.distance_m`` of odometry straight uphill
(heading hold) at ``drive.speed_mps``. Slip is an output of the wheel-soil physics. Trials are
numbered soil x payload x slope x seed (seed innermost); every trial is its own task.

Measured per trial (``METRIC_COLUMNS``): the steady-state slip 1 - made good / wheel travel over
the odometry after ``startup_m`` (made good = the chassis' 3D displacement, signed by its
progress along the start heading, so sliding back gives slip > 1), the median of the rover's
per-step mean wheel slip over the same window, the mean wheel sinkage there, how the drive ended
(``completed``, the hazard ``stuck``, ``tip_over`` or ``timeout``) and whether it *climbed*:
completed with made good at least ``CLIMB_MIN_FRACTION`` of the wheel travel (the stuck
hazard's own threshold). The relief makes the slope under the path differ from the incline's:
``path_slope_deg`` is the chassis' mean climb angle over the steady window (rise over run along
the start heading). Beside it, the single-wheel model's prediction for the same soil,
wheel load and slope (``roversim.terramechanics.steady_state``: slip and sinkage, NaN where it
cannot climb).

Run order (``run_order``; ``--trials N`` runs its first N): seed 0 of every cell, then seed 1,
and so on. Random inputs: the trial's scenario takes the seed ``derive_seed(study seed,
"slope", seed_id)``, which draws the relief; it depends on the seed index only, so seed k is
the same relief in every cell (common random numbers) and no result depends on the worker count.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from roversim.config import Scenario
from roversim.errors import ConfigError
from roversim.experiments.trials import StudyTask
from roversim.io import write_json
from roversim.report.slope_study import write_slope_report
from roversim.rng import derive_seed
from roversim.rover.drive import HEADING_GAIN_PER_S, TIMEOUT_FACTOR, drive_straight
from roversim.rover.hazards import STUCK_PROGRESS_FRACTION
from roversim.rover.log import COLUMNS as LOG_COLUMNS
from roversim.rover.start import ROVER_HALF_LENGTH_M, START_MARGIN_M
from roversim.sim import build_simulation
from roversim.terrain.field import RockField, generate_field
from roversim.terramechanics import WheelSoilModel, soil_preset, steady_state

BASE_COLUMNS = ["trial_id", "cell_id", "seed_id", "seed", "soil", "payload_kg", "slope_deg"]
METRIC_COLUMNS = [
    "end_reason", "climbed", "wheel_travel_m", "made_good_m", "slip", "steady_window_m",
    "steady_slip", "steady_step_slip_median", "path_slope_deg", "model_slip_path_slope",
    "sinkage_mean_m", "rover_mass_kg", "wheel_load_n",
    "wheel_radius_m", "wheel_width_m", "model_slip", "model_sinkage_m", "drive_seconds",
    "seconds", "error"]
COLUMNS = BASE_COLUMNS + METRIC_COLUMNS
#: a drive climbed if it completed and made good at least this fraction of its wheel travel
#: (slip below 90 %: the stuck hazard's threshold, ``roversim.rover.hazards``)
CLIMB_MIN_FRACTION = STUCK_PROGRESS_FRACTION
#: the steady window is at least this much odometry (else, for a drive that stopped early, the
#: window starts at half its odometry)
MIN_WINDOW_M = 0.5


@dataclass(frozen=True)
class SlopeSpec:
    """One trial's indices and values."""

    trial_id: int
    cell_id: int
    seed_id: int
    soil: str
    payload_kg: float
    slope_deg: float


@dataclass
class SlopeTask(StudyTask):
    """One trial (one drive): the unit of work sent to a worker."""

    scenario: dict[str, Any]
    trial_id: int
    trials: list[SlopeSpec] = field(default_factory=list)

    def trial_seed(self, spec: SlopeSpec) -> int:
        """The drive's scenario seed: the seed index's, the same relief in every cell."""
        return derive_seed(self.study_seed, "slope", spec.seed_id) % (2 ** 31)


# ---------------------------------------------------------------------------------------------
# enumeration (the protocol of roversim.experiments.study)


def cell_count(scen: Scenario) -> int:
    ss = scen.slope_study
    return len(ss.soils) * len(ss.payloads_kg) * len(ss.slopes_deg)


def trial_count(scen: Scenario) -> int:
    return cell_count(scen) * scen.slope_study.seeds


def trial_spec(scen: Scenario, trial_id: int) -> SlopeSpec:
    """Decode a trial id (range-checked by ``study.trial_spec``): soil x payload x slope x seed."""
    ss = scen.slope_study
    cell, seed_id = divmod(trial_id, ss.seeds)
    rest, k = divmod(cell, len(ss.slopes_deg))
    i, j = divmod(rest, len(ss.payloads_kg))
    return SlopeSpec(trial_id, cell, seed_id, ss.soils[i], float(ss.payloads_kg[j]),
                     float(ss.slopes_deg[k]))


def run_order(scen: Scenario) -> list[int]:
    """Every trial id once, seed-major: seed k of every cell before seed k + 1."""
    n = scen.slope_study.seeds
    return [c * n + s for s in range(n) for c in range(cell_count(scen))]


def task_key(spec: SlopeSpec) -> int:
    return spec.trial_id


def make_task(scenario: dict[str, Any], spec: SlopeSpec) -> SlopeTask:
    return SlopeTask(scenario, spec.trial_id)


def columns(scen: Scenario) -> list[str]:
    return list(COLUMNS)


# ---------------------------------------------------------------------------------------------
# the trial's scenario


def start_x_m() -> float:
    """Where the drive starts along the strip (the rover's start margin)."""
    return START_MARGIN_M + ROVER_HALF_LENGTH_M


def trial_scenario(scen: Scenario, spec: SlopeSpec, seed: int) -> Scenario:
    """The scenario one climb runs: the study's, on an incline strip of the trial's slope with
    the study's relief, the trial's soil and payload, the drive starting heading +x (uphill)."""
    ss = scen.slope_study
    data = scen.model_dump(mode="json")
    length = ss.distance_m + 2.0 * start_x_m()
    data["terrain"]["area_m"] = [length, ss.strip_width_m]
    g = data["terrain"]["ground"]
    g.update({"type": "incline", "incline_deg": spec.slope_deg,
              "rms_slope_deg": ss.relief_rms_slope_deg})
    data["terrain"]["craters"]["enabled"] = False
    data["slip"]["model"] = "terramechanics"
    data["slip"]["soil"] = {"preset": spec.soil}
    data["rover"]["payload_kg"] = float(data["rover"]["payload_kg"]) + spec.payload_kg
    d = data["drive"]
    d.update({"distance_m": ss.distance_m, "start_xy_m": [start_x_m(), ss.strip_width_m / 2.0],
              "start_yaw_deg": 0.0, "stations_m": []})
    data["seed"] = int(seed)
    data["name"] = f"{scen.name}/{spec.soil},payload={spec.payload_kg:g},slope={spec.slope_deg:g}"
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ()))
        raise ConfigError(err.get("msg", "invalid value").removeprefix("Value error, "),
                          key=loc, value=err.get("input")) from None


def bare_field(scen: Scenario) -> RockField:
    """The trial's ground (incline plus the seed's relief) without rocks."""
    return generate_field(scen.terrain, scen.seed).subset(np.array([], dtype=np.int64))


def validate(scen: Scenario) -> None:
    """Fail early, with one line, on a sweep the trials cannot run."""
    if scen.drive.speed_mps > scen.rover.max_speed_mps:
        raise ConfigError("drive speed above the rover's limit", key="drive.speed_mps",
                          value=scen.drive.speed_mps,
                          allowed=f"<= rover.max_speed_mps = {scen.rover.max_speed_mps:g}")
    given = scen.slip.soil.overrides()
    if given:  # the trials and the model's columns run the named presets as they are
        raise ConfigError("a slope sweep runs the presets of slope_study.soils as they are; "
                          f"these parameters would be ignored: {', '.join(sorted(given))}",
                          key="slip.soil", value=given,
                          allowed="no slip.soil parameters in a slope sweep")
    for c in range(cell_count(scen)):
        trial_scenario(scen, trial_spec(scen, c * scen.slope_study.seeds), 0)


# ---------------------------------------------------------------------------------------------
# running


def _base_row(task: SlopeTask, spec: SlopeSpec) -> dict[str, Any]:
    return {"trial_id": spec.trial_id, "cell_id": spec.cell_id, "seed_id": spec.seed_id,
            "seed": task.trial_seed(spec), "soil": spec.soil, "payload_kg": spec.payload_kg,
            "slope_deg": spec.slope_deg, "error": ""}


def made_good(p0: np.ndarray, p1: np.ndarray, yaw0: float) -> float:
    """The 3D displacement from p0 to p1, negative if it went backwards along heading yaw0."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    along = math.cos(yaw0) * d[0] + math.sin(yaw0) * d[1]
    return float(math.copysign(np.linalg.norm(d), along))


def path_slope_deg(p0: np.ndarray, p1: np.ndarray, yaw0: float) -> float:
    """The mean slope climbed from p0 to p1: rise over the run along heading yaw0 (NaN for a
    run under 5 cm)."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    run = math.cos(yaw0) * d[0] + math.sin(yaw0) * d[1]
    return math.degrees(math.atan(d[2] / run)) if abs(run) >= 0.05 else math.nan


def model_prediction(soil: str, grouser_m: float, radius_m: float, width_m: float,
                     wheel_load_n: float, slope_deg: float) -> tuple[float, float]:
    """The single-wheel model's steady (slip, sinkage) for one wheel's share of the weight."""
    m = WheelSoilModel(soil_preset(soil), radius_m, width_m, grouser_height_m=grouser_m)
    return steady_state(m, wheel_load_n, slope_deg)


def climb(scen: Scenario, spec: SlopeSpec) -> dict[str, Any]:
    """Build the trial's simulation, drive uphill, measure (see the module docstring)."""
    ss = scen.slope_study
    t0 = time.perf_counter()
    with build_simulation(scen, field=bare_field(scen), meshes=[]) as sim:
        rover = sim.rover
        sinkage: list[float] = []

        def on_step(r) -> None:  # noqa: ANN001
            sinkage.append(float(np.mean(r.soil.sinkage)))

        dc = scen.drive
        log = drive_straight(sim.world, rover, ss.distance_m, dc.speed_mps,
                             heading_hold=dc.heading_hold, heading_gain_per_s=HEADING_GAIN_PER_S,
                             settle_s=dc.settle_s, timeout_factor=TIMEOUT_FACTOR,
                             on_step=on_step)
        L = rover.body.layout
        mass, g, n_wheels = rover.mass_kg, sim.world.gravity_mps2, len(L.drive)
        radius, width = L.wheel_radius, L.wheel_width
    a = log.array()
    pos = a[:, [LOG_COLUMNS.index(n) for n in ("x_m", "y_m", "z_m")]]
    odom = a[:, LOG_COLUMNS.index("odom_distance_m")]
    yaw0 = float(a[0, LOG_COLUMNS.index("yaw_rad")])
    total = float(odom[-1])
    start = ss.startup_m if total >= ss.startup_m + MIN_WINDOW_M else 0.5 * total
    i0 = int(np.searchsorted(odom, start))
    i0 = min(i0, len(odom) - 1)
    window = total - float(odom[i0])
    good_all = made_good(pos[0], pos[-1], yaw0)
    good_win = made_good(pos[i0], pos[-1], yaw0)
    moving = a[1:, LOG_COLUMNS.index("v_cmd_mps")] != 0.0    # rows 1.. are the control steps (on_step)
    win = np.zeros(len(a) - 1, bool)
    win[max(i0 - 1, 0):] = True
    sel = win & moving if (win & moving).any() else win
    step_slip = a[1:, LOG_COLUMNS.index("slip")][sel]
    sink = np.asarray(sinkage)[sel]
    load = mass * g / n_wheels
    slope = spec.slope_deg
    m_slip, m_sink = model_prediction(spec.soil, scen.rover.grouser_height_m, radius, width,
                                      load, slope)
    path = path_slope_deg(pos[i0], pos[-1], yaw0)
    m_path = model_prediction(spec.soil, scen.rover.grouser_height_m, radius, width, load,
                              path)[0] if math.isfinite(path) else math.nan
    climbed = log.end_reason == "completed" and good_all >= CLIMB_MIN_FRACTION * total
    return {"end_reason": log.end_reason, "climbed": int(climbed), "wheel_travel_m": total,
            "made_good_m": good_all,
            "slip": 1.0 - good_all / total if total > 0 else math.nan,
            "steady_window_m": window,
            "steady_slip": 1.0 - good_win / window if window > 0 else math.nan,
            "steady_step_slip_median": float(np.median(step_slip)) if len(step_slip) else math.nan,
            "path_slope_deg": path, "model_slip_path_slope": m_path,
            "sinkage_mean_m": float(np.mean(sink)) if len(sink) else math.nan,
            "rover_mass_kg": mass, "wheel_load_n": load, "wheel_radius_m": radius,
            "wheel_width_m": width, "model_slip": m_slip, "model_sinkage_m": m_sink,
            "drive_seconds": time.perf_counter() - t0}


def run_task(scen: Scenario, task: SlopeTask) -> list[dict[str, Any]]:
    """Run the task's trial (one climb)."""
    rows = []
    for spec in task.trials:
        t0 = time.perf_counter()
        m = climb(trial_scenario(scen, spec, task.trial_seed(spec)), spec)
        rows.append({**_base_row(task, spec), **m, "seconds": time.perf_counter() - t0})
    return rows


def failed_row(scen: Scenario, task: SlopeTask, spec: SlopeSpec, message: str,
               seconds: float) -> dict[str, Any]:
    """A trial that raised: recorded with its error (its metrics NaN)."""
    row: dict[str, Any] = {c: math.nan for c in METRIC_COLUMNS}
    row.update(_base_row(task, spec))
    row.update({"end_reason": "", "climbed": "", "seconds": seconds,
                "error": message.replace("\n", " ")[:800]})
    return row


def write_report(scen: Scenario, out: Path, rows: list[dict[str, str]]) -> dict[str, Any]:
    return write_slope_report(scen, out, rows, trial_count(scen))


def rerun_trial(scen: Scenario, spec: SlopeSpec, out: Path) -> dict[str, Any]:
    """Rerun one trial alone: ``trial.json`` (its row)."""
    task = make_task(scen.model_dump(mode="json"), spec)
    task.trials.append(spec)
    row = run_task(scen, task)[0]
    write_json(out / "trial.json", row)
    return row
