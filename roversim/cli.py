"""The ``roversim`` command: thin argument parsing that calls the packages.

Each sub-command lives in ``roversim/commands/<name>.py`` with ``add_parser(subparsers)`` and
``run(args) -> int``. Exit status: 0 done; 2 a user's mistake (:class:`ConfigError`, a bad
flag: one line on stderr, never a traceback, nothing written); 3 a drive that ended stuck,
tipped over or timed out (its outputs are written and say so); 130 interrupted (Ctrl-C), 143
terminated (SIGTERM, as a batch system or ``timeout`` sends it): both leave what an interrupt
leaves, a resumable sweep and no half-written folder.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings

from roversim.commands import drive, nav, run, scenarios, sweep, terrain, train, trial
from roversim.errors import ConfigError
from roversim.versions import versions

#: the sub-commands, in the order ``roversim --help`` lists them
COMMANDS = [terrain, drive, run, sweep, trial, nav, train, scenarios]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="roversim", description="roversim: headless planetary-rover traversal "
                     "and map-registration simulator (PyBullet, ray-cast stereo, ICP, Monte Carlo).")
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print the versions of roversim and its numerical dependencies")
    parser.add_argument("--quiet", "-q", action="store_true",
                        help="no progress bars or progress lines (errors and warnings still)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


class _Version(argparse.Action):
    """``--version`` without argparse's line wrapping."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:  # noqa: ANN001
        sys.stdout.write(version_line() + "\n")
        raise SystemExit(0)


def version_line() -> str:
    """``roversim X (python ..., numpy ..., ...)``: the versions that decide the numbers."""

    v = versions()
    deps = ", ".join(f"{k} {x}" for k, x in v.items() if k not in ("roversim", "implementation") and x)
    return f"roversim {v['roversim']} ({deps})"


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    sys.stderr.write(f"roversim: warning: {message}\n")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is so that it unwinds as an interrupt does: staging
    folders removed, a sweep's finished trials kept, its workers stopped."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _warning_line
    # the caller's own handler comes back afterwards (main() also runs inside other programs)
    previous = (signal.signal(signal.SIGTERM, _terminate)
                if threading.current_thread() is threading.main_thread() else None)
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        sys.stderr.write(f"roversim {args.command}: error: {_naming_the_scenario(e, args)}\n")
        return 2
    except Terminated:
        sys.stderr.write("roversim: terminated\n")
        return 143
    except KeyboardInterrupt:
        sys.stderr.write("roversim: interrupted\n")
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


#: scenario keys a flag of ``run``, ``drive`` or ``terrain`` sets, and the flag's attribute
FLAG_OF_KEY = {"registration.method": "method", "registration.initializer": "initializer",
               "drive.distance_m": "distance", "slip.soil": "soil", "slip": "slip",
               "terrain.site": "site", "terrain.shapes": "shape", "seed": "seed"}


def _naming_the_scenario(e: ConfigError, args: argparse.Namespace) -> ConfigError:
    """A scenario key's error names where its value came from (checks made after loading
    raise without a file): the flag that set it, else the scenario the user gave. A flag's
    own error names the flag alone."""
    if not e.key or e.key.startswith("-"):
        return e
    for key, attr in FLAG_OF_KEY.items():
        if (e.key == key or e.key.startswith(key + ".")) and getattr(args, attr, None) is not None:
            return e.with_file("--" + attr)
    scenario = getattr(args, "scenario", None)
    return e.with_file(str(scenario)) if scenario else e


if __name__ == "__main__":
    raise SystemExit(main())
