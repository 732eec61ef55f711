"""The bus layer over a real router with clients in separate OS processes."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from common.bus import (
    BusConfig,
    BusError,
    PresenceWatcher,
    close_quietly,
    free_tcp_port,
    open_session,
    parse_endpoint,
)
from tests.conftest import wait_ready

PROBE = str(Path(__file__).with_name("probe.py"))


def test_put_from_one_process_arrives_at_another(router, spawn):
    sub = spawn(PROBE, "sub", router, "fk/t1/hello")
    wait_ready(sub)
    pub = spawn(PROBE, "pub", router, "fk/t1/hello", "payload-42")
    wait_ready(pub)
    out, _ = sub.communicate(timeout=15)
    assert "RECEIVED payload-42" in out


def test_liveliness_token_vanishes_when_its_process_is_sigkilled(router, spawn):
    session = open_session(BusConfig(connect=[router]), wait_s=5)
    try:
        watcher = PresenceWatcher(session, "fk/t2/alive/*")
        tok = spawn(PROBE, "token", router, "fk/t2/alive/l1")
        wait_ready(tok)
        assert watcher.wait_for("fk/t2/alive/l1", timeout=5.0), "token never appeared"
        t0 = time.monotonic()
        tok.kill()  # SIGKILL: no goodbye, the socket just closes
        assert watcher.wait_for("fk/t2/alive/l1", timeout=3.0, present=False), "token still alive after 3 s"
        gone_after = time.monotonic() - t0
        assert gone_after < 3.0
        watcher.close()
    finally:
        close_quietly(session)


@pytest.mark.parametrize("bad", ["foo", "tcp/127.0.0.1", "tcp/127.0.0.1:99999", "tcp/:7447", "http/x:1"])
def test_malformed_endpoints_are_refused(bad):
    with pytest.raises(BusError):
        parse_endpoint(bad)


def test_client_without_router_gives_a_bus_error_quickly():
    port = free_tcp_port()
    t0 = time.monotonic()
    with pytest.raises(BusError, match="no zenoh router"):
        open_session(BusConfig(connect=[f"tcp/127.0.0.1:{port}"]), wait_s=0.5)
    assert time.monotonic() - t0 < 5


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "common.router", *args], capture_output=True, text=True, timeout=30)


def test_router_command_malformed_endpoint_is_one_line_and_exit_2():
    r = _run("--listen", "tcp/127.0.0.1:notaport")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "malformed endpoint" in r.stderr
    assert "Traceback" not in r.stderr


def test_router_command_port_in_use_is_one_line_and_exit_2(router):
    r = _run("--listen", router)
    assert r.returncode == 2
    assert "address already in use" in r.stderr and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0


def test_client_reaches_router_started_later(spawn):
    """A service started before its router (docker compose) connects once the router is up."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    sub = spawn(PROBE, "sub", endpoint, "fk/t3/x")
    time.sleep(1.0)
    assert sub.poll() is None, "client gave up although its router may still come"
    router = spawn("-m", "common.router", "--listen", endpoint)
    wait_ready(router)
    wait_ready(sub, timeout=15)
    pub = spawn(PROBE, "pub", endpoint, "fk/t3/x", "late")
    wait_ready(pub)
    out, _ = sub.communicate(timeout=15)
    assert "RECEIVED late" in out


def test_shared_memory_is_off_unless_asked_for():
    """zenoh's default is on: every sender's 16 MB segment stayed mapped in the server and router."""
    import json

    from common.bus import BusConfig, zenoh_config

    ep = ["tcp/127.0.0.1:7447"]
    assert json.loads(zenoh_config(BusConfig(connect=ep)).get_json("transport/shared_memory/enabled")) is False
    assert json.loads(zenoh_config(BusConfig(connect=ep, shared_memory=True)).get_json("transport/shared_memory/enabled")) is True
