"""The lockstep loop on the bus: gather the cmds of cycle t, step, publish cycle t+1.

Zenoh entities (keys of PROTOCOL.md, common.keys):

* queryables ``server/init`` (join), ``server/status`` (StatusReply) and ``server/recent`` (the newest
  monitor records and episode says for a viewer that asks instead of subscribing, sim_server.recent);
* a liveliness subscriber on ``alive/*`` (history on): who is present;
* one callback subscriber on ``**/cmd`` (the players' and the trainer's): drop what is not on a joined
  participant's key or lacks the token of its join (before decoding), decode (sim_server.wire's fast
  path), check the cycle, store; the callback that stores the last expected cmd of the cycle steps the
  simulation and publishes the next cycle itself, on its own thread (no hand-over to the loop);
* declared publishers: one ``sense`` and one ``error`` per joined player, ``trainer/look`` (all
  lockstep keys with congestion control BLOCK), and ``monitor`` (DROP; published only while its
  matching listener says somebody subscribes).

With ``game_seeds`` (``--games N``) the same loop runs N games in lockstep (sim_server.batch.BatchSim)
over the batch keys ``batch/player/{id}/sense``, ``batch/player/{id}/cmd``, ``batch/trainer/look`` and
``batch/trainer/cmd`` (one message per role and cycle for all games; its :class:`~sim_server.batch.Transport`
holds the keys and codecs, docs/protocol-extensions.md).

A participant is a client that joined and whose liveliness token lives.  In synch mode the loop
steps as soon as every participant expected for the cycle (those present when the cycle was
published) has answered, or after ``synch_timeout_ms`` (the loop's thread sleeps until that deadline
and steps a cycle that reached it); with no participant it idles at ``simulator_step`` pace.  In
real-time mode the loop steps every ``simulator_step`` ms.  Whoever steps first claims the cycle
(``_phase`` WAITING -> STEPPING under the lock), so each cycle is stepped exactly once.  Nothing a
client does stops the loop; only the stop event (SIGINT/SIGTERM) does.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import zenoh

from common.cmd_token import new_token
from common.keys import Keys, id_from_key, player_id
from common.protocol import PROTOCOL_VERSION, DecodeError, InitReply, InitRequest, StatusReply, decode, encode
from sim_server.batch import BatchSim, batch_transport, single_transport
from sim_server.params import ServerParams
from sim_server.recent import RecentRecords, episode_says, parse_since
from sim_server.record import GameRecorder
from sim_server.simulation import JoinRefused, Simulation
from sim_server.wire import packer

log = logging.getLogger("sim_server")

TRAINER = "trainer"
COUNTERS = ("late", "malformed", "refused", "timeouts", "unjoined", "duplicate", "init_refused", "joins",
            "monitor_sent", "recent_sent", "silenced", "forged")
#: a participant that missed this many cycles in a row (each a synch timeout) is no longer waited for
#: until it answers again, as rcssserver drops a client that stays silent
SILENT_AFTER = 3
#: the loop's states of the current cycle: published and waiting for cmds, published with nobody to
#: wait for (or real time), claimed by the one thread that steps it, not running
WAITING, IDLE, STEPPING, STOPPED = "waiting", "idle", "stepping", "stopped"
_POLL_S = 0.05  # the loop's longest sleep (a stop or the end of max_cycles is seen within this)


class SimServer:
    """One run's simulation server on an open zenoh session."""

    def __init__(self, session: zenoh.Session, run: str, params: ServerParams,
                 record: str | None = None, seed: int | None = None,
                 wait_for: frozenset[str] | set[str] | tuple[str, ...] = (), require_token: bool = False,
                 game_seeds: list[int | None] | None = None) -> None:
        self.session = session
        self.keys = Keys(run)
        self.params = params
        self.synch = bool(params.synch_mode)
        #: None: PROTOCOL.md's one game; a list: one game per seed over the batch keys
        #: (sim_server.batch, ``--games``)
        self.games = None if game_seeds is None else len(game_seeds)
        self.sim = Simulation(params, seed) if game_seeds is None else BatchSim(params, game_seeds)
        self.lock = threading.Lock()  # pending, expect, cycle, joined, alive, counters (short sections)
        self.sim_lock = threading.Lock()  # the Simulation (taken before self.lock, never after)
        self.cycle = 0
        self.pending: dict[str, Any] = {}  # id -> PlayerCmd / TrainerCmd for self.cycle
        self.expect: frozenset[str] = frozenset()  # who must answer self.cycle
        self._phase = STOPPED
        self._seq = 0  # cycles published
        self._published_at = 0.0  # perf_counter when the current cycle was published
        self._put_done = time.perf_counter()  # ... and when its puts were done
        self._running = False
        self._failure: BaseException | None = None  # what stopped a step made in a callback
        self._max_cycles: int | None = None
        self._done = 0  # steps made by run()
        self._begun = False  # sim.begin_step() of the next step already made (after the last puts)
        self._packer = packer()  # used under sim_lock only
        # the keys and codecs: pack(sim.look()) and [pack(m) for m in sim.senses(...)], faster (wire),
        # for one game, or for every game of a batch
        self.transport = t = (single_transport(self.keys, self._packer) if self.games is None
                              else batch_transport(self.keys, self._packer, self.games))
        self._encode_look, self._encode_senses = t.encode_look, t.encode_senses
        #: who joined / is alive changed (bumped under the lock): the cached roster of _publish is stale
        self._roster_version = 0
        self._roster: tuple[int, list[str], list[Any], bool, frozenset[str]] | None = None
        self.joined: list[str] = []  # ids in join order ("trainer" too)
        self.alive: set[str] = set()
        self.bound: set[str] = set()  # joined ids whose token has lived since their join
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        #: wall time spent per phase of the loop, microseconds (reported in status as us_*)
        self.timing: dict[str, int] = {"us_publish": 0, "us_put": 0, "us_wait": 0, "us_step": 0}
        #: the cmd key of every joined participant -> (its id, its join token; None for a client that
        #: asked for none): the cmd callback's gate, read without the lock (replaced, never mutated)
        self._gates: dict[str, tuple[str, bytes | None]] = {}
        #: refuse a join that asks for no token (``--require-token``: every cmd is checked before decoding)
        self.require_token = require_token
        self._sense_pubs: dict[str, zenoh.Publisher] = {}
        self._error_pubs: dict[str, zenoh.Publisher] = {}
        self._monitor_on = False
        #: the recent records and says for a viewer that asks (server/recent, sim_server.recent)
        self.recent = RecentRecords()
        self._recorder = GameRecorder(record, run, params) if record else None
        self._entities: list[Any] = []
        #: the participants the run starts with (``--wait-for``): until every one of them has joined
        #: and its token lives, the server holds at cycle 0 and draws nothing (a reproducible start)
        self._notes: list[tuple[str, str]] = []  # roster events for the next step (under the lock)
        self._missed: dict[str, int] = {}  # timed-out cycles in a row, per participant that missed one
        self.silent: set[str] = set()  # participants not waited for (SILENT_AFTER cycles missed)
        self.wait_for = frozenset(wait_for)
        self._holding = bool(self.wait_for)
        self._start = threading.Event()
        self._declare()

    # ---- zenoh entities ----------------------------------------------------------------------
    def _declare(self) -> None:
        s, k = self.session, self.keys
        block = zenoh.CongestionControl.BLOCK
        self._look_pub = s.declare_publisher(self.transport.look_key, congestion_control=block)
        self._monitor_pub = s.declare_publisher(k.monitor, congestion_control=zenoh.CongestionControl.DROP)
        self._entities += [
            self._monitor_pub.declare_matching_listener(self._on_monitor_matching),
            s.liveliness().declare_subscriber(k.alive_all, self._on_alive, history=True),
            # one subscriber for the players' and the trainer's cmds: one zenoh callback thread
            # instead of two handing the GIL and the step to each other (a pinned run: 681-896 ->
            # 906-930 cycles/s, docs/benchmarks.md)
            s.declare_subscriber(k.cmd_every, self._on_cmd),
            s.declare_queryable(k.init, self._on_init),
            s.declare_queryable(k.status, self._on_status),
            s.declare_queryable(k.recent, self._on_recent),
        ]

    def close(self) -> None:
        with self.sim_lock:  # a callback in the middle of a step finishes it; none starts another
            self._running = False
        for e in self._entities:
            try:
                e.undeclare()
            except Exception:
                pass
        self._entities.clear()
        for pub in (*self._sense_pubs.values(), *self._error_pubs.values(), self._look_pub, self._monitor_pub):
            try:
                pub.undeclare()
            except Exception:
                pass
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None

    # ---- callbacks (zenoh threads) -----------------------------------------------------------
    def _on_monitor_matching(self, status: Any) -> None:
        self._monitor_on = bool(status.matching)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        pid = id_from_key(str(sample.key_expr))
        if pid is None:
            return
        with self.lock:
            self._roster_version += 1
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(pid)
                self._check_start()
                return
            self.alive.discard(pid)
            self.bound.discard(pid)
            if pid in self.joined and pid != TRAINER:
                self._notes.append(("left", pid))
            if pid not in self.expect:
                return
            self.expect = self.expect - {pid}
            claim = self._check_ready()
        if claim:  # the last one we waited for is gone
            self._advance()

    def _count(self, name: str, detail: str = "") -> None:
        # caller holds the lock
        n = self.counters[name] = self.counters[name] + 1
        if n == 1 or n % 1000 == 0:
            log.warning("%s message #%d%s", name, n, f": {detail}" if detail else "")

    def _on_cmd(self, sample: zenoh.Sample) -> None:
        """The one cmd subscriber (``fk/{run}/**/cmd``, the batch keys' too): what is not on a joined participant's own cmd key
        (``fk/{run}/player/l1/x/cmd`` is nobody's), or does not carry the token of its join, is counted
        and dropped before anything is decoded: a flood costs a dict look-up and a comparison each."""
        gate = self._gates.get(str(sample.key_expr))
        if gate is None:
            self._drop("unjoined", str(sample.key_expr))
            return
        pid, token = gate
        if token is not None:
            attachment = sample.attachment
            if attachment is None or attachment.to_bytes() != token:
                self._drop("forged", f"{pid}: no join token" if attachment is None else f"{pid}: a wrong join token")
                return
        payload = sample.payload.to_bytes()
        t = self.transport   # one game's codec, or the batch's (sim_server.batch)
        self._store(pid, t.decode_trainer(payload) if pid == TRAINER else t.decode_player(payload))

    def _drop(self, name: str, detail: str) -> None:
        with self.lock:
            self._count(name, detail)

    def _store(self, pid: str | None, msg: Any) -> None:
        claim = False
        with self.lock:
            if isinstance(msg, DecodeError):
                self._count("malformed", f"{pid}: {msg.reason}")
            elif pid is None or pid not in self.joined:
                self._count("unjoined", str(pid))
            else:
                if self._missed and pid in self._missed:
                    self._heard_from(pid)
                if msg.cycle != self.cycle:
                    self._count("late", f"{pid} sent cycle {msg.cycle} in cycle {self.cycle}")
                elif pid in self.pending:
                    self._count("duplicate", f"{pid} cycle {msg.cycle}")
                else:
                    self.pending[pid] = msg
                    claim = self._check_ready()
        if claim:  # this was the last cmd of the cycle: step and publish the next one here
            self._advance()

    def _on_init(self, query: zenoh.Query) -> None:
        payload = query.payload
        req = decode(payload.to_bytes(), InitRequest) if payload is not None else DecodeError("empty init query")
        try:
            with self.sim_lock, self.lock:
                reply = self._join(req, token_seen=True)
        except Exception as exc:  # a bug or a zenoh failure must not leave the querier without an answer
            log.exception("join failed")
            reply = InitReply(ok=False, error=f"server error: {type(exc).__name__}")
        try:
            query.reply(self.keys.init, encode(reply))
        except Exception as exc:  # the querier may be gone already
            log.warning("init reply failed: %s", exc)

    def _join(self, req: InitRequest | DecodeError, token_seen: bool = False) -> InitReply:
        """Admit a participant (caller holds sim_lock and lock).  With ``token_seen`` (a join over the
        bus) only one whose liveliness token the server has seen: a refusal the client may retry, as
        the token may still be on its way.  In-process callers (the tests, the offline benchmark)
        mark the participants alive themselves."""
        if isinstance(req, DecodeError):
            self._count("init_refused", req.reason)
            return InitReply(ok=False, error=f"bad init request: {req.reason}")
        if req.protocol != PROTOCOL_VERSION:
            self._count("init_refused", f"protocol {req.protocol}")
            return InitReply(ok=False, error=f"protocol {req.protocol} is not supported (this server speaks "
                                             f"{PROTOCOL_VERSION})")
        if req.games != self.games:
            self._count("init_refused", f"games {req.games}")
            return InitReply(ok=False, error=f"this server runs {self.games} games in a batch: join with --games "
                                             f"{self.games}" if self.games is not None else
                                             "this server runs one game: join without --games")
        if req.client == TRAINER:
            pid = TRAINER
        else:
            try:
                pid = player_id(req.side, req.unum)
            except ValueError as exc:
                self._count("init_refused", str(exc))
                return InitReply(ok=False, error=str(exc))
        if token_seen and pid not in self.alive:
            self._count("init_refused", f"{pid}: no liveliness token")
            return InitReply(ok=False, retry=True,
                             error=f"no liveliness token {self.keys.alive(pid)} seen: declare it before joining")
        if self.require_token and not req.token:
            self._count("init_refused", f"{pid}: no join token asked for")
            return InitReply(ok=False, error="this server requires join tokens (--require-token): ask for one "
                                             "with \"token\": true in the init request (docs/protocol-extensions.md)")
        self._missed.pop(pid, None)   # a (re)join starts its count of missed cycles afresh
        if pid in self.silent:
            self.silent.discard(pid)
            self._roster_version += 1
        if pid in self.bound:
            self._count("init_refused", f"{pid} taken")
            return InitReply(ok=False, error=f"id {pid} is taken by a client that is still alive")
        if pid != TRAINER:
            try:
                self.sim.join(req.side, req.unum, req.role, req.goalie)
            except JoinRefused as exc:
                self._count("init_refused", str(exc))
                return InitReply(ok=False, error=str(exc))
            if pid not in self._sense_pubs:
                block = zenoh.CongestionControl.BLOCK
                t = self.transport
                self._sense_pubs[pid] = self.session.declare_publisher(t.sense_key(pid), congestion_control=block)
                self._error_pubs[pid] = self.session.declare_publisher(t.error_key(pid))
        if pid != TRAINER and self._running:   # a join once the run is under way is news for the trainer
            self._notes.append(("joined", pid))
        if pid not in self.joined:
            self.joined.append(pid)
        self._roster_version += 1
        self.bound.add(pid)
        token = new_token() if req.token else None   # a rejoin voids the token of the earlier join
        self._gates = {**self._gates, self._cmd_key(pid): (pid, token)}
        self.counters["joins"] += 1
        self._check_start()
        log.info("%s joined at cycle %d", pid, self.cycle)
        return InitReply(ok=True, id=pid, cycle=self.cycle, server_params=self.params.as_dict(), token=token)

    def _cmd_key(self, pid: str) -> str:
        t = self.transport
        return t.trainer_cmd_key if pid == TRAINER else t.cmd_key(pid)

    def status(self) -> StatusReply:
        with self.lock:
            return StatusReply(run=self.keys.run, cycle=self.cycle, mode=self.sim.referee.mode, synch=self.synch,
                               participants=[p for p in self.joined if p in self.alive],
                               counters={**self.counters, "refused": self.counters["refused"] + self.sim.refused,
                                         **({} if self.games is None else {"retired": self.sim.retired}),
                                         **self.timing})

    def _on_status(self, query: zenoh.Query) -> None:
        try:
            query.reply(self.keys.status, encode(self.status()))
        except Exception as exc:
            log.warning("status reply failed: %s", exc)

    def _on_recent(self, query: zenoh.Query) -> None:
        try:
            query.reply(self.keys.recent, self.recent.reply(parse_since(query.parameters)))
            with self.lock:
                self.counters["recent_sent"] += 1
        except Exception as exc:
            log.warning("recent reply failed: %s", exc)

    # ---- silent participants ---------------------------------------------------------------------
    def _missed_cycles(self, missing: list[str]) -> None:
        """Count a timed-out cycle against each participant that did not answer it; one that missed
        ``SILENT_AFTER`` cycles in a row is no longer waited for until it answers again (its token
        may live on: a frozen or hung process), and the trainer hears that it left (caller holds the
        lock)."""
        for pid in missing:
            n = self._missed[pid] = self._missed.get(pid, 0) + 1
            if n >= SILENT_AFTER and pid not in self.silent:
                self.silent.add(pid)
                self._roster_version += 1
                self._count("silenced", f"{pid} missed {n} cycles in a row: not waited for until it answers")
                if pid != TRAINER:
                    self._notes.append(("left", pid))

    def _heard_from(self, pid: str) -> None:
        """A joined participant sent a cmd (caller holds the lock, and has seen _missed non-empty)."""
        self._missed.pop(pid, None)
        if pid in self.silent:
            self.silent.discard(pid)
            self._roster_version += 1
            log.warning("%s answers again: waited for from the next cycle on", pid)
            if pid != TRAINER:
                self._notes.append(("joined", pid))

    # ---- the start -----------------------------------------------------------------------------
    def _check_start(self) -> None:
        """Release the hold once every ``wait_for`` participant has joined and is alive (caller
        holds the lock)."""
        if self._holding and self.wait_for <= self.bound and self.wait_for <= self.alive:
            self._start.set()

    def _begin(self) -> None:
        """End the hold: put the roster in a canonical order, so that the senses, the physics and
        the noise draws do not depend on the order the participants happened to join in (caller
        holds sim_lock)."""
        with self.lock:
            self._holding = False
            self._notes.clear()   # the joins before the start are no news (and came in wall-clock order)
            self.joined.sort(key=lambda p: (p != TRAINER, p))
            self._roster_version += 1
        self.sim.canonical_order()
        log.info("every participant of %s joined: the run starts at cycle %d", sorted(self.wait_for), self.cycle)

    def _hold(self, stop: threading.Event) -> bool:
        """Wait (bounded polls) until the roster is complete; False when stopped first."""
        t0 = time.monotonic()
        next_note = t0 + 10.0
        while not stop.is_set():
            if self._start.wait(_POLL_S):
                return True
            if time.monotonic() >= next_note:
                with self.lock:
                    missing = sorted(self.wait_for - (self.bound & self.alive))
                log.warning("still waiting for %s after %.0f s", ", ".join(missing), time.monotonic() - t0)
                next_note += 10.0
        return False

    # ---- the loop ------------------------------------------------------------------------------
    def _check_ready(self) -> bool:
        """Claim the current cycle's step when every expected participant has answered (caller holds
        the lock; the claimer calls :meth:`_advance` once it has released it)."""
        if self._phase == WAITING and len(self.pending) >= len(self.expect) and self.expect.issubset(self.pending):
            self._phase = STEPPING
            return True
        return False

    def _advance(self) -> None:
        """Step the claimed cycle and publish the next one (again while the next is already complete).

        Called by whoever claimed the step: in synch mode the callback that stored the last expected
        cmd (or saw the last expected token vanish), so the step and the next senses go out on that
        thread with no hand-over to another; the loop on a timeout, an idle tick or a real-time tick.
        """
        with self.sim_lock:
            try:
                self._advance_locked()
            except BaseException as exc:  # a bug: stop as the loop would have (run() raises it)
                self._failure = exc
                self._running = False
                raise

    def _advance_locked(self) -> None:
        # caller holds sim_lock
        clock = time.perf_counter
        timing = self.timing
        while True:
            if not self._running:
                return
            t2 = clock()
            waited = t2 - self._put_done
            self._step()
            self._done += 1
            t3 = clock()
            if self._max_cycles is not None and self._done >= self._max_cycles:
                self._running = False
                with self.lock:
                    self._phase = STOPPED
                return
            again = self._publish()
            # from here on the clients have their messages: bookkeeping is off the critical path
            timing["us_wait"] += int(waited * 1e6)
            timing["us_step"] += int((t3 - t2) * 1e6)
            timing["us_publish"] += int((self._put_done - t3) * 1e6)
            if not again:
                self.sim.begin_step()  # clear the step's lists for the next one while the clients think
                self._begun = True
                return

    def _publish(self) -> bool:
        """Open the wait for the cmds of the current cycle and publish its messages (caller holds
        sim_lock).  Returns True when the cycle is already complete (the caller steps it)."""
        sim = self.sim
        with self.lock:
            roster = self._roster
            if roster is None or roster[0] != self._roster_version:  # somebody joined, came or went
                joined, alive = self.joined, self.alive
                players = [p for p in joined if p != TRAINER]
                roster = self._roster = (self._roster_version, players, [self._sense_pubs[p] for p in players],
                                         len(players) != len(joined),
                                         frozenset(p for p in joined if p in alive and p not in self.silent))
            _, players, pubs, trainer, self.expect = roster
            self._seq += 1
            self._published_at = time.perf_counter()
            if self.synch and self.expect:
                self._phase = WAITING
                claim = self._check_ready()
            else:
                self._phase = IDLE
                claim = False
        out = self._encode_senses(sim, players)
        look = None
        recent = self.recent if self.recent.watched else None
        if trainer or self._monitor_on or self._recorder is not None or recent is not None:
            look = self._encode_look(sim)
        t_put = time.perf_counter()
        for pub, data in zip(pubs, out, strict=True):  # back to back: zenoh batches them into fewer writes
            pub.put(data)
        if trainer:  # after the players' (the senses are what the slower clients wait for)
            self._look_pub.put(look)
        self._put_done = t = time.perf_counter()
        self.timing["us_put"] += int((t - t_put) * 1e6)
        if look is not None and (self._monitor_on or self._recorder is not None or recent is not None):
            look = self.transport.monitor_look(look)   # game 0's of a batch
            if recent is not None:
                recent.add(sim.cycle, look)
            if self._monitor_on:
                self._monitor_pub.put(look)
                self.counters["monitor_sent"] += 1
            if self._recorder is not None:
                self._recorder.write(look)
        return claim

    def _step(self) -> None:
        """Apply the stored cmds of the current cycle (trainer first) and step to the next (caller
        holds sim_lock)."""
        sim = self.sim
        with self.lock:
            pending, self.pending = self.pending, {}
            joined = list(self.joined)
            self.cycle = sim.cycle + 1  # from now on a cmd of this cycle is late
            notes = self._notes
            if notes:
                self._notes = []
        if not self._begun:
            sim.begin_step()
        self._begun = False
        tcmd = pending.pop(TRAINER, None)
        if tcmd is not None and tcmd.cmds:
            if self.recent.watched:
                says = episode_says(tcmd.cmds if self.games is None else tcmd.cmds[0])
                if says:
                    self.recent.add_says(tcmd.cycle, says)
            for problem in sim.trainer_cmds(tcmd.cmds):
                with self.lock:
                    self._count("refused", f"trainer: {problem}")
        errors: list[tuple[str, dict]] = []
        if pending:
            player_cmd = sim.player_cmd
            for pid in joined:
                cmd = pending.get(pid)
                if cmd is not None:
                    for err in player_cmd(pid, cmd):
                        errors.append((pid, err))
        for kind, pid in notes:
            sim.note(kind, pid)
        sim.end_step()
        for pid, err in errors:
            self._error_pubs[pid].put(self.transport.error_payload(err))

    def run(self, stop: threading.Event, max_cycles: int | None = None) -> None:
        """Run until ``stop`` is set (or ``max_cycles`` steps were made).

        In synch mode the steps are made by the cmd callbacks (:meth:`_advance`); this loop only
        sleeps until the current cycle's deadline (``synch_timeout_ms`` after it was published) and
        steps a cycle that reached it, steps at ``simulator_step`` pace while nobody is expected,
        and in real-time mode steps every ``simulator_step``.
        """
        step_s = self.params.simulator_step / 1000.0
        timeout_s = self.params.synch_timeout_ms / 1000.0
        clock = time.perf_counter
        if self._holding and not self._hold(stop):
            return
        with self.sim_lock:
            if self.wait_for:
                self._begin()
            self._max_cycles, self._done = max_cycles, 0
            self._running = max_cycles is None or max_cycles > 0
            claim = self._publish() if self._running else False
        if claim:
            self._advance()
        next_tick = time.monotonic() + step_s
        try:
            while self._running and not stop.is_set():
                with self.lock:
                    seq, phase, t_pub = self._seq, self._phase, self._published_at
                if phase == STEPPING:  # somebody is stepping: wait until it is done
                    with self.sim_lock:
                        pass
                    continue
                if phase == WAITING:
                    delay = t_pub + timeout_s - clock()
                elif self.synch:  # nobody expected: idle at simulator_step pace
                    delay = t_pub + step_s - clock()
                else:
                    delay = next_tick - time.monotonic()
                if delay > 0:
                    stop.wait(min(delay, _POLL_S))
                    continue
                with self.lock:
                    claim = self._seq == seq and self._phase == phase
                    if claim:
                        self._phase = STEPPING
                        if phase == WAITING:
                            missing = sorted(self.expect - set(self.pending))
                            self._count("timeouts", f"cycle {self.cycle}: no cmd from {missing}")
                            self._missed_cycles(missing)
                if claim:
                    self._advance()
                    if not self.synch:
                        next_tick = max(next_tick + step_s, time.monotonic())
        finally:
            with self.sim_lock:
                self._running = False
                with self.lock:
                    self._phase = STOPPED
        if self._failure is not None:
            raise self._failure
