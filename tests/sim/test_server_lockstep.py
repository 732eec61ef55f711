"""The lockstep's liveness over a real router and real processes: slow and vanished clients, rejoin,
idle pace, real-time mode, other topologies, separate player processes, game log and replay."""

from __future__ import annotations

import queue
import subprocess
import sys
import time

import msgpack
import pytest

from common.bus import free_tcp_port
from common.protocol import Look, decode
from tests.conftest import REPO, child_env, wait_ready
from tests.sim.conftest import start_server
from tests.sim.lockclient import Client, Driver


def test_missed_deadline_idles_the_player_and_a_vanished_one_is_not_waited_for(spawn, router) -> None:
    start_server(spawn, router, "slow", "--param", "synch_timeout_ms=300")
    c = Client(router, "slow")
    try:
        assert c.join_trainer().ok and c.join_player("l", 1).ok
        d = Driver(c, ["l1"])
        d.sync()
        d.step(trainer=[["move", "l1", 5.0, 5.0, 0.0], ["change_mode", "play_on"]])
        d.players = []  # l1 stops answering: the server waits synch_timeout_ms, then goes on without it
        t0 = time.monotonic()
        d.step(cmds={})
        d.step(cmds={})
        waited = time.monotonic() - t0
        assert 0.5 < waited < 3.0, waited   # two 300 ms deadlines (a loaded machine adds its stalls)
        status = c.status()
        assert status.counters["timeouts"] >= 2 and "l1" in status.participants
        c.leave("l1")  # its token vanishes: no more waiting
        time.sleep(0.2)
        t0 = time.monotonic()
        for _ in range(20):
            d.step()
        assert time.monotonic() - t0 < 3.0   # waiting for l1 would take 20 x 300 ms = 6 s
        assert c.status().participants == ["trainer"]
        # it rejoins under the same id and continues where it stood
        c2 = Client(router, "slow")
        try:
            reply = c2.join_player("l", 1)
            assert reply.ok and reply.id == "l1"
            d.step()
            l1 = next(p for p in d.look.players if p.id == "l1")
            assert (l1.x, l1.y) == (5.0, 5.0)
        finally:
            c2.close()
    finally:
        c.close()


def test_no_participant_idles_at_simulator_step_pace_and_init_returns_the_whole_table(spawn, router,
                                                                                       tmp_path) -> None:
    config = tmp_path / "server.toml"
    config.write_text("[server]\nball_decay = 0.9\nuse_offside = false\n")
    start_server(spawn, router, "idle", "--config", str(config), "--param", "ball_decay=0.91", "--fullstate")
    c = Client(router, "idle")
    try:
        first = c.status()
        time.sleep(1.0)
        second = c.status()
        assert 5 <= second.cycle - first.cycle <= 14  # 10 cycles a second
        assert second.participants == []
        reply = c.join_player("l", 1)
        params = reply.server_params
        assert reply.ok and len(params) == 237
        assert (params["ball_decay"], params["use_offside"], params["fullstate"]) == (0.91, False, True)
        assert params["kickable_margin"] == 0.7 and params["synch_mode"] is True
        sense = c.senses["l1"].get(timeout=5)
        assert sense.full is not None and [p.id for p in sense.full.players] == ["l1"]
    finally:
        c.close()


def test_realtime_mode_steps_every_simulator_step(spawn, router) -> None:
    start_server(spawn, router, "rt", "--realtime", "--param", "simulator_step=20")
    c = Client(router, "rt")
    try:
        assert c.join_player("l", 1).ok
        q = c.senses["l1"]
        first = q.get(timeout=5)
        time.sleep(1.0)
        last = first
        while True:
            try:
                last = q.get_nowait()
            except queue.Empty:
                break
        assert 35 <= last.cycle - first.cycle <= 60  # 50 cycles a second, nobody answering
        assert c.status().synch is False
    finally:
        c.close()


