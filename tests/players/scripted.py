"""What the scripted test players share: following the trainer's episode events."""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager

from common.bus import BusConfig, close_quietly, open_session
from common.keys import Keys
from common.protocol import PROTOCOL_VERSION, InitRequest
from services.players.process import PlayerLink, join


class ScriptedPlayer:
    """A stand-in agent for bus tests: tracks the trainer's ``go``/``end``/``setup``/``stop`` says.

    ``go`` is true from the trainer's "go" of an episode until its "end" (or the next "setup");
    ``kicked`` is for the subclass's one kick per episode; ``done`` ends the player process."""

    done = False
    role = "scripted"

    def __init__(self, pid: str, goalie: bool = False):
        self.pid, self.goalie = pid, goalie
        self.report_fn = None
        self.episode, self.go, self.kicked = -1, False, False

    def follow_trainer(self, sense) -> None:
        for h in sense.hear:
            if h.sender != "trainer" or not isinstance(h.msg, dict):
                continue
            ev = h.msg.get("ev")
            if ev == "go":
                self.episode, self.go, self.kicked = h.msg["ep"], True, False
            elif ev in ("end", "setup"):
                self.go = False
            elif ev == "stop":
                self.done = True


@contextmanager
def players_on_bus(router: str, run: str, agents: dict, wait_s: float = 30.0):
    """Join ``agents`` (player id -> agent) to run ``run`` through ``router`` from this process, one
    PlayerLink each on one session; an agent with ``on_joined`` gets the init reply.  Everything is
    closed on exit."""
    session = open_session(BusConfig(connect=[router]))
    stop = threading.Event()
    keys = Keys(run)
    links = []
    try:
        for pid, agent in agents.items():
            links.append(PlayerLink(session, keys, pid, agent, stop))
        for link, (pid, agent) in zip(links, agents.items(), strict=True):
            goalie = bool(getattr(agent, "goalie", False))
            reply = join(session, keys, InitRequest(PROTOCOL_VERSION, "player", pid[0], int(pid[1:]),
                                                    getattr(agent, "role", "scripted") or "scripted", goalie,
                                                    token=True), wait_s, cmd=link.cmd)
            if hasattr(agent, "on_joined"):
                agent.on_joined(reply)
        yield links
    finally:
        stop.set()
        for lk in links:
            lk.close()
        close_quietly(session)
        time.sleep(0.05)
