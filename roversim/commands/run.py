"""``roversim run``: the main job. Terrain -> drive with slip -> local maps at 70 % overlap ->
each map registered to the previous one from odometry -> corrected trajectory -> global map.

Outputs in ``--out``: ``summary.json`` (per-pair errors before/after registration, map errors
with corrected and with odometry poses, final position errors, timings), ``global_map.npz``
(``elevation``, ``variance``, ``count``, ``resolution_m``, ``origin_xy_m``), ``global_map.png``,
``report.md`` (read this first), and the drive outputs (``trajectory.csv``, ``drive.json``,
``trajectory.png``, ``scene.ply``, ``localmaps/``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

from roversim.commands.common import (EXIT_DRIVE_FAILED, add_scenario_args, out_dir, preflight,
                                      progress_bar, say, scenario_from_args)
from roversim.config import Scenario
from roversim.mapping.metrics import SUCCESS_ERROR_M
from roversim.outputs import staged_out_dir
from roversim.report.provenance import versions_line


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the main job: drive, capture, register, fuse the global map")
    add_scenario_args(p)
    p.add_argument("--method", default=None, help="registration method (registration.method)")
    p.add_argument("--initializer", default=None, help="none, grid or fpfh_fgr (registration.initializer)")
    p.add_argument("--slip", type=float, default=None, metavar="S",
                   help="constant slip ratio S in [-1, 1) (1 would mean no progress)")
    p.add_argument("--distance", type=float, default=None, metavar="M", help="drive distance, metres")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="run seeds SEED .. SEED+N-1 (one folder each, resumable) and write the "
                        "median and range of the headline figures (seeds.json, seeds.md, seeds.png)")
    p.add_argument("--workers", type=int, default=None,
                   help="with --seeds: worker processes (default: all cores)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from roversim.commands.drive import _overrides

    ov = {**_overrides(args), "registration.method": args.method,
          "registration.initializer": args.initializer}
    scen = scenario_from_args(args, ov)
    slip_flag = "--slip" if args.slip is not None else None
    if args.seeds is not None:
        from roversim.commands.run_seeds import run_seeds

        return run_seeds(args, scen, slip_flag)
    out = out_dir(args)
    preflight(args, scen, "run", slip_flag=slip_flag)
    say(args, f"roversim run: {scen.name}: driving {scen.drive.distance_m:g} m ...")
    with staged_out_dir(out, "run") as stage:
        summary = run_job(scen, stage, args)
    _print_result(args, summary, out)
    return 0 if summary["drive"]["end_reason"] == "completed" else EXIT_DRIVE_FAILED


def run_job(scen: Scenario, out: Path, args: argparse.Namespace | None = None) -> dict[str, Any]:
    """The main job into the folder ``out``; returns ``summary.json``'s content."""
    from roversim.commands.drive import write_drive_outputs
    from roversim.experiments.traversal import drive, final_errors, map_rmse, register_maps
    from roversim.io import atomic_writer, write_json, write_npz
    from roversim.report.run_figs import plot_global_map
    from roversim.versions import versions

    t0 = time.perf_counter()
    ns = args if args is not None else argparse.Namespace(quiet=True)
    with progress_bar(ns, scen.drive.distance_m, "drive", "m") as bar:
        def moved(d: float) -> None:
            bar.update(min(d, bar.total) - bar.n)
        trav = drive(scen, capture=True, on_progress=moved)
    maps = trav.capture.maps
    with progress_bar(ns, len(maps), "register", "maps") as bar:
        pipe = register_maps(trav, on_map=lambda k: bar.update(1))
    t_map = time.perf_counter()
    grid, err = map_rmse(trav, pipe, "corrected")
    _, err_odom = map_rmse(trav, pipe, "odom")
    trav.timings_s["global_map"] = time.perf_counter() - t_map
    pairs = [p.to_dict() for p in pipe.pairs]
    n_ok = sum(p["error_after_m"] < SUCCESS_ERROR_M for p in pairs)
    dsum = trav.summary
    summary = {
        "scenario": scen.name, "seed": scen.seed,
        "registration": {"method": scen.registration.method,
                         "initializer": scen.registration.initializer,
                         "inner": scen.registration.inner, "kernel": scen.registration.kernel},
        "local_maps": len(pipe.maps),
        "pairs": pairs,
        "pairs_under_success_error": n_ok,
        "pairs_success_fraction": n_ok / len(pairs) if pairs else None,
        "median_error_before_m": statistics.median(p["error_before_m"] for p in pairs) if pairs else None,
        "median_error_after_m": statistics.median(p["error_after_m"] for p in pairs) if pairs else None,
        "map_rmse_m": err["rmse_m"], "map_rmse_odometry_m": err_odom["rmse_m"],
        "map_error": err, "map_error_odometry": err_odom,
        # the final errors are those of the last local map's pose (where the last map was taken)
        **final_errors(pipe),
        "drive": {"end_reason": trav.log.end_reason, "completed": trav.log.completed,
                  "measured_slip": dsum["slip"]["measured"], "distance_m": dsum["distance_m"],
                  "events": dsum["events"],
                  "odometry_error_at_end_m": dsum["final_odometry_error"]["horizontal_m"],
                  "duration_s": dsum["duration_s"]},
        "versions": versions(),
    }
    write_drive_outputs(trav, out)
    write_npz(out / "global_map.npz", **grid.to_npz_dict())
    plot_global_map(grid, trav.log, {"true": pipe.poses("true"), "odom": pipe.poses("odom"),
                                     "corrected": pipe.poses("corrected")},
                    out / "global_map.png",
                    f"{scen.name}: map RMSE {100 * err['rmse_m']:.1f} cm (odometry "
                    f"{100 * err_odom['rmse_m']:.1f} cm)")
    trav.timings_s["total"] = time.perf_counter() - t0
    summary["timings_s"] = {k: round(v, 3) for k, v in trav.timings_s.items()}
    write_json(out / "summary.json", summary)
    with atomic_writer(out / "report.md") as f:
        f.write(report_markdown(summary))
    return summary


