"""Bus benchmark: round-trip time of a 200-byte message between two OS processes, and messages/s.

Two topologies: through the Python-hosted router (``python -m common.router``, a third process)
and peer to peer (the echo process listens, the pinger connects).  Usage::

    python benchmarks/bus.py [--rtts 3000] [--seconds 2]

Prints median and p99 round-trip times (µs) and one-way messages per second for each topology.
Loopback only; every wait is bounded.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from common.bus import BusConfig, close_quietly, free_tcp_port, open_session  # noqa: E402
from common.runtime import stop_processes  # noqa: E402

PAYLOAD = b"x" * 200
PING, PONG, FLOOD, COUNT = "bench/bus/ping", "bench/bus/pong", "bench/bus/flood", "bench/bus/count"


def _config(role: str, topology: str, endpoint: str) -> BusConfig:
    if topology == "router":
        return BusConfig(mode="client", connect=[endpoint])
    if role == "echo":  # the peer that listens
        return BusConfig(mode="peer", listen=[endpoint])
    return BusConfig(mode="peer", connect=[endpoint])


def echo_main(topology: str, endpoint: str) -> int:
    """Child process: echo every ping as a pong; count flood messages and report the count on request."""
    session = open_session(_config("echo", topology, endpoint), wait_s=10)
    pong = session.declare_publisher(PONG, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    counter = [0]
    count_pub = session.declare_publisher(COUNT, congestion_control=zenoh.CongestionControl.BLOCK)

    def on_flood(sample: zenoh.Sample) -> None:
        counter[0] += 1

    def on_ping(sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        if data == b"count?":
            count_pub.put(str(counter[0]).encode())
        else:
            pong.put(data)

    subs = [session.declare_subscriber(PING, on_ping), session.declare_subscriber(FLOOD, on_flood)]
    print("READY", flush=True)
    try:
        sys.stdin.read()  # until the parent closes our stdin (bounded by the parent's timeout)
    finally:
        for s in subs:
            s.undeclare()
        close_quietly(session)
    return 0


def _wait_line(proc: subprocess.Popen, token: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith(token):
            return
        if not line and proc.poll() is not None:
            raise RuntimeError(f"child exited: {proc.stderr.read()}")
    raise RuntimeError(f"child not {token} within {timeout} s")


def measure(topology: str, rtts: int, seconds: float) -> dict[str, float]:
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    try:
        if topology == "router":
            router = subprocess.Popen([sys.executable, "-m", "common.router", "--listen", endpoint],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
            procs.append(router)
            _wait_line(router, "READY", 15)
        echo = subprocess.Popen([sys.executable, __file__, "--echo", topology, endpoint], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
        procs.append(echo)
        _wait_line(echo, "READY", 15)
        session = open_session(_config("ping", topology, endpoint), wait_s=10)
        try:
            return _measure_session(session, rtts, seconds)
        finally:
            close_quietly(session)
    finally:
        stop_processes(procs)


def _measure_session(session: zenoh.Session, rtts: int, seconds: float) -> dict[str, float]:
    got = threading.Event()
    count_box: list[int] = []
    sub = session.declare_subscriber(PONG, lambda s: got.set())
    csub = session.declare_subscriber(COUNT, lambda s: (count_box.append(int(s.payload.to_bytes())), got.set()))
    ping = session.declare_publisher(PING, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    flood = session.declare_publisher(FLOOD, congestion_control=zenoh.CongestionControl.BLOCK)
    # warm up until the echo answers (routes are established)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        got.clear()
        ping.put(PAYLOAD)
        if got.wait(0.2):
            break
    else:
        raise RuntimeError("echo never answered")
    samples: list[float] = []
    lost = 0
    for _ in range(rtts):
        got.clear()
        t0 = time.perf_counter()
        ping.put(PAYLOAD)
        if got.wait(1.0):
            samples.append(time.perf_counter() - t0)
        else:
            lost += 1
    # one-way flood: as many 200-byte puts as we can in `seconds`, then ask the echo how many arrived
    sent = 0
    t_end = time.perf_counter() + seconds
    t0 = time.perf_counter()
    while time.perf_counter() < t_end:
        for _ in range(100):
            flood.put(PAYLOAD)
        sent += 100
    elapsed = time.perf_counter() - t0
    time.sleep(0.3)
    got.clear()
    ping.put(b"count?")
    got.wait(2.0)
    received = count_box[-1] if count_box else 0
    sub.undeclare()
    csub.undeclare()
    samples.sort()
    return {
        "rtt_median_us": statistics.median(samples) * 1e6,
        "rtt_p99_us": samples[min(len(samples) - 1, int(0.99 * len(samples)))] * 1e6,
        "rtt_lost": lost,
        "sent_per_s": sent / elapsed,
        "received_per_s": received / elapsed,
        "received_fraction": received / sent if sent else 0.0,
    }


def main() -> int:
    if len(sys.argv) >= 2 and sys.argv[1] == "--echo":
        return echo_main(sys.argv[2], sys.argv[3])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtts", type=int, default=3000)
    ap.add_argument("--seconds", type=float, default=2.0)
    ns = ap.parse_args()
    print(f"200-byte messages, {ns.rtts} round trips and a {ns.seconds:.0f} s one-way flood per topology")
    print(f"{'topology':<22}{'RTT median µs':>15}{'RTT p99 µs':>12}{'lost':>6}{'sent msg/s':>12}{'recv msg/s':>12}")
    results = {}
    for topology, label in (("router", "via Python router"), ("peer", "peer to peer")):
        r = measure(topology, ns.rtts, ns.seconds)
        results[topology] = r
        print(f"{label:<22}{r['rtt_median_us']:>15.0f}{r['rtt_p99_us']:>12.0f}{r['rtt_lost']:>6}"
              f"{r['sent_per_s']:>12.0f}{r['received_per_s']:>12.0f}")
    ratio = results["router"]["rtt_median_us"] / results["peer"]["rtt_median_us"]
    print(f"router/peer median RTT ratio (same run): {ratio:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
