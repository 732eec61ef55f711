"""The game log: ``--record FILE`` writes one msgpack map per cycle, read back by replay.py.

Format (a plain msgpack stream, no framing of its own):

1. a header ``{"format": "freekick-gamelog", "version": 1, "run": str, "started": ISO-8601 UTC,
   "server_params": {...the whole table...}}``;
2. one record per cycle, exactly the ``look`` map of that cycle (PROTOCOL.md's trainer look:
   cycle, mode, score, ball, players, events), written as the server published it.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import msgpack

from common.protocol import encode
from sim_server.params import ServerParams

FORMAT = "freekick-gamelog"
VERSION = 1


class GameRecorder:
    """Appends the per-cycle records to a file (buffered; flushed every 100 records and on close)."""

    def __init__(self, path: str | Path, run: str, params: ServerParams) -> None:
        try:
            self._f: BinaryIO | None = open(path, "wb")
        except OSError as exc:
            raise ValueError(f"cannot write the game log {str(path)!r}: {exc.strerror or exc}") from None
        started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        self._f.write(encode({"format": FORMAT, "version": VERSION, "run": run, "started": started,
                              "server_params": params.as_dict()}))
        self._n = 0

    def write(self, record: bytes) -> None:
        """Append one cycle's look, already msgpack-encoded."""
        if self._f is None:
            return
        self._f.write(record)
        self._n += 1
        if self._n % 100 == 0:
            self._f.flush()

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


def read_log(path: str | Path) -> tuple[dict[str, Any], Iterator[dict[str, Any]]]:
    """Open a game log: its header and an iterator over the cycle records.

    Raises ValueError with a one-line reason when the file is missing or is not a game log.  A
    truncated last record (a server killed mid-write) ends the iteration quietly.
    """
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    unpacker = msgpack.Unpacker(f, raw=False, strict_map_key=True, max_buffer_size=64 * 2**20)
    try:
        header = next(unpacker)
    except (StopIteration, ValueError, msgpack.UnpackException) as exc:
        f.close()
        raise ValueError(f"{str(path)!r} is not a freekick game log ({type(exc).__name__})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        f.close()
        raise ValueError(f"{str(path)!r} is not a freekick game log (no {FORMAT} header)")

    def records() -> Iterator[dict[str, Any]]:
        try:
            while True:
                try:
                    rec = next(unpacker)
                except StopIteration:
                    return
                except (ValueError, msgpack.UnpackException):
                    return
                if isinstance(rec, dict):
                    yield rec
        finally:
            f.close()

    return header, records()
