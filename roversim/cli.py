"""The ``roversim`` command: thin argument parsing that calls the packages.

Each sub-command lives in ``roversim/commands/<name>.py`` with ``add_parser(subparsers)`` and
``run(args) -> int``. A user's mistake (:class:`ConfigError`, a bad flag) prints one line on
stderr and exits with status 2; never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from roversim.errors import ConfigError

COMMANDS = ["terrain", "drive", "run", "sweep", "trial", "nav", "scenarios"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="roversim", description="roversim: headless planetary-rover traversal "
                     "and map-registration simulator (PyBullet, ray-cast stereo, ICP, Monte Carlo).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"roversim.commands.{name}").add_parser(sub)
    return parser


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    sys.stderr.write(f"roversim: warning: {message}\n")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _warning_line
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        sys.stderr.write(f"roversim {args.command}: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("roversim: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
