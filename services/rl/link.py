"""The env's bus side: one zenoh session, one player link per controlled agent, and the trainer's
looks when the observations are the full state.

Each agent's link is the players' own :class:`services.players.process.PlayerLink` (token, cmd and
report publishers, sense and error subscribers, joining with :func:`services.players.process.join`)
with one change: a sense is queued for the env instead of being answered in the subscriber's
callback, since the answer is the env user's next action.
"""

from __future__ import annotations

import queue
import threading
import time

import zenoh

from common.bus import BusConfig, close_quietly, open_session, undeclare_all
from common.keys import Keys
from common.protocol import PROTOCOL_VERSION, InitRequest, Look, PlayerCmd, Sense, decode, encode
from services.players.process import PlayerLink, join


class EnvError(RuntimeError):
    """The env lost its run: a process exited, or no sense came within the step timeout."""


class QueuedPlayerLink(PlayerLink):
    """A PlayerLink whose senses wait in :attr:`inbox` until the env answers them with :meth:`send`."""

    def __init__(self, session: zenoh.Session, keys: Keys, pid: str, agent, stop: threading.Event):
        self.inbox: queue.SimpleQueue[Sense] = queue.SimpleQueue()
        super().__init__(session, keys, pid, agent, stop)

    def _on_sense(self, sample: zenoh.Sample) -> None:
        sense = decode(sample.payload.to_bytes(), Sense)
        if not sense:
            self.malformed += 1
            return
        self.inbox.put(sense)

    def send(self, cmd: PlayerCmd) -> None:
        self.cmd.put(encode(cmd))


class EnvBus:
    """The env's session on the run's router, its agents joined."""

    def __init__(self, endpoint: str, run_id: str, agents: dict, lowlatency: bool, looks: bool,
                 wait_s: float):
        self.keys = Keys(run_id)
        self.stop = threading.Event()
        self.session = open_session(BusConfig(mode="client", connect=[endpoint], lowlatency=lowlatency),
                                    wait_s=wait_s)
        self.links: dict[str, QueuedPlayerLink] = {}
        self._subs = []
        self.looks: queue.SimpleQueue[Look] | None = None
        try:
            if looks:
                self.looks = queue.SimpleQueue()
                self._subs.append(self.session.declare_subscriber(self.keys.look, self._on_look))
            for pid, agent in agents.items():
                self.links[pid] = QueuedPlayerLink(self.session, self.keys, pid, agent, self.stop)
            deadline = time.monotonic() + wait_s
            for pid, agent in agents.items():
                request = InitRequest(PROTOCOL_VERSION, "player", pid[0], int(pid[1:]), agent.role, agent.goalie,
                                      token=True)
                reply = join(self.session, self.keys, request, max(0.5, deadline - time.monotonic()), self.stop,
                             self.links[pid].cmd)
                agent.on_joined(reply)
        except BaseException:
            self.close()
            raise

    def _on_look(self, sample: zenoh.Sample) -> None:
        look = decode(sample.payload.to_bytes(), Look)
        if look and self.looks is not None:
            self.looks.put(look)

    def close(self) -> None:
        self.stop.set()
        for link in self.links.values():
            link.close()
        undeclare_all(self._subs)
        self._subs = []
        close_quietly(self.session)
