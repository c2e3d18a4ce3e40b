"""Append-only, crash-safe trial results: one CSV row per finished trial.

Rows are written by the coordinating process only, each as one ``os.write`` of a whole line on a
file opened with ``O_APPEND`` followed by ``fsync``, so a ``kill -9`` at any moment leaves every
earlier row intact and at most a torn last line, which :meth:`TrialStore.open` drops when the same
command resumes. The header is fixed by the study's column list.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from roversim.errors import ConfigError
from roversim.io import atomic_writer
from roversim.report.trial_rows import unique_trials


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


class TrialStore:
    """``trials.csv`` of a study folder: resume-aware appends with a fixed header."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.done: set[int] = set()
        self._fd: int | None = None

    def open(self) -> "TrialStore":
        """Read finished trial ids (dropping a torn last line) and open for appending."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists() and self.path.stat().st_size > 0:
            text = self.path.read_text(encoding="utf-8")
            lines = text.split("\n")
            header = next(csv.reader([lines[0]]))
            if header != self.columns:
                raise ConfigError("trials.csv in this folder belongs to another study (its "
                                  "columns differ); use a new --out folder", file=str(self.path))
            good = [lines[0]]
            for line in lines[1:]:
                if not line:
                    continue
                row = next(csv.reader([line]))
                if len(row) != len(self.columns):
                    continue  # torn line from a killed run
                try:
                    tid = int(row[0])
                except ValueError:
                    continue
                if tid in self.done:
                    continue
                self.done.add(tid)
                good.append(line)
            clean = "\n".join(good) + "\n"
            if clean != text:  # rewrite atomically without the torn tail

                with atomic_writer(self.path) as f:
                    f.write(clean)
        else:
            self._write_line(self.columns, create=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        return self

    def _line(self, values: Iterable[Any]) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_fmt(v) for v in values])
        return buf.getvalue()

    def _write_line(self, values: Iterable[Any], create: bool = False) -> None:
        data = self._line(values).encode("utf-8")
        if create:
            with atomic_writer(self.path, "wb") as f:
                f.write(data)
            return
        assert self._fd is not None
        os.write(self._fd, data)
        os.fsync(self._fd)

    def append(self, row: dict[str, Any]) -> None:
        """Append one finished trial (keys must be the study's columns)."""
        self._write_line(row.get(c) for c in self.columns)
        self.done.add(int(row[self.columns[0]]))

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "TrialStore":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_trials(path: Path) -> list[dict[str, str]]:
    """The rows of a trials.csv as dicts of strings, one per trial id
    (:func:`roversim.report.trial_rows.unique_trials`)."""
    with open(path, newline="", encoding="utf-8") as f:
        return unique_trials(csv.DictReader(f))
