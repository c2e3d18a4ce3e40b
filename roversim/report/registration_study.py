"""Summaries and figures of a registration Monte Carlo study.

``summary.json``: per group (condition x shape x method) successes, trials, convergence rate,
its Wilson 95 % interval and the station-resampled interval (``roversim.stats.station_interval``:
the whole-station bootstrap, widened to Wilson's where that is wider),
the median time per pair and the verdicts (how many ``ok`` / ``degenerate`` / ``failed``), plus
the verdict's quality pooled over all groups (``verdict_quality``: of the ``ok`` pairs, the
fraction within ``GROSS_ERROR_M`` / ``GROSS_YAW_DEG`` and the fraction of successes; of the
failures, the fraction not ``ok``), the convergence basin (rate against initial yaw and initial
translation), and the software ``versions``; one row per trial id (``trial_rows.unique_trials``).
Each group also has ``rate_translation`` (success by the translation alone, the study's own
criterion) with its station-resampled interval, and with two or more shapes
``paired_differences`` gives, per condition, method, pair of shapes and criterion, the paired
difference of the rates with its station-resampled interval. 3D groups carry ``informative``:
the trials whose maps share at least ``INFORMATIVE_ROCKS`` rocks (the row's ``rocks_in_both``)
and their successes, the rate a method can be asked for where the scene fixes the heading.
``summary.md``: a table like the study's Table 1 and the compared shapes' differences. Figures:
``convergence_rate.png`` (rate per shape with interval bars, like the study's Figs. 4 and 6),
``shape_difference.png`` (the compared shapes' difference per condition, sorted),
``basin_yaw.png`` and ``basin_translation.png`` (success against the initial error).
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from roversim.io import save_figure, write_json, write_text
from roversim.mapping.metrics import SUCCESS_ERROR_M, SUCCESS_YAW_DEG
from roversim.report import subplots  # pyplot on first use, Agg backend
from roversim.report.provenance import versions_line
from roversim.report.trial_rows import cell_float, unique_trials
from roversim.rng import generator
from roversim.stats import paired_cluster_difference, rate_summary, station_interval
from roversim.versions import versions


def _groups(rows: list[dict[str, str]], keys: tuple[str, ...]) -> dict[tuple, list[dict[str, str]]]:
    g: dict[tuple, list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        g[tuple(r[k] for k in keys)].append(r)
    return g


def _order(values: list[str], preferred: list[str]) -> list[str]:
    return [v for v in preferred if v in values] + sorted(v for v in values if v not in preferred)


# a gross failure: further off than this (the verdict's "no gross failure passes as ok")
GROSS_ERROR_M = 0.10
GROSS_YAW_DEG = 1.0


def _status(r: dict[str, str]) -> str:
    """``ok`` / ``degenerate`` / ``failed`` of a row ("" when the method gave none)."""
    return r.get("verdict", "").split("(")[0]


def verdict_counts(rows: list[dict[str, str]]) -> dict[str, int]:
    out = {"ok": 0, "degenerate": 0, "failed": 0, "none": 0}
    for r in rows:
        out[_status(r) or "none"] += 1
    return out


def verdict_quality(rows: list[dict[str, str]]) -> dict[str, Any]:
    """How far the verdict can be trusted, over ``rows`` (errors excluded)."""
    rows = [r for r in rows if not r.get("error") and _status(r)]
    ok = [r for r in rows if _status(r) == "ok"]
    fails = [r for r in rows if r["success"] != "1"]

    def within(r: dict[str, str]) -> bool:
        return (cell_float(r, "final_error_m") < GROSS_ERROR_M
                and cell_float(r, "final_yaw_error_deg") < GROSS_YAW_DEG)

    def frac(n: int, d: int) -> float | None:
        return n / d if d else None

    return {"pairs": len(rows), "ok": len(ok),
            "ok_within_gross": frac(sum(within(r) for r in ok), len(ok)),
            "ok_successes": frac(sum(r["success"] == "1" for r in ok), len(ok)),
            "failures": len(fails),
            "failures_not_ok": frac(sum(_status(r) != "ok" for r in fails), len(fails)),
            "gross_error_m": GROSS_ERROR_M, "gross_yaw_deg": GROSS_YAW_DEG}


INFORMATIVE_ROCKS = 2  # a pair whose maps share this many rocks has an observable heading


def summarize(scen, rows: list[dict[str, str]], trials_total: int) -> dict[str, Any]:  # noqa: ANN001
    """Group rows by (condition, shape, method) with Wilson intervals; the basin by yaw and
    translation; the verdict's quality."""
    s = scen.study
    rows = unique_trials(rows)  # one row per trial id, whoever passed the rows
    for r in rows:
        r.setdefault("condition", "")
    ok_rows = [r for r in rows if not r.get("error")]
    conds = [c.name for c in s.conditions]
    groups = []
    for (cond, shape, method), rs in sorted(
            _groups(rows, ("condition", "shape", "method")).items(),
            key=lambda kv: (conds.index(kv[0][0]) if kv[0][0] in conds else -1,
                            s.shapes.index(kv[0][1]) if kv[0][1] in s.shapes else 99,
                            s.methods.index(kv[0][2]) if kv[0][2] in s.methods else 99)):
        summ = rate_summary(r["success"] == "1" for r in rs)
        stations = [(r["terrain_id"], r["station_id"]) for r in rs]
        lo, hi = station_interval([r["success"] == "1" for r in rs], stations,
                                  generator(scen.seed, "bootstrap", shape, method,
                                            *([cond] if cond else [])))
        summ.update({"stations": len(set(stations)), "ci95_station_low": lo,
                     "ci95_station_high": hi})
        tflags = [r.get("success_translation", r["success"]) == "1" for r in rs]
        tlo, thi = station_interval(tflags, stations,
                                    generator(scen.seed, "bootstrap_translation", shape, method,
                                              *([cond] if cond else [])))
        summ.update({"rate_translation": sum(tflags) / len(tflags) if tflags else math.nan,
                     "ci95_station_translation_low": tlo,
                     "ci95_station_translation_high": thi})
        seen = [r for r in rs if r.get("rocks_in_both", "") not in ("", None)
                and float(r["rocks_in_both"]) >= INFORMATIVE_ROCKS]
        if any(r.get("rocks_in_both", "") not in ("", None) for r in rs):
            summ["informative"] = {"trials": len(seen),
                                   "successes": sum(r["success"] == "1" for r in seen)}
        succ_err = [cell_float(r, "final_error_m") for r in rs if r["success"] == "1"]
        secs = [cell_float(r, "seconds") for r in rs]
        summ.update({
            "condition": cond, "shape": shape, "method": method,
            "verdicts": verdict_counts(rs),
            "failed_trials": sum(1 for r in rs if r.get("error")),
            "median_error_of_successes_m": statistics.median(succ_err) if succ_err else None,
            "median_seconds": statistics.median(secs) if secs else None,
            "reference_rate": s.reference_rates.get(shape),
        })
        groups.append(summ)
    # the convergence basin, per condition as well: a matrix's conditions are not one curve
    order = {c: i for i, c in enumerate(conds)}
    by_yaw = []
    for (cond, shape, method, yaw), rs in _groups(
            ok_rows, ("condition", "shape", "method", "init_dyaw_deg")).items():
        by_yaw.append({"condition": cond, "shape": shape, "method": method,
                       "init_yaw_deg": float(yaw), **rate_summary(r["success"] == "1" for r in rs)})
    by_yaw.sort(key=lambda d: (order.get(d["condition"], -1), d["shape"], d["method"],
                               d["init_yaw_deg"]))
    edges = np.linspace(0.0, max(1e-9, s.translation_error_m * math.sqrt(2)), 6)
    by_t = []
    for (cond, shape, method), rs in sorted(
            _groups(ok_rows, ("condition", "shape", "method")).items(),
            key=lambda kv: (order.get(kv[0][0], -1), kv[0][1], kv[0][2])):
        mag = np.array([math.hypot(cell_float(r, "init_dx_m"), cell_float(r, "init_dy_m")) for r in rs])
        succ = np.array([r["success"] == "1" for r in rs])
        for a, b in zip(edges[:-1], edges[1:]):
            sel = (mag >= a) & (mag < b) if b < edges[-1] else (mag >= a)
            if sel.any():
                by_t.append({"condition": cond, "shape": shape, "method": method,
                             "init_translation_m": [a, b], **rate_summary(succ[sel])})
    return {
        "study": scen.name, "seed": scen.seed, "kind": s.kind, "dims": s.dims,
        "trials_total": trials_total, "trials_done": len(rows),
        "trials_failed": sum(1 for r in rows if r.get("error")),
        "success_definition": {"error_m_below": SUCCESS_ERROR_M,
                               "yaw_error_deg_below": SUCCESS_YAW_DEG},
        "initial_error": {"yaw_errors_deg": s.yaw_errors_deg,
                          "translation_uniform_m": [-s.translation_error_m, s.translation_error_m]},
        "overlap_target": s.overlap, "units_note": s.units_note,
        "groups": groups, "verdict_quality": verdict_quality(ok_rows),
        "compare_shapes": list(pair) if (pair := compare_pair(s)) else None,
        "reference_rates": dict(s.reference_rates),
        "paired_differences": paired_differences(scen, rows),
        "by_yaw": by_yaw, "by_translation": by_t,
        "versions": versions(),
    }


