"""``roversim sweep``: run or resume a Monte Carlo study into an output folder."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from roversim.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run (or resume) a Monte Carlo study: trials.csv, summary, figures")
    p.add_argument("scenario", help="study scenario: a YAML file or a shipped "
                   "scenario name (e.g. study_table1; list: `roversim scenarios`)")
    p.add_argument("--out", required=True, help="study folder (created; resumed if it has trials)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--executor", choices=["local", "ray"], default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray)")
    p.add_argument("--trials", type=int, default=None, help="run only the first N trials")
    p.add_argument("--seed", type=int, default=None, help="override the study seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from roversim.config import load_scenario
    from roversim.experiments.study import kind_module, run_study, trial_count

    if args.workers is not None and args.workers < 1:
        raise ConfigError("must be at least 1", key="--workers", value=args.workers)
    if args.trials is not None and args.trials < 1:
        raise ConfigError("must be at least 1", key="--trials", value=args.trials)
    scen = load_scenario(args.scenario, {"seed": args.seed})
    try:  # checks that span several keys (methods, axes): name the scenario file too
        kind_module(scen).validate(scen)
    except ConfigError as e:
        raise e.with_file(args.scenario) from None
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError("exists and is not a folder", key="--out", value=str(out))
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = run_study(scen, out, workers=args.workers, executor=args.executor,
                        address=args.address, max_trials=args.trials,
                        progress=not args.no_progress)
    dt = time.perf_counter() - t0
    n = min(trial_count(scen), args.trials or trial_count(scen))
    ran = max(0, summary["trials_done"] - summary["resumed_from_trials"])
    print(f"roversim sweep: {summary['trials_done']}/{n} trials in {out} "
          f"({ran} run now in {dt:.1f} s)")
    for g in summary.get("groups", []):
        if "rate" in g:
            print(f"  {g['shape']:>10s} {g['method']:>14s}: {g['successes']}/{g['trials']} = "
                  f"{100 * g['rate']:.1f} % [{100 * g['ci95_low']:.1f}, {100 * g['ci95_high']:.1f}]")
    (out / "sweep_timing.json").write_text(json.dumps({"seconds": dt, "trials_run": ran,
                                                       "workers": args.workers,
                                                       "executor": args.executor}) + "\n")
    return 0
