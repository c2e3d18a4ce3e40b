"""Flags shared by several sub-commands, and turning them into scenario overrides."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from roversim.config import Scenario, load_scenario
from roversim.errors import ConfigError


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    """``[SCENARIO] --seed N --out DIR``, the flags every run command takes."""
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario YAML file or shipped scenario name (default: the shipped "
                   "`default`; list: `roversim scenarios`)")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--out", required=True, help="output folder (created)")


def scenario_from_args(args: argparse.Namespace, overrides: dict[str, Any]) -> Scenario:
    """Load the scenario and apply the command-line overrides (flags win over the file)."""
    ov = {"seed": args.seed, **overrides}
    return load_scenario(args.scenario, ov)


def out_dir(args: argparse.Namespace) -> Path:
    """The output folder, created; a file in the way is a user error."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError("exists and is not a folder", key="--out", value=str(out))
    out.mkdir(parents=True, exist_ok=True)
    return out