@pytest.mark.parametrize("mode", ["router", "peer"])
def test_server_hosting_the_router_or_a_peer_star(spawn, mode) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc = spawn.module("sim_server", "--run", f"topo{mode}", "--mode", mode, "--listen", endpoint)
    wait_ready(proc, "READY", timeout=20)
    c = Client(endpoint, f"topo{mode}", mode="peer" if mode == "peer" else "client")
    try:
        assert c.join_trainer().ok and c.join_player("l", 1).ok
        d = Driver(c, ["l1"])
        d.sync()
        t = d.look.cycle
        for _ in range(50):
            d.step(cmds={"l1": {"body": ["dash", 50]}})
        assert d.look.cycle == t + 50 and c.status().counters["timeouts"] == 0
    finally:
        c.close()


def test_player_processes_in_the_lockstep(spawn, router) -> None:
    start_server(spawn, router, "procs")
    players = [spawn("tests/sim/lockclient.py", router, "procs", side, str(unum), "20")
               for side, unum in (("l", 1), ("l", 2), ("r", 1))]
    for p in players:
        wait_ready(p, "JOINED", timeout=20)
    c = Client(router, "procs")
    try:
        assert c.join_trainer().ok
        d = Driver(c, [])
        d.sync()
        t0, c0 = time.monotonic(), d.look.cycle
        for _ in range(200):
            d.step()
        rate = 200 / (time.monotonic() - t0)
        status = c.status()
        assert set(status.participants) == {"trainer", "l1", "l2", "r1"}
        assert status.counters["timeouts"] == 0 and status.counters["malformed"] == 0
        assert d.look.cycle == c0 + 200
        moved = [p for p in d.look.players if abs(p.vx) + abs(p.vy) > 0]
        assert len(moved) == 3  # every process's dashes arrived
        assert rate > 50  # a loose floor: the benchmark measures the real figure
    finally:
        c.close()


def test_monitor_stream_record_and_replay(spawn, router, tmp_path) -> None:
    log = tmp_path / "game.fkl"
    server = start_server(spawn, router, "rec", "--record", str(log))
    c = Client(router, "rec")
    time.sleep(0.5)
    assert c.status().counters["monitor_sent"] == 0  # nobody listens: nothing is sent
    mon: queue.Queue = queue.Queue()
    sub = c.session.declare_subscriber(c.keys.monitor, lambda s: mon.put(decode(s.payload.to_bytes(), Look)))
    try:
        assert c.join_trainer().ok
        d = Driver(c, [])
        d.sync()
        for _ in range(30):
            d.step(trainer=[["move", "ball", 1.0, 2.0]])
        looks = [mon.get(timeout=5)]
        while looks[-1].cycle < d.look.cycle:
            looks.append(mon.get(timeout=5))
        assert looks[-1].ball.x == 1.0 and looks[-1] == d.look  # the monitor carries the look
        assert c.status().counters["monitor_sent"] >= 30
    finally:
        sub.undeclare()
        c.close()
    server.terminate()
    assert server.wait(10) == 0
    with open(log, "rb") as f:
        items = list(msgpack.Unpacker(f, raw=False))
    assert items[0]["format"] == "freekick-gamelog" and items[0]["server_params"]["ball_decay"] == 0.94
    cycles = [r["cycle"] for r in items[1:]]
    assert len(cycles) >= 30 and cycles == list(range(cycles[0], cycles[0] + len(cycles)))
    res = subprocess.run([sys.executable, "-m", "sim_server.replay", str(log), "--summary"], capture_output=True,
                         text=True, timeout=30, env=child_env(), cwd=REPO)
    assert res.returncode == 0 and f"{len(cycles)} records" in res.stdout, res.stdout + res.stderr
    # played back on the monitor key of another run
    c = Client(router, "replayed")
    mon = queue.Queue()
    sub = c.session.declare_subscriber(c.keys.monitor, lambda s: mon.put(decode(s.payload.to_bytes(), Look)))
    try:
        rp = spawn.module("sim_server.replay", str(log), "--run", "replayed", "--connect", router, "--speed", "0")
        wait_ready(rp, "READY")
        assert rp.wait(20) == 0
        seen = []
        while True:
            try:
                seen.append(mon.get(timeout=1.0).cycle)
            except queue.Empty:
                break
        assert len(seen) >= len(cycles) - 5 and seen == sorted(seen)
    finally:
        sub.undeclare()
        c.close()
