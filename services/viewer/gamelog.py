"""Replay side of the viewer: a game log written by ``--record`` (sim_server/record.py), indexed.

The file is read once into memory and indexed by each record's byte offset; a frame is decoded only
when it is shown, so a long training log (about 600 bytes a cycle) stays cheap to seek in.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

from services.viewer.frames import TRAIL_LEN, Trail, frame
from sim_server.record import read_log


@dataclass
class GameLog:
    """The records of one game log: ``len(log)``, ``log.frame(i)``, ``log.index_of(cycle)``."""

    path: Path
    header: dict[str, Any]
    data: bytes
    offsets: list[int] = field(default_factory=list)   # start of record i (and one past the last)
    cycles: list[int] = field(default_factory=list)

    @classmethod
    def open(cls, path: str | Path) -> GameLog:
        """Read and index a game log; ValueError (one line) when it is missing or not a game log."""
        header, records = read_log(path)   # checks the header
        records.close()
        try:
            data = Path(path).read_bytes()
        except OSError as exc:
            raise ValueError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
        log = cls(Path(path), header, data)
        unpacker = msgpack.Unpacker(raw=False, strict_map_key=True, max_buffer_size=max(len(data), 1024))
        unpacker.feed(data)
        next(unpacker)   # the header
        pos = unpacker.tell()
        while True:
            try:
                rec = next(unpacker)
            except StopIteration:
                break
            except (ValueError, msgpack.UnpackException):   # a torn last record: the log ends before it
                break
            end = unpacker.tell()
            if isinstance(rec, dict) and isinstance(rec.get("cycle"), int):
                log.offsets.append(pos)
                log.cycles.append(rec["cycle"])
            pos = end
        log.offsets.append(pos)
        if not log.cycles:
            raise ValueError(f"{str(path)!r} holds no cycle records")
        return log

    def __len__(self) -> int:
        return len(self.cycles)

    def record(self, i: int) -> dict[str, Any]:
        return msgpack.unpackb(self.data[self.offsets[i]:self._end(i)], raw=False, strict_map_key=True)

    def _end(self, i: int) -> int:
        return self.offsets[i + 1]

    def index_of(self, cycle: int) -> int:
        """The index of the first record at or after ``cycle`` (clamped to the log)."""
        return min(bisect.bisect_left(self.cycles, int(cycle)), len(self.cycles) - 1)

    def frame(self, i: int) -> dict[str, Any]:
        """Record ``i`` as the page's frame, with the ball's trail over the records before it."""
        i = max(0, min(int(i), len(self) - 1))
        trail = Trail()
        for j in range(max(0, i - TRAIL_LEN + 1), i + 1):
            ball = self.record(j).get("ball") or {}
            trail.add(float(ball.get("x", 0.0)), float(ball.get("y", 0.0)))
        f = frame(self.record(i)) or {"t": "frame", "cycle": self.cycles[i]}
        f.update(trail=trail.points(), index=i, count=len(self))
        return f
