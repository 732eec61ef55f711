"""One writer per output directory: an advisory lock file held for the life of the writer.

``hold(directory, name, what)`` takes an exclusive ``flock`` on ``directory/name`` (created if
needed) and writes who holds it.  A second writer gets a one-line :class:`UsageError` naming the
holder, instead of two runs overwriting each other's files.  The lock goes with the process that
holds it, however it ends (a SIGKILLed run leaves the file, never the lock), so a crashed run can
always be resumed.
"""

from __future__ import annotations

import fcntl
import os
import sys
from pathlib import Path

from common.runtime import UsageError


class OutputLock:
    """An exclusive lock on one file; ``release()`` (or process exit) frees it."""

    def __init__(self, path: Path, fd: int) -> None:
        self.path, self._fd = path, fd

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)   # closing the descriptor drops the flock
            self._fd = -1

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def hold(directory: Path | str, name: str, what: str) -> OutputLock:
    """Lock ``directory/name`` for ``what`` (e.g. "freekick train"); UsageError when it is held."""
    directory = Path(directory)
    path = directory / name
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise UsageError(f"cannot create the lock file {path}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        try:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
        finally:
            os.close(fd)
        raise UsageError(f"{directory} is in use by another run ({holder}); wait for it to end or use "
                         f"another --out") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid {os.getpid()}: {what} ({' '.join(sys.argv[:1])})\n".encode(), 0)
    return OutputLock(path, fd)
