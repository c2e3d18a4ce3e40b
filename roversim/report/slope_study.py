"""Summaries and figures of a slope sweep (``study.kind: slope``).

Per (soil, payload, slope) cell, over its seeds: the mean steady-state slip with a 95 %
Student-t interval of the mean over seeds (``stats.t_interval``; the seeds differ by the relief
they draw), the mean sinkage with the same interval, the fraction of drives that climbed (with
its Wilson interval) and the single-wheel model's prediction (``roversim.terramechanics.
steady_state`` for the rover's wheel load, recorded in every row). Per (soil, payload): the
model's maximum gradeable slope (``max_gradeable_slope_deg``) and the steepest swept slope the
simulated rover climbed on every seed (and on any seed).

Every trial id counts once (``trial_rows.unique_trials``). Outputs: ``summary.json`` (with the
software ``versions``), ``summary.csv`` (one row per cell), ``summary.md`` and
``slip_vs_slope.png``: slip against slope, one panel per soil, the measured mean with its band
per payload, each drive as a dot at the slope its path climbed (the relief tilts it), the
model's curves, and the reference points of :data:`REFERENCES` and the BenchNav
curve (:data:`BENCHNAV`).
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from roversim.io import atomic_writer, save_figure, write_json, write_text
from roversim.report import subplots  # pyplot on first use, Agg backend
from roversim.report.provenance import versions_line
from roversim.report.trial_rows import cell_float, format_interval, unique_trials
from roversim.rover.slip import benchnav_slip
from roversim.stats import rate_summary, t_interval
from roversim.terramechanics import WheelSoilModel, max_gradeable_slope_deg, soil_preset, steady_state
from roversim.versions import versions

# ---------------------------------------------------------------------------------------------
# reference points (all in one place). [P] = published flight data, [E] = engineering estimate.
# Sources: MER flight operations [P] (Lindemann & Voorhees 2005, "Mars Exploration Rover
# mobility assembly design, test and performance"; Maimone, Cheng & Matthies 2007, "Two years
# of visual odometry on the Mars Exploration Rovers"): Opportunity's slip on the flat Meridiani
# plains at most 2.5 %, up to 50 % on the sandy 15-20 deg slopes of Endurance crater, and it
# failed to climb a 17 deg dusty slope. 'Values to tune to' [E]: the simulator's own slip
# targets (roversim.config.SlipConfig docstring, docs/rover.md). BenchNav: Endo, Honda &
# Ishigami 2024, "BenchNav: simulation platform for benchmarking off-road navigation algorithms
# with probabilistic traversability": s = a 1e-3 |phi|^n + c, example a = 1, n = 2, c = 0.1,
# drawn from a in [1, 9], n in [1.4, 2.0], c in [0, 0.1].
REFERENCES: dict[str, Any] = {
    "mer_flight": {  # MER flight operations [P]
        "flat_plains_max": {"slope_deg": 0.0, "slip": 0.025},
        "endurance_sandy_slopes": {"slope_deg": (15.0, 20.0), "slip_max": 0.50},
        "failed_dusty_slope": {"slope_deg": 17.0, "slip": 1.0},
    },
    "tune_to": [  # values to tune to [E]: (label, slope range deg, slip range)
        ("flat firm", (0.0, 0.0), (0.00, 0.05)),
        ("flat loose", (0.0, 0.0), (0.05, 0.15)),
        ("10 deg loose", (10.0, 10.0), (0.15, 0.30)),
        ("15 deg", (15.0, 15.0), (0.30, 0.50)),
        ("20 deg", (20.0, 20.0), (0.50, 0.80)),
    ],
}
BENCHNAV: dict[str, Any] = {"example": {"a": 1.0, "n": 2.0, "c": 0.1},
                            "a": (1.0, 9.0), "n": (1.4, 2.0), "c": (0.0, 0.1)}
#: slips above this (a rover sliding back: slip > 1) are drawn at it
SLIP_CEILING = 1.05
INTERVAL = ("mean over seeds with a two-sided 95 % Student-t interval of the mean "
            "(roversim.stats.t_interval); climbed fraction with a Wilson 95 % interval")


def _clean(x: float) -> float | None:
    """JSON has no NaN: None instead."""
    return None if x is None or not math.isfinite(x) else float(x)


def _interval(values: list[float], bounds: tuple[float, float] = (-math.inf, math.inf)
              ) -> dict[str, Any]:
    """Mean and Student-t 95 % interval of the finite values, cut to ``bounds``."""
    v = [x for x in values if math.isfinite(x)]
    m, lo, hi = t_interval(v, bounds=bounds)
    return {"mean": _clean(m), "ci95_low": _clean(lo), "ci95_high": _clean(hi), "n": len(v)}


def model_curve(soil: str, radius_m: float, width_m: float, grouser_m: float, load_n: float,
                slopes_deg: np.ndarray) -> tuple[np.ndarray, float]:
    """The single-wheel model's steady slip at ``slopes_deg`` (NaN where it cannot climb) and
    its maximum gradeable slope, for one wheel's share of the weight."""
    m = WheelSoilModel(soil_preset(soil), radius_m, width_m, grouser_height_m=grouser_m)
    slip = np.array([steady_state(m, load_n, float(a))[0] for a in slopes_deg])
    return slip, float(max_gradeable_slope_deg(m, load_n))


