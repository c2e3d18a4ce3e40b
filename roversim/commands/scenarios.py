"""``roversim scenarios``: list the shipped scenarios, or copy one to edit it.

``roversim scenarios`` (or ``roversim scenarios list``) prints one line per shipped scenario:
its name and the first line of its leading comment. ``roversim scenarios copy NAME [DEST]``
writes the scenario's file to DEST (default ``./NAME.yaml``; a folder gets ``NAME.yaml`` inside)
and never overwrites an existing file. Any command taking a scenario also takes its name.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from roversim.errors import ConfigError
from roversim.resources import scenario_path, shipped_scenarios


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenarios", help="list the shipped scenarios, or copy one to edit it")
    p.set_defaults(func=run)
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.add_parser("list", help="name and description of every shipped scenario (default)")
    c = actions.add_parser("copy", help="copy a shipped scenario to a file (never overwrites)")
    c.add_argument("name", help="shipped scenario name (see `roversim scenarios`)")
    c.add_argument("dest", nargs="?", default=None,
                   help="file or existing folder to write (default ./NAME.yaml)")


def first_comment_line(text: str) -> str:
    """The first ``#`` comment line of a YAML file, without the ``#`` ('' if there is none)."""
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#"):
            return s.lstrip("#").strip()
    return ""


def run(args: argparse.Namespace) -> int:
    shipped = shipped_scenarios()
    if args.action in (None, "list"):
        width = max(len(n) for n in shipped)
        for name, t in shipped.items():
            print(f"{name:<{width}s}  {first_comment_line(t.read_text(encoding='utf-8'))}")
        return 0
    if args.name not in shipped:
        raise ConfigError("not a shipped scenario", key="NAME", value=args.name,
                          allowed=", ".join(shipped))
    src = scenario_path(args.name)
    if args.dest is not None and not args.dest.strip():
        raise ConfigError("empty path", key="DEST", value=args.dest,
                          allowed="a file or folder name, or none for ./NAME.yaml")
    dest = Path(args.dest) if args.dest is not None else Path(f"{args.name}.yaml")
    if dest.is_dir():
        dest = dest / src.name
    if dest.exists() or dest.is_symlink():
        raise ConfigError("exists, not overwritten (remove it or choose another DEST)",
                          key="DEST", value=str(dest))
    if not dest.parent.is_dir():
        raise ConfigError("folder does not exist", key="DEST", value=str(dest.parent))
    try:
        with open(dest, "xb") as f:  # "x": never overwrite, even if the file appeared meanwhile
            f.write(src.read_bytes())
    except OSError as e:
        raise ConfigError(f"cannot write: {e.strerror}", key="DEST", value=str(dest)) from None
    print(f"roversim scenarios: {args.name} -> {dest}")
    return 0
