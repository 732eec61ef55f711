"""A batched player's learner reports on a real router: a cycle's reports of several games travel as one
message (``[k1, r1, k2, r2, ...]``, docs/protocol-extensions.md), a lone report in the one-game shape
``[k, r]``, and the viewer's live source takes game 0's out of a many-game message."""

from __future__ import annotations

import threading
import time

import msgpack

from common.batch import pack_batch, pack_one, unpack_many
from common.bus import BusConfig, close_quietly, open_session
from common.keys import Keys
from common.protocol import PlayerCmd, encode
from services.players.process import BatchPlayerLink
from services.viewer.live import LiveSource
from sim_server.batch import decode_batch
from sim_server.wire import decode_player_cmd

GAMES = 5
ME = {"x": 20.0, "y": 0.0, "body": 0.0, "neck": 0.0, "stamina": 8000.0, "effort": 1.0, "speed": 0.0,
      "speed_dir": 0.0, "view": "normal"}


class Reporter:
    """A stand-in agent (not a stand-in bus): the episode of every even game ends on each sense."""

    def __init__(self, game: int) -> None:
        self.game, self.report_fn = game, None

    def act(self, sense):
        if self.game % 2 == 0:
            self.report_fn({"ep": 7, "cell": 10 + self.game, "weights": [1.0] * 5})
        return PlayerCmd(sense.cycle)


def _wait(cond, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def test_a_cycles_reports_go_in_one_message_and_the_viewer_takes_game_0s(router) -> None:
    keys = Keys("reports")
    player = open_session(BusConfig(connect=[router]))
    tester = open_session(BusConfig(connect=[router]))
    got: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def record(sample) -> None:
        with lock:
            got.append((str(sample.key_expr), sample.payload.to_bytes()))

    def seen(key: str) -> list[bytes]:
        with lock:
            return [data for k, data in got if k == key]

    subs = [tester.declare_subscriber(keys.batch_report("l1"), record),
            tester.declare_subscriber(keys.batch_cmd("l1"), record)]
    source = LiveSource(tester, router, run="reports", wait_s=5)
    source.episodes.on_say({"ev": "setup", "ep": 7, "exp": 1, "trial": 0}, {})
    link = BatchPlayerLink(player, keys, "l1", [Reporter(k) for k in range(GAMES)], threading.Event())
    pub = tester.declare_publisher(keys.batch_sense("l1"))
    try:
        sense = msgpack.packb({"cycle": 7, "mode": "play_on", "self": ME, "players": [], "hear": []})
        # the subscribers may still be propagating through the router: put until the cmd comes back
        assert _wait(lambda: seen(keys.batch_cmd("l1")) or pub.put(pack_batch([sense] * GAMES)), 10), got
        time.sleep(0.3)   # a sense still in flight is answered too
        # each answered sense: one cmd and one report message (the cmds go at a higher priority, so a cmd
        # may arrive before the report put just before it)
        assert _wait(lambda: len(seen(keys.batch_report("l1"))) == len(seen(keys.batch_cmd("l1"))), 5), got
        cmds, reports = seen(keys.batch_cmd("l1")), seen(keys.batch_report("l1"))
        assert decode_batch(cmds[0], GAMES, decode_player_cmd).cycle == 7
        items = unpack_many(reports[0], GAMES)
        assert [(game, msgpack.unpackb(data)["cell"]) for game, data in items] == [(0, 10), (2, 12), (4, 14)]
        # the viewer shows game 0: its report out of the many-game message, not game 2's or 4's
        assert _wait(lambda: source.episodes.snapshot()["current"]["cells"].get("kicker") == 10, 5), \
            source.episodes.snapshot()
        # a report outside a sense's answer goes at once, in the one-game shape [k, r]
        link.report(3, {"ep": 1})
        assert _wait(lambda: pack_one(3, encode({"ep": 1})) in seen(keys.batch_report("l1")), 5), got
    finally:
        link.close()
        source.close()
        for sub in subs:
            sub.undeclare()
        pub.undeclare()
        close_quietly(player)
        close_quietly(tester)
