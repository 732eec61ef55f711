"""``--wait-for``: the server holds at cycle 0, drawing nothing, until every named participant has
joined; then it starts with the roster in a canonical order, whatever order they joined in."""

from __future__ import annotations

import time

from tests.sim.conftest import start_server
from tests.sim.lockclient import Client


def test_server_holds_until_the_roster_is_complete(spawn, router):
    start_server(spawn, router, "hold1", "--seed", "3", "--wait-for", "trainer,l1,r1")
    client = Client(router, "hold1")
    try:
        assert client.join_player("r", 1, "goalie", True).ok   # joins first, but r1 sorts after l1
        assert client.join_trainer().ok
        time.sleep(0.5)   # five simulator_step idle ticks would have passed without the hold
        st = client.status()
        assert st.cycle == 0
        assert client.looks.empty() and client.senses["r1"].empty()   # nothing published while holding
        assert client.join_player("l", 1, "kicker").ok
        look = client.looks.get(timeout=10)
        assert look.cycle == 0
        assert [p.id for p in look.players] == ["l1", "r1"]
        assert client.senses["l1"].get(timeout=10).cycle == 0
    finally:
        client.close()


def test_without_wait_for_the_server_idles_on(spawn, router):
    start_server(spawn, router, "hold2", "--seed", "3")
    client = Client(router, "hold2")
    try:
        deadline = time.monotonic() + 10
        while client.status().cycle < 3 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert client.status().cycle >= 3
    finally:
        client.close()
