"""Plumbing every player process shares, once: arguments, bus, presence, joining, the sense loop.

A player process is ``run_player(AgentClass, argv, prog)``.  It

1. parses the common flags (``--run``, the bus flags of :func:`common.bus.add_bus_arguments`,
   ``--side``, ``--unum``, ``--join-wait``, ``--log-level``) plus the agent's own
   (``AgentClass.add_arguments``), printing one line and exiting 2 on bad input (the one CLI error
   path of common.runtime; the agent's run parameters are parsed by services.run_config);
2. opens the zenoh session, declares its liveliness token ``fk/{run}/alive/{id}``, a publisher on
   ``fk/{run}/player/{id}/cmd`` (common.cmd_token: congestion control BLOCK, the join token as the
   attachment of every cmd) and a callback subscriber on ``.../sense`` and ``.../error``;
3. joins by querying ``fk/{run}/server/init`` with a request for a join token (retried, bounded by
   ``--join-wait``; also while the server has not seen our liveliness token yet);
4. answers every sense straight from the subscriber callback: ``agent.act(sense) -> PlayerCmd`` is
   published at once, so per-cycle latency is one decode, a little arithmetic and one encode;
5. follows the server's liveliness token ``fk/{run}/alive/server`` (:class:`ServerWatch`): when it
   vanishes (the server died, or the router between us is down) the player logs one line and waits;
   when it is back (the same server after a router outage, or a new one) it joins again (a new
   server starts afresh at cycle 0; the trainer aborts the episode in flight and sets it up again);
   after ``--server-wait`` seconds without it, it exits 1 with one line;
6. exits 0 on SIGTERM/SIGINT or when the agent says it is done (the trainer's ``{"ev": "stop"}``),
   closing the session so zenoh's callback threads end.

With ``--games N`` the process hosts its role in N games of one batched server (sim_server.batch,
docs/protocol-extensions.md): N agents, agent k built from the flags with ``--seed`` + k and
``--trial`` + k, or with the k-th ``--game-run E:T:S``'s experiment, trial and seed (its learner state
file the k-th ``--game-state``), all answered from one batch sense
per cycle with one batch cmd (:class:`BatchPlayerLink`); it exits when every game's agent is done.

An agent is any object with ``act(sense) -> PlayerCmd``, ``done: bool``, optionally
``on_joined(InitReply)``, ``on_error(ErrorMsg)`` and ``close()``; it may publish logging-only
reports by calling ``self.report_fn(dict)`` when the base gives it one (learners do).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import threading
import time
from typing import Any

import zenoh

from common.batch import decode_batch_of, encode_batch, pack_many, unpack_one
from common.bus import (
    BusError,
    add_bus_arguments,
    bus_config_from_args,
    close_quietly,
    declare_token,
    open_session,
    undeclare_all,
)
from common.cmd_token import CmdPublisher
from common.keys import Keys, player_id
from common.protocol import (
    PROTOCOL_VERSION,
    ErrorMsg,
    InitReply,
    InitRequest,
    PlayerCmd,
    Sense,
    decode,
    encode,
)
from common.runtime import ArgumentParser, UsageError, print_error, run_cli, setup_logging, stop_event
from services.run_config import add_game_run_argument, check_game_specs, check_games, flag_type

log = logging.getLogger("services.player")

#: the longest wait for one answer to a join query (a loaded server may take seconds)
JOIN_ATTEMPT_S = 10.0
#: how long a client waits for a lost server (its liveliness token gone) to come back
SERVER_WAIT_S = 30.0


def _seconds(text: str) -> float:
    """An argparse ``type=``: a positive, finite number of seconds."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def base_parser(prog: str, description: str) -> ArgumentParser:
    p = ArgumentParser(prog=prog, description=description)
    p.add_argument("--run", default=os.environ.get("FK_RUN"), help="run id (default $FK_RUN)")
    add_bus_arguments(p)
    p.add_argument("--join-wait", type=float, default=60.0, metavar="SECONDS",
                   help="how long to keep asking the server to let us join (default 60)")
    p.add_argument("--server-wait", type=_seconds, default=SERVER_WAIT_S, metavar="SECONDS",
                   help=f"how long to wait for a lost server to come back before giving up "
                        f"(default {SERVER_WAIT_S:g})")
    p.add_argument("--log-level", default=None, help="logging level (default $FK_LOG_LEVEL or WARNING)")
    return p


