"""Flags shared by several sub-commands, the checks every job passes before its work starts,
and the progress and messages a job shows.

Order of a job (``terrain``, ``drive``, ``run``, ``nav``): parse flags -> load the scenario ->
check the output folder (:func:`roversim.outputs.check_out_dir`) -> check the job fits the
machine (:mod:`roversim.experiments.job_size`) -> work in a staging folder that becomes
``--out`` when the job is done (:func:`roversim.outputs.staged_out_dir`).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from roversim.config import Scenario, load_scenario
from roversim.experiments.job_size import check_fits, check_plannable_slip, estimate
from roversim.outputs import check_out_dir
from roversim.progress import bar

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
                   help="run even when the resource estimate says the job will not fit in memory "
                   "or would run for more than a day")


def scenario_from_args(args: argparse.Namespace, overrides: dict[str, Any]) -> Scenario:
    """Load the scenario and apply the command-line overrides (flags win over the file)."""
    ov = {"seed": args.seed, **overrides}
    return load_scenario(args.scenario, ov)


def out_dir(args: argparse.Namespace) -> Path:
    """The checked output folder (nothing is created yet)."""
    return check_out_dir(args.out, key="--out")


def preflight(args: argparse.Namespace, scen: Scenario, command: str, *,
              capture: bool = False, slip_flag: str | None = None, workers: int = 1,
              jobs: int = 1) -> None:
    """Refuse, before any work, a job that cannot plan its stations or would not fit (with
    ``workers`` copies of it running at once, ``jobs`` of them in all: the time is that of
    ``ceil(jobs / workers)`` one after another)."""
    if capture or command == "run":
        check_plannable_slip(scen, slip_flag)
    est = estimate(scen, command, capture=capture)
    what = command if workers == 1 else f"{command} on {workers} workers"
    if jobs > 1:
        what = f"{command} of {jobs:,} seeds on {workers} worker(s)"
    check_fits(replace(est, memory_bytes=est.memory_bytes * workers,
                       seconds=est.seconds * -(-jobs // workers)), what,
               force=getattr(args, "force", False))
    if est.seconds > 120:
        say(args, f"roversim {command}: estimated {est.describe()}")


def quiet(args: argparse.Namespace) -> bool:
    return bool(getattr(args, "quiet", False))


def say(args: argparse.Namespace, message: str) -> None:
    """A progress or result line on stdout, unless ``--quiet``."""
    if not quiet(args):
        print(message, flush=True)


def shows_progress(args: argparse.Namespace) -> bool:
    """Progress bars on a terminal only: silent in logs and with ``--quiet``."""
    return not quiet(args) and sys.stderr.isatty()


def progress_bar(args: argparse.Namespace, total: float, desc: str, unit: str) -> tqdm:
    """A bar with ETA for a long job (:func:`roversim.progress.bar`) when it shows."""
    return bar(total, desc, unit, shows_progress(args), fractional=True)
