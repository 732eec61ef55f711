"""sim_server.wire's fast cmd decoding accepts and rejects exactly what common.protocol does, with the
same result (value and types) or the same error, for hand-picked and for random payloads."""

from __future__ import annotations

import itertools
import math
import random

import msgpack

from common.protocol import PlayerCmd, TrainerCmd, decode, encode
from sim_server.params import ServerParams
from sim_server.simulation import Simulation
from sim_server.wire import decode_player_cmd, decode_trainer_cmd, packer

NUMBERS = [0, 5, -1, 100, 2**53, 2**53 + 1, -(2**53), -(2**53) - 1, 2**63, 1.5, -0.0, 0.0, 100.0,
           math.nan, math.inf, -math.inf, 1e308]
OTHER = [None, True, False, "", "dash", "normal", "wide", "narrow", "Normal", "hello", "a b", "x" * 40,
         b"bytes", {}, {"a": 1}, [], [1]]
BODIES = [["dash", 100.0], ["dash", 100.0, 0.0], ["dash", 100, -30], ["dash"], ["dash", 1.0, 2.0, 3.0],
          ["dash", True], ["dash", None], ["dash", "100"], ["dash", math.nan], ["dash", 2**60],
          ["turn", 30.0], ["turn", 30.0, 1.0], ["turn", math.inf], ["kick", 100.0, 0.0], ["kick", 100.0],
          ["catch", 10], ["catch", -0.0], ["move", -10.0, 5], ["move", 1.0], ["tackle", 1.0], ["Dash", 1.0],
          [5, 1.0], [None], [], ["dash", [1.0]], ["move", 1.0, 2.0, 3.0]]
TRAINER_CMDS = [[], None, [["recover"]], [["move", "l1", 1.0, 2.0]], [["say", "hi"]], [[]], ["recover"],
                [["change_mode", "play_on"]], [["change_mode", "nope"]], "recover", {}, 0]


def _same(data: bytes) -> None:
    assert repr(decode_player_cmd(data)) == repr(decode(data, PlayerCmd)), msgpack.unpackb(data)
    assert repr(decode_trainer_cmd(data)) == repr(decode(data, TrainerCmd)), msgpack.unpackb(data)


def _pack(obj) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def test_usual_cmds_take_the_fast_path_and_equal_the_codecs(monkeypatch) -> None:
    import sim_server.wire as wire

    slow = wire.decode
    monkeypatch.setattr(wire, "decode", lambda *a: (_ for _ in ()).throw(AssertionError("slow path")))
    for body in (["dash", 100.0, 0.0], ["turn", 30.0], ["dash", 100, 0]):
        data = _pack({"cycle": 7, "body": body})
        fast = decode_player_cmd(data)
        assert repr(fast) == repr(decode(data, PlayerCmd))
        assert isinstance(fast, PlayerCmd) and all(type(a) is float for a in fast.body[1:])
    data = _pack({"cycle": 3, "body": ["kick", 50, 10.5], "neck": 20, "view": "wide", "say": "hi"})
    assert repr(decode_player_cmd(data)) == repr(decode(data, PlayerCmd))
    assert repr(decode_trainer_cmd(_pack({"cycle": 9, "cmds": []}))) == repr(TrainerCmd(9, []))
    monkeypatch.setattr(wire, "decode", slow)
    assert not decode_player_cmd(_pack({"cycle": 3, "body": ["dash", True]}))  # refused: the codec's reason


def test_hand_picked_payloads_give_the_same_result_or_error() -> None:
    raw = [b"", b"\xc1", b"\x81", _pack([1, 2]), _pack("cmd"), _pack(None), _pack({1: 2}), _pack({}),
           _pack({"cycle": 1})[:-1], _pack({"cycle": 1}) + b"\x00", b"\x91" * 3000 + b"\x00"]
    for data in raw:
        _same(data)
    for cycle in [*NUMBERS, *OTHER]:
        _same(_pack({"cycle": cycle}))
        _same(_pack({"cycle": cycle, "cmds": []}))
    for body in [*BODIES, *OTHER]:
        _same(_pack({"cycle": 4, "body": body}))
    for value in [*NUMBERS, *OTHER]:
        for key in ("neck", "view", "say", "cmds", "other"):
            _same(_pack({"cycle": 4, "body": ["dash", 1.0], key: value}))
    for cmds in TRAINER_CMDS:
        _same(_pack({"cycle": 2, "cmds": cmds}))


def test_random_payloads_give_the_same_result_or_error() -> None:
    rng = random.Random(11)
    values = NUMBERS + OTHER + BODIES + TRAINER_CMDS
    keys = ["cycle", "cycle", "cycle", "body", "body", "neck", "view", "say", "cmds", "x"]
    for _ in range(10000):
        msg = {rng.choice(keys): rng.choice(values) for _ in range(rng.randint(0, 5))}
        if rng.random() < 0.5:
            msg["cycle"] = rng.choice([0, 1, 12345, 2**53, -3, 1.0, True])
        _same(_pack(msg))


def test_the_packer_gives_the_codecs_bytes() -> None:
    pack = packer().pack
    sim = Simulation(ServerParams({"fullstate": True}), seed=3)
    for side, unum in itertools.product("lr", (1, 2)):
        sim.join(side, unum)
    sim.trainer_cmds([["move", "l1", 0.0, 0.0, 0.0], ["move", "l2", 5.0, 1.0, 180.0], ["move", "ball", 2.0, 0.0],
                      ["say", {"any": [1, 2.5, "x"]}]])
    for _ in range(3):
        sim.step()
        for pid in sim.world.players:
            msg = sim.sense(pid)
            assert pack(msg) == encode(msg)
        look = sim.look()
        assert pack(look) == encode(look)


def test_senses_in_one_go_equal_one_sense_per_player() -> None:
    for fullstate in (False, True):
        sims = [Simulation(ServerParams({"fullstate": fullstate}), seed=5) for _ in range(2)]
        for sim in sims:
            for side, unum in itertools.product("lr", (1, 2, 3)):
                sim.join(side, unum)
            sim.trainer_cmds([["move", "l1", 0.0, 0.0, 0.0], ["move", "r1", 8.0, 2.0, 180.0],
                              ["move", "l2", 30.0, 1.0, 0.0], ["move", "ball", 1.0, 0.0]])
        pids = list(sims[0].world.players)
        for _ in range(4):
            for sim in sims:
                sim.step()
            assert sims[0].senses(pids) == [sims[1].sense(pid) for pid in pids]