def summarize(scen, rows: list[dict[str, str]], trials_total: int) -> dict[str, Any]:  # noqa: ANN001
    """Group rows by (soil, payload, slope) (see the module docstring)."""
    ss = scen.slope_study
    rows = unique_trials(rows)
    ok = [r for r in rows if not r.get("error")]
    by: dict[tuple[str, float, float], list[dict[str, str]]] = defaultdict(list)
    for r in ok:
        by[(r["soil"], cell_float(r, "payload_kg"), cell_float(r, "slope_deg"))].append(r)
    cells = []
    for soil in ss.soils:
        for payload in ss.payloads_kg:
            for slope in ss.slopes_deg:
                rs = by.get((soil, float(payload), float(slope)), [])
                if not rs:
                    continue
                climbed = [r.get("climbed") in ("1", "True", "true") for r in rs]
                rate = rate_summary(climbed)
                ends: dict[str, int] = defaultdict(int)
                for r in rs:
                    ends[r["end_reason"]] += 1
                cells.append({
                    "soil": soil, "payload_kg": float(payload), "slope_deg": float(slope),
                    "drives": len(rs),
                    "steady_slip": _interval([cell_float(r, "steady_slip") for r in rs]),
                    "step_slip_median": _interval([cell_float(r, "steady_step_slip_median") for r in rs]),
                    "sinkage_m": _interval([cell_float(r, "sinkage_mean_m") for r in rs],
                                           (0.0, math.inf)),
                    "climbed_fraction": {"rate": rate["rate"], "ci95_low": rate["ci95_low"],
                                         "ci95_high": rate["ci95_high"], "n": rate["trials"]},
                    "end_reasons": dict(ends),
                    "model_slip": _clean(cell_float(rs[0], "model_slip")),
                    "model_sinkage_m": _clean(cell_float(rs[0], "model_sinkage_m")),
                    "wheel_load_n": cell_float(rs[0], "wheel_load_n"),
                })
    gradeable = []
    for soil in ss.soils:
        for payload in ss.payloads_kg:
            cs = [c for c in cells if c["soil"] == soil and c["payload_kg"] == float(payload)]
            if not cs:
                continue
            r0 = next(r for r in ok if r["soil"] == soil and cell_float(r, "payload_kg") == float(payload))
            _, mg = model_curve(soil, cell_float(r0, "wheel_radius_m"), cell_float(r0, "wheel_width_m"),
                                scen.rover.grouser_height_m, cell_float(r0, "wheel_load_n"), np.zeros(0))
            all_ = [c["slope_deg"] for c in cs if c["climbed_fraction"]["rate"] == 1.0]
            any_ = [c["slope_deg"] for c in cs if c["climbed_fraction"]["rate"] > 0.0]
            gradeable.append({"soil": soil, "payload_kg": float(payload),
                              "wheel_load_n": cell_float(r0, "wheel_load_n"),
                              "model_max_gradeable_deg": mg,
                              "steepest_climbed_all_seeds_deg": max(all_) if all_ else None,
                              "steepest_climbed_any_seed_deg": max(any_) if any_ else None,
                              "slopes_swept_deg": [c["slope_deg"] for c in cs]})
    return {
        "study": scen.name, "seed": scen.seed, "kind": scen.study.kind,
        "trials_total": trials_total, "trials_done": len(rows),
        "trials_failed": sum(1 for r in rows if r.get("error")),
        "slopes_deg": list(ss.slopes_deg), "soils": list(ss.soils),
        "payloads_kg": list(ss.payloads_kg), "seeds": ss.seeds, "distance_m": ss.distance_m,
        "startup_m": ss.startup_m, "relief_rms_slope_deg": ss.relief_rms_slope_deg,
        "gravity": scen.world.gravity_body, "speed_mps": scen.drive.speed_mps,
        "interval": INTERVAL, "cells": cells, "gradeable": gradeable,
        "references": REFERENCES, "benchnav": BENCHNAV, "versions": versions(),
    }