def _print_result(args: argparse.Namespace, s: dict[str, Any], out: Path) -> None:
    nan = float("nan")
    n_pairs = len(s["pairs"])
    say(args, f"roversim run: {s['pairs_under_success_error']}/{n_pairs} pairs under 5 cm; map "
              f"RMSE {100 * s['map_rmse_m']:.1f} cm (odometry {100 * s['map_rmse_odometry_m']:.1f}"
              f" cm); final position error {s.get('final_position_error_corrected_m', nan):.3f} m "
              f"(odometry {s.get('final_position_error_odometry_m', nan):.3f} m); "
              f"{s['timings_s']['total']:.1f} s -> {out}")
    if s["drive"]["end_reason"] != "completed":
        import sys

        sys.stderr.write(f"roversim run: the drive ended {s['drive']['end_reason']} after "
                         f"{s['drive']['distance_m']['odometry']:.2f} m of odometry; the "
                         f"figures are at the last local map (exit status {EXIT_DRIVE_FAILED})\n")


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
        f"| heading error | {s.get('final_heading_error_odometry_deg', nan):.2f} deg | "
        f"{s.get('final_heading_error_corrected_deg', nan):.2f} deg |",
        f"| global map RMSE vs truth | {100 * s['map_rmse_odometry_m']:.1f} cm | "
        f"{100 * s['map_rmse_m']:.1f} cm |", "",
        "![global map](global_map.png)", "",
        "Files: `summary.json` (all numbers), `global_map.npz` (elevation, variance, count), "
        "`trajectory.csv`, `drive.json`, `localmaps/`, `scene.ply`.", "",
        f"Timings (s): {', '.join(f'{k} {v:.1f}' for k, v in s['timings_s'].items())}.", "",
        versions_line(s["versions"]), "",
    ]
    return "\n".join(lines)
