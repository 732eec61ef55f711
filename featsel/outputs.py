"""All-or-nothing output files for the featsel commands.

Every file a command writes (``select``'s ``-o`` and ``--report``, ``evaluate``'s and ``sweep``'s
tables and figures) goes through one :class:`OutputSet`: each file is first written completely to a
temporary file in its own directory, and only when *all* of them are written are they renamed onto
their final names (``os.replace``, atomic within a directory).  A failure anywhere (a full disk, a
file-size limit, an unwritable directory, an error while computing a later file) removes the
temporaries and the directories the set created, so an existing output is never replaced by a
partial one and a failed command leaves nothing behind.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with OutputSet() as out:
    ...     out.write_text(d / "a.txt", "one\\n")
    ...     out.write_text(d / "b.txt", "two\\n")
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']

A problem the user can fix is raised as :class:`featsel.errors.FeatselInputError` naming the file
(``OUT: cannot write (File too large)``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from featsel.errors import FeatselInputError

__all__ = ["OutputSet", "check_output_dir"]


def _reason(err: OSError) -> str:
    return err.strerror or str(err)


def _missing_dirs(directory: Path) -> list[Path]:
    """The ancestors of ``directory`` (itself included) that do not exist, outermost first."""
    missing = []
    d = directory
    while not d.exists():
        missing.append(d)
        if d.parent == d:
            break
        d = d.parent
    return missing[::-1]


def check_output_dir(directory: str | os.PathLike, what: str = "--out") -> Path:
    """Check, without creating anything, that ``directory`` is or can be made a writable directory.

    Raises FeatselInputError when it exists and is not a directory, or when its nearest existing
    ancestor is not a writable directory.  Used before a long command starts, so that bad input
    fails fast and leaves no directory behind.
    """
    path = Path(directory)
    if path.exists() and not path.is_dir():
        raise FeatselInputError(f"{what} {str(path)!r} exists and is not a directory")
    missing = _missing_dirs(path)
    base = missing[0].parent if missing else path
    if not base.is_dir():
        raise FeatselInputError(f"{what} {str(path)!r}: cannot create ({str(base)!r} is not a directory)")
    if not os.access(base, os.W_OK | os.X_OK):
        raise FeatselInputError(f"{what} {str(path)!r}: cannot create ({str(base)!r}: Permission denied)")
    return path


class OutputSet:
    """Files written together: all renamed into place at the end of the ``with`` block, or none.

    Use :meth:`write_text` / :meth:`write_bytes` for content in memory, and :meth:`write_with` for a
    writer that needs a path (a matplotlib figure).  With ``make_dirs=True`` missing parent
    directories are created (and removed again on failure); otherwise a missing directory is an
    error.  Leaving the block by an exception discards everything; leaving it normally commits
    (:meth:`commit`), and an error while committing is a FeatselInputError.  The renames of a
    commit happen one after the other, each atomic; they are in one directory or a few, after
    every file is complete, so the window in which only some are in place is that of a few renames.
    """

    def __init__(self, *, make_dirs: bool = False) -> None:
        self.make_dirs = make_dirs
        self._pending: list[tuple[Path, Path]] = []   # (temporary, final)
        self._created: list[Path] = []                # directories made by this set, outermost first

    # -- writing

    def _temporary(self, final: Path) -> Path:
        missing = _missing_dirs(final.parent) if self.make_dirs else []
        for d in missing:
            try:
                d.mkdir()
            except FileExistsError:
                continue
            except OSError as err:
                raise FeatselInputError(f"{final}: cannot write ({d}: {_reason(err)})") from None
            self._created.append(d)
        try:
            # the final suffix kept last: writers that pick the format by it (matplotlib) still can
            fd, name = tempfile.mkstemp(dir=final.parent, prefix=f".{final.stem}.", suffix=f".tmp{final.suffix}")
        except OSError as err:
            raise FeatselInputError(f"{final}: cannot write ({_reason(err)})") from None
        os.close(fd)
        temp = Path(name)
        self._pending.append((temp, final))
        return temp

    def write_with(self, path: str | os.PathLike, writer: Callable[[Path], object]) -> None:
        """Let ``writer(temporary_path)`` write the file that becomes ``path``."""
        final = Path(path)
        temp = self._temporary(final)
        try:
            writer(temp)
        except OSError as err:
            raise FeatselInputError(f"{final}: cannot write ({_reason(err)})") from None

    def write_bytes(self, path: str | os.PathLike, data: bytes) -> None:
        def write(temp: Path) -> None:
            with open(temp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())

        self.write_with(path, write)

    def write_text(self, path: str | os.PathLike, text: str) -> None:
        self.write_bytes(path, text.encode("utf-8"))

    # -- committing

    def commit(self) -> None:
        """Rename every temporary onto its final name (after all were written)."""
        for _temp, final in self._pending:
            if final.is_dir():
                self.discard()
                raise FeatselInputError(f"{final}: cannot write (Is a directory)")
        done = 0
        try:
            for temp, final in self._pending:
                os.replace(temp, final)
                done += 1
        except OSError as err:
            # only a rename can fail here (same directory, so hardly ever): drop what is left
            failed = self._pending[done][1]
            self._pending = self._pending[done:]
            self.discard()
            raise FeatselInputError(f"{failed}: cannot write ({_reason(err)})") from None
        self._pending = []
        self._created = []

    def discard(self) -> None:
        """Remove the temporaries and the (empty) directories this set created."""
        for temp, _ in self._pending:
            try:
                temp.unlink()
            except FileNotFoundError:
                pass
        self._pending = []
        for d in reversed(self._created):
            try:
                d.rmdir()
            except OSError:
                pass   # not empty: something else wrote there meanwhile; leave it
        self._created = []

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()
