"""The main job into one folder: drive with capture, register the local maps in order, fuse
and score the global map, write ``summary.json``, ``report.md``, the figures and the drive's
files. ``roversim run`` runs it once, ``roversim run --seeds`` once per seed."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from roversim.commands.drive import write_drive_outputs
from roversim.config import Scenario
from roversim.experiments.traversal import OnlineMapping, drive, final_errors
from roversim.io import write_json, write_npz, write_text
from roversim.mapping.capture import write_base_poses
from roversim.mapping.gridmap import map_error
from roversim.mapping.metrics import SUCCESS_ERROR_M
from roversim.mapping.pipeline import MappingPipeline
from roversim.mapping.registration.api import applied_kernel
from roversim.mapping.rockmap import write_rocks_csv
from roversim.progress import bar
from roversim.report.provenance import versions_line
from roversim.report.run_figs import plot_global_map, plot_rock_map
from roversim.versions import versions

SCORE_NAMES = {"corrected": "corrected", "odom": "odometry", "true": "true_poses"}


def run_job(scen: Scenario, out: Path, show_progress: bool = False) -> dict[str, Any]:
    """The main job into the folder ``out``; returns ``summary.json``'s content."""
    t0 = time.perf_counter()
    # registered and fused while the rover drives: only the latest maps keep their points
    online = OnlineMapping(scen, out_dir=out)
    with bar(scen.drive.distance_m, "drive", "m", show_progress, fractional=True) as b:
        trav = drive(scen, capture=True, on_progress=lambda d: b.update(min(d, b.total) - b.n),
                     online=online)
    pipe = trav.pipeline = online.pipe
    trav.timings_s["registration"] = online.registration_s
    t_map = time.perf_counter()
    grid = online.global_map("corrected")
    err = map_error(grid, trav.scene)
    err_odom = map_error(online.global_map("odom"), trav.scene)
    err_true = map_error(online.global_map("true"), trav.scene)
    trav.timings_s["global_map"] = time.perf_counter() - t_map + online.fusion_s
    t_score = time.perf_counter()
    scored = online.map_scores(trav)
    trav.timings_s["map_score"] = time.perf_counter() - t_score
    pairs = [p.to_dict() for p in online.pairs]
    n_ok = sum(p["error_after_m"] < SUCCESS_ERROR_M for p in pairs)
    dsum = trav.summary
    fe = final_errors(pipe)
    summary = {
        "scenario": scen.name, "seed": scen.seed,
        "registration": {"method": scen.registration.method,
                         "initializer": scen.registration.initializer,
                         "inner": scen.registration.inner,
                         "kernel": applied_kernel(scen.registration)},
        "local_maps": len(pipe.maps),
        "pairs": pairs,
        "pairs_under_success_error": n_ok,
        "pairs_success_fraction": n_ok / len(pairs) if pairs else None,
        "verdicts": {k: sum(p["verdict"].split("(")[0] == k for p in pairs)
                     for k in ("ok", "degenerate", "failed")},
        "pairs_accepted": sum(bool(p["accepted"]) for p in pairs),
        "median_error_before_m": statistics.median(p["error_before_m"] for p in pairs) if pairs else None,
        "median_error_after_m": statistics.median(p["error_after_m"] for p in pairs) if pairs else None,
        "map_rmse_m": err["rmse_m"], "map_rmse_odometry_m": err_odom["rmse_m"],
        "map_error": err, "map_error_odometry": err_odom,
        # the floor: the map fused from the true poses (each cell keeps its highest noisy
        # stereo point, which lies above the surface, so this is not zero)
        "map_rmse_true_poses_m": err_true["rmse_m"], "map_error_true_poses": err_true,
        # the Lunar Autonomy Challenge's score of the maps fused from each pose source
        "map_score": {SCORE_NAMES[k]: v.score.to_dict() for k, v in scored.items()},
        "map_score_settings": scen.map_score.model_dump(),
        # the final errors are those of the last local map's pose (where the last map was taken)
        **fe,
        **per_100m(fe, last_map_distance(trav.log.stations, pipe)),
        "drive": {"end_reason": trav.log.end_reason, "completed": trav.log.completed,
                  "measured_slip": dsum["slip"]["measured"], "distance_m": dsum["distance_m"],
                  "events": dsum["events"],
                  "odometry_error_at_end_m": dsum["final_odometry_error"]["horizontal_m"],
                  "duration_s": dsum["duration_s"]},
        "versions": versions(),
    }
    write_drive_outputs(trav, out)
    write_base_poses(out / "localmaps" / "poses_corrected.csv", [m.index for m in pipe.maps],
                     pipe.poses("corrected"))
    write_npz(out / "global_map.npz", **grid.to_npz_dict())
    plot_global_map(grid, trav.log, {"true": pipe.poses("true"), "odom": pipe.poses("odom"),
                                     "corrected": pipe.poses("corrected")},
                    out / "global_map.png",
                    f"{scen.name}: map RMSE {100 * err['rmse_m']:.1f} cm (odometry "
                    f"{100 * err_odom['rmse_m']:.1f} cm)")
    best = scored["corrected"]
    write_rocks_csv(best.rocks.rocks, out / "rocks_detected.csv")
    sc = best.score
    plot_rock_map(best.grid, best.rocks.flag, best.truth.rock, best.area, out / "rock_map.png",
                  f"{scen.name}: rock cells, precision {sc.rock_precision:.2f}, recall "
                  f"{sc.rock_recall:.2f}, F1 {sc.rock_f1:.2f} ({100 * sc.resolution_m:g} cm cells)")
    trav.timings_s["total"] = time.perf_counter() - t0
    summary["timings_s"] = {k: round(v, 3) for k, v in trav.timings_s.items()}
    write_json(out / "summary.json", summary)
    write_text(out / "report.md", report_markdown(summary))
    return summary


