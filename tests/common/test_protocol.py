"""Every message type survives a codec round trip; garbage gives an error value, never an exception."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.keys import Keys, id_from_key, parse_player_id, player_id
from common.protocol import (
    MESSAGE_TYPES,
    BallState,
    DecodeError,
    ErrorMsg,
    Event,
    FullState,
    Heard,
    InitReply,
    InitRequest,
    Look,
    PlayerCmd,
    PlayerState,
    SeenBall,
    SeenPlayer,
    SelfState,
    Sense,
    StatusReply,
    TrainerCmd,
    decode,
    encode,
    say_problem,
)

PLAYER = PlayerState(id="l1", side="l", unum=1, role="kicker", goalie=False, x=28.5, y=-3.0, vx=0.1, vy=0.0,
                     body=12.0, neck=-5.0, stamina=7999.5)
EXAMPLES = [
    InitRequest(protocol=1, client="player", side="r", unum=1, role="goalie", goalie=True),
    InitRequest(protocol=1, client="trainer", side="l", unum=0, role="trainer", goalie=False),
    InitReply(ok=True, id="l1", cycle=0, server_params={"ball_decay": 0.94, "say_msg_size": 10}),
    InitReply(ok=False, error="id taken"),
    StatusReply(run="r1", cycle=12, mode="play_on", synch=True, participants=["l1", "trainer"],
                counters={"late": 1, "malformed": 2}),
    Sense(cycle=3, mode="free_kick_l", me=SelfState(1.0, 2.0, 3.0, 4.0, 8000.0, 1.0, 0.0, 0.0, "wide"),
          ball=SeenBall(10.5, -3.0, 0.1, None),
          players=[SeenPlayer(goalie=True, dist=20.1, dir=5.0, side="r", unum=1, body=180.0),
                   SeenPlayer(goalie=False, dist=45.0, dir=-40.0)],
          hear=[Heard("trainer", 2, {"ev": "go", "ep": 3}), Heard("l2", 2, "W1a(b)c")],
          full=FullState(ball=BallState(1, 2, 3, 4), players=[PLAYER])),
    Sense(cycle=0, mode="before_kick_off", me=SelfState(0, 0, 0, 0)),
    PlayerCmd(cycle=5, body=["kick", 80.0, 20.0], neck=10.0, view="narrow", say="hello"),
    PlayerCmd(cycle=6),
    ErrorMsg(cycle=4, command="say", reason="too long"),
    Look(cycle=9, mode="play_on", score={"l": 1, "r": 0}, ball=BallState(30.0, 1.0, 2.0, 0.0), players=[PLAYER],
         events=[Event("kick", 8, "l1"), Event("goal", 9)]),
    TrainerCmd(cycle=1, cmds=[["move", "ball", 28.5, 3.0], ["move", "l1", 28.0, 3.0, 0.0, 0.0, 0.0],
                              ["change_mode", "free_kick_l"], ["recover"], ["say", {"ev": "setup", "ep": 1}]]),
]


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    back = decode(encode(msg), type(msg))
    assert not isinstance(back, DecodeError), back
    assert back == msg


def test_every_message_type_has_an_example():
    assert {type(m) for m in EXAMPLES} == set(MESSAGE_TYPES)


@pytest.mark.parametrize("payload,kind,fragment", [
    (b"\xc1", PlayerCmd, "not msgpack"),
    (b"", PlayerCmd, "not msgpack"),
    (msgpack.packb([1, 2]), PlayerCmd, "must be a map"),
    (msgpack.packb({"body": ["dash", 100]}), PlayerCmd, "missing field 'cycle'"),
    (msgpack.packb({"cycle": 1, "body": ["fly", 1]}), PlayerCmd, "unknown command"),
    (msgpack.packb({"cycle": 1, "body": ["kick", 80]}), PlayerCmd, "arguments"),
    (msgpack.packb({"cycle": 1, "body": ["dash", float("nan")]}), PlayerCmd, "finite"),
    (msgpack.packb({"cycle": "1"}), PlayerCmd, "integer"),
    (msgpack.packb({"cycle": True}), PlayerCmd, "integer"),
    (msgpack.packb({"cycle": 1, "view": "huge"}), PlayerCmd, "unknown value"),
    (msgpack.packb({"cycle": 1, "cmds": [["change_mode", "nap_time"]]}), TrainerCmd, "unknown mode"),
    (msgpack.packb({"cycle": 1, "cmds": [["move", "x9", 1, 2]]}), TrainerCmd, "bad target"),
    (msgpack.packb({"protocol": 1, "client": "robot"}), InitRequest, "unknown value"),
    (msgpack.packb({"cycle": 1, "body": ["dash", 2**60]}), PlayerCmd, "out of range"),
])
def test_specific_garbage_gives_a_precise_error(payload, kind, fragment):
    err = decode(payload, kind)
    assert isinstance(err, DecodeError) and not err
    assert fragment in err.reason


def _sense_wire(**player):
    wire = EXAMPLES[5].to_wire()
    wire["players"][0].update(player)
    return msgpack.packb(wire)


@pytest.mark.parametrize("player,fragment", [
    ({"dist": float("nan")}, "finite"), ({"dir": float("inf")}, "finite"), ({"unum": True}, "integer"),
    ({"side": "x"}, "unknown value"), ({"goalie": 1}, "boolean"), ({"body": "north"}, "number"),
    ({"dist": 2**60}, "out of range"),
])
def test_fast_path_rejects_what_the_validator_rejects(player, fragment):
    err = decode(_sense_wire(**player), Sense)
    assert isinstance(err, DecodeError) and fragment in err.reason


def test_int_numbers_become_floats():
    out = decode(_sense_wire(dist=20, dir=-3), Sense)
    assert out.players[0].dist == 20.0 and type(out.players[0].dist) is float


def test_deep_nesting_is_an_error_not_a_crash():
    payload = b"\x91" * 5000 + b"\x00"  # 5000 nested one-element arrays
    assert isinstance(decode(payload, PlayerCmd), DecodeError)


json_like = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(2**64), max_value=2**64 - 1).filter(lambda i: -(2**63) <= i < 2**64)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20) | st.binary(max_size=20),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=8), children, max_size=5),
    max_leaves=25,
)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200), st.sampled_from(MESSAGE_TYPES))
def test_random_bytes_never_raise(data, kind):
    out = decode(data, kind)
    assert isinstance(out, (DecodeError, kind))


@settings(max_examples=400, deadline=None)
@given(json_like, st.sampled_from(MESSAGE_TYPES))
def test_random_structures_never_raise(obj, kind):
    out = decode(msgpack.packb(obj, use_bin_type=True), kind)
    assert isinstance(out, (DecodeError, kind))


field_values = st.one_of(st.none(), st.booleans(), st.integers(min_value=-(2**63), max_value=2**63 - 1),
                         st.floats(), st.text(max_size=12),
                         st.lists(st.integers(min_value=-(2**63), max_value=2**63 - 1), max_size=3))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(EXAMPLES), st.data())
def test_mutated_fields_give_message_or_error(msg, data):
    """Wrong types, missing fields, huge numbers and NaN in real messages: never an exception."""
    wire = msg.to_wire()
    keys = sorted(wire)
    for key in data.draw(st.lists(st.sampled_from(keys), max_size=3, unique=True)):
        if data.draw(st.booleans()):
            del wire[key]
        else:
            wire[key] = data.draw(field_values)
    out = decode(msgpack.packb(wire, use_bin_type=True), type(msg))
    assert isinstance(out, (DecodeError, type(msg)))
    if isinstance(out, PlayerCmd) and out.body:
        assert all(math.isfinite(a) for a in out.body[1:])


def test_say_rules():
    assert say_problem("abcdefghij") is None
    assert "more than" in say_problem("abcdefghijk")
    assert "alphabet" in say_problem("hi!")
    assert say_problem("W(1.5)<>_?") is None


def test_keys():
    k = Keys("run-1")
    assert k.sense("l1") == "fk/run-1/player/l1/sense"
    assert k.alive("r2") == "fk/run-1/alive/r2"
    assert id_from_key(k.cmd("r11")) == "r11" and id_from_key(k.alive_trainer) == "trainer"
    assert id_from_key("fk/x/player/zz/cmd") is None
    assert player_id("l", 2) == "l2" and parse_player_id("r1") == ("r", 1) and parse_player_id("x1") is None
    for bad in ("", "a b", "x" * 65, "a/b"):
        with pytest.raises(ValueError):
            Keys(bad)
