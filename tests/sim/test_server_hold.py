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


def _answer_as_trainer(client: Client, seconds: float) -> list:
    """Answer every look as the trainer for ``seconds``; returns the looks seen."""
    looks = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            look = client.looks.get(timeout=0.5)
        except Exception:
            continue
        looks.append(look)
        client.send("trainer", {"cycle": look.cycle, "cmds": []})
    return looks


def test_a_silent_participant_is_dropped_after_three_cycles_and_back_when_it_answers(spawn, router):
    start_server(spawn, router, "silent1", "--seed", "3", "--param", "synch_timeout_ms=200",
                 "--wait-for", "trainer,l1")
    client = Client(router, "silent1")
    try:
        assert client.join_trainer().ok and client.join_player("l", 1, "kicker").ok
        looks = _answer_as_trainer(client, 3.0)   # l1's token lives, but it never answers
        cycles = [lk.cycle for lk in looks]
        assert cycles and cycles[-1] > 20   # three timeouts (0.6 s), then the trainer alone sets the pace
        left = [e for lk in looks for e in lk.events if e.type == "left"]
        assert [(e.by) for e in left] == ["l1"]
        # l1, and also this test's trainer if a loaded machine stalled its answer past the 200 ms deadline three
        # times (a parallel test run can): the server does not tell them apart in this counter
        assert client.status().counters["silenced"] >= 1
        client.send("l1", {"cycle": looks[-1].cycle})   # l1 answers again (late: it is counted, and heard)
        more = _answer_as_trainer(client, 1.0)
        assert [e.by for lk in more for e in lk.events if e.type == "joined"] == ["l1"]
    finally:
        client.close()
