"""One sweep per study folder: an exclusive ``flock`` on ``DIR/sweep.lock`` held for the run.

Two sweeps appending to one ``trials.csv`` would record every trial twice and a summary would
count both copies. So a sweep takes an exclusive, non-blocking ``fcntl.flock`` on a lock file
inside its folder before it touches anything else there, and holds it until it ends. The kernel
drops a ``flock`` when the last descriptor of its open file closes, which includes the holder
dying by ``kill -9``: a killed sweep never leaves the folder locked, and the same command
resumes. The descriptor is not inherited (Python opens files non-inheritable), so pool workers
or Ray processes that outlive the coordinator cannot keep the lock. The holder writes its pid
into the file, only to name it in the refusal.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path
from types import TracebackType

from roversim.errors import ConfigError

LOCK_NAME = "sweep.lock"


def _holder_pid(fd: int) -> int | None:
    """The pid the holder wrote, if it is written and that process is alive."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        pid = int(text)
        os.kill(pid, 0)
    except (ValueError, OSError):
        return None  # not written yet (the holder just took the lock), stale or unreadable
    return pid


class FolderLock:
    """Exclusive use of a study folder for one process; ``ConfigError`` if another has it."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd: int | None = None

    def acquire(self) -> "FolderLock":
        """Take the lock or refuse at once (never waits, never changes the holder's file)."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                os.close(fd)
                raise
            pid = _holder_pid(fd)
            os.close(fd)
            who = f"another sweep (pid {pid})" if pid else "another sweep"
            raise ConfigError(f"this study folder is in use by {who}; wait for it to end or "
                              "use another --out", key="--out", value=str(self.folder)) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Drop the lock (closing the descriptor releases the ``flock``)."""
        if self._fd is not None:
            os.ftruncate(self._fd, 0)  # no stale pid for the next reader
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()
