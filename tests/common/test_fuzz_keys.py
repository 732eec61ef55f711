"""Every key each process reads, fuzzed (issue 14): 0 crashes allowed.

For each key the payloads go through the very callback the process's zenoh subscriber or queryable
calls, on a stand-in session (no router): the server's ``player/{id}/cmd`` and ``trainer/cmd``
(``SimServer._on_cmd``, then the server's own step and publish: the next senses and look are
encoded, where a trainer move of 1e308 used to crash), its ``server/init`` query
(``SimServer._on_init``) and its ``server/recent`` query's parameters (``SimServer._on_recent``);
the viewer's reading of a ``server/recent`` reply (``sim_server.recent.decode_reply`` into its
``LiveSource``); the trainer's ``look`` and ``player/*/report`` (``TrainerLink._on_look``,
``TrainerLink._on_report`` then a flush); each player's ``sense`` and ``error``
(``PlayerLink._on_sense`` / ``_on_error``) for the kicker, the receiver, both Trilearn-like
opponents and both planner opponents.

The payloads are built from common.protocol's message types (their ``to_wire`` maps) with extreme
numbers (+-1e308, denormals, +-0.0, the largest 64-bit integers), long strings, unknown commands
and event kinds, then mutated (a field replaced by a value of any type, NaN and inf included since
a hostile sender can send anything, a field deleted, an unknown field added), plus garbage,
truncated and deeply nested bytes.  Besides "no exception escapes", the state must stay sane: the
simulation's positions finite and every message the server then puts a valid one, no trainer row
without both learners' reports, the learners' weights unchanged by any end event whose reward is
not one of the paper's -30 / 5 / 100.
"""

from __future__ import annotations

import math
import os
import tempfile
import threading
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import msgpack
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common.keys import Keys
from common.protocol import (
    BODY_COMMANDS,
    EVENT_TYPES,
    PLAY_MODES,
    ErrorMsg,
    InitReply,
    Look,
    PlayerCmd,
    Sense,
    TrainerCmd,
    decode,
    encode,
    unpack_map,
)
from services.players.defender import Defender
from services.players.goalie import Goalie
from services.players.kicker import Kicker
from services.players.process import PlayerLink
from services.players.receiver import Receiver
from services.players.trilearn_defender import TrilearnDefender
from services.players.trilearn_goalie import TrilearnGoalie
from services.run_config import RunConfig
from services.trainer.trainer import Trainer, TrainerConfig, TrainerLink
from services.viewer.live import LiveSource
from sim_server.params import ServerParams
from sim_server.recent import REPLY_MAX, decode_reply
from sim_server.server import STEPPING, TRAINER, SimServer
from sim_server.wire import look_cycle
from tests.stand_in import StandInSession

RUN = "fuzz"
KEYS = Keys(RUN)
PLAYERS = (("l", 1, "kicker", False), ("l", 2, "receiver", False), ("r", 1, "goalie", True),
           ("r", 2, "defender", False))
PIDS = tuple(f"{s}{u}" for s, u, _, _ in PLAYERS)
FUZZ = settings(max_examples=int(os.environ.get("FK_FUZZ_EXAMPLES", "150")), deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                        HealthCheck.data_too_large])

# ---- strategies over the protocol's types ------------------------------------------------------
EXTREMES = (1e308, -1e308, 1.7976931348623157e308, -1.7976931348623157e308, 5e-324, -5e-324,
            2.2250738585072014e-308, 0.0, -0.0, 1e-300, 360.0, -180.0, 1e16, 2.0**53)
big_int = st.sampled_from([2**53, -(2**53), 2**53 + 1, 2**63 - 1, -(2**63), 2**64 - 1])
number = st.one_of(st.sampled_from(EXTREMES), st.floats(allow_nan=False, allow_infinity=False),
                   st.integers(-(2**53), 2**53), big_int)
text = st.one_of(st.text(max_size=30), st.text(alphabet="ab", min_size=1000, max_size=5000))
#: any msgpack value (NaN and inf included), nested a little
scalar = st.one_of(st.none(), st.booleans(), st.integers(-(2**63), 2**64 - 1), st.floats(), number, text,
                   st.binary(max_size=20))
