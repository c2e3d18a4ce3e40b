"""``roversim sweep``: run or resume a Monte Carlo study into an output folder."""

from __future__ import annotations

import argparse

from roversim.commands.common import shows_progress
from roversim.config import load_scenario
from roversim.errors import ConfigError
from roversim.experiments.executors import check_ray_address
from roversim.experiments.study import kind_module, run_study, trial_count
from roversim.outputs import check_out_dir

MAX_TRIALS = 10_000_000  # one study's trial list is held in memory (about 1 kB a trial)

TRIALS_HELP = (
    "run only the first N trials of the study's run order, which spans the whole study: "
    "registration studies take each (terrain, station) in turn and, within it, each initial "
    "error for every shape and method; traversal sweeps take seed 0 of every axis combination "
    "(all methods), then seed 1, ...; slope sweeps seed 0 of every (soil, payload, slope), "
    "then seed 1, ... A later run with a larger N continues; trial ids, seeds "
    "and results do not depend on N or on the worker count")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run (or resume) a Monte Carlo study: trials.csv, summary, figures",
                       description="Run (or resume) a Monte Carlo study into a folder. One sweep "
                       "at a time per folder: a second one into a folder in use exits 2.")
    p.add_argument("scenario", help="study scenario: a YAML file or a shipped "
                   "scenario name (e.g. study_table1; list: `roversim scenarios`)")
    p.add_argument("--out", required=True, help="study folder (created; resumed if it has "
                   "trials; locked while the sweep runs)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes working on trials, this one included (default: all cores)")
    p.add_argument("--executor", choices=["local", "ray"], default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray)")
    p.add_argument("--trials", type=int, default=None, metavar="N", help=TRIALS_HELP)
    p.add_argument("--seed", type=int, default=None, help="override the study seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise ConfigError("must be at least 1", key="--workers", value=args.workers)
    if args.trials is not None and args.trials < 1:
        raise ConfigError("must be at least 1", key="--trials", value=args.trials)
    if args.address is not None and args.workers is not None:
        raise ConfigError("a Ray cluster runs one trial task per CPU it has; --workers sets the "
                          "local pool or the local Ray", key="--workers", value=args.workers,
                          allowed="no --workers with --address")
    check_ray_address(args.executor, args.address)
    scen = load_scenario(args.scenario, {"seed": args.seed})
    if "study" not in scen.model_fields_set:
        raise ConfigError("has no study section: a sweep runs the study a scenario describes",
                          file=args.scenario, key="study",
                          allowed="a study scenario, e.g. study_table1 or slip_sweep "
                          "(`roversim scenarios`); `roversim run` for one drive")
    try:  # checks that span several keys (methods, axes): name the scenario file too
        kind_module(scen).validate(scen)
    except ConfigError as e:
        raise e.with_file(args.scenario) from None
    n = trial_count(scen)
    if n > MAX_TRIALS:
        raise ConfigError(f"the study has {n:,} trials", file=args.scenario, key="study",
                          allowed=f"at most {MAX_TRIALS:,} in one study folder (fewer terrains, "
                          "stations, errors or seeds; split it into several studies)")
    out = check_out_dir(args.out, key="--out", replace=False)  # a sweep resumes into its folder
    out.mkdir(parents=True, exist_ok=True)
    s = run_study(scen, out, workers=args.workers, executor=args.executor,
                  address=args.address, max_trials=args.trials,
                  progress=shows_progress(args) and not args.no_progress)
    if args.quiet:
        return 0
    extra = ""
    if s["trials_done"] != s["trials_selected_done"] or s["trials_selected"] != s["trials_total"]:
        extra = f"; the study: {s['trials_done']}/{s['trials_total']}"
    print(f"roversim sweep: {s['trials_selected_done']}/{s['trials_selected']} trials in {out} "
          f"({s['trials_run']} run now in {s['seconds']:.1f} s{extra})")
    for g in s.get("groups", []):
        if "rate" in g:
            print(f"  {g['shape']:>10s} {g['method']:>14s}: {g['successes']}/{g['trials']} = "
                  f"{100 * g['rate']:.1f} % [{100 * g['ci95_low']:.1f}, {100 * g['ci95_high']:.1f}]")
    return 0

