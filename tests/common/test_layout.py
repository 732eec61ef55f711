"""common.protocol's fast path for the server's byte layout of a sense and a look gives exactly what the
general path (msgpack + from_wire) gives: the same message for the server's payloads (and the fast path
takes them all), and for every mutation of them (a byte replaced, the payload cut or extended) the same
message or the same DecodeError."""

from __future__ import annotations

import math
import struct

import pytest

import services.study.offline_game as offline_game
from common.protocol import Look, Sense, _decode_wire, _look_layout, _sense_layout, decode

LAYOUT = {Sense: _sense_layout, Look: _look_layout}


def _payloads(fullstate: bool) -> dict[type, list[bytes]]:
    """The sense and look payloads of a short in-process game, as the roles receive them."""
    return offline_game.received_payloads(15, experiment=1, seed=3, fullstate=fullstate)


@pytest.fixture(scope="module")
def payloads() -> dict[type, list[bytes]]:
    return _payloads(False)


def _same(data: bytes, kind: type) -> None:
    # repr, not ==: 1 == 1.0, but an int where the general path gives a float is a difference
    assert repr(decode(data, kind)) == repr(_decode_wire(data, kind)), data


@pytest.mark.parametrize("kind", [Sense, Look])
def test_the_servers_payloads_take_the_fast_path_and_decode_the_same(payloads, kind) -> None:
    items = payloads[kind]
    assert len(items) > 150
    for data in items:
        msg = LAYOUT[kind](data)
        assert msg is not None, data
        assert repr(msg) == repr(_decode_wire(data, kind))
    # the layouts the fast path reads all occur: seen players of each kind, a ball with and without its
    # changes, heard messages, events
    senses = [decode(d, Sense) for d in items] if kind is Sense else []
    if kind is Sense:
        assert {p.side is None for s in senses for p in s.players} == {True, False}
        assert {p.unum is None for s in senses for p in s.players if p.side} == {True, False}
        assert {s.ball is None for s in senses} == {True, False}
        assert {s.ball.dist_chg is None for s in senses if s.ball} == {True, False}
        assert any(s.hear for s in senses)
    else:
        assert any(decode(d, Look).events for d in items)


def test_fullstate_senses_take_the_general_path_and_decode_the_same() -> None:
    items = _payloads(True)
    for data in items[Sense][:300]:
        assert _sense_layout(data) is None
        _same(data, Sense)
    for data in items[Look][:300]:
        _same(data, Look)


@pytest.mark.parametrize("kind", [Sense, Look])
def test_every_mutation_decodes_the_same_as_the_general_path(payloads, kind) -> None:
    items = payloads[kind]
    picked = items[:: max(1, len(items) // 12)]
    picked += [d for d in items if (b"\xa4hear\x90" not in d if kind is Sense else not d.endswith(b"\x90"))][:4]
    for data in picked:
        for i in range(len(data)):
            for b in {0x00, 0x7F, 0x80, 0x90, 0xA0, 0xC0, 0xC2, 0xC3, 0xCB, 0xCC, 0xD0, 0xFF, data[i] ^ 1}:
                _same(data[:i] + bytes([b]) + data[i + 1:], kind)
            _same(data[:i], kind)
        _same(data + b"\x00", kind)
        _same(bytearray(data), kind)
        _same(memoryview(data), kind)


@pytest.mark.parametrize("kind", [Sense, Look])
def test_a_float_that_is_not_finite_is_refused_as_the_general_path_refuses_it(payloads, kind) -> None:
    for data in payloads[kind][::25]:
        at = [i for i in range(len(data) - 8) if data[i] == 0xCB]
        assert at
        for i in at:
            for bad in (math.nan, math.inf, -math.inf, 1e308):
                mutated = data[:i + 1] + struct.pack(">d", bad) + data[i + 9:]
                _same(mutated, kind)
        first = at[0]   # self.x in a sense, ball.x in a look: the first float64 of the payload
        for bad in (math.nan, math.inf, -math.inf):
            msg = decode(data[:first + 1] + struct.pack(">d", bad) + data[first + 9:], kind)
            assert not msg and "must be finite" in msg.reason