anything = st.recursive(scalar, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                        st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                        max_leaves=12)
view = st.one_of(st.sampled_from(["narrow", "normal", "wide"]), text)
mode = st.one_of(st.sampled_from(sorted(PLAY_MODES)), text)
player_ids = st.one_of(st.sampled_from([*PIDS, "l3", "r11", "trainer", "referee"]), text)


def _opt(d: dict) -> st.SearchStrategy:
    """A map strategy whose keys may each be missing."""
    return st.fixed_dictionaries({}, optional=d)


@st.composite
def mutated(draw, wire: st.SearchStrategy) -> Any:
    """A wire value with a few fields (at any depth) replaced by anything, deleted, or added."""
    obj = draw(wire)
    for _ in range(draw(st.integers(0, 3))):
        node = obj
        while isinstance(node, (dict, list)) and node:
            keys = list(node) if isinstance(node, dict) else list(range(len(node)))
            k = draw(st.sampled_from(keys))
            child = node[k]
            if isinstance(child, (dict, list)) and child and draw(st.booleans()):
                node = child
                continue
            action = draw(st.sampled_from(["replace", "delete", "add"]))
            if action == "replace":
                node[k] = draw(anything)
            elif action == "delete":
                del node[k]
            elif isinstance(node, dict):
                node[draw(st.text(max_size=8))] = draw(anything)
            else:
                node.append(draw(anything))
            break
    return obj


def payloads(wire: st.SearchStrategy) -> st.SearchStrategy:
    """Bytes for one key: well-formed, mutated, truncated, garbage, deeply nested."""
    packed = st.one_of(wire, mutated(wire)).map(lambda o: msgpack.packb(o, use_bin_type=True))

    @st.composite
    def truncated(draw):
        data = draw(packed)
        return data[:draw(st.integers(0, max(0, len(data) - 1)))]

    deep = st.integers(1, 100_000).map(lambda n: b"\x81\xa1a" * n + b"\xc0")   # {"a": {"a": ... nil}}
    deep_list = st.integers(1, 100_000).map(lambda n: b"\x91" * n + b"\xc0")
    return st.one_of(packed, packed, packed, truncated(), st.binary(max_size=64), deep, deep_list,
                     anything.map(lambda o: msgpack.packb(o, use_bin_type=True)))


def player_cmd_wire(cycle: int) -> st.SearchStrategy:
    name = st.one_of(st.sampled_from(sorted(BODY_COMMANDS)), text)
    body = st.tuples(name, st.lists(number, max_size=3)).map(lambda t: [t[0], *t[1]])
    return _opt({"body": body, "neck": number, "view": view, "say": text}).flatmap(
        lambda d: st.one_of(st.just(cycle), st.integers(-(2**53), 2**53), big_int).map(lambda c: {"cycle": c, **d}))


def trainer_cmd_wire(cycle: int) -> st.SearchStrategy:
    target = st.one_of(st.sampled_from(["ball", *PIDS, "l3"]), text)
    move = st.tuples(target, st.lists(st.one_of(number, st.none()), min_size=2, max_size=5)).map(
        lambda t: ["move", t[0], *t[1]])
    command = st.one_of(move, move, mode.map(lambda m: ["change_mode", m]), st.just(["recover"]),
                        anything.map(lambda v: ["say", v]),
                        st.tuples(text, st.lists(anything, max_size=3)).map(lambda t: [t[0], *t[1]]))
    return st.fixed_dictionaries({"cycle": st.one_of(st.just(cycle), big_int, st.integers(-(2**63), 2**63 - 1)),
                                  "cmds": st.lists(command, max_size=6)})


init_wire = _opt({"protocol": st.one_of(st.just(1), st.integers(-(2**63), 2**64 - 1)),
                  "client": st.one_of(st.sampled_from(["player", "trainer"]), text),
                  "side": st.one_of(st.sampled_from(["l", "r"]), text),
                  "unum": st.one_of(st.integers(-1, 12), big_int), "role": text, "goalie": st.booleans()})


def ball_wire(extra: dict | None = None) -> st.SearchStrategy:
    return st.fixed_dictionaries({"x": number, "y": number, "vx": number, "vy": number, **(extra or {})})


