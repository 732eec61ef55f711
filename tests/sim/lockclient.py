"""A small lockstep client for the sim tests: one zenoh session that can join as the trainer and as
players, answer each cycle, and collect what it receives.  Used in-process by the tests and run as
its own OS process by ``python tests/sim/lockclient.py`` (see main)."""

from __future__ import annotations

import queue
import sys
import threading
import time
from typing import Any

import zenoh

from common.bus import BusConfig, close_quietly, declare_token, open_session
from common.keys import Keys
from common.protocol import (
    PROTOCOL_VERSION,
    ErrorMsg,
    InitReply,
    InitRequest,
    Look,
    Sense,
    StatusReply,
    decode,
    encode,
)


def init(session: zenoh.Session, keys: Keys, req: InitRequest, timeout: float = 10.0) -> InitReply:
    """Query ``server/init`` until a reply that is not a refusal marked ``retry`` (the server has not
    seen our liveliness token yet); the last refusal when ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    reply = None
    while time.monotonic() < deadline:
        for r in session.get(keys.init, payload=encode(req), timeout=2.0):
            if r.ok is not None:
                reply = decode(r.ok.payload.to_bytes(), InitReply)
                if not (reply and reply.retry):
                    return reply
        time.sleep(0.1)
    if reply is not None:
        return reply
    raise AssertionError("no init reply")


class Client:
    """Join as trainer and/or players; ``sense``/``look`` queues hold the decoded messages."""

    def __init__(self, endpoint: str, run: str, mode: str = "client") -> None:
        self.session = open_session(BusConfig(mode=mode, connect=[endpoint]), wait_s=10)
        self.keys = Keys(run)
        self.senses: dict[str, queue.Queue] = {}
        self.errors: dict[str, queue.Queue] = {}
        self.looks: queue.Queue = queue.Queue()
        self._entities: list[Any] = []
        self._tokens: dict[str, Any] = {}
        self._pubs: dict[str, zenoh.Publisher] = {}
        self.join_tokens: dict[str, bytes | None] = {}  # id -> the token of its join (attached to its cmds)

    def _init(self, req: InitRequest, timeout: float = 10.0) -> InitReply:
        return init(self.session, self.keys, req, timeout)

    def join_player(self, side: str, unum: int, role: str = "", goalie: bool = False, token: bool = False,
                    alive: bool = True) -> InitReply:
        """Join as player ``side``/``unum``; ``token``: ask for a join token (attached to its cmds from
        then on); ``alive=False``: without declaring its liveliness token first (the server refuses)."""
        pid = f"{side}{unum}"
        q: queue.Queue = queue.Queue()
        eq: queue.Queue = queue.Queue()
        self.senses[pid], self.errors[pid] = q, eq
        self._entities.append(self.session.declare_subscriber(
            self.keys.sense(pid), lambda s: q.put(decode(s.payload.to_bytes(), Sense))))
        self._entities.append(self.session.declare_subscriber(
            self.keys.error(pid), lambda s: eq.put(decode(s.payload.to_bytes(), ErrorMsg))))
        if alive:
            self._tokens[pid] = declare_token(self.session, self.keys.alive(pid))
        self._pubs[pid] = self.session.declare_publisher(self.keys.cmd(pid),
                                                         congestion_control=zenoh.CongestionControl.BLOCK)
        reply = self._init(InitRequest(protocol=PROTOCOL_VERSION, client="player", side=side, unum=unum,
                                       role=role, goalie=goalie, token=token), timeout=10.0 if alive else 2.0)
        if reply and reply.ok:
            self.join_tokens[pid] = reply.token
        return reply

    def join_trainer(self, token: bool = False) -> InitReply:
        self._entities.append(self.session.declare_subscriber(
            self.keys.look, lambda s: self.looks.put(decode(s.payload.to_bytes(), Look))))
        self._tokens["trainer"] = declare_token(self.session, self.keys.alive_trainer)
        self._pubs["trainer"] = self.session.declare_publisher(self.keys.trainer_cmd,
                                                               congestion_control=zenoh.CongestionControl.BLOCK)
        reply = self._init(InitRequest(protocol=PROTOCOL_VERSION, client="trainer", token=token))
        if reply and reply.ok:
            self.join_tokens["trainer"] = reply.token
        return reply

    def leave(self, pid: str) -> None:
        tok = self._tokens.pop(pid, None)
        if tok is not None:
            tok.undeclare()

    def send(self, pid: str, msg: Any) -> None:
        self._pubs[pid].put(encode(msg), attachment=self.join_tokens.get(pid))

    def send_raw(self, key: str, data: bytes, attachment: bytes | None = None) -> None:
        self.session.put(key, data, attachment=attachment)

    def status(self, wait: float = 10.0) -> StatusReply:
        """The server's status; retried (bounded) because a query sent before this client's session
        has learnt the server's queryable gets no reply at all."""
        deadline = time.monotonic() + wait
        while True:
            for r in self.session.get(self.keys.status, timeout=3.0):
                if r.ok is not None:
                    return decode(r.ok.payload.to_bytes(), StatusReply)
            if time.monotonic() >= deadline:
                raise AssertionError(f"no status reply within {wait} s")
            time.sleep(0.05)

    def close(self) -> None:
        for e in self._entities:
            try:
                e.undeclare()
            except Exception:
                pass
        for t in self._tokens.values():
            try:
                t.undeclare()
            except Exception:
                pass
        close_quietly(self.session)


