"""The live side of the viewer: passive zenoh subscriptions of one run, and queries of its server.

* While a browser watches (:meth:`LiveSource.watch`), the viewer asks the server for its recent
  monitor records and the trainer's episode says (``fk/{run}/server/recent?since=N``,
  sim_server.recent) once per poll, at the web server's pace (:meth:`LiveSource.poll`): one query
  and one reply a poll instead of two messages every cycle, so nothing is put, forwarded or
  received per cycle for the viewer and the server's monitor stream stays off.  Once
  :data:`ASK_MISSES` queries in a row have found nobody to answer (a log played back by ``freekick
  replay`` on ``fk/{run}/monitor``, an older server, a server not up yet), the run is also watched the
  way PROTOCOL.md offers, until a query is answered again: ``fk/{run}/monitor`` and ``fk/{run}/trainer/cmd``
  are subscribed, into zenoh ring channels (the newest :data:`RING` samples kept on zenoh's side, no
  Python callback per cycle) drained by each poll.
* ``fk/{run}/player/*/report`` (the learners' per-episode reports; game 0's on
  ``fk/{run}/batch/player/*/report`` in a batched run) and the run's liveliness tokens ``fk/{run}/alive/*``
  are subscribed all along (a few messages per episode).

Of each record only the ball's position is read (for the trail) and the newest one is decoded (and
the one of each episode say, for the positions of the policy).  A slow viewer or browser loses
records and never slows the lockstep, and no subscriber ever blocks the router.

Follow mode (``prefix`` instead of ``run``): watch the first run, in id order, whose id starts with
the prefix and whose trainer token lives (``fk/*/alive/trainer``), and move on to the next one when it
ends (how ``freekick reproduce --view`` follows a study's trials).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import msgpack
import zenoh

from common.batch import unpack_many
from common.keys import RUN_ID, Keys, id_from_batch_key, id_from_key
from services.viewer.episodes import EpisodeTracker, trainer_says
from services.viewer.frames import Trail, frame
from sim_server.recent import decode_reply
from sim_server.wire import look_ball_xy, look_cycle

STALE_S = 3.0   # no monitor record for this long while watched: the page says so
RING = 256      # per-cycle samples kept between two polls (the newest 256; a poll every 1/FPS s is 1000 cycles apart at
                # 1000 cycles/s and 1 frame/s: only the newest episode is shown)
ASK_TIMEOUT_S = 0.15  # a recent-records query is over after this (a loopback reply takes about 1 ms)
ASK_MISSES = 3        # queries in a row that nobody answered: subscribe to the monitor stream instead


@dataclass
class Poll:
    """What changed since the last poll: a new frame, a new panel, the status line."""

    frame: dict[str, Any] | None
    episode: dict[str, Any] | None
    status: str
    run: str | None


def _record_ball(data: bytes) -> tuple[float, float] | None:
    """The ball's x, y of a monitor record (read in place, or decoded when laid out otherwise)."""
    xy = look_ball_xy(data)
    if xy is None:   # not the server's layout (a replayed log, say): decode it
        look = _unpack(data)
        ball = look.get("ball") if isinstance(look, dict) else None
        if not isinstance(ball, dict):
            return None
        x, y = ball.get("x", 0.0), ball.get("y", 0.0)
        if not isinstance(x, (int, float)) or not isinstance(y, (int, float)):
            return None
        xy = float(x), float(y)
    return xy if math.isfinite(xy[0]) and math.isfinite(xy[1]) else None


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
        self._subs: list[Any] = []             # monitor, trainer cmd ring channels (while watched, fallback)
        self._asking = False                   # watched by asking the server (server/recent)
        self._ask: Any = None                  # the replies' handler of the last poll's query
        self._ask_misses = 0                   # queries in a row nobody answered
        self._since: int | None = None         # the newest cycle received so far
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
        if self._asking and self.run is not None:
            self._drain_asked()
        mon, cmd = (self._subs + [None, None])[:2]
        if mon is None:
            return
        self._add_records([sample.payload.to_bytes() for sample in iter(mon.try_recv, None)])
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

    def _add_records(self, records: list[bytes], balls: list[tuple[float, float]] | None = None) -> None:
        """Monitor records, oldest first: the recent ones by cycle, the newest; and the trail, from
        ``balls`` (the ball of every cycle, from the server) or else from the records themselves."""
        if balls is None:
            balls = [xy for xy in map(_record_ball, records) if xy is not None]
        for xy in balls:
            self._trail.add(*xy)
        for data in records:
            self._recent.append((look_cycle(data), data))
        if records:
            self._latest = self._recent[-1][1]
            self._seq += 1
            self._last_data = time.monotonic()

    def _drain_asked(self) -> None:
        """Take the reply to the last poll's query and ask again (polls are at least 1/60 s apart and a
        loopback reply takes about a millisecond; one that is not there by the next poll is not taken)."""
        replies, self._ask = self._ask, None
        if replies is not None:
            try:
                reply = replies.try_recv()
            except Exception:
                reply = None
            got = decode_reply(reply.ok.payload.to_bytes()) if reply is not None and reply.ok is not None else None
            if got is None:
                self._ask_misses += 1
                if self._ask_misses >= ASK_MISSES and not self._subs:
                    self._subscribe()   # nobody answers (yet): the monitor stream, as PROTOCOL.md has it
            else:
                self._ask_misses = 0
                if self._subs:          # the server answers after all: the stream is no longer needed
                    self._undeclare(self._subs)
                if got.cycle is not None:
                    self._since = got.cycle
                self._add_records(got.records, got.balls)
                for say_cycle, ev in got.says:
                    self.episodes.on_say(ev, self._positions(say_cycle))
        selector = Keys(self.run).recent + ("" if self._since is None else f"?since={self._since}")
        try:
            self._ask = self.session.get(selector, timeout=ASK_TIMEOUT_S)
        except Exception:   # a closed session: the status line will say the data stopped
            self._ask = None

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

    def _on_batch_report(self, sample: zenoh.Sample) -> None:
        """A learner's reports of one cycle in a batched run (``[game, report, ...]``): game 0's, the
        game the records show."""
        items = unpack_many(sample.payload.to_bytes())
        pid = id_from_batch_key(str(sample.key_expr))
        if not isinstance(items, list) or pid is None:
            return
        for game, payload in items:
            if game == 0:
                msg = _unpack(payload)
                if isinstance(msg, dict):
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
        self._asking, self._ask, self._since = False, None, None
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
                           self.session.declare_subscriber(k.batch_report_all, self._on_batch_report),
                           self.session.liveliness().declare_subscriber(k.alive_all, self._on_alive, history=True)]
        if self._watching:
            self._declare_watch()

    def _declare_watch(self) -> None:
        self._asking, self._ask, self._ask_misses = True, None, 0

    def _subscribe(self) -> None:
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
            self._asking, self._ask = False, None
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

    def poll(self, panel: bool = True) -> Poll:
        """The newest state; ``frame`` and ``episode`` are None when unchanged since the last poll
        (``episode`` also when ``panel`` is False: its snapshot, and the policies in it, are computed
        only when the panel is to be sent)."""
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
        if panel and self.episodes.version != self._ep_version:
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
