"""Join tokens and liveliness at the door (issue 14, deliverable 4), on a real server process and a
real router: a cmd on a joined participant's key is decoded only when its attachment is the token of
that participant's join (the rest is counted ``forged``, before decoding), and a join whose liveliness
token the server has not seen is refused (no phantom player on the field)."""

from __future__ import annotations

import time

from tests.sim.conftest import start_server
from tests.sim.lockclient import Client


def _counters_when(client: Client, name: str, at_least: int, wait: float = 10.0) -> dict:
    deadline = time.monotonic() + wait
    while True:
        counters = client.status().counters
        if counters[name] >= at_least or time.monotonic() >= deadline:
            return counters
        time.sleep(0.05)


def test_only_cmds_with_the_join_token_are_decoded(spawn, router):
    start_server(spawn, router, "tok1", "--seed", "3", "--param", "synch_timeout_ms=5000",
                 "--wait-for", "trainer,l1", "--require-token")
    client = Client(router, "tok1")
    try:
        assert client.join_trainer(token=True).ok
        reply = client.join_player("l", 1, "kicker", token=True)
        assert reply.ok and isinstance(reply.token, bytes) and len(reply.token) == 16
        look = client.looks.get(timeout=10)
        assert look.cycle == 0
        cycle = look.cycle
        key = client.keys.cmd("l1")
        valid = client.keys.cmd("l1"), b"\x81\xa5cycle\x00"   # a well-formed cmd of cycle 0 ({"cycle": 0})
        # a valid cmd of the current cycle without the token, with another's token, with a wrong one:
        # none is decoded (not late, not duplicate, not stored: the cycle still waits for l1)
        client.send_raw(*valid)
        client.send_raw(*valid, attachment=client.join_tokens["trainer"])
        client.send_raw(*valid, attachment=b"x" * 16)
        for _ in range(100):   # and a malformed flood
            client.send_raw(key, b"\xc1")
        counters = _counters_when(client, "forged", 103)
        assert counters["forged"] == 103 and counters["malformed"] == 0 and counters["late"] == 0
        client.send("trainer", {"cycle": cycle, "cmds": []})
        time.sleep(0.3)
        assert client.status().cycle == cycle   # l1 has not answered: nothing forged counted as its cmd
        client.send("l1", {"cycle": cycle})      # its own, with its token
        assert client.looks.get(timeout=10).cycle == cycle + 1
    finally:
        client.close()


def test_a_client_that_asks_for_no_token_is_refused_by_a_strict_server_and_admitted_by_default(spawn, router):
    start_server(spawn, router, "tok2", "--seed", "3", "--require-token")
    start_server(spawn, router, "tok3", "--seed", "3")
    strict, lenient = Client(router, "tok2"), Client(router, "tok3")
    try:
        refused = strict.join_player("l", 1, "kicker")
        assert not refused.ok and "--require-token" in refused.error
        admitted = lenient.join_player("l", 1, "kicker")   # a PROTOCOL.md-only client: no token, cmds decoded
        assert admitted.ok and admitted.token is None
        sense = lenient.senses["l1"].get(timeout=10)
        lenient.send("l1", {"cycle": sense.cycle, "body": ["turn", 40.0]})
        deadline = time.monotonic() + 10
        while lenient.status().counters["joins"] < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert lenient.status().counters["forged"] == 0
    finally:
        strict.close()
        lenient.close()


def test_a_join_without_a_liveliness_token_is_refused_and_no_phantom_takes_the_field(spawn, router):
    start_server(spawn, router, "tok4", "--seed", "3")
    client = Client(router, "tok4")
    try:
        assert client.join_trainer(token=True).ok
        phantom = client.join_player("l", 3, "kicker", token=True, alive=False)
        assert not phantom.ok and phantom.retry and "liveliness" in phantom.error
        st = client.status()
        assert "l3" not in st.participants and st.counters["init_refused"] >= 1
        deadline = time.monotonic() + 10
        look = client.looks.get(timeout=10)
        while look.cycle < 3 and time.monotonic() < deadline:   # the field, a few cycles on
            client.send("trainer", {"cycle": look.cycle, "cmds": []})
            look = client.looks.get(timeout=10)
        assert [p.id for p in look.players] == []
        assert client.join_player("l", 4, "kicker", token=True).ok   # with its token, the same client is let in
    finally:
        client.close()
