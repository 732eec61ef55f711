"""The live side of the viewer: passive zenoh subscriptions of one run.

* ``fk/{run}/monitor`` (the whole true state every cycle) and ``fk/{run}/trainer/cmd`` (the
  trainer's episode says) are subscribed only while a browser watches (:meth:`LiveSource.watch`),
  so the server's monitor stream stays off otherwise (it publishes only while it has a matching
  subscriber);
* ``fk/{run}/player/*/report`` (the learners' per-episode reports) and the run's liveliness tokens
  ``fk/{run}/alive/*`` are subscribed all along (a few messages per episode).

The two per-cycle keys are received into zenoh ring channels (the newest :data:`RING` samples are
kept on zenoh's side, older ones dropped; no Python callback runs per cycle), drained by
:meth:`LiveSource.poll` at the web server's pace: it reads only the ball's position out of each
monitor record (for the trail) and decodes just the newest one and the one of a ``go``.  So a slow
viewer or browser loses samples and never slows the lockstep, and no subscriber ever blocks the
router.  Nothing is queried.

Follow mode (``prefix`` instead of ``run``): watch the first run, in id order, whose id starts with
the prefix and whose trainer token lives (``fk/*/alive/trainer``), and move on to the next one when it
ends (how ``freekick reproduce --view`` follows a study's trials).
"""

from __future__ import annotations

import struct
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import msgpack
import zenoh

from common.keys import RUN_ID, Keys, id_from_key
from services.viewer.episodes import EpisodeTracker, trainer_says
from services.viewer.frames import Trail, frame

STALE_S = 3.0   # no monitor record for this long while watched: the page says so
RING = 256      # per-cycle samples kept between two polls (a poll every 1/FPS s: about 50 at 1000 cycles/s)
_BALL = b"\xa4ball\x84\xa1x\xcb"   # the look's ball map as sim_server.wire.LookEncoder packs it
_Y = b"\xa1y\xcb"
_CYCLE = b"\x86\xa5cycle"
_INT = {0xcc: ">B", 0xcd: ">H", 0xce: ">I", 0xcf: ">Q"}


@dataclass
class Poll:
    """What changed since the last poll: a new frame, a new panel, the status line."""

    frame: dict[str, Any] | None
    episode: dict[str, Any] | None
    status: str
    run: str | None


def ball_xy(data: bytes) -> tuple[float, float] | None:
    """The ball's x, y out of a monitor record's bytes without decoding it (None: another layout)."""
    i = data.find(_BALL)
    if i < 0 or data[i + 17:i + 20] != _Y:
        return None
    return struct.unpack_from(">d", data, i + 9)[0], struct.unpack_from(">d", data, i + 20)[0]


def record_cycle(data: bytes) -> int | None:
    """A monitor record's cycle out of its bytes (None: another layout)."""
    if not data.startswith(_CYCLE) or len(data) < 8:
        return None
    b = data[7]
    if b < 0x80:
        return b
    fmt = _INT.get(b)
    return struct.unpack_from(fmt, data, 8)[0] if fmt else None


def _unpack(data: bytes) -> Any:
    try:
        return msgpack.unpackb(data, raw=False, strict_map_key=True)
    except Exception:
        return None


