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


from roversim.commands.common import add_scenario_args, out_dir, scenario_from_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the main job: drive, capture, register, fuse the global map")
    add_scenario_args(p)
    p.add_argument("--method", default=None, help="registration method (registration.method)")
    p.add_argument("--initializer", default=None, help="none, grid or fpfh_fgr (registration.initializer)")
    p.add_argument("--slip", type=float, default=None, metavar="S", help="constant slip ratio")
    p.add_argument("--distance", type=float, default=None, metavar="M", help="drive distance, metres")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from roversim.commands.drive import _overrides, write_drive_outputs
    from roversim.experiments.traversal import drive, final_errors, map_rmse, register_maps
    from roversim.io import atomic_writer, write_json, write_npz
    from roversim.report.run_figs import plot_global_map

    t0 = time.perf_counter()
    ov = {**_overrides(args), "registration.method": args.method,
          "registration.initializer": args.initializer}
    scen = scenario_from_args(args, ov)
    out = out_dir(args)
    print(f"roversim run: {scen.name}: driving {scen.drive.distance_m:g} m ...", flush=True)
    trav = drive(scen, capture=True)
    print(f"roversim run: {len(trav.capture.maps)} local maps; registering ...", flush=True)
    pipe = register_maps(trav)
    t_map = time.perf_counter()
    grid, err = map_rmse(trav, pipe, "corrected")
    _, err_odom = map_rmse(trav, pipe, "odom")
    trav.timings_s["global_map"] = time.perf_counter() - t_map
    pairs = [p.to_dict() for p in pipe.pairs]
    n_ok = sum(p["error_after_m"] < scen.registration.success_error_m for p in pairs)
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
        **final_errors(pipe),
        "drive": {"end_reason": trav.log.end_reason, "measured_slip": trav.summary["slip"]["measured"],
                  "distance_m": trav.summary["distance_m"]},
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
    print(f"roversim run: {n_ok}/{len(pairs)} pairs under "
          f"{100 * scen.registration.success_error_m:g} cm; map RMSE {100 * err['rmse_m']:.1f} cm "
          f"(odometry {100 * err_odom['rmse_m']:.1f} cm); final position error "
          f"{summary.get('final_position_error_corrected_m', float('nan')):.3f} m "
          f"(odometry {summary.get('final_position_error_odometry_m', float('nan')):.3f} m); "
          f"{trav.timings_s['total']:.1f} s -> {out}")
    return 0


def report_markdown(s: dict) -> str:
    """The page a person reads first."""
    pairs = s["pairs"]
    lines = [
        f"# roversim run: {s['scenario']} (seed {s['seed']})", "",
        f"Drive: {s['drive']['end_reason']}, odometry {s['drive']['distance_m']['odometry']:.2f} m, "
        f"true path {s['drive']['distance_m']['true_path']:.2f} m, measured slip "
        f"{s['drive']['measured_slip']:.3f}. {s['local_maps']} local maps.", "",
        f"Registration ({s['registration']['initializer']} + {s['registration']['method']}): "
        f"{s['pairs_under_success_error']}/{len(pairs)} consecutive pairs end under 5 cm; median "
        f"relative error {100 * (s['median_error_before_m'] or 0):.1f} cm from odometry -> "
        f"{100 * (s['median_error_after_m'] or 0):.2f} cm after registration.", "",
        "| | odometry | corrected |", "|---|---|---|",
        f"| final position error | {s.get('final_position_error_odometry_m', float('nan')):.3f} m | "
        f"{s.get('final_position_error_corrected_m', float('nan')):.3f} m |",
        f"| final heading error | {s.get('final_heading_error_odometry_deg', float('nan')):.2f} deg | "
        f"{s.get('final_heading_error_corrected_deg', float('nan')):.2f} deg |",
        f"| global map RMSE vs truth | {100 * s['map_rmse_odometry_m']:.1f} cm | "
        f"{100 * s['map_rmse_m']:.1f} cm |", "",
        "![global map](global_map.png)", "",
        "Files: `summary.json` (all numbers), `global_map.npz` (elevation, variance, count), "
        "`trajectory.csv`, `drive.json`, `localmaps/`, `scene.ply`.", "",
        f"Timings (s): {', '.join(f'{k} {v:.1f}' for k, v in s['timings_s'].items())}.", "",
    ]
    return "\n".join(lines)



