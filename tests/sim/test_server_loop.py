"""SimServer's loop without the bus (a stand-in session): the callback that stores the last cmd of a
cycle steps it and publishes the next, a timeout is stepped by the loop, a failing step stops run()."""

from __future__ import annotations

import threading
import time

import msgpack
import pytest

from common.protocol import InitRequest
from sim_server.params import ServerParams
from sim_server.server import SimServer


class _Pub:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def put(self, data: bytes) -> None:
        self.sent.append(data)

    def undeclare(self) -> None:
        pass

    def declare_matching_listener(self, callback):
        return _Pub()


class _Session:
    def declare_publisher(self, *args, **kwargs):
        return _Pub()

    def declare_subscriber(self, *args, **kwargs):
        return _Pub()

    def declare_queryable(self, *args, **kwargs):
        return _Pub()

    def liveliness(self):
        return self


class _Sample:
    def __init__(self, key: str, data: bytes) -> None:
        self.key_expr, self._data = key, data
        self.payload = self

    def to_bytes(self) -> bytes:
        return self._data


def _server(**params) -> SimServer:
    s = SimServer(_Session(), "loop", ServerParams({"half_time": -1, **params}), seed=1)
    with s.sim_lock, s.lock:
        assert s._join(InitRequest(protocol=1, client="trainer")).ok
        assert s._join(InitRequest(protocol=1, client="player", side="l", unum=1)).ok
        s.alive = {"trainer", "l1"}
    return s


def _answer(s: SimServer, cycle: int) -> None:
    # through the server's one cmd subscriber, as the bus delivers them
    s._on_cmd(_Sample("fk/loop/player/l1/cmd", msgpack.packb({"cycle": cycle, "body": ["dash", 50.0]})))
    s._on_cmd(_Sample("fk/loop/trainer/cmd", msgpack.packb({"cycle": cycle, "cmds": []})))


def _start(s: SimServer, **kwargs) -> tuple[threading.Event, threading.Thread, list]:
    stop, raised = threading.Event(), []

    def target() -> None:
        try:
            s.run(stop, **kwargs)
        except BaseException as exc:
            raised.append(exc)

    t = threading.Thread(target=target, daemon=True)
    t.start()
    deadline = time.monotonic() + 5
    while s._seq == 0 and time.monotonic() < deadline:
        time.sleep(0.001)
    return stop, t, raised


def test_the_last_cmd_steps_the_cycle_in_its_callback_and_timeouts_are_the_loops() -> None:
    s = _server(synch_timeout_ms=200)
    stop, t, raised = _start(s)
    try:
        for cycle in range(5):
            assert s.cycle == cycle
            _answer(s, cycle)
            assert s.cycle == cycle + 1  # stepped and published by the callback, at once
        assert s._sense_pubs["l1"].sent and s.counters["timeouts"] == 0
        t0 = time.monotonic()
        while s.cycle == 5 and time.monotonic() - t0 < 3:  # nobody answers: the loop steps at the deadline
            time.sleep(0.01)
        assert s.cycle == 6 and s.counters["timeouts"] == 1 and 0.15 < time.monotonic() - t0 < 2.0
    finally:
        stop.set()
        t.join(5)
    assert not t.is_alive() and not raised


def test_max_cycles_and_a_failing_step() -> None:
    s = _server()
    stop, t, raised = _start(s, max_cycles=3)
    for cycle in range(3):
        _answer(s, cycle)
    t.join(5)
    assert not t.is_alive() and not raised and s.cycle == 3 and s._seq == 3
    _answer(s, 3)  # after the end nothing steps
    assert s.cycle == 3

    s = _server()
    stop, t, raised = _start(s)

    def broken() -> None:
        raise RuntimeError("bug in a step")

    s.sim.end_step = broken
    with pytest.raises(RuntimeError):
        _answer(s, 0)
    t.join(5)
    assert not t.is_alive() and isinstance(raised[0], RuntimeError)