SUMMARY_CSV = ["soil", "payload_kg", "slope_deg", "drives", "steady_slip_mean",
               "steady_slip_ci95_low", "steady_slip_ci95_high", "sinkage_mean_m",
               "sinkage_ci95_low_m", "sinkage_ci95_high_m", "climbed_fraction", "model_slip",
               "model_sinkage_m", "wheel_load_n"]


def _csv_cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def write_summary_csv(s: dict[str, Any], path: Path) -> None:
    """One row per cell (empty cells where a value does not exist)."""
    with atomic_writer(path) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(SUMMARY_CSV)
        for c in s["cells"]:
            sl, sk = c["steady_slip"], c["sinkage_m"]
            w.writerow([_csv_cell(v) for v in (
                c["soil"], c["payload_kg"], c["slope_deg"], c["drives"], sl["mean"],
                sl["ci95_low"], sl["ci95_high"], sk["mean"], sk["ci95_low"], sk["ci95_high"],
                c["climbed_fraction"]["rate"], c["model_slip"], c["model_sinkage_m"],
                c["wheel_load_n"])])


def _num(v: float | None, digits: int = 3, scale: float = 1.0) -> str:
    return "-" if v is None else f"{scale * v:.{digits}f}"


def summary_markdown(s: dict[str, Any]) -> str:
    lines = [f"# {s['study']}: slope sweep", "",
             f"{s['trials_done']} of {s['trials_total']} trials ({s['seeds']} seeds per cell, "
             f"{s['distance_m']:g} m of odometry uphill at {s['speed_mps']:g} m/s, steady "
             f"window after {s['startup_m']:g} m, relief rms slope "
             f"{s['relief_rms_slope_deg']:g} deg, gravity {s['gravity']}; "
             f"{s['trials_failed']} failed with an error). {INTERVAL}.", "",
             "| soil | payload [kg] | slope [deg] | drives | steady slip | model slip | "
             "sinkage [mm] | model sinkage [mm] | climbed | ended |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c in s["cells"]:
        lines.append(f"| {c['soil']} | {c['payload_kg']:g} | {c['slope_deg']:g} | {c['drives']} "
                     f"| {format_interval(c['steady_slip'])} | {_num(c['model_slip'])} "
                     f"| {format_interval(c['sinkage_m'], 1000.0, 1)} "
                     f"| {_num(c['model_sinkage_m'], 1, 1000.0)} "
                     f"| {c['climbed_fraction']['rate']:.2f} "
                     f"| {', '.join(f'{k} {v}' for k, v in sorted(c['end_reasons'].items()))} |")
    lines += ["", "| soil | payload [kg] | wheel load [N] | model max gradeable [deg] | "
              "steepest climbed, all seeds [deg] | any seed [deg] |", "|---|---|---|---|---|---|"]
    for g in s["gradeable"]:
        lines.append(f"| {g['soil']} | {g['payload_kg']:g} | {g['wheel_load_n']:.1f} "
                     f"| {g['model_max_gradeable_deg']:.1f} "
                     f"| {_num(g['steepest_climbed_all_seeds_deg'], 0)} "
                     f"| {_num(g['steepest_climbed_any_seed_deg'], 0)} |")
    lines += ["", versions_line(s.get("versions"))]
    return "\n".join(lines) + "\n"


def _benchnav_band(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Envelope of the BenchNav curve over its parameter box (corners suffice: monotone in
    a and c, and in n for |phi| >= 1)."""
    curves = [benchnav_slip(phi, a, n, c) for a in BENCHNAV["a"] for n in BENCHNAV["n"]
              for c in BENCHNAV["c"]]
    return np.min(curves, axis=0), np.max(curves, axis=0)


def _draw_references(ax: Any, xmax: float) -> None:
    """BenchNav's curve and band, the 'values to tune to' and the MER flight points."""
    phi = np.linspace(0.0, xmax, 101)
    lo, hi = _benchnav_band(phi)
    ax.fill_between(phi, np.clip(lo, 0, 1), np.clip(hi, 0, 1), color="0.6", alpha=0.18, lw=0,
                    label="BenchNav band a 1-9, n 1.4-2, c 0-0.1")
    e = BENCHNAV["example"]
    ax.plot(phi, np.clip(benchnav_slip(phi, e["a"], e["n"], e["c"]), 0, 1), color="0.35",
            ls=":", lw=1.5, label="BenchNav a=1, n=2, c=0.1")
    for k, (label, (x0, _), (s0, s1)) in enumerate(REFERENCES["tune_to"]):
        x = x0 + (0.35 if label == "flat loose" else 0.0)
        ax.plot([x, x], [s0, s1], color="tab:purple", lw=5, alpha=0.45, solid_capstyle="butt",
                label="values to tune to [E]" if k == 0 else None)
    mer = REFERENCES["mer_flight"]
    ax.plot([mer["flat_plains_max"]["slope_deg"]], [mer["flat_plains_max"]["slip"]], "v",
            color="tab:red", ms=7, label="MER flat plains max 2.5 % [P]")
    a0, a1 = mer["endurance_sandy_slopes"]["slope_deg"]
    ax.plot([a0, a1], [mer["endurance_sandy_slopes"]["slip_max"]] * 2, color="tab:red", lw=2.5,
            label="MER Endurance sandy slopes up to 50 % [P]")
    ax.plot([mer["failed_dusty_slope"]["slope_deg"]], [mer["failed_dusty_slope"]["slip"]], "X",
            color="tab:red", ms=9, label="MER failed 17 deg dusty slope [P]")


def plot_slip_vs_slope(s: dict[str, Any], rows: list[dict[str, str]], path: Path,
                       grouser_m: float) -> None:
    """Slip against slope per soil: measured mean and band per payload, model curves and the
    reference points. Cells where some drive did not climb are drawn with open markers."""
    soils = s["soils"]
    xmax = max(max(s["slopes_deg"]), 25.0) + 1.0
    fig, axes = subplots(1, len(soils), figsize=(5.2 * len(soils), 5.4), sharey=True,
                             layout="constrained", squeeze=False)
    ok = [r for r in unique_trials(rows) if not r.get("error")]
    for ax, soil in zip(axes[0], soils):
        _draw_references(ax, xmax)
        for j, payload in enumerate(s["payloads_kg"]):
            col = f"C{j % 10}"
            cs = sorted((c for c in s["cells"] if c["soil"] == soil
                         and c["payload_kg"] == float(payload)), key=lambda c: c["slope_deg"])
            if not cs:
                continue
            x = np.array([c["slope_deg"] for c in cs])
            y = np.array([np.nan if c["steady_slip"]["mean"] is None else c["steady_slip"]["mean"]
                          for c in cs])
            lo = np.array([c["steady_slip"]["ci95_low"] if c["steady_slip"]["ci95_low"] is not None
                           else np.nan for c in cs])
            hi = np.array([c["steady_slip"]["ci95_high"] if c["steady_slip"]["ci95_high"]
                           is not None else np.nan for c in cs])
            load = cs[0]["wheel_load_n"]
            ax.plot(x, np.minimum(y, SLIP_CEILING), "-", color=col, lw=1.8,
                    label=f"simulated, payload {payload:g} kg ({load:.0f} N/wheel)")
            ax.fill_between(x, np.minimum(lo, SLIP_CEILING), np.minimum(hi, SLIP_CEILING),
                            color=col, alpha=0.25, lw=0)
            full = np.array([c["climbed_fraction"]["rate"] == 1.0 for c in cs])
            y = np.minimum(y, SLIP_CEILING)
            ax.plot(x[full], y[full], "o", color=col, ms=5)
            ax.plot(x[~full], y[~full], "o", mfc="white", color=col, ms=6)
            mine = [r for r in ok if r["soil"] == soil and cell_float(r, "payload_kg") == float(payload)]
            ax.plot([cell_float(r, "path_slope_deg") for r in mine],
                    [min(cell_float(r, "steady_slip"), SLIP_CEILING) for r in mine], ".", color=col,
                    ms=3, alpha=0.5)
            r0 = mine[0]
            phi = np.linspace(0.0, xmax, 53)
            ms, mg = model_curve(soil, cell_float(r0, "wheel_radius_m"), cell_float(r0, "wheel_width_m"),
                                 grouser_m, load, phi)
            ax.plot(phi, ms, "--", color=col, lw=1.2,
                    label=f"single-wheel model (max {mg:.1f} deg)")
        ax.set_title(soil, fontsize=10)
        ax.set_xlabel("slope [deg]")
        ax.set_xlim(-0.5, xmax)
        ax.set_ylim(0.0, 1.1)
        ax.grid(alpha=0.3)
        h, lab = ax.get_legend_handles_labels()
        mine_h = [(a, b) for a, b in zip(h, lab) if b.startswith(("simulated", "single-wheel"))]
        ax.legend(*zip(*mine_h), fontsize=7, loc="upper left")
    h, lab = axes[0][0].get_legend_handles_labels()
    refs = [(a, b) for a, b in zip(h, lab) if not b.startswith(("simulated", "single-wheel"))]
    fig.legend(*zip(*refs), fontsize=7.5, loc="outside lower center", ncol=4)
    axes[0][0].set_ylabel("steady-state slip (mean, 95 % t band over seeds)")
    fig.suptitle(f"{s['study']}: steady slip vs slope ({s['gravity']} gravity). Open marker: not "
                 f"every drive climbed; dots: single drives at their path's slope; slip > 1 (slid "
                 f"back) drawn at {SLIP_CEILING:g}", fontsize=9)
    save_figure(fig, path)


def write_slope_report(scen, out: Path, rows: list[dict[str, str]],  # noqa: ANN001
                       trials_total: int) -> dict[str, Any]:
    """summary.json, summary.csv, summary.md and slip_vs_slope.png of a slope sweep."""
    s = summarize(scen, rows, trials_total)
    figures = []
    if s["cells"]:
        plot_slip_vs_slope(s, rows, out / "slip_vs_slope.png", scen.rover.grouser_height_m)
        figures.append("slip_vs_slope.png")
    s["figures"] = figures
    write_json(out / "summary.json", s)
    write_summary_csv(s, out / "summary.csv")
    write_text(out / "summary.md", summary_markdown(s))
    return s
