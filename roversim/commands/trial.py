"""``roversim trial DIR --id N``: rerun one trial of a study alone and write its figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from pydantic import ValidationError

from roversim.commands.common import say
from roversim.config import Scenario, first_error, read_yaml
from roversim.errors import ConfigError
from roversim.experiments.study import kind_module, trial_spec
from roversim.outputs import check_out_dir, staged_out_dir


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("trial", help="rerun one trial of a study folder and write its figures")
    p.add_argument("dir", help="study folder written by `roversim sweep`")
    p.add_argument("--id", type=int, required=True, help="trial_id to rerun")
    p.add_argument("--out", default=None, help="where to write (default DIR/trial_<id>; "
                   "written whole, replacing an earlier rerun there)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    d = Path(args.dir)
    src = d / "scenario.yaml"
    if not src.is_file():
        raise ConfigError("not a study folder (no scenario.yaml; run `roversim sweep` first)",
                          file=str(src))
    try:  # read_yaml: an unreadable or malformed file is one ConfigError line
        scen = Scenario.model_validate(read_yaml(src))
    except ValidationError as e:
        raise first_error(e, Scenario, str(src)) from None
    spec = trial_spec(scen, args.id)
    out = check_out_dir(args.out if args.out else d / f"trial_{args.id}", key="--out")
    with staged_out_dir(out, "trial") as stage:
        row = kind_module(scen).rerun_trial(scen, spec, stage)
    keys = [k for k in ("trial_id", "shape", "method", "final_error_m", "final_yaw_error_deg",
                        "success") if k in row]
    say(args, "roversim trial: " + ", ".join(f"{k}={row[k]}" for k in keys) + f" -> {out}")
    return 0
