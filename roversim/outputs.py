"""A command's output folder: checked before any work, written whole or not at all.

``check_out_dir`` turns every problem with ``--out`` (empty, under a file, not writable, a
folder of someone else's files, the current folder) into one :class:`ConfigError` line before
the command starts its work. :func:`staged_out_dir` then gives the command a fresh staging
folder beside the target (``.NAME.partial-PID-XXXX``); when the command finishes, the staging
folder replaces the target in two renames, so a reader sees the old complete result or the
new complete result, never a mix of both (a rerun leaves no stale files of the previous run)
and a failed or killed run leaves no half-written folder under the target's name. A marker file
(:data:`MARKER`) identifies folders roversim wrote, so only those are ever replaced.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from roversim.errors import ConfigError
from roversim.io import UMASK
from roversim.versions import versions

#: written into every output folder roversim made; only such folders are replaced by a rerun
MARKER = ".roversim"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def check_out_dir(value: str | os.PathLike[str] | None, *, key: str = "--out",
                  replace: bool = True) -> Path:
    """The absolute output folder for ``value``, or a ConfigError saying why it cannot be one.

    ``replace``: the folder will be replaced as a whole (run, drive, terrain, nav), so an
    existing folder must be empty or one roversim wrote. Otherwise (a sweep, which resumes into
    its folder) an existing folder must be empty or a study's: its ``scenario.yaml`` and no
    other command's marker.
    """
    text = "" if value is None else os.fspath(value)
    if not text.strip():
        raise ConfigError("an empty path would write into the current folder", key=key,
                          value=text, allowed="a folder path, e.g. out/run")
    out = Path(os.path.abspath(os.path.expanduser(text)))
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise ConfigError("is the current folder or holds it; the output needs a folder of its "
                          "own", key=key, value=text)
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise ConfigError("exists and is not a folder", key=key, value=text)
        if replace and not (out / MARKER).is_file() and any(out.iterdir()):
            raise ConfigError("holds files roversim did not write; use a new or empty folder",
                              key=key, value=text)
        if not replace:
            _check_study_folder(out, key, text)
            _probe_writable(out, key, text)
    # the nearest existing ancestor must be a folder we can write into
    anc = out.parent
    while not anc.exists():
        if anc.is_symlink():  # a dangling symlink on the way
            raise ConfigError(f"{anc} is a broken link", key=key, value=text)
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(f"{anc} is a file, not a folder", key=key, value=text)
    _probe_writable(anc, key, text)
    return out


def _check_study_folder(out: Path, key: str, text: str) -> None:
    """A non-empty folder a sweep may resume into: a study's ``scenario.yaml``, and nothing
    another roversim command wrote (its marker)."""
    if not any(out.iterdir()):
        return
    if (out / MARKER).is_file():
        raise ConfigError("holds the output of another roversim command, not a study; use a new "
                          "folder", key=key, value=text)
    if not (out / "scenario.yaml").is_file():
        raise ConfigError("holds files that are not a study's (no scenario.yaml); use a new or "
                          "empty folder, or the folder of the study to resume", key=key,
                          value=text)


def _probe_writable(folder: Path, key: str, text: str) -> None:
    try:
        probe = tempfile.mkdtemp(prefix=".roversim-probe-", dir=folder)
    except OSError as e:
        raise ConfigError(f"cannot write in {folder}: {e.strerror or e}", key=key,
                          value=text) from None
    os.rmdir(probe)


def write_marker(folder: Path, command: str) -> None:
    """Mark ``folder`` as written by roversim's ``command`` (with the versions used)."""

    (folder / MARKER).write_text(json.dumps({"command": command, "versions": versions()}) + "\n",
                                 encoding="utf-8")


def _clean_stale(out: Path) -> None:
    """Remove staging / retired folders of ``out`` left by runs that were killed."""
    for p in out.parent.glob(f".{out.name}.*-*"):
        parts = p.name[len(out.name) + 2:].split("-")
        if len(parts) >= 2 and parts[0] in ("partial", "old") and parts[1].isdigit() \
                and not _pid_alive(int(parts[1])):
            shutil.rmtree(p, ignore_errors=True)


@contextlib.contextmanager
def staged_out_dir(out: Path, command: str) -> Iterator[Path]:
    """Yield a staging folder beside ``out``; on success it becomes ``out`` (replacing a
    previous roversim output there), on any failure it is removed and ``out`` is untouched."""
    out.parent.mkdir(parents=True, exist_ok=True)
    _clean_stale(out)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-{os.getpid()}-", dir=out.parent))
    try:
        write_marker(stage, command)
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    os.chmod(stage, 0o777 & ~UMASK)  # mkdtemp made it private
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-{os.getpid()}-", dir=out.parent))
        os.rmdir(old)
        os.replace(out, old)
    os.replace(stage, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


__all__ = ["MARKER", "check_out_dir", "staged_out_dir", "write_marker"]