def check_run(run: str | None) -> Keys:
    if not run:
        raise UsageError("--run is required (or set FK_RUN)")
    try:
        return Keys(run)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def join(session: zenoh.Session, keys: Keys, request: InitRequest, wait_s: float,
         stop: threading.Event | None = None, cmd: CmdPublisher | None = None) -> InitReply:
    """Ask the server to let us join, retrying until it answers or ``wait_s`` passes; ``cmd`` (the
    joiner's cmd publisher) is armed with the reply's join token before the reply is returned.

    A refusal marked ``retry`` (the server has not seen our liveliness token yet) is asked again.
    Raises BusError with a one-line reason when the server refuses or never answers.
    """
    deadline = time.monotonic() + max(0.1, wait_s)
    payload = encode(request)
    refusal = None
    if cmd is not None:
        cmd.joining()
    while True:
        left = deadline - time.monotonic()
        # a get with no server there returns at once; a long wait per attempt is for a slow server,
        # whose answer a retry would turn into "id taken" (by our own first attempt)
        for reply in session.get(keys.init, payload=payload, timeout=max(0.2, min(JOIN_ATTEMPT_S, left))):
            sample = reply.ok
            if sample is None:
                continue
            msg = decode(sample.payload.to_bytes(), InitReply)
            if not msg:
                log.warning("malformed init reply: %s", msg.reason)
                continue
            if msg.ok:
                if cmd is not None:
                    cmd.arm(msg)
                return msg
            if not msg.retry:
                raise BusError(f"the server refused to let {request.client} join: {msg.error}")
            refusal = msg.error
        if time.monotonic() >= deadline or (stop is not None and stop.is_set()):
            if refusal is not None:
                raise BusError(f"the server refused to let {request.client} join: {refusal}")
            raise BusError(f"no simulation server answered on {keys.init} within {wait_s:g} s")
        time.sleep(0.1)


class ServerGone(Exception):
    """The server's liveliness token stayed away longer than ``--server-wait`` (one-line message)."""