class LiveSource:
    """One run (or the followed run of a study) on an open zenoh session."""

    def __init__(self, session: zenoh.Session, endpoint: str, run: str | None = None, prefix: str | None = None,
                 wait_s: float = 20.0) -> None:
        if (run is None) == (prefix is None):
            raise ValueError("give a run id or a run prefix")
        self.session, self.endpoint, self.prefix, self.wait_s = session, endpoint, prefix, wait_s
        self._lock = threading.Lock()
        self._latest: bytes | None = None      # the newest monitor record
        self._recent: deque[tuple[int | None, bytes]] = deque(maxlen=RING)   # (cycle, record)
        self._seq = self._sent_seq = 0
        self._trail = Trail()
        self._last_data = 0.0
        self._t0 = time.monotonic()
        self._present: set[str] = set()        # ids with a live token in the watched run
        self._trainers: set[str] = set()       # follow mode: runs whose trainer token lives
        self.episodes = EpisodeTracker()
        self._ep_version = -1
        self._watching = False
        self._subs: list[Any] = []             # monitor, trainer cmd ring channels (while watched)
        self._run_subs: list[Any] = []         # reports + tokens (while the run is the one shown)
        self._follow_sub = None
        self.run: str | None = None
        if prefix is not None:
            self._follow_sub = session.liveliness().declare_subscriber("fk/*/alive/trainer", self._on_trainer,
                                                                       history=True)
        else:
            self._switch(run)

    # ---- the per-cycle keys, drained by poll() -------------------------------------------------
    def _drain(self) -> None:
        mon, cmd = (self._subs + [None, None])[:2]
        if mon is None:
            return
        got = False
        while (sample := mon.try_recv()) is not None:
            data = sample.payload.to_bytes()
            xy = ball_xy(data)
            if xy is None:   # not the server's layout (a replayed log, say): decode it
                look = _unpack(data)
                ball = look.get("ball") if isinstance(look, dict) else None
                xy = (float(ball.get("x", 0.0)), float(ball.get("y", 0.0))) if isinstance(ball, dict) else None
            if xy is not None:
                self._trail.add(*xy)
            self._recent.append((record_cycle(data), data))
            got = True
        if got:
            self._latest = self._recent[-1][1]
            self._seq += 1
            self._last_data = time.monotonic()
        while cmd is not None and (sample := cmd.try_recv()) is not None:
            data = sample.payload.to_bytes()
            if b"ev" not in data:   # the common cycle: an empty cmd, nothing to decode
                continue
            msg = _unpack(data)
            says = trainer_says(msg)
            if says:
                pos = self._positions(msg.get("cycle"))
                for ev in says:
                    self.episodes.on_say(ev, pos)

    def _positions(self, cycle: Any) -> dict[str, tuple[float, float]]:
        """Everybody's position in the monitor record of ``cycle`` (else the newest one)."""
        data = next((d for c, d in reversed(self._recent) if c == cycle), self._latest)
        look = _unpack(data) if data is not None else None
        if not isinstance(look, dict):
            return {}
        pos = {p["id"]: (float(p["x"]), float(p["y"])) for p in look.get("players") or []
               if isinstance(p, dict) and "id" in p and "x" in p and "y" in p}
        ball = look.get("ball")
        if isinstance(ball, dict):
            pos["ball"] = (float(ball.get("x", 0.0)), float(ball.get("y", 0.0)))
        return pos

    def _on_report(self, sample: zenoh.Sample) -> None:
        msg = _unpack(sample.payload.to_bytes())
        pid = id_from_key(str(sample.key_expr))
        if isinstance(msg, dict) and pid is not None:
            self.episodes.on_report(pid, msg)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        pid = id_from_key(str(sample.key_expr))
        if pid is None:
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._present.add(pid)
            else:
                self._present.discard(pid)

    def _on_trainer(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        if len(parts) != 4 or not RUN_ID.match(parts[1]) or not parts[1].startswith(self.prefix or ""):
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._trainers.add(parts[1])
            else:
                self._trainers.discard(parts[1])

    # ---- the web server's side (one thread: the event loop) -----------------------------------
    def _undeclare(self, subs: list[Any]) -> None:
        for s in subs:
            try:
                s.undeclare()
            except Exception:
                pass
        subs.clear()

    def _switch(self, run: str | None) -> None:
        """Show ``run`` from now on (declare its subscribers, forget the previous run's state)."""
        self._undeclare(self._subs)
        self._undeclare(self._run_subs)
        with self._lock:
            self.run, self._latest, self._present = run, None, set()
            self._recent.clear()
            self._trail.clear()
            self._seq = self._sent_seq = 0
            self._last_data = 0.0
            self._t0 = time.monotonic()
        self.episodes = EpisodeTracker()
        self._ep_version = -1
        if run is None:
            return
        k = Keys(run)
        self._run_subs += [self.session.declare_subscriber(k.report_all, self._on_report),
                           self.session.liveliness().declare_subscriber(k.alive_all, self._on_alive, history=True)]
        if self._watching:
            self._declare_watch()

    def _declare_watch(self) -> None:
        k = Keys(self.run)
        ring = zenoh.handlers.RingChannel
        self._subs += [self.session.declare_subscriber(k.monitor, ring(RING)),
                       self.session.declare_subscriber(k.trainer_cmd, ring(RING))]

    def watch(self, on: bool) -> None:
        """Subscribe to the per-cycle keys while somebody watches, and only then."""
        if on == self._watching:
            return
        self._watching = on
        if on and self.run is not None:
            self._declare_watch()
        elif not on:
            self._undeclare(self._subs)

    def _status(self, now: float) -> str:
        if self.run is None:
            return (f"waiting for a run whose id starts with {self.prefix!r} on {self.endpoint} "
                    f"({now - self._t0:.0f} s)")
        if self._last_data and now - self._last_data < STALE_S:
            return ""
        if self._last_data:
            return f"run {self.run}: no monitor data for {now - self._last_data:.0f} s (the run ended or stopped)"
        if now - self._t0 < self.wait_s:
            return f"waiting for run {self.run} on {self.endpoint} ..."
        there = "its processes are present but send no monitor data" if self._present else "nothing of it is on the bus"
        return (f"run {self.run} has not shown up on {self.endpoint} after {now - self._t0:.0f} s ({there}): "
                f"check --run and --connect")

    def poll(self) -> Poll:
        """The newest state; ``frame`` and ``episode`` are None when unchanged since the last poll."""
        if self.prefix is not None:
            with self._lock:
                runs = sorted(self._trainers)
            if self.run not in runs and runs and (self.run is None or not self._fresh()):
                self._switch(runs[0])
        self._drain()
        now = time.monotonic()
        out_frame = None
        if self._seq != self._sent_seq and self._latest is not None:
            self._sent_seq = self._seq
            out_frame = frame(_unpack(self._latest))
            if out_frame is not None:
                out_frame["trail"] = self._trail.points()
        episode = None
        if self.episodes.version != self._ep_version:
            self._ep_version = self.episodes.version
            episode = self.episodes.snapshot()
        return Poll(out_frame, episode, self._status(now), self.run)

    def _fresh(self) -> bool:
        return bool(self._last_data) and time.monotonic() - self._last_data < STALE_S

    def close(self) -> None:
        self._undeclare(self._subs)
        self._undeclare(self._run_subs)
        if self._follow_sub is not None:
            self._undeclare([self._follow_sub])
