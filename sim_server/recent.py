"""The recent monitor records, for a viewer that asks instead of subscribing (extension).

A browser shows a few frames a second of a lockstep that runs about a thousand cycles a second.
Subscribing to ``fk/{run}/monitor`` costs every cycle: the server puts the record, the router
forwards it, the viewer's zenoh threads wake up for it, all on the CPUs the lockstep waits for.
Instead the server keeps references to the newest :data:`KEEP` records (the look bytes it builds
anyway) and the trainer's episode says, and answers a query on ``fk/{run}/server/recent?since=N``
with what came after cycle N, in one small reply (:class:`RecentReply`):

    {"cycle": the newest cycle kept, "balls": [[cycle, x, y], ...] (the ball of every such cycle),
     "records": [record bytes, ...] (the newest one and those of the says' cycles, oldest first),
     "says": [[cycle, say map], ...]}

Each record is byte for byte what ``fk/{run}/monitor`` would have carried (game 0's look in a
batched run).  A reply stays under :data:`REPLY_MAX` bytes, because a lowlatency zenoh link does
not fragment (a larger message would be dropped silently): the oldest records go first.  Nothing
is kept while nobody asks: the store is *watched* for :data:`WATCH_S` after each query and forgets
everything when that lapses.  docs/protocol-extensions.md describes it.
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import msgpack

from sim_server.wire import look_ball_xy, look_cycle

KEEP = 256      # records kept (about a quarter of a second of the lockstep; a viewer asks 2 times a second by default)
KEEP_SAYS = 64  # trainer says with an "ev" kept (three per episode)
WATCH_S = 2.0   # the store keeps records this long after the last query
_SINCE = re.compile(r"[0-9]{1,12}")
MAX_RECORDS = 24       # whole records in one reply
REPLY_MAX = 60_000     # bytes of one reply (a lowlatency link's batch is 65,535 and is not fragmented)


def episode_says(cmds: Any) -> list[dict]:
    """The ``say`` payloads with an ``ev`` among one game's trainer commands (the episode events)."""
    out = []
    for c in cmds or ():
        if isinstance(c, (list, tuple)) and len(c) == 2 and c[0] == "say" and isinstance(c[1], dict) \
                and "ev" in c[1]:
            out.append(c[1])
    return out


class RecentRecords:
    """The newest records and says; written by the lockstep, read by the query callback."""

    def __init__(self, keep: int = KEEP, keep_says: int = KEEP_SAYS, watch_s: float = WATCH_S) -> None:
        self._records: deque[tuple[int, bytes]] = deque(maxlen=keep)
        self._says: deque[tuple[int, dict]] = deque(maxlen=keep_says)
        self._watch_s = watch_s
        self._until = 0.0        # monotonic time until which the store is watched
        self._lock = threading.Lock()

    @property
    def watched(self) -> bool:
        """True while a query came within the last WATCH_S; turning False forgets what was kept."""
        if self._until == 0.0:
            return False
        if time.monotonic() < self._until:
            return True
        with self._lock:
            self._until = 0.0
            self._records.clear()
            self._says.clear()
        return False

    def add(self, cycle: int, record: bytes) -> None:
        with self._lock:
            self._records.append((cycle, record))

    def add_says(self, cycle: int, says: list[dict]) -> None:
        with self._lock:
            self._says.extend((cycle, s) for s in says)

    def reply(self, since: int | None) -> bytes:
        """The reply to a query (and the store is watched from now on)."""
        with self._lock:
            self._until = time.monotonic() + self._watch_s
            records = [(c, r) for c, r in self._records if since is None or c > since]
            says = [[c, s] for c, s in self._says if since is None or c > since]
        balls = []
        for c, r in records:
            xy = look_ball_xy(r)
            if xy is not None:
                balls.append([c, xy[0], xy[1]])
        wanted = {c for c, _ in says}
        whole = [r for c, r in records if c in wanted]
        if records and (not whole or whole[-1] is not records[-1][1]):
            whole.append(records[-1][1])   # the newest
        whole = whole[-MAX_RECORDS:]
        newest = records[-1][0] if records else since

        def pack() -> bytes:
            return msgpack.packb({"cycle": newest, "balls": balls, "records": whole, "says": says}, use_bin_type=True)

        data = pack()
        while len(data) > REPLY_MAX:   # the oldest go first: records, then half the trail, then says
            if len(whole) > 1:
                whole = whole[1:]
            elif len(balls) > 1:
                balls = balls[len(balls) // 2:]
            elif says:
                says = says[1:]
            else:
                break
            data = pack()
        return data


@dataclass(frozen=True)
class RecentReply:
    """A server/recent reply, checked field by field (what the viewer uses of it)."""

    cycle: int | None
    balls: list[tuple[float, float]]
    records: list[bytes]
    says: list[tuple[int, dict]]


def _cycle(v: Any) -> bool:
    return type(v) is int and 0 <= v < 2**53


def _coord(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and abs(v) <= 1e4


def decode_reply(data: bytes | None) -> RecentReply | None:
    """A reply's bytes checked: None when malformed; entries of the wrong shape are left out."""
    if data is None:
        return None
    try:
        msg = msgpack.unpackb(data, raw=False, strict_map_key=True)
    except Exception:
        return None
    if not isinstance(msg, dict):
        return None
    cycle, balls, records, says = (msg.get(k) for k in ("cycle", "balls", "records", "says"))
    if (cycle is not None and not _cycle(cycle)) or not all(isinstance(v, list) for v in (balls, records, says)):
        return None
    return RecentReply(
        cycle,
        [(float(b[1]), float(b[2])) for b in balls
         if isinstance(b, list) and len(b) == 3 and _cycle(b[0]) and _coord(b[1]) and _coord(b[2])],
        [r for r in records if isinstance(r, bytes) and look_cycle(r) is not None],
        [(s[0], s[1]) for s in says if isinstance(s, list) and len(s) == 2 and _cycle(s[0]) and isinstance(s[1], dict)])


def parse_since(parameters: Any) -> int | None:
    """The ``since`` of a query's parameters: a cycle number, or None (absent or not a number)."""
    try:
        raw = parameters.get("since")
    except Exception:
        return None
    raw = None if raw is None else str(raw)
    if raw is None or not _SINCE.fullmatch(raw):   # ASCII digits only ("²".isdigit() is True, int() refuses it)
        return None
    return int(raw)
