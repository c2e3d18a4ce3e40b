"""Summaries and figures of a traversal sweep (``study.kind: traversal``).

Every drive appears once per method in trials.csv; the odometry-only baseline (method ``none``)
is read from the drive columns of each drive, so it is there whichever methods ran. Per axis
combination and method: the mean across seeds with its 95 % interval (Student t, ``stats.t_interval``)
of the final position and heading error, the global map's RMSE against the true scene and the
fraction of registrations converged, the pairs per registration verdict, the map score of the
Lunar Autonomy Challenge (cells within 5 cm, rock precision, recall and F1;
``roversim.mapping.map_score``) with its ceiling from the true poses, plus the paired
reduction of the final position error against odometry on the same drives (the interval of
the mean difference, narrower than two separate intervals because seed k is the same drive
for both).

Every trial id counts once (``trial_rows.unique_trials``). Outputs: ``summary.json`` (with the
software ``versions``), ``summary.md`` (one table row per combination and method) and, per
swept axis, ``position_error_vs_<axis>.png``, ``heading_error_vs_<axis>.png`` and
``map_rmse_vs_<axis>.png``, ``map_cells_within_5cm_vs_<axis>.png``,
``map_rock_f1_vs_<axis>.png``: the mean against the axis value with its 95 % band, one line per
method (and per value of the other axes); ``measured_slip_vs_<axis>.png``: the drives' slip, one
line per value of the other axes (every method places the same drive). A string-valued axis
(a soil preset, a site) is spaced evenly in its declared order.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from roversim.io import save_figure, write_json, write_text
from roversim.report import subplots  # pyplot on first use, Agg backend
from roversim.report.provenance import versions_line
from roversim.report.trial_rows import cell_float, format_interval, unique_trials
from roversim.stats import t_interval
from roversim.versions import versions

BASELINE = "none"
METRICS = {  # summary key: (method's column, odometry's column)
    "final_position_error_m": ("final_position_error_m", "final_position_error_odometry_m"),
    "final_heading_error_deg": ("final_heading_error_deg", "final_heading_error_odometry_deg"),
    "map_rmse_m": ("map_rmse_m", "map_rmse_odometry_m"),
    "converged_fraction": ("converged_fraction", None),
    "accepted_fraction": ("accepted_fraction", None),  # the pairs the pipeline used
    "success_fraction": ("success_fraction", None),  # the pairs whose estimate is a success
    "measured_slip": ("measured_slip", "measured_slip"),
    "seconds": ("seconds", None),
    # the Lunar Autonomy Challenge's map score (roversim.mapping.map_score) ...
    **{f"map_{f}": (f"map_{f}", f"map_{f}_odometry")
       for f in ("cells_within_tolerance", "rock_precision", "rock_recall", "rock_f1")},
    # ... and its ceiling: the same local maps fused from the true poses (a drive metric)
    **{f"map_{f}_true_poses": (f"map_{f}_true_poses", f"map_{f}_true_poses")
       for f in ("cells_within_tolerance", "rock_f1")},
}
FIGURES = (("final_position_error_m", "final position error [m]", "position_error"),
           ("final_heading_error_deg", "final heading error [deg]", "heading_error"),
           ("map_rmse_m", "global map RMSE vs truth [m]", "map_rmse"),
           ("measured_slip", "measured slip 1 - true / odometry distance", "measured_slip"),
           ("map_cells_within_tolerance", "map score: fraction of cells within {cm} cm",
            "map_cells_within_{cm}cm"),  # {cm}: map_score.tolerance_m in cm
           ("map_rock_f1", "map score: rock-cell F1", "map_rock_f1"))
DRIVE_METRICS = ("measured_slip", "map_cells_within_tolerance_true_poses",
                 "map_rock_f1_true_poses")  # a property of the drive: one line, not one per method


FRACTION, NONNEGATIVE = (0.0, 1.0), (0.0, math.inf)
RANGES = {  # what a metric's interval cannot leave (others, e.g. slip and reductions: none)
    "final_position_error_m": NONNEGATIVE, "final_heading_error_deg": (0.0, 180.0),
    "map_rmse_m": NONNEGATIVE, "seconds": NONNEGATIVE, "converged_fraction": FRACTION,
    "accepted_fraction": FRACTION, "success_fraction": FRACTION,
    **{k: FRACTION for k in METRICS if k.startswith("map_") and k != "map_rmse_m"},
}


def _interval(values: list[float], bounds: tuple[float, float] = (-math.inf, math.inf)
              ) -> dict[str, float | int]:
    """Mean and Student-t 95 % interval of the finite values, cut to ``bounds``: a sweep has a
    handful of seeds per cell (8-20), where the normal interval is too narrow (by 17 % at 8)."""
    v = [x for x in values if math.isfinite(x)]
    m, lo, hi = t_interval(v, bounds=bounds)
    return {"mean": m, "ci95_low": lo, "ci95_high": hi, "n": len(v)}


def _axis_value(raw: str, declared: list[Any]) -> Any:
    """The declared axis value a CSV cell stands for (CSV holds strings)."""
    for d in declared:
        if str(d) == raw or (isinstance(d, (int, float)) and _num(raw) == float(d)):
            return d
    return raw


def _num(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        return math.nan


def _verdict_totals(rows: list[dict[str, str]]) -> dict[str, int]:
    """The group's pairs per registration verdict, and those not registered (too few rock
    points, or a plugin without a verdict)."""
    out = {}
    for v in ("ok", "degenerate", "failed"):
        counts = (cell_float(r, f"pairs_{v}") for r in rows)
        out[v] = int(sum(c for c in counts if math.isfinite(c)))
    pairs = (cell_float(r, "pairs") for r in rows)
    out["not_registered"] = int(sum(p for p in pairs if math.isfinite(p))) - sum(out.values())
    return out


def summarize(scen, rows: list[dict[str, str]], trials_total: int) -> dict[str, Any]:  # noqa: ANN001
    """Group rows by axis combination and method (see the module docstring)."""
    ts = scen.traversal_study
    axes = list(ts.axes.items())
    rows = unique_trials(rows)  # one row per trial id, whoever passed the rows
    ok = [r for r in rows if not r.get("error")]
    by: dict[tuple[int, str], list[dict[str, str]]] = defaultdict(list)
    drives: dict[int, dict[int, dict[str, str]]] = defaultdict(dict)
    for r in ok:
        c = int(r["combo_id"])
        by[(c, r["method"])].append(r)
        drives[c].setdefault(int(r["seed_id"]), r)
    methods = [BASELINE] + [m for m in ts.methods if m != BASELINE]
    groups = []
    for c in sorted(drives):
        some = next(iter(drives[c].values()))
        values = {k: _axis_value(some[k], v) for k, v in axes}
        base = drives[c]
        for m in methods:
            rs = list(base.values()) if m == BASELINE else by.get((c, m), [])
            if not rs:
                continue
            g: dict[str, Any] = {"combo_id": c, "values": values, "method": m, "drives": len(rs)}
            for key, (col, odo_col) in METRICS.items():
                use = odo_col if m == BASELINE else col
                if use is None:
                    continue
                g[key] = _interval([cell_float(r, use) for r in rs],
                                   RANGES.get(key, (-math.inf, math.inf)))
            if m != BASELINE:
                paired = [cell_float(base[int(r["seed_id"])], "final_position_error_odometry_m")
                          - cell_float(r, "final_position_error_m") for r in rs if int(r["seed_id"]) in base]
                g["position_error_reduction_m"] = _interval(paired)
                g["pairs_verdicts"] = _verdict_totals(rs)
            groups.append(g)
    return {
        "study": scen.name, "seed": scen.seed, "kind": scen.study.kind,
        "trials_total": trials_total, "trials_done": len(rows),
        "trials_failed": sum(1 for r in rows if r.get("error")),
        "drives": sum(len(d) for d in drives.values()),
        "axes": {k: v for k, v in axes}, "methods": methods, "seeds": ts.seeds,
        "distance_m": ts.distance_m if ts.distance_m is not None else scen.drive.distance_m,
        "map_tolerance_cm": f"{100 * scen.map_score.tolerance_m:g}",
        "interval": "mean across seeds, Student-t 95 % interval (roversim.stats.t_interval)",
        "groups": groups,
        "versions": versions(),
    }


def summary_markdown(s: dict[str, Any]) -> str:
    keys = list(s["axes"])
    lines = [f"# {s['study']}: traversal sweep", "",
             f"{s['trials_done']} of {s['trials_total']} trials ({s['drives']} drives of "
             f"{s['distance_m']:g} m odometry, {s['seeds']} seeds per combination; "
             f"{s['trials_failed']} failed with an error). Means across seeds with 95 % "
             "intervals; `none` = odometry only; reduction = odometry minus method on the same "
             "drives (paired).", "",
             "| " + " | ".join(keys + ["method", "drives", "final position error [m]",
                                       "reduction vs odometry [m]", "final heading error [deg]",
                                       "map RMSE [cm]", f"cells within {s['map_tolerance_cm']} cm",
                                       "rock F1 (map from the true poses)", "converged",
                                       "pairs ok / degenerate / failed / not registered",
                                       "pairs used; within 5 cm, 0.5 deg", "measured slip"]) + " |",
             "|" + "---|" * (len(keys) + 12)]
    for g in s["groups"]:
        vals = [str(g["values"][k]) for k in keys]
        lines.append("| " + " | ".join(vals + [
            g["method"], str(g["drives"]), format_interval(g.get("final_position_error_m")),
            format_interval(g.get("position_error_reduction_m")),
            format_interval(g.get("final_heading_error_deg")),
            format_interval(g.get("map_rmse_m"), 100.0, 2),
            format_interval(g.get("map_cells_within_tolerance"), 1.0, 3),
            format_interval(g.get("map_rock_f1"), 1.0, 2)
            + (f" ({g['map_rock_f1_true_poses']['mean']:.2f})"
               if g.get("map_rock_f1_true_poses") and g["map_rock_f1_true_poses"]["n"] else ""),
            format_interval(g.get("converged_fraction"), 1.0, 2),
            " / ".join(str(n) for n in g["pairs_verdicts"].values()) if "pairs_verdicts" in g
            else "-",
            _used(g), format_interval(g.get("measured_slip"), 1.0, 3)]) + " |")
    lines += ["", versions_line(s.get("versions"))]
    return "\n".join(lines) + "\n"


def _used(g: dict[str, Any]) -> str:
    """The mean share of a drive's pairs the pipeline used, and of those whose relative pose
    it ends with (registered or odometry's) is within 5 cm and 0.5 deg of the truth."""
    a, b = g.get("accepted_fraction"), g.get("success_fraction")
    if not a or not a["n"] or not b or not b["n"]:
        return "-"
    return f"{100 * a['mean']:.0f} %, {100 * b['mean']:.0f} %"


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in name).strip("_")


