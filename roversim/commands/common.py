"""Flags shared by several sub-commands, the checks every job passes before its work starts,
and the progress and messages a job shows.

Order of a job (``terrain``, ``drive``, ``run``, ``nav``): parse flags -> load the scenario ->
check the output folder (:func:`roversim.outputs.check_out_dir`) -> check the job fits the
machine (:mod:`roversim.experiments.job_size`) -> work in a staging folder that becomes
``--out`` when the job is done (:func:`roversim.outputs.staged_out_dir`).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from roversim.config import Scenario, load_scenario
from roversim.experiments.job_size import check_fits, check_plannable_slip, estimate
from roversim.outputs import check_out_dir

#: exit status of a job whose drive ended stuck, tipped over or timed out (its outputs are
#: written and say so); 2 is a user's mistake, 0 a drive that completed
EXIT_DRIVE_FAILED = 3


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    """``[SCENARIO] --seed N --out DIR --force``, the flags every run command takes."""
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario YAML file or shipped scenario name (default: the shipped "
                   "`default`; list: `roversim scenarios`)")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--out", required=True,
                   help="output folder (created; a previous roversim output there is replaced)")
    add_force_arg(p)


def add_force_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true",
                   help="run even when the resource estimate says the job will not fit in memory")


def scenario_from_args(args: argparse.Namespace, overrides: dict[str, Any]) -> Scenario:
    """Load the scenario and apply the command-line overrides (flags win over the file)."""
    ov = {"seed": args.seed, **overrides}
    return load_scenario(args.scenario, ov)


def out_dir(args: argparse.Namespace) -> Path:
    """The checked output folder (nothing is created yet)."""
    return check_out_dir(args.out, key="--out")


def preflight(args: argparse.Namespace, scen: Scenario, command: str, *,
              capture: bool = False, slip_flag: str | None = None) -> None:
    """Refuse, before any work, a job that cannot plan its stations or would not fit."""

    if capture or command == "run":
        check_plannable_slip(scen, slip_flag)
    est = estimate(scen, command, capture=capture)
    check_fits(est, command, force=getattr(args, "force", False))
    if est.seconds > 120:
        say(args, f"roversim {command}: estimated {est.describe()}")


def quiet(args: argparse.Namespace) -> bool:
    return bool(getattr(args, "quiet", False))


def say(args: argparse.Namespace, message: str) -> None:
    """A progress or result line on stdout, unless ``--quiet``."""
    if not quiet(args):
        print(message, flush=True)


def progress_bar(args: argparse.Namespace, total: float, desc: str, unit: str):  # noqa: ANN201
    """A tqdm bar with ETA on stderr when it is a terminal; silent in logs and with --quiet."""

    enabled = not quiet(args) and sys.stderr.isatty()
    size = shutil.get_terminal_size((100, 20))  # a pty of size 0 (tqdm would hide the bar)
    return tqdm(total=total, desc=desc, unit=unit, disable=not enabled, mininterval=0.5,
                ncols=size.columns, nrows=size.lines, file=sys.stderr,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} {unit} "
                           "[{elapsed}<{remaining}]")