#: the success criteria a paired difference is computed under: (name, the row's column)
CRITERIA: tuple[tuple[str, str], ...] = (
    (f"{100 * SUCCESS_ERROR_M:g} cm and {SUCCESS_YAW_DEG:g} deg", "success"),
    (f"{100 * SUCCESS_ERROR_M:g} cm", "success_translation"))


def compare_pair(s) -> tuple[str, str] | None:  # noqa: ANN001
    """The two shapes whose difference the report plots (``study.compare_shapes``, else the
    study's first two), or None for a study of one shape."""
    if s.compare_shapes is not None:
        return tuple(s.compare_shapes)
    return (s.shapes[0], s.shapes[1]) if len(s.shapes) >= 2 else None


def paired_differences(scen, rows: list[dict[str, str]]) -> list[dict[str, Any]]:  # noqa: ANN001
    """Per condition, method, pair of shapes and success criterion: the paired difference of
    the rates (first shape minus second) over the trials both shapes ran (same station and
    initial error), with its 95 % interval from resampling stations
    (:func:`roversim.stats.paired_cluster_difference`). A trial that raised (for example a map
    with too few points to register) counts as a failure, as in the rates."""
    s = scen.study
    shapes = list(dict.fromkeys(s.shapes))
    if len(shapes) < 2:
        return []
    by: dict[tuple, dict[str, dict[str, str]]] = defaultdict(dict)
    for r in rows:
        by[(r["condition"], r["method"], r["terrain_id"], r["station_id"], r["error_id"])][r["shape"]] = r
    conds = [c.name for c in s.conditions] or [""]
    wanted = compare_pair(s)
    out = []
    for cond in conds:
        methods = list(dict.fromkeys(k[1] for k in by if k[0] == cond))
        for method in methods:
            keys = [k for k in by if k[0] == cond and k[1] == method]
            for i, first in enumerate(shapes):
                for second in shapes[i + 1:]:
                    # the pair the report plots in the order it names (first minus second)
                    a, b = (second, first) if wanted == (second, first) else (first, second)
                    both = [by[k] for k in keys if a in by[k] and b in by[k]]
                    if not both:
                        continue
                    stations = [(t[a]["terrain_id"], t[a]["station_id"]) for t in both]
                    for crit, col in CRITERIA:
                        fa = [t[a].get(col, t[a]["success"]) == "1" for t in both]
                        fb = [t[b].get(col, t[b]["success"]) == "1" for t in both]
                        d, lo, hi = paired_cluster_difference(
                            fa, fb, stations,
                            generator(scen.seed, "paired", cond, method, a, b, col))
                        out.append({"condition": cond, "method": method, "shape_a": a,
                                    "shape_b": b, "criterion": crit, "pairs": len(both),
                                    "stations": len(set(stations)),
                                    "rate_a": sum(fa) / len(fa), "rate_b": sum(fb) / len(fb),
                                    "difference": d, "ci95_low": lo, "ci95_high": hi,
                                    "excludes_zero": bool(lo > 0.0 or hi < 0.0)})
    return out