class ServerWatch:
    """Follows the server's liveliness token ``fk/{run}/alive/server`` for a client (a player, the trainer).

    Once the token was seen, its disappearance is a lost server: one warning, then the client's main
    loop calls :meth:`tend` (bounded polls).  When the token is back, :meth:`tend` joins again (the
    same server after a router outage, or a new server that starts afresh) and returns the reply;
    after ``wait_s`` seconds without it, :meth:`tend` raises :class:`ServerGone`.  ``on_lost()`` runs
    on zenoh's thread when the token vanishes (the trainer gives up the episode in flight).
    """

    def __init__(self, session: zenoh.Session, keys: Keys, who: str, wait_s: float,
                 on_lost: Any = None, cmd: CmdPublisher | None = None) -> None:
        self.keys, self.who, self.wait_s, self.on_lost, self.cmd = keys, who, max(0.1, wait_s), on_lost, cmd
        self._lock = threading.Lock()
        self.present = False
        self.lost_at: float | None = None   # monotonic time the token vanished; None: not lost
        self._back = False
        self.losses = 0
        self._sub = session.liveliness().declare_subscriber(keys.alive_server, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            was, self.present = self.present, alive
            if alive:
                self._back = self.lost_at is not None
                return
            if not was or self.lost_at is not None:
                return
            self.lost_at, self._back = time.monotonic(), False
            self.losses += 1
        log.warning("%s: the server of run %s is gone; waiting up to %g s for it to come back",
                    self.who, self.keys.run, self.wait_s)
        if self.cmd is not None:   # its join token is void: a new join brings the next
            self.cmd.disarm()
        if self.on_lost is not None:
            try:
                self.on_lost()
            except Exception:   # a bug must not kill zenoh's thread
                log.exception("%s: server-lost handler failed", self.who)

    @property
    def lost(self) -> bool:
        with self._lock:
            return self.lost_at is not None

    def tend(self, session: zenoh.Session, request: InitRequest, stop: threading.Event | None = None
             ) -> InitReply | None:
        """The main loop's check: the reply of a join made because the server is back, or None.

        Raises ServerGone once the server has been away for ``wait_s``, BusError when it refuses
        the join or does not answer it within what is left of ``wait_s``.
        """
        with self._lock:
            lost_at, back = self.lost_at, self._back
        if lost_at is None:
            return None
        left = lost_at + self.wait_s - time.monotonic()
        if not back:
            if left <= 0:
                raise ServerGone(f"the server of run {self.keys.run} has been gone for {self.wait_s:g} s "
                                 f"(--server-wait): giving up")
            return None
        reply = join(session, self.keys, request, max(1.0, left), stop, self.cmd)
        with self._lock:
            if self.lost_at == lost_at:   # not lost again meanwhile
                self.lost_at, self._back = None, False
        log.warning("%s: the server of run %s is back: joined again at cycle %d after %.1f s", self.who,
                    self.keys.run, reply.cycle, time.monotonic() - lost_at)
        return reply

    def close(self) -> None:
        undeclare_all([self._sub])


class PlayerLink:
    """The bus side of one player: token, cmd publisher, sense/error subscribers, report publisher."""

    def __init__(self, session: zenoh.Session, keys: Keys, pid: str, agent: Any, stop: threading.Event):
        self.session, self.keys, self.pid, self.agent, self.stop = session, keys, pid, agent, stop
        self.malformed = 0
        self.errors = 0
        self.failures = 0
        self.senses = 0
        self.cmd = CmdPublisher(session, keys.cmd(pid))   # attaches the join token
        self._report = session.declare_publisher(keys.report(pid), congestion_control=zenoh.CongestionControl.BLOCK)
        agent.report_fn = self.report
        self._subs = [session.declare_subscriber(keys.sense(pid), self._on_sense),
                      session.declare_subscriber(keys.error(pid), self._on_error)]
        # the token last: a player that rejoins a running server (its id is still on the roster) is
        # waited for as soon as its token shows, so its sense subscriber must already be there (else
        # the first sense is lost and the cycle waits out the server's synch timeout)
        self._token = declare_token(session, keys.alive(pid))

    def report(self, msg: dict) -> None:
        try:
            self._report.put(encode(msg))
        except zenoh.ZError:
            pass

    def _on_sense(self, sample: zenoh.Sample) -> None:
        sense = decode(sample.payload.to_bytes(), Sense)
        if not sense:
            self.malformed += 1
            if self.malformed in (1, 10, 100) or self.malformed % 1000 == 0:
                log.warning("%s: dropped %d malformed sense messages (%s)", self.pid, self.malformed, sense.reason)
            return
        self.senses += 1
        try:
            cmd = self.agent.act(sense)
        except Exception:  # an agent bug must not stall the lockstep: answer "nothing" this cycle
            self.failures += 1
            if self.failures in (1, 10, 100) or self.failures % 1000 == 0:
                log.exception("%s: agent failed on cycle %d (%d failures)", self.pid, sense.cycle, self.failures)
            cmd = PlayerCmd(sense.cycle)
        try:
            self.cmd.put(encode(cmd))
        except zenoh.ZError:   # the session is closing under an in-flight callback: nothing to answer
            return
        if getattr(self.agent, "done", False):
            self.stop.set()

    def _on_error(self, sample: zenoh.Sample) -> None:
        err = decode(sample.payload.to_bytes(), ErrorMsg)
        if not err:
            return
        self.errors += 1
        if self.errors in (1, 10, 100) or self.errors % 1000 == 0:
            log.warning("%s: server refused %s at cycle %d: %s (%d so far)", self.pid, err.command, err.cycle,
                        err.reason, self.errors)
        handler = getattr(self.agent, "on_error", None)
        if handler is not None:
            handler(err)

    def close(self) -> None:
        undeclare_all([*self._subs, self._token, self.cmd])


class BatchPlayerLink:
    """The bus side of one player in the N games of a batched server (``--games``): token, one
    batch cmd publisher, batch sense/error subscribers, the batch report publisher.  Each game's
    sense is decoded and answered by that game's agent exactly as :class:`PlayerLink` does it."""

    def __init__(self, session: zenoh.Session, keys: Keys, pid: str, agents: list[Any], stop: threading.Event):
        self.session, self.keys, self.pid, self.agents, self.stop = session, keys, pid, agents, stop
        self.games = len(agents)
        self.malformed = self.errors = self.failures = self.senses = 0
        block = zenoh.CongestionControl.BLOCK
        self.cmd = CmdPublisher(session, keys.batch_cmd(pid))   # attaches the join token, as PlayerLink's
        self._report = session.declare_publisher(keys.batch_report(pid), congestion_control=block)
        self._collecting = threading.local()   # .reports: the reports of the batch sense being answered
        for k, agent in enumerate(agents):
            agent.report_fn = (lambda game: lambda msg: self.report(game, msg))(k)
        self._subs = [session.declare_subscriber(keys.batch_sense(pid), self._on_sense),
                      session.declare_subscriber(keys.batch_error(pid), self._on_error)]
        self._token = declare_token(session, keys.alive(pid))   # last, as PlayerLink's

    def report(self, game: int, msg: dict) -> None:
        """Game ``game``'s learner report: collected while a batch sense is answered (all the reports
        of a cycle go in one message, before the cycle's cmd), put at once otherwise."""
        item = (game, encode(msg))
        sink = getattr(self._collecting, "reports", None)
        if sink is not None:
            sink.append(item)
        else:
            self._put_reports([item])

    def _put_reports(self, items: list[tuple[int, bytes]]) -> None:
        try:
            self._report.put(pack_many(items))
        except zenoh.ZError:
            pass

    def _drop(self, reason: str) -> None:
        self.malformed += 1
        if self.malformed in (1, 10, 100) or self.malformed % 1000 == 0:
            log.warning("%s: dropped %d malformed batch senses (%s)", self.pid, self.malformed, reason)

    def _on_sense(self, sample: zenoh.Sample) -> None:
        senses = decode_batch_of(sample.payload.to_bytes(), self.games, Sense)
        if not isinstance(senses, list):
            return self._drop(senses.reason)
        self.senses += 1
        cmds = []
        reports: list[tuple[int, bytes]] = []
        self._collecting.reports = reports
        try:
            self._answer(senses, cmds)
        finally:
            self._collecting.reports = None
        if reports:   # one message for the cycle's reports: one per game and episode was about 4 more a cycle at
            # 40 games, each routed through the server, beside the lockstep's 10
            self._put_reports(reports)
        try:
            self.cmd.put(encode_batch(cmds))
        except zenoh.ZError:   # the session is closing under an in-flight callback
            return
        if all(getattr(a, "done", False) for a in self.agents):
            self.stop.set()

    def _answer(self, senses: list, cmds: list) -> None:
        """Each game's agent's cmd for its sense (None for a retired game), appended to ``cmds``."""
        for k, (agent, sense) in enumerate(zip(self.agents, senses, strict=True)):
            if sense is None:   # the server retired game k (its trainer said stop): nothing to play
                agent.done = True
                cmds.append(None)
                continue
            try:
                cmd = agent.act(sense)
            except Exception:  # an agent bug must not stall the lockstep: answer "nothing" this cycle
                self.failures += 1
                if self.failures in (1, 10, 100) or self.failures % 1000 == 0:
                    log.exception("%s: game %d's agent failed on cycle %d (%d failures)", self.pid, k, sense.cycle,
                                  self.failures)
                cmd = PlayerCmd(sense.cycle)
            cmds.append(cmd.to_wire())   # packed by the caller, in one go

    def _on_error(self, sample: zenoh.Sample) -> None:
        one = unpack_one(sample.payload.to_bytes(), self.games)
        if not isinstance(one, tuple):
            return
        game, payload = one
        err = decode(payload, ErrorMsg)
        if not err:
            return
        self.errors += 1
        if self.errors in (1, 10, 100) or self.errors % 1000 == 0:
            log.warning("%s: server refused game %d's %s at cycle %d: %s (%d so far)", self.pid, game, err.command,
                        err.cycle, err.reason, self.errors)
        handler = getattr(self.agents[game], "on_error", None)
        if handler is not None:
            handler(err)

    def close(self) -> None:
        undeclare_all([*self._subs, self._token, self.cmd, self._report])


def game_namespace(ns: argparse.Namespace, k: int, state: str | None) -> argparse.Namespace:
    """The parsed flags of game k of ``--games``: the k-th ``--game-run``'s experiment, trial and seed
    (those the role takes), else ``--seed`` + k, ``--trial`` + k (ints, or the text of one, as the
    agent's parser keeps them; services.run_config.game_runs), and the learner's state file ``state``."""
    game = argparse.Namespace(**vars(ns))
    specs = check_game_specs(ns.games, getattr(ns, "game_run", []))
    for name in ("experiment", "trial", "seed"):
        value = getattr(ns, name, None)
        if value is None:
            continue   # a flag this role does not take
        if specs:
            given = getattr(specs[k], name)
            setattr(game, name, str(given) if isinstance(value, str) else given)
        elif name == "experiment":
            continue   # game_run: every game plays the run's experiment
        elif isinstance(value, int) and not isinstance(value, bool):
            setattr(game, name, value + k)
        elif isinstance(value, str):
            try:
                setattr(game, name, str(int(value) + k))
            except ValueError:
                pass   # the agent's own check names the bad value
    if hasattr(ns, "state"):
        game.state = state
    return game


def add_games_arguments(parser: argparse.ArgumentParser, state: bool) -> None:
    """``--games N``, for a role that plays a run's experiment, trial or seed ``--game-run E:T:S``
    once per game, and for a learner ``--game-state FILE`` once per game."""
    parser.add_argument("--games", type=flag_type("--games", int, check_games), default=None, metavar="N",
                        help="host this role in N games of a batched server (game k: --seed + k, --trial + k)")
    if any(a.dest in ("experiment", "trial", "seed") for a in parser._actions):
        add_game_run_argument(parser)
    if state:
        parser.add_argument("--game-state", action="append", default=[], metavar="FILE",
                            help="with --games: game k's state file (give it once per game, or never)")


def game_states(ns: argparse.Namespace) -> list[str | None]:
    """Each game's state file of ``--games`` (UsageError when they do not match the games)."""
    given = getattr(ns, "game_state", [])
    if getattr(ns, "state", None) is not None:
        raise UsageError("--state names one game's file: with --games give --game-state FILE once per game")
    if given and len(given) != ns.games:
        raise UsageError(f"--game-state must be given once per game ({ns.games}), got {len(given)}")
    return given or [None] * ns.games


class AgentSet:
    """The agents of one role process's games, as the process's join loop sees one agent."""

    def __init__(self, agents: list[Any]) -> None:
        self.agents = agents
        self.role, self.goalie = agents[0].role, agents[0].goalie

    def on_joined(self, reply: InitReply) -> None:
        for a in self.agents:
            if hasattr(a, "on_joined"):
                a.on_joined(reply)

    def close(self) -> None:
        for a in self.agents:
            if hasattr(a, "close"):
                a.close()


def run_player(agent_cls: Any, argv: list[str] | None, prog: str, description: str) -> int:
    """Entry point of every player process (see the module docstring)."""
    parser = base_parser(prog, description)
    parser.add_argument("--side", choices=("l", "r"), default=getattr(agent_cls, "default_side", "l"))
    parser.add_argument("--unum", type=int, default=getattr(agent_cls, "default_unum", 1))
    agent_cls.add_arguments(parser)
    add_games_arguments(parser, state=any(a.dest == "state" for a in parser._actions))

    def run() -> int:
        ns = parser.parse_args(argv)
        keys = check_run(ns.run)
        try:
            pid = player_id(ns.side, ns.unum)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        check_game_specs(ns.games, getattr(ns, "game_run", []))
        try:
            if ns.games is None:
                agent = agent_cls.from_args(ns)   # validates the agent's own flags
            else:
                agent = AgentSet([agent_cls.from_args(game_namespace(ns, k, state))
                                  for k, state in enumerate(game_states(ns))])
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        setup_logging(prog, ns.log_level)
        cfg = bus_config_from_args(ns)
        stop = stop_event()
        session = open_session(cfg, wait_s=ns.connect_wait)
        link = watch = None
        rc = 0
        try:
            if ns.games is None:
                link = PlayerLink(session, keys, pid, agent, stop)
            else:
                link = BatchPlayerLink(session, keys, pid, agent.agents, stop)
            watch = ServerWatch(session, keys, pid, ns.server_wait, cmd=link.cmd)
            request = InitRequest(PROTOCOL_VERSION, "player", ns.side, ns.unum, agent.role, agent.goalie,
                                  token=True, games=ns.games)
            reply = join(session, keys, request, ns.join_wait, stop, link.cmd)
            while reply is not None or not stop.wait(0.2):
                if reply is not None:
                    if hasattr(agent, "on_joined"):
                        agent.on_joined(reply)
                    log.info("%s joined run %s as %s at cycle %s", prog, keys.run, reply.id, reply.cycle)
                try:
                    reply = watch.tend(session, request, stop)
                except ServerGone as exc:
                    print_error(prog, exc)
                    rc = 1
                    break
        finally:
            if watch is not None:
                watch.close()
            if link is not None:
                link.close()
            if hasattr(agent, "close"):
                agent.close()
            close_quietly(session)
        return rc

    return run_cli(prog, run)


def main_for(agent_cls: Any, prog: str, description: str) -> None:
    sys.exit(run_player(agent_cls, None, prog, description))
