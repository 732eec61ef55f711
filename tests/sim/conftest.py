"""Fixtures of the sim tests: a real router and a real sim_server process, plus a lockstep client."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import pytest

from common.bus import free_tcp_port
from tests.conftest import Spawner, wait_ready
from tests.sim.lockclient import Client, Driver

_runs = itertools.count()


def start_server(spawn: Spawner, endpoint: str, run: str, *args: str):
    proc = spawn.module("sim_server", "--run", run, "--connect", endpoint, *args)
    wait_ready(proc, "READY", timeout=20)
    return proc


@pytest.fixture(scope="module")
def module_spawn() -> Iterator[Spawner]:
    s = Spawner()
    try:
        yield s
    finally:
        s.close()


@pytest.fixture(scope="module")
def module_router(module_spawn: Spawner) -> str:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    wait_ready(module_spawn.module("common.router", "--listen", endpoint))
    return endpoint


@pytest.fixture(scope="module")
def game(module_spawn: Spawner, module_router: str) -> Iterator[Driver]:
    """One noisy server (seeded) with the trainer and players l1, l2 (kicker, receiver), r1 (goalie)
    and r2 (defender) joined from the test's own session; tests place everything they need."""
    run = f"simgame{next(_runs)}"
    start_server(module_spawn, module_router, run, "--seed", "7", "--param", "synch_timeout_ms=3000")
    client = Client(module_router, run)
    assert client.join_trainer().ok
    for side, unum, role, goalie in (("l", 1, "kicker", False), ("l", 2, "receiver", False),
                                     ("r", 1, "goalie", True), ("r", 2, "defender", False)):
        reply = client.join_player(side, unum, role, goalie)
        assert reply.ok, reply
    driver = Driver(client, ["l1", "l2", "r1", "r2"])
    driver.sync()
    try:
        yield driver
    finally:
        client.close()