def last_map_distance(stations: list[dict], pipe: MappingPipeline) -> float | None:
    """Odometry's distance at the last local map's station: the final errors are that map's,
    so their rate per 100 m divides by it (not by the drive's whole distance, which runs up to a
    station spacing further)."""
    if not pipe.maps:
        return None
    last = pipe.maps[-1].index
    return next((float(st["odom_distance_m"]) for st in stations if st["index"] == last), None)


def per_100m(fe: dict[str, float], distance_m: float | None) -> dict[str, float]:
    """The final position errors per 100 m of odometry (how drift over long traverses reads)."""
    if not distance_m or distance_m <= 0:
        return {}
    return {f"final_position_error_per_100m_{w}_m": 100.0 * fe[f"final_position_error_{w}_m"]
            / distance_m for w in ("odometry", "corrected") if f"final_position_error_{w}_m" in fe}


def score_lines(ms: dict, tolerance_m: float) -> list[str]:
    """The map score table of ``report.md``: one column per pose source (cells within
    ``map_score.tolerance_m``)."""
    names = [k for k in ("odometry", "corrected", "true_poses") if k in ms]
    c = ms[names[0]]
    within = f"cells within {100 * tolerance_m:g} cm"
    rows = [(f"{within} (scored cells)", "cells_within_tolerance", "{:.1%}"),
            (f"{within} (observed cells)", "cells_within_tolerance_observed", "{:.1%}"),
            ("rock precision", "rock_precision", "{:.2f}"), ("rock recall", "rock_recall", "{:.2f}"),
            ("rock F1", "rock_f1", "{:.2f}"), ("geometric points (of 300)", "geometric_points", "{:.0f}"),
            ("rock points (of 300)", "rock_points", "{:.0f}")]
    out = [f"Map score (Lunar Autonomy Challenge style, {100 * c['resolution_m']:g} cm cells, "
           f"{c['cells']} cells scored):", "",
           "| | " + " | ".join(n.replace("_", " ") for n in names) + " |",
           "|---|" + "---|" * len(names)]
    for label, key, fmt in rows:
        out.append(f"| {label} | " + " | ".join(fmt.format(ms[n][key]) for n in names) + " |")
    return [*out, ""]


def report_markdown(s: dict) -> str:
    """The page a person reads first."""
    pairs = s["pairs"]
    d = s["drive"]
    nan = float("nan")
    lines = [f"# roversim run: {s['scenario']} (seed {s['seed']})", ""]
    if d["end_reason"] != "completed":
        lines += [f"**The drive did not complete: it ended `{d['end_reason']}` after "
                  f"{d['distance_m']['odometry']:.2f} m of odometry ({d['distance_m']['true_path']:.2f} m "
                  f"true). Odometry was {d['odometry_error_at_end_m']:.3f} m off at the end of the "
                  f"drive; the errors below are at the last local map, taken before the drive "
                  f"ended. `roversim run` exits with status 3.**", ""]
    lines += [
        f"Drive: {d['end_reason']}, odometry {d['distance_m']['odometry']:.2f} m, "
        f"true path {d['distance_m']['true_path']:.2f} m, measured slip "
        f"{d['measured_slip']:.3f}. {s['local_maps']} local maps.", "",
        f"Registration ({s['registration']['initializer']} + {s['registration']['method']}): "
        f"{s['pairs_under_success_error']}/{len(pairs)} consecutive pairs end under 5 cm; median "
        f"relative error {100 * (s['median_error_before_m'] or 0):.1f} cm from odometry -> "
        f"{100 * (s['median_error_after_m'] or 0):.2f} cm after registration.", "",
        "| at the last local map | odometry | corrected |", "|---|---|---|",
        f"| position error | {s.get('final_position_error_odometry_m', nan):.3f} m | "
        f"{s.get('final_position_error_corrected_m', nan):.3f} m |",
        f"| position error per 100 m of odometry | "
        f"{s.get('final_position_error_per_100m_odometry_m', nan):.3f} m | "
        f"{s.get('final_position_error_per_100m_corrected_m', nan):.3f} m |",
        f"| heading error | {s.get('final_heading_error_odometry_deg', nan):.2f} deg | "
        f"{s.get('final_heading_error_corrected_deg', nan):.2f} deg |",
        f"| global map RMSE vs truth | {100 * s['map_rmse_odometry_m']:.1f} cm | "
        f"{100 * s['map_rmse_m']:.1f} cm |", "",
        f"The map fused from the true poses, the sensor's floor: RMSE "
        f"{100 * s['map_rmse_true_poses_m']:.1f} cm, mean error "
        f"{100 * s['map_error_true_poses']['mean_m']:+.1f} cm (each cell keeps its highest noisy "
        f"stereo point, which lies above the surface).", "",
        "![global map](global_map.png)", "",
        *score_lines(s["map_score"], s["map_score_settings"]["tolerance_m"]),
        "![rock map](rock_map.png)", "",
        "Files: `summary.json` (all numbers), `global_map.npz` (elevation, variance, count), "
        "`rocks_detected.csv`, `trajectory.csv`, `drive.json`, `localmaps/`, `scene.ply`.", "",
        f"Timings (s): {', '.join(f'{k} {v:.1f}' for k, v in s['timings_s'].items())}.", "",
        versions_line(s["versions"]), "",
    ]
    return "\n".join(lines)