def player_state_wire() -> st.SearchStrategy:
    pid = st.one_of(st.sampled_from(PIDS), player_ids)
    return pid.flatmap(lambda p: st.fixed_dictionaries({
        "id": st.just(p), "side": st.sampled_from(["l", "r"]), "unum": st.one_of(st.integers(0, 12), big_int),
        "role": text, "goalie": st.booleans(), "x": number, "y": number, "vx": number, "vy": number,
        "body": number, "neck": number, "stamina": number}))


def look_wire(cycle: int) -> st.SearchStrategy:
    event = st.fixed_dictionaries({"type": st.one_of(st.sampled_from(sorted(EVENT_TYPES)), text),
                                   "cycle": st.integers(-(2**53), 2**53)},
                                  optional={"by": player_ids})
    return st.fixed_dictionaries({
        "cycle": st.one_of(st.just(cycle), st.just(cycle + 1), st.integers(-(2**53), 2**53)), "mode": mode,
        "score": st.fixed_dictionaries({"l": st.integers(-(2**53), 2**53), "r": st.integers(-(2**53), 2**53)}),
        "ball": ball_wire(), "players": st.lists(player_state_wire(), max_size=6),
        "events": st.lists(event, max_size=4)})


#: the trainer's episode events, with extreme and unknown values
reward = st.one_of(st.sampled_from([-30, 5, 100, -30.0, 5.0, 100.0]), number, anything)
trainer_event = st.one_of(
    st.fixed_dictionaries({"ev": st.just("end"), "ep": st.one_of(st.integers(-1, 3), big_int),
                           "outcome": text, "pass": anything, "shot": anything, "reward": reward}),
    st.fixed_dictionaries({"ev": st.sampled_from(["setup", "go", "abort"]),
                           "ep": st.one_of(st.integers(-1, 3), big_int, anything)}),
    st.fixed_dictionaries({"ev": text, "ep": anything}),
    anything)


def sense_wire(cycle: int, fullstate: bool) -> st.SearchStrategy:
    me = st.fixed_dictionaries({"x": number, "y": number, "body": number, "neck": number, "stamina": number,
                                "effort": number, "speed": number, "speed_dir": number, "view": view})
    ball = st.fixed_dictionaries({"dist": number, "dir": number}, optional={"dist_chg": number, "dir_chg": number})
    seen = st.fixed_dictionaries({"goalie": st.booleans(), "dist": number, "dir": number},
                                 optional={"side": st.sampled_from(["l", "r"]),
                                           "unum": st.one_of(st.integers(0, 12), big_int), "body": number})
    heard = st.one_of(
        st.fixed_dictionaries({"from": st.just("trainer"), "cycle": st.integers(-(2**53), 2**53),
                               "msg": trainer_event}),
        st.fixed_dictionaries({"from": player_ids, "cycle": st.integers(-(2**53), 2**53), "msg": text}))
    optional = {"ball": ball}
    if fullstate:
        optional["full"] = st.fixed_dictionaries({"ball": ball_wire(), "players": st.lists(player_state_wire(),
                                                                                           max_size=5)})
    return st.fixed_dictionaries({
        "cycle": st.one_of(st.just(cycle), st.integers(-(2**53), 2**53)), "mode": mode, "self": me,
        "players": st.lists(seen, max_size=6), "hear": st.lists(heard, max_size=4)}, optional=optional)


error_wire = st.fixed_dictionaries({"cycle": st.one_of(st.integers(-(2**53), 2**53), big_int),
                                    "command": st.one_of(st.sampled_from(sorted(BODY_COMMANDS)), text),
                                    "reason": text})


# ---- a stand-in zenoh session (as tests/sim/test_golden.py's) ----------------------------------
_Session = StandInSession


def _sample(key: str, data: bytes) -> SimpleNamespace:
    return SimpleNamespace(key_expr=key, payload=SimpleNamespace(to_bytes=lambda: data))


class _Query:
    def __init__(self, data: bytes | None) -> None:
        self.payload = None if data is None else SimpleNamespace(to_bytes=lambda: data)
        self.replies: list[bytes] = []

    def reply(self, key, data: bytes) -> None:
        self.replies.append(bytes(data))