def plot_axis(s: dict[str, Any], axis: str, metric: str, label: str, path: Path) -> None:
    """Mean of ``metric`` against ``axis`` with 95 % bands: one line per method and per value
    of the other axes (a categorical axis, e.g. a site, is spaced evenly); a drive metric
    (``DRIVE_METRICS``) gets the baseline's line only, since every method shares the drive."""
    declared = s["axes"][axis]
    numeric = all(isinstance(v, (int, float)) for v in declared)
    xpos = {json.dumps(v): (float(v) if numeric else i) for i, v in enumerate(declared)}
    others = [k for k in s["axes"] if k != axis]
    lines: dict[tuple[str, str], list[tuple[float, dict[str, Any]]]] = defaultdict(list)
    for g in s["groups"]:
        if metric not in g or (metric in DRIVE_METRICS and g["method"] != BASELINE):
            continue
        rest = ", ".join(f"{k}={g['values'][k]}" for k in others)
        lines[(g["method"], rest)].append((xpos[json.dumps(g["values"][axis])], g[metric]))
    fig, ax = subplots(figsize=(10.5, 4.8), layout="constrained")
    rests = list(dict.fromkeys(r for _, r in lines))
    styles = {m: ls for m, ls in zip(s["methods"], ["--", "-", "-.", ":", (0, (5, 1)), (0, (1, 1))])}
    for (method, rest), pts in lines.items():
        pts.sort(key=lambda p: p[0])
        x = np.array([p[0] for p in pts])
        y = np.array([p[1]["mean"] for p in pts])
        lo = np.array([p[1]["ci95_low"] for p in pts])
        hi = np.array([p[1]["ci95_high"] for p in pts])
        col = f"C{rests.index(rest) % 10}" if len(rests) > 1 else \
            f"C{s['methods'].index(method) % 10}"
        name = "drive" if metric in DRIVE_METRICS else \
            "odometry only (none)" if method == BASELINE else f"registration ({method})"
        ax.plot(x, y, ls=styles.get(method, "-"), marker="o", ms=4, color=col,
                label=name + (f" / {rest}" if rest else ""))
        ax.fill_between(x, lo, hi, color=col, alpha=0.15, lw=0)
    ceiling = f"{metric}_true_poses"  # the map score's ceiling: the maps placed by the truth
    tops: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for g in s["groups"]:
        if g["method"] == BASELINE and g.get(ceiling) and g[ceiling]["n"]:
            rest = ", ".join(f"{k}={g['values'][k]}" for k in others)
            tops[rest].append((xpos[json.dumps(g["values"][axis])], g[ceiling]["mean"]))
    for rest, pts in tops.items():
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], ls=":", color="0.35", lw=1.2,
                label="true poses (the sensor's ceiling)" + (f" / {rest}" if rest else ""))
    if not numeric:
        ax.set_xticks(range(len(declared)), [str(v) for v in declared])
    ax.set_xlabel(axis)
    ax.set_ylabel(label + " (mean, 95 % band)")
    ax.set_title(f"{s['study']}: {label} vs {axis}", fontsize=10)
    ax.grid(alpha=0.3)
    if metric not in DRIVE_METRICS:  # errors are >= 0; slip may be negative (skid)
        ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    save_figure(fig, path)


def write_traversal_report(scen, out: Path, rows: list[dict[str, str]],  # noqa: ANN001
                           trials_total: int) -> dict[str, Any]:
    s = summarize(scen, rows, trials_total)
    write_json(out / "summary.json", s)
    write_text(out / "summary.md", summary_markdown(s))
    figures = []
    if s["groups"]:
        for axis in s["axes"]:
            for metric, label, stem in FIGURES:
                label, stem = label.format(cm=s["map_tolerance_cm"]), stem.format(cm=s["map_tolerance_cm"])
                p = out / f"{stem}_vs_{_safe(axis)}.png"
                plot_axis(s, axis, metric, label, p)
                figures.append(p.name)
    s["figures"] = figures
    return s
