"""The viewer's live source on a real router: a source that answers no recent-records query (a game
log played back on the bus) is watched through the monitor stream instead."""

from __future__ import annotations

import time

from common.bus import BusConfig, close_quietly, open_session
from services.viewer.live import ASK_MISSES, LiveSource
from tests.sim.small_game import write_game_log


def test_a_log_played_back_on_the_bus_is_watched_through_the_monitor_stream(spawn, router, tmp_path):
    log = write_game_log(tmp_path / "game.fkl", cycles=600, run="played")
    session = open_session(BusConfig(connect=[router]))
    try:
        source = LiveSource(session, router, run="played", wait_s=5)
        source.watch(True)
        for _ in range(ASK_MISSES + 1):   # nobody answers the questions: the monitor stream is subscribed
            source.poll()
            time.sleep(0.05)
        spawn("-m", "sim_server.replay", str(log), "--connect", router, "--speed", "20")
        cycles: list[int] = []
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(cycles) < 4:
            got = source.poll()
            if got.frame is not None:
                cycles.append(got.frame["cycle"])
            time.sleep(0.2)
        assert len(cycles) >= 4 and cycles == sorted(cycles) and cycles[-1] > cycles[0], cycles
        assert got.status == ""
        source.close()
    finally:
        close_quietly(session)