# ---- the server --------------------------------------------------------------------------------
def _server(start_mode: str = "before_kick_off") -> tuple[SimServer, _Session]:
    session = _Session()
    srv = SimServer(session, RUN, ServerParams({"half_time": -1}), seed=3)
    from common.protocol import InitRequest
    with srv.sim_lock, srv.lock:
        assert srv._join(InitRequest(protocol=1, client="trainer")).ok
        for side, unum, role, goalie in PLAYERS:
            assert srv._join(InitRequest(1, "player", side, unum, role, goalie)).ok
        srv.alive.update([TRAINER, *PIDS])
        srv._running = True
    if start_mode != "before_kick_off":   # the ball at the kicker's feet, kicks and catches allowed
        srv.sim.trainer_cmds([["move", "ball", 28.0, 0.0], ["move", "l1", 27.6, 0.0, 0.0],
                              ["move", "r1", 28.6, 0.3, 180.0], ["change_mode", start_mode]])
    with srv.sim_lock:
        srv._publish()
    return srv, session


def _own_step(srv: SimServer, session: _Session) -> None:
    """The server's own step, as its loop claims a cycle on a timeout (the session's log cleared first)."""
    session.log.clear()
    with srv.lock:
        claim = srv._phase != STEPPING
        if claim:
            srv._phase = STEPPING
    if claim:
        srv._advance()


def _step_and_check(srv: SimServer, session: _Session) -> None:
    """The server's own step, then every put it made checked."""
    _own_step(srv, session)
    w = srv.sim.world
    b = w.ball
    assert all(math.isfinite(v) for v in (b.x, b.y, b.vx, b.vy))
    for pl in w.players.values():
        assert all(math.isfinite(v) for v in (pl.x, pl.y, pl.vx, pl.vy, pl.body, pl.neck, pl.stamina, pl.effort))
    kinds = {"sense": Sense, "look": Look, "error": ErrorMsg}
    seen = set()
    for key, data in session.log:
        kind = key.rsplit("/", 1)[1]
        if kind in kinds:
            msg = decode(data, kinds[kind])
            assert msg, (key, msg)
            seen.add(kind)
    assert {"sense", "look"} <= seen


@FUZZ
@given(data=st.data(), start=st.sampled_from(["before_kick_off", "play_on", "free_kick_l"]))
def test_server_player_cmds(data, start) -> None:
    srv, session = _server(start)
    for _ in range(data.draw(st.integers(1, 4))):
        pid = data.draw(st.sampled_from([*PIDS, "l5"]))
        key = data.draw(st.sampled_from([KEYS.cmd(pid), f"{KEYS.root}/player/{pid}/x/cmd"]))
        srv._on_cmd(_sample(key, data.draw(payloads(player_cmd_wire(srv.cycle)))))
        _step_and_check(srv, session)
    assert srv._failure is None


@FUZZ
@given(data=st.data())
def test_server_trainer_cmds(data) -> None:
    srv, session = _server(data.draw(st.sampled_from(["before_kick_off", "play_on"])))
    for _ in range(data.draw(st.integers(1, 4))):
        srv._on_cmd(_sample(KEYS.trainer_cmd, data.draw(payloads(trainer_cmd_wire(srv.cycle)))))
        # a player's cmd in the same cycle: the trainer's applies first, then the player acts on it
        body = data.draw(st.sampled_from([["kick", 100.0, 0.0], ["dash", 100.0], ["catch", 0.0], ["turn", 30.0]]))
        pid = "r1" if body[0] == "catch" else "l1"
        srv._on_cmd(_sample(KEYS.cmd(pid), msgpack.packb({"cycle": srv.cycle, "body": body})))
        _step_and_check(srv, session)
    assert srv._failure is None


def test_server_survives_the_reported_move() -> None:
    srv, session = _server("play_on")
    for _ in range(3):   # issue 14: 2 of 3 tries crashed in perception.see_wire
        srv._on_cmd(_sample(KEYS.trainer_cmd, msgpack.packb(
            {"cycle": srv.cycle, "cmds": [["move", "ball", 1e308, 0, 0, 1e308, 0]]})))
        _step_and_check(srv, session)


