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
import sys
import warnings
from pathlib import Path
from typing import Any

from roversim.commands import common
from roversim.commands.drive import _overrides, add_soil_arg
from roversim.commands.run_job import run_job
from roversim.commands.run_seeds import run_seeds
from roversim.errors import ConfigError
from roversim.outputs import staged_out_dir


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the main job: drive, capture, register, fuse the global map")
    common.add_scenario_args(p)
    p.add_argument("--method", default=None,
                   help="registration method (registration.method): icp, overlap_icp, "
                        "trimmed_icp, open3d_icp, gicp, an entry point of roversim.registration, "
                        "or a plugin package.module:function")
    p.add_argument("--initializer", default=None, help="none, grid or fpfh_fgr (registration.initializer)")
    p.add_argument("--slip", type=float, default=None, metavar="S",
                   help="constant slip ratio S in [-1, 1) (1 would mean no progress)")
    add_soil_arg(p)
    p.add_argument("--distance", type=float, default=None, metavar="M", help="drive distance, metres")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="run seeds SEED .. SEED+N-1 (one folder each, resumable) and write the "
                        "median and range of the headline figures (seeds.json, seeds.md, seeds.png)")
    p.add_argument("--workers", type=int, default=None,
                   help="with --seeds: processes running seeds, this one included (default: all cores)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    ov = {**_overrides(args), "registration.method": args.method,
          "registration.initializer": args.initializer}
    scen = common.scenario_from_args(args, ov)
    if "study" in scen.model_fields_set:  # a study scenario: its one drive is rarely what is meant
        warnings.warn(f"{args.scenario}: run drives the scenario once and leaves its study "
                      f"section ({scen.study.kind}) unused; `roversim sweep` runs the study",
                      stacklevel=1)
    slip_flag = "--slip" if args.slip is not None else None
    if args.seeds is not None:
        return run_seeds(args, scen, slip_flag)
    if args.workers is not None:
        raise ConfigError("runs seeds side by side: one run is one process", key="--workers",
                          value=args.workers, allowed="--workers with --seeds N")
    out = common.out_dir(args)
    common.preflight(args, scen, "run", slip_flag=slip_flag)
    common.say(args, f"roversim run: {scen.name}: driving {scen.drive.distance_m:g} m ...")
    with staged_out_dir(out, "run") as stage:
        summary = run_job(scen, stage, common.shows_progress(args))
    _print_result(args, summary, out)
    return 0 if summary["drive"]["end_reason"] == "completed" else common.EXIT_DRIVE_FAILED


def _print_result(args: argparse.Namespace, s: dict[str, Any], out: Path) -> None:
    nan = float("nan")
    n_pairs = len(s["pairs"])
    common.say(args, f"roversim run: {s['pairs_under_success_error']}/{n_pairs} pairs under 5 cm; map "
              f"RMSE {100 * s['map_rmse_m']:.1f} cm (odometry {100 * s['map_rmse_odometry_m']:.1f}"
              f" cm); final position error {s.get('final_position_error_corrected_m', nan):.3f} m "
              f"(odometry {s.get('final_position_error_odometry_m', nan):.3f} m); "
              f"{s['timings_s']['total']:.1f} s -> {out}")
    if s["drive"]["end_reason"] != "completed":
        sys.stderr.write(f"roversim run: the drive ended {s['drive']['end_reason']} after "
                         f"{s['drive']['distance_m']['odometry']:.2f} m of odometry; the "
                         f"figures are at the last local map (exit status {common.EXIT_DRIVE_FAILED})\n")
