"""The server's recent-records store (server/recent) and its reply, checked as the viewer reads it."""

from __future__ import annotations

import time

import msgpack

from sim_server.params import ServerParams
from sim_server.recent import REPLY_MAX, RecentRecords, decode_reply, episode_says, parse_since
from sim_server.simulation import Simulation
from sim_server.wire import LookEncoder, look_ball_xy, look_cycle, packer
from tests.sim.small_game import ROSTER


def _looks(n: int) -> list[bytes]:
    """The look bytes of the first ``n`` cycles of a small game, as the server builds them."""
    sim = Simulation(ServerParams({"half_time": -1}), seed=3)
    for side, unum, role, goalie in ROSTER:
        sim.join(side, unum, role, goalie)
    encode = LookEncoder(packer()).encode
    out = []
    for _ in range(n):
        out.append(encode(sim))
        sim.begin_step()
        sim.end_step()
    return out


def test_the_look_readers_agree_with_the_decoded_look():
    for data in _looks(300)[::37]:
        look = msgpack.unpackb(data)
        assert look_cycle(data) == look["cycle"]
        assert look_ball_xy(data) == (look["ball"]["x"], look["ball"]["y"])
    assert look_ball_xy(b"\xa4ball\x84\xa1x\xcb" + bytes(8) + b"\xa1y\xcb") is None   # cut short
    assert look_cycle(b"\x86\xa5cycle\xcd\x01") is None
    assert look_cycle(msgpack.packb({"mode": 1})) is None


def test_a_reply_has_what_came_since_the_asked_cycle():
    store = RecentRecords()
    assert not store.watched
    first = decode_reply(store.reply(None))   # the first question: nothing kept yet, watched from now on
    assert first is not None and first.records == [] and first.balls == [] and first.cycle is None
    assert store.watched
    looks = _looks(40)
    for data in looks:
        store.add(look_cycle(data), data)
    store.add_says(12, [{"ev": "go", "ep": 1}])
    got = decode_reply(store.reply(None))
    assert got.cycle == 39 and len(got.balls) == 40
    assert got.records == [looks[12], looks[39]]      # the say's cycle's record and the newest
    assert got.says == [(12, {"ev": "go", "ep": 1})]
    later = decode_reply(store.reply(20))
    assert later.cycle == 39 and len(later.balls) == 19 and later.says == [] and later.records == [looks[39]]
    assert later.balls[0] == look_ball_xy(looks[21])
    nothing = decode_reply(store.reply(39))
    assert nothing.cycle == 39 and nothing.records == [] and nothing.balls == []


def test_the_store_forgets_once_nobody_asks():
    store = RecentRecords(watch_s=0.05)
    store.reply(None)
    data = _looks(1)[0]
    store.add(0, data)
    assert store.watched
    time.sleep(0.08)
    assert not store.watched
    store.reply(None)
    assert decode_reply(store.reply(None)).records == []


def test_a_reply_stays_under_the_size_a_lowlatency_link_carries():
    store = RecentRecords()
    store.reply(None)
    big = bytes(6000)   # records far larger than a look (a crowded field), says on many cycles
    for c in range(256):
        store.add(c, b"\x86\xa5cycle" + msgpack.packb(c) + big)
    for c in range(0, 64, 2):
        store.add_says(c, [{"ev": "setup", "ep": c}])
    data = store.reply(None)
    assert len(data) <= REPLY_MAX
    got = decode_reply(data)
    assert 1 < len(got.records) < 24 and look_cycle(got.records[-1]) == 255   # the oldest went, the newest is there
    assert len(got.says) == 32


def test_malformed_replies_and_parameters_are_refused():
    for bad in (None, b"", b"\xc1", msgpack.packb([1, 2]), msgpack.packb({"cycle": -1, "balls": [], "records": [],
                                                                          "says": []}),
                msgpack.packb({"cycle": 1, "balls": {}, "records": [], "says": []}),
                msgpack.packb({"cycle": "1", "balls": [], "records": [], "says": []})):
        assert decode_reply(bad) is None
    mixed = decode_reply(msgpack.packb({"cycle": 5, "balls": [[1, 2.0, 3.0], [1, float("nan"), 0.0], [1, 1e300, 0],
                                                              "x", [True, 1.0, 1.0]],
                                        "records": [b"junk", "text", _looks(1)[0]],
                                        "says": [[3, {"ev": "go"}], [3, "go"], ["3", {}]]}, use_bin_type=True))
    assert mixed.balls == [(2.0, 3.0)] and len(mixed.records) == 1 and mixed.says == [(3, {"ev": "go"})]

    class Params(dict):
        pass

    assert parse_since(Params(since="17")) == 17
    for bad in ("", "-1", "1e3", "9" * 13, None, "\u00b2", "\u0663", " 7", "7\n"):
        assert parse_since(Params(since=bad)) is None
    assert parse_since(object()) is None


def test_the_episode_says_of_a_trainer_cmd():
    cmds = [["move", "ball", 0, 0], ["say", {"ev": "end", "ep": 2}], ["say", {"text": "hi"}], ["say"], "say"]
    assert episode_says(cmds) == [{"ev": "end", "ep": 2}]
    assert episode_says(None) == []