def _pct(x: float | None) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f} %"


def summary_markdown(summary: dict[str, Any]) -> str:
    lines = [f"# {summary['study']}: convergence rates", "",
             f"{summary['trials_done']} of {summary['trials_total']} trials "
             f"({summary['trials_failed']} failed with an error). Success: final error under "
             f"{100 * summary['success_definition']['error_m_below']:g} cm and "
             f"{summary['success_definition']['yaw_error_deg_below']:g} deg.", ""]
    if summary.get("units_note"):
        lines += [f"Units: {summary['units_note']}", ""]
    informative = any("informative" in g for g in summary["groups"])
    lines += ["| condition | shape | method | successes | runs | convergence rate "
              "| 95 % interval (Wilson) | 95 % interval (stations resampled) | ok / degenerate / "
              "failed | median s | study |"
              + (f" successes / runs with >= {INFORMATIVE_ROCKS} rocks in both maps |"
                 if informative else ""),
              "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if informative else "")]
    for g in summary["groups"]:
        v = g.get("verdicts", {})
        med = g.get("median_seconds")
        inf = g.get("informative")
        lines.append(f"| {g.get('condition') or '-'} | {g['shape']} | {g['method']} | "
                     f"{g['successes']} | {g['trials']} | "
                     f"{_pct(g['rate'])} | {_pct(g['ci95_low'])} - {_pct(g['ci95_high'])} | "
                     f"{_pct(g.get('ci95_station_low'))} - {_pct(g.get('ci95_station_high'))} | "
                     f"{v.get('ok', 0)} / {v.get('degenerate', 0)} / {v.get('failed', 0)} | "
                     f"{'-' if med is None else f'{med:.2f}'} | {_pct(g['reference_rate'])} |"
                     + ((f" {inf['successes']} / {inf['trials']} |" if inf else " - |")
                        if informative else ""))
    pair = summary.get("compare_shapes")
    diffs = [d for d in summary.get("paired_differences", [])
             if pair and (d["shape_a"], d["shape_b"]) == tuple(pair)]
    if diffs:
        lines += ["", f"Paired difference {pair[0]} minus {pair[1]} (same stations and initial "
                  "errors; 95 % interval from resampling stations):", "",
                  "| condition | method | success | " + f"{pair[0]} | {pair[1]} | difference | "
                  "95 % interval | excludes 0 |", "|---|---|---|---|---|---|---|---|"]
        for d in diffs:
            lines.append(f"| {d['condition'] or '-'} | {d['method']} | {d['criterion']} | "
                         f"{_pct(d['rate_a'])} | {_pct(d['rate_b'])} | "
                         f"{100 * d['difference']:+.1f} pts | {100 * d['ci95_low']:+.1f} .. "
                         f"{100 * d['ci95_high']:+.1f} | {'yes' if d['excludes_zero'] else 'no'} |")
    q = summary.get("verdict_quality")
    if q and q["pairs"]:
        lines += ["", f"Verdict, all groups pooled ({q['pairs']} pairs): {q['ok']} marked ok, "
                  f"of which {_pct(q['ok_within_gross'])} within {100 * q['gross_error_m']:g} cm "
                  f"and {q['gross_yaw_deg']:g} deg and {_pct(q['ok_successes'])} successes; "
                  f"{_pct(q['failures_not_ok'])} of the {q['failures']} failures not marked ok."]
    lines += ["", "The Wilson interval treats every trial as independent; the trials of one "
              "station share its rocks, so the interval from resampling whole stations "
              "(percentile bootstrap, 2,000 replicates, never narrower than Wilson's: it cannot "
              "vary where every station has the same rate) is the one to quote."]
    lines += ["", versions_line(summary.get("versions"))]
    return "\n".join(lines) + "\n"


def plot_convergence(summary: dict[str, Any], path: Path) -> None:
    groups = [{**g, "shape": f"{g['condition']}/{g['shape']}" if g.get("condition") else g["shape"]}
              for g in summary["groups"]]
    shapes = list(dict.fromkeys(g["shape"] for g in groups))
    methods = list(dict.fromkeys(g["method"] for g in groups))
    fig, ax = subplots(figsize=(max(6, 1.2 * len(shapes) * max(1, len(methods)) / 1.5), 4.5))
    width = 0.8 / max(1, len(methods))
    marked = False  # the triangles mean the same on every method's bar: one legend entry
    for j, m in enumerate(methods):
        xs, ys, lo, hi, inf = [], [], [], [], []
        for i, sh in enumerate(shapes):
            g = next((g for g in groups if g["shape"] == sh and g["method"] == m), None)
            if g is None or not g["trials"]:
                continue
            xs.append(i + (j - (len(methods) - 1) / 2) * width)
            if g.get("informative", {}).get("trials"):
                inf.append((xs[-1], g["informative"]["successes"] / g["informative"]["trials"]))
            ys.append(g["rate"])
            lo.append(max(0.0, g["rate"] - g.get("ci95_station_low", g["ci95_low"])))
            hi.append(max(0.0, g.get("ci95_station_high", g["ci95_high"]) - g["rate"]))
        ax.bar(xs, ys, width=width * 0.9, yerr=[lo, hi], capsize=3, label=m)
        if inf:
            ax.plot([x for x, _ in inf], [r for _, r in inf], "v", color="darkorange", ms=7,
                    markeredgecolor="black",
                    label=None if marked else f"on each bar: its pairs with >= {INFORMATIVE_ROCKS} "
                    "rocks in both maps")
            marked = True
    refs = [(i, next(g["reference_rate"] for g in groups if g["shape"] == sh))
            for i, sh in enumerate(shapes)]
    refs = [(i, r) for i, r in refs if r is not None]
    if refs:
        ax.plot([i for i, _ in refs], [r for _, r in refs], "k*", ms=12, label="study (Table 1)")
    ax.set_xticks(range(len(shapes)), shapes, rotation=30 if len(shapes) > 4 else 0,
                  ha="right" if len(shapes) > 4 else "center", fontsize=8 if len(shapes) > 4 else 10)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("convergence rate (95 %, stations resampled)")
    ax.set_title(f"{summary['study']}: success = error < "
                 f"{100 * summary['success_definition']['error_m_below']:g} cm and "
                 f"{summary['success_definition']['yaw_error_deg_below']:g} deg")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    save_figure(fig, path)


def plot_differences(summary: dict[str, Any], path: Path) -> None:
    """The compared shapes' paired difference per condition (and method), with intervals,
    sorted, under both success criteria."""
    a, b = summary["compare_shapes"]
    diffs = [d for d in summary["paired_differences"] if (d["shape_a"], d["shape_b"]) == (a, b)]
    main, trans = CRITERIA[0][0], CRITERIA[1][0]
    label = {(d["condition"], d["method"]) for d in diffs}
    methods = {m for _, m in label}
    keys = sorted(label, key=lambda k: next(d["difference"] for d in diffs
                                            if (d["condition"], d["method"]) == k
                                            and d["criterion"] == main))
    fig, ax = subplots(figsize=(7.5, max(3.0, 0.32 * len(keys) + 1.2)))
    for off, crit, style in ((-0.15, main, "o"), (0.15, trans, "s")):
        ys, xs, lo, hi = [], [], [], []
        for i, k in enumerate(keys):
            d = next((d for d in diffs if (d["condition"], d["method"]) == k
                      and d["criterion"] == crit), None)
            if d is None:
                continue
            ys.append(i + off)
            xs.append(100 * d["difference"])
            lo.append(100 * (d["difference"] - d["ci95_low"]))
            hi.append(100 * (d["ci95_high"] - d["difference"]))
        ax.errorbar(xs, ys, xerr=[lo, hi], fmt=style, capsize=2, ms=4,
                    mfc="none" if crit == trans else None, label=f"success: {crit}")
    ax.axvline(0.0, color="k", lw=0.8)
    ref = summary.get("reference_rates") or {}
    if a in ref and b in ref:  # the study's own figures for the two shapes
        ax.axvline(100 * (ref[a] - ref[b]), color="k", ls="--", lw=1.0,
                   label=f"the study's Table 1 ({100 * (ref[a] - ref[b]):+.1f})")
    ax.set_yticks(range(len(keys)), [(k[0] or "-") + (f" / {k[1]}" if len(methods) > 1 else "")
                                     for k in keys], fontsize=8)
    ax.set_xlabel(f"{a} minus {b}: success rate difference [points] (95 %, stations resampled)")
    ax.set_title(f"{summary['study']}: where does rock shape matter?")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    save_figure(fig, path)


def plot_basin(summary: dict[str, Any], key: str, path: Path) -> None:
    rows = summary["by_yaw" if key == "yaw" else "by_translation"]
    fig, ax = subplots(figsize=(7, 4.5))
    for group in dict.fromkeys((r["condition"], r["shape"], r["method"]) for r in rows):
        cond, shape, method = group
        rs = [r for r in rows if (r["condition"], r["shape"], r["method"]) == group]
        if key == "yaw":
            x = [r["init_yaw_deg"] for r in rs]
        else:
            x = [0.5 * (r["init_translation_m"][0] + r["init_translation_m"][1]) for r in rs]
        y = np.array([r["rate"] for r in rs])
        lo = np.clip(y - np.array([r["ci95_low"] for r in rs]), 0, None)
        hi = np.clip(np.array([r["ci95_high"] for r in rs]) - y, 0, None)
        ax.errorbar(x, y, yerr=[lo, hi],
                    marker="o", capsize=2,
                    label=(f"{cond}: " if cond else "") + f"{shape} / {method}")
    ax.set_xlabel("initial yaw error [deg]" if key == "yaw" else "initial translation error [m]")
    ax.set_ylabel("success rate (95 % Wilson interval)")
    ax.set_ylim(-0.02, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    save_figure(fig, path)


def write_registration_report(scen, out: Path, rows: list[dict[str, str]],  # noqa: ANN001
                              trials_total: int) -> dict[str, Any]:
    summary = summarize(scen, rows, trials_total)
    write_json(out / "summary.json", summary)
    write_text(out / "summary.md", summary_markdown(summary))
    if summary["groups"]:
        plot_convergence(summary, out / "convergence_rate.png")
    if summary.get("compare_shapes") and any(
            (d["shape_a"], d["shape_b"]) == tuple(summary["compare_shapes"])
            for d in summary["paired_differences"]):
        plot_differences(summary, out / "shape_difference.png")
    if summary["by_yaw"]:
        plot_basin(summary, "yaw", out / "basin_yaw.png")
    if summary["by_translation"]:
        plot_basin(summary, "translation", out / "basin_translation.png")
    return summary