@settings(FUZZ, max_examples=max(20, FUZZ.max_examples // 3))   # each example steps a 3-game server
@given(data=st.data())
def test_batched_server_cmds(data) -> None:
    """A batched server's cmd keys (``--games``): arrays of game payloads, nil slots (a retired game's)
    and garbage among them, the trainer's stop say retiring games; every put after a step is a valid
    batch of senses or looks (nil for a retired game)."""
    from common.batch import decode_batch_of
    from common.protocol import InitRequest

    games = 3
    session = _Session()
    srv = SimServer(session, RUN, ServerParams({"half_time": -1}), game_seeds=[1, 2, 3])
    with srv.sim_lock, srv.lock:
        assert srv._join(InitRequest(1, "trainer", games=games)).ok
        for side, unum, role, goalie in PLAYERS:
            assert srv._join(InitRequest(1, "player", side, unum, role, goalie, games=games)).ok
        srv.alive.update([TRAINER, *PIDS])
        srv._running = True
    with srv.sim_lock:
        srv._publish()
    stop = msgpack.packb({"cycle": 0, "cmds": [["say", {"ev": "stop"}]]})
    for _ in range(data.draw(st.integers(1, 6))):
        def part(wire):
            return st.one_of(st.none(), payloads(wire), st.integers(-2**63, 2**64 - 1), st.text(max_size=3))
        pid = data.draw(st.sampled_from([*PIDS, TRAINER]))
        wire = trainer_cmd_wire(srv.cycle) if pid == TRAINER else player_cmd_wire(srv.cycle)
        parts = data.draw(st.lists(part(wire), min_size=games - 1, max_size=games + 1))
        if pid == TRAINER and data.draw(st.booleans()):
            parts = [msgpack.packb({"cycle": srv.cycle, "cmds": [["say", {"ev": "stop"}]]}) if p else p
                     for p in parts] or [stop]
        key = KEYS.batch_trainer_cmd if pid == TRAINER else KEYS.batch_cmd(pid)
        srv._on_cmd(_sample(key, msgpack.packb(parts, use_bin_type=True)))
        _own_step(srv, session)
        for g, live in zip(srv.sim.games, srv.sim.live, strict=True):
            if live:
                assert all(math.isfinite(v) for v in (g.world.ball.x, g.world.ball.y))
        for key, payload in session.log:
            kind = {"sense": Sense, "look": Look}.get(key.rsplit("/", 1)[1])
            if kind is not None:
                msgs = decode_batch_of(payload, games, kind)
                assert isinstance(msgs, list), (key, msgs)
                assert [m is None for m in msgs] == [not live for live in srv.sim.live]
    assert srv._failure is None


@FUZZ
@given(data=st.data())
def test_server_init_queries(data) -> None:
    srv, session = _server()
    for _ in range(data.draw(st.integers(1, 5))):
        raw = data.draw(st.one_of(st.none(), payloads(init_wire)))
        query = _Query(raw)
        srv._on_init(query)
        assert len(query.replies) == 1
        reply = decode(query.replies[0], InitReply)
        assert reply, reply
        assert reply.ok or not (reply.error or "").startswith("server error"), reply.error
        _step_and_check(srv, session)


@FUZZ
@given(since=st.one_of(st.none(), text, st.integers(-(2**63), 2**64 - 1).map(str)), watched=st.booleans())
def test_server_recent_queries(since, watched) -> None:
    srv, session = _server("play_on")
    if watched:
        srv.recent.reply(None)
    _step_and_check(srv, session)
    query = _Query(None)
    query.parameters = {} if since is None else {"since": since}
    srv._on_recent(query)
    assert len(query.replies) == 1 and len(query.replies[0]) <= REPLY_MAX
    got = decode_reply(query.replies[0])
    assert got is not None and all(look_cycle(r) is not None for r in got.records)
    if not watched:
        assert not got.records   # kept only while somebody asks
    elif since is None:
        assert got.records


def recent_wire() -> st.SearchStrategy:
    record = st.one_of(st.just(_legal_look(7)), st.binary(max_size=40), text)
    return _opt({"cycle": st.one_of(st.integers(-(2**63), 2**64 - 1), number),
                 "balls": st.lists(st.one_of(st.lists(number, max_size=4), scalar), max_size=5),
                 "records": st.lists(record, max_size=3),
                 "says": st.lists(st.one_of(st.tuples(st.integers(0, 50), st.dictionaries(text, scalar, max_size=4))
                                            .map(list), scalar), max_size=4)})


@FUZZ
@given(data=st.data())
def test_viewer_recent_replies(data) -> None:
    """The viewer's side of server/recent: whatever the reply, the page's frame and panel stay sane."""
    source = LiveSource(StandInSession(), "tcp/127.0.0.1:1", run=RUN)
    for _ in range(data.draw(st.integers(1, 4))):
        got = decode_reply(data.draw(payloads(recent_wire())))
        if got is not None:
            source._add_records(got.records, got.balls)
            for cycle, ev in got.says:
                source.episodes.on_say(ev, source._positions(cycle))
        polled = source.poll()
        if polled.frame is not None:
            assert all(math.isfinite(v) for v in polled.frame["ball"])
        source.episodes.snapshot()
    source.close()


# ---- the trainer -------------------------------------------------------------------------------
class _TrainerRig:
    def __init__(self, out: Path) -> None:

        self.out = out
        self.trainer = Trainer(TrainerConfig(run=RunConfig(experiment=2, episodes=3), out=out, run_id=RUN,
                                             progress=0))
        self.session = _Session()
        self.stop = threading.Event()
        self.link = TrainerLink(self.session, KEYS, self.trainer, self.stop)

    def rows(self) -> list[str]:
        self.trainer.log._f.flush()
        return (self.out / "episodes.csv").read_text().splitlines()[1:]

    def close(self) -> None:
        self.link.close()
        self.trainer.close()


def _legal_look(cycle: int, events: list | None = None, mode: str = "free_kick_l", ball=(28.0, 0.0)) -> bytes:
    players = [{"id": pid, "side": pid[0], "unum": int(pid[1:]), "role": "", "goalie": pid == "r1",
                "x": 20.0 + i, "y": 1.0, "vx": 0.0, "vy": 0.0, "body": 0.0, "neck": 0.0, "stamina": 8000.0}
               for i, pid in enumerate(PIDS)]
    return msgpack.packb({"cycle": cycle, "mode": mode, "score": {"l": 0, "r": 0},
                          "ball": {"x": ball[0], "y": ball[1], "vx": 0.0, "vy": 0.0}, "players": players,
                          "events": events or []})


@FUZZ
@given(data=st.data(), legal_start=st.booleans())
def test_trainer_looks(data, legal_start) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rig = _TrainerRig(Path(tmp))
        try:
            cycle = 10
            if legal_start:   # into an episode first: the fuzzed looks then reach the judge
                for c in range(cycle, cycle + 4):
                    rig.link._on_look(_sample(KEYS.look, _legal_look(c)))
                cycle += 4
                assert rig.trainer.state == Trainer.PLAY
            for _ in range(data.draw(st.integers(1, 4))):
                rig.link._on_look(_sample(KEYS.look, data.draw(payloads(look_wire(cycle)))))
                cycle += 1
                assert rig.link.failures == 0
                for _key, cmd in rig.session.log:
                    assert decode(cmd, TrainerCmd), cmd
            assert rig.rows() == []   # no learner reported: nothing may be logged
        finally:
            rig.close()


report_wire = st.fixed_dictionaries({}, optional={
    "ep": st.one_of(st.integers(-1, 3), big_int, anything), "cell": st.one_of(st.integers(-1, 40), big_int, anything),
    "weights": st.one_of(st.lists(st.one_of(number, st.none(), anything), max_size=7), anything),
    "max_pi": st.one_of(number, anything), "entropy": st.one_of(number, anything),
    "teammate": anything, "teammate_updates": anything})


@FUZZ
@given(data=st.data(), pending=st.booleans())
def test_trainer_reports(data, pending) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rig = _TrainerRig(Path(tmp))
        try:
            cycle = 10
            if pending:   # a real episode ended by a goal: its row waits for both reports
                for c in range(cycle, cycle + 4):
                    rig.link._on_look(_sample(KEYS.look, _legal_look(c)))
                rig.link._on_look(_sample(KEYS.look, _legal_look(cycle + 4, [{"type": "goal", "cycle": cycle + 3,
                                                                              "by": "l1"}], "goal_l", (53.0, 0.0))))
                cycle += 5
                assert rig.trainer.pending
            for _ in range(data.draw(st.integers(1, 3))):
                pid = data.draw(st.sampled_from(["l1", "l2", "r1", "l3", "trainer"]))
                key = data.draw(st.sampled_from([KEYS.report(pid), f"{KEYS.root}/player/{pid}/x/report"]))
                rig.link._on_report(_sample(key, data.draw(payloads(report_wire))))
                for mate in ("l1", "l2"):   # both learners on the pending episode, any other fields
                    fields = data.draw(mutated(report_wire))
                    rig.link._on_report(_sample(KEYS.report(mate), msgpack.packb({**fields, "ep": 0})))
                rig.link._on_look(_sample(KEYS.look, _legal_look(cycle)))   # each look flushes what it can
                cycle += 1
                assert rig.link.failures == 0
            rig.trainer._flush_rows(cycle)
            rows = rig.rows()
            if not pending:
                assert rows == []
            for row in rows:   # a logged row holds only sane learner fields
                fields = row.split(",")
                assert fields[2] == "0" and fields[5] == "GOAL"
                assert all(v == "" or 0 <= int(v) < 35 for v in fields[3:5])
                assert all(v == "" or math.isfinite(float(v)) for v in fields[10:20])
        finally:
            rig.close()


def test_trainer_survives_reports_whose_weights_are_no_list() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rig = _TrainerRig(Path(tmp))
        try:
            for c in range(10, 14):
                rig.link._on_look(_sample(KEYS.look, _legal_look(c)))
            rig.link._on_look(_sample(KEYS.look, _legal_look(14, [{"type": "goal", "cycle": 13, "by": "l1"}],
                                                              "goal_l", (53.0, 0.0))))
            for pid, weights in (("l1", 5), ("l2", {"a": 1})):   # weights=5 once raised in _flush_rows
                rig.link._on_report(_sample(KEYS.report(pid), msgpack.packb({"ep": 0, "weights": weights})))
            rig.link._on_look(_sample(KEYS.look, _legal_look(15)))
            assert rig.link.failures == 0
            assert [r.split(",")[5] for r in rig.rows()] == ["GOAL"]
        finally:
            rig.close()


# ---- the players -------------------------------------------------------------------------------
def _agents(tmp: Path) -> list[Any]:
    return [Kicker("l", 1, experiment=2, seed=1, state=str(tmp / "k.jsonl")),
            Receiver("l", 2, experiment=2, seed=1, state=str(tmp / "r.jsonl")),
            TrilearnGoalie("r", 1), TrilearnDefender("r", 2), Goalie("r", 1), Defender("r", 2)]


def _weights(agent) -> list | None:
    return list(agent.learner.weights) if hasattr(agent, "learner") else None


def _go(link: PlayerLink, cycle: int, ep: int = 0) -> None:
    """A legal setup and go, so that a learner has a decision an end event could update."""
    me = {"x": 20.0, "y": 0.0, "body": 0.0, "neck": 0.0, "stamina": 8000.0, "effort": 1.0, "speed": 0.0,
          "speed_dir": 0.0, "view": "normal"}
    for c, ev in ((cycle, {"ev": "setup", "ep": ep}), (cycle + 1, {"ev": "go", "ep": ep})):
        link._on_sense(_sample(KEYS.sense(link.pid), msgpack.packb({
            "cycle": c, "mode": "free_kick_l", "self": me, "ball": {"dist": 5.0, "dir": 0.0}, "players": [],
            "hear": [{"from": "trainer", "cycle": c - 1, "msg": ev}]})))


PAPER_REWARDS = {-30.0, 5.0, 100.0}


@FUZZ
@given(data=st.data(), which=st.integers(0, 5), fullstate=st.booleans(), go=st.booleans())
def test_player_senses_and_errors(data, which, fullstate, go) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        agent = _agents(Path(tmp))[which]
        session = _Session()

        link = PlayerLink(session, KEYS, agent.wm.my_id, agent, threading.Event())
        try:
            cycle = 5
            if go:
                _go(link, cycle)
                cycle += 2
            for _ in range(data.draw(st.integers(1, 5))):
                before = _weights(agent)
                decision = getattr(getattr(agent, "learner", None), "decision", None)
                episode = agent.episode
                if data.draw(st.booleans()):
                    raw = data.draw(payloads(sense_wire(cycle, fullstate)))
                    sense = decode(raw, Sense)
                    if sense:   # PlayerLink._on_sense's call, uncaught here so that a failure shows
                        assert decode(encode(agent.act(sense)), PlayerCmd)
                    else:
                        malformed = link.malformed
                        link._on_sense(_sample(KEYS.sense(link.pid), raw))
                        assert link.malformed == malformed + 1 and link.failures == 0
                    if before is not None and sense:
                        ends = [h.msg for h in sense.hear
                                if h.sender == "trainer" and isinstance(h.msg, dict) and h.msg.get("ev") == "end"]
                        legal = any(decision is not None and e.get("ep") == episode
                                    and type(e.get("reward")) in (int, float)
                                    and float(e["reward"]) in PAPER_REWARDS for e in ends)
                        if not legal:
                            assert _weights(agent) == before, ends
                    if before is not None:
                        assert all(w is None or math.isfinite(w) for w in _weights(agent))
                else:
                    link._on_error(_sample(KEYS.error(link.pid), data.draw(payloads(error_wire))))
                cycle += 1
                for key, out in session.log:   # every cmd the player sent is a valid one, every report a map
                    assert key in (KEYS.cmd(link.pid), KEYS.report(link.pid)), key
                    assert decode(out, PlayerCmd) if key == KEYS.cmd(link.pid) else type(unpack_map(out)) is dict, out
                session.log.clear()
        finally:
            link.close()
            if hasattr(agent, "close"):
                agent.close()


def test_players_survive_a_sense_at_1e308() -> None:
    """body + neck = 2e308 overflowed to inf, and norm_deg's fmod raised; after a go, the planner
    goalie's distance to a 1e308 position overflowed to inf in ``math.ceil`` (both found by the fuzz
    above, the second one by CI).  The world model now clips what it believes to WORLD_LIMIT."""
    big = {k: 1e308 for k in ("x", "y", "body", "neck", "stamina", "effort", "speed", "speed_dir")}
    big["y"] = 1.7976931348623157e308
    for mode in ("play_on", "back_pass_l", "free_kick_l"):
        sense = decode(msgpack.packb({"cycle": 7, "mode": mode, "self": {**big, "view": "narrow"},
                                      "ball": {"dist": 1e308, "dir": 1e308, "dist_chg": 1e308, "dir_chg": 1e308},
                                      "players": [{"dist": 1e308, "dir": -1e308}], "hear": []}), Sense)
        assert sense is not None
        for go in (False, True):
            with tempfile.TemporaryDirectory() as tmp:
                for agent in _agents(Path(tmp)):
                    link = PlayerLink(_Session(), KEYS, agent.wm.my_id, agent, threading.Event())
                    try:
                        if go:
                            _go(link, 5)
                        assert decode(encode(agent.act(sense)), PlayerCmd), (mode, go, type(agent).__name__)
                        wm = agent.wm
                        assert all(abs(v) <= 1000.0 for v in (wm.x, wm.y, wm.ball.x, wm.ball.y))
                    finally:
                        link.close()
                        if hasattr(agent, "close"):
                            agent.close()


def test_players_survive_a_sense_cycle_that_goes_back_or_jumps_far() -> None:
    """A cycle below the ball's last sighting made its age negative, and the Trilearn players'
    confidence 0.99 ** -(2**53) overflowed (found by the fuzz); a jump of 2**53 cycles with the ball
    unseen would have extrapolated its path 2**53 times."""
    me = {"x": 20.0, "y": 0.0, "body": 0.0, "neck": 0.0, "stamina": 8000.0, "effort": 1.0, "speed": 0.0,
          "speed_dir": 0.0, "view": "normal"}
    seen = {"cycle": 40, "mode": "play_on", "self": me, "ball": {"dist": 5.0, "dir": 0.0, "dist_chg": 0.5,
                                                                 "dir_chg": 1.0}, "players": [], "hear": []}
    with tempfile.TemporaryDirectory() as tmp:
        for agent in _agents(Path(tmp)):
            try:
                for cycle, ball in ((40, True), (-(2**53), False), (41, True), (2**53, False)):
                    msg = {**seen, "cycle": cycle} if ball else {k: v for k, v in {**seen, "cycle": cycle}.items()
                                                                 if k != "ball"}
                    sense = decode(msgpack.packb(msg), Sense)
                    assert sense is not None
                    assert decode(encode(agent.act(sense)), PlayerCmd), (cycle, type(agent).__name__)
                    assert agent.wm.ball_age() >= 0
            finally:
                if hasattr(agent, "close"):
                    agent.close()