def trivial_player(endpoint: str, run: str, side: str, unum: int, seconds: float) -> int:
    """An OS-process player: answers every sense with a dash 100 (or a turn every 5th cycle)."""
    session = open_session(BusConfig(mode="client", connect=[endpoint]), wait_s=10)
    keys = Keys(run)
    pid = f"{side}{unum}"
    pub = session.declare_publisher(keys.cmd(pid), congestion_control=zenoh.CongestionControl.BLOCK)
    done = threading.Event()

    def on_sense(sample: zenoh.Sample) -> None:
        s = decode(sample.payload.to_bytes(), Sense)
        if s:
            body = ["turn", 30.0] if s.cycle % 5 == 0 else ["dash", 100.0, 0.0]
            pub.put(encode({"cycle": s.cycle, "body": body}))

    sub = session.declare_subscriber(keys.sense(pid), on_sense)
    token = declare_token(session, keys.alive(pid))
    print("JOINED", init(session, keys, InitRequest(protocol=PROTOCOL_VERSION, client="player", side=side,
                                                    unum=unum)).ok, flush=True)
    done.wait(seconds)
    token.undeclare()
    sub.undeclare()
    close_quietly(session)
    return 0


if __name__ == "__main__":
    ep, run_id, side_, unum_, secs = sys.argv[1:6]
    sys.exit(trivial_player(ep, run_id, side_, int(unum_), float(secs)))


class Driver:
    """Lockstep from the test's side: the trainer and some players in one session.

    ``sync()`` waits for the messages of the current cycle; ``step(trainer=[...], cmds={pid: {...}})``
    sends this cycle's cmds (an empty one for every player not named) and returns the look and the
    senses of the next cycle.
    """

    def __init__(self, client: Client, players: list[str], timeout: float = 5.0) -> None:
        self.client = client
        self.players = list(players)
        self.timeout = timeout
        self.look: Look | None = None
        self.senses: dict[str, Sense] = {}

    def _wait(self, cycle: int) -> None:
        look = self.look
        while look is None or look.cycle < cycle:
            look = self.client.looks.get(timeout=self.timeout)
        cycle = look.cycle
        senses = {}
        for pid in self.players:
            s = self.senses.get(pid)
            while s is None or s.cycle < cycle:
                s = self.client.senses[pid].get(timeout=self.timeout)
            senses[pid] = s
        self.look, self.senses = look, senses

    def sync(self) -> Look:
        """Wait until the look and every player's sense are of the same cycle (a player that joined
        after a cycle was published gets its first sense a cycle later: answer until they agree)."""
        for _ in range(50):
            self.look = _newest(self.client.looks, self.look, self.timeout)
            senses = {pid: _newest(self.client.senses[pid], self.senses.get(pid), 0.0) for pid in self.players}
            self.senses = {pid: s for pid, s in senses.items() if s is not None}
            if all(s is not None and s.cycle == self.look.cycle for s in senses.values()):
                return self.look
            t = self.look.cycle
            self.client.send("trainer", {"cycle": t, "cmds": []})
            for pid in self.players:
                self.client.send(pid, {"cycle": t})
            self._wait_look(t + 1)
        raise AssertionError("the lockstep did not settle")

    def _wait_look(self, cycle: int) -> None:
        while self.look.cycle < cycle:
            self.look = self.client.looks.get(timeout=self.timeout)

    def step(self, trainer: list | None = None, cmds: dict[str, dict] | None = None) -> Look:
        t = self.look.cycle
        self.client.send("trainer", {"cycle": t, "cmds": list(trainer or [])})
        for pid in self.players:
            body = dict((cmds or {}).get(pid, {}))
            body["cycle"] = t
            self.client.send(pid, body)
        self._wait(t + 1)
        return self.look

    def player(self, pid: str):
        return next(p for p in self.look.players if p.id == pid)


def _newest(q: queue.Queue, current, timeout: float):
    """The newest item of ``q`` without waiting, or (when there is none yet) waiting ``timeout``."""
    try:
        if current is None and timeout > 0:
            current = q.get(timeout=timeout)
        while True:
            current = q.get_nowait()
    except queue.Empty:
        return current
