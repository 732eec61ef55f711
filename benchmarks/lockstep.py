"""Lockstep throughput: sim_server + a trainer + four trivial players, six OS processes, against the
floor of a bare zenoh lockstep of the same six processes with no simulation, in three topologies.

    python benchmarks/lockstep.py [--cycles N] [--topologies router,hosted,peer] [--lowlatency]
                                  [--profile FILE.prof]

Topologies: ``router`` (a separate router process, everybody a client), ``hosted`` (the server's own
session hosts the router: ``--mode router --listen``), ``peer`` (a peer star: the server listens, the
others connect as peers).  The trivial clients are identical in both runs: each player answers every
sense with a dash (a turn every 10th cycle), the trainer answers every look with an empty cmd and
times N cycles after a warm-up.  Only the server differs: ``python -m sim_server`` or the bare
server below (publish 4 senses + 1 look of similar size, wait for the 5 cmds, count).

``run_trivial_lockstep(topology, cycles, bare=False) -> float`` is the function other benchmarks call.
"""

from __future__ import annotations

import os
import select
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from common.runtime import ArgumentParser, UsageError, print_error, stop_processes  # noqa: E402

TOPOLOGIES = ("router", "hosted", "peer")
PLAYERS = (("l", 1), ("l", 2), ("r", 1), ("r", 2))
WARMUP = 100


# --------------------------------------------------------------------------------------------
# the processes (run as ``python benchmarks/lockstep.py _role ...``)
# --------------------------------------------------------------------------------------------
def _session(mode: str, endpoint: str, lowlatency: bool):
    from common.bus import BusConfig, open_session

    return open_session(BusConfig(mode=mode, connect=[endpoint], lowlatency=lowlatency), wait_s=20)


def _join(session, keys, req: dict) -> None:
    import msgpack

    for _ in range(100):
        for reply in session.get(keys.init, payload=msgpack.packb(req), timeout=2.0):
            if reply.ok is not None and msgpack.unpackb(reply.ok.payload.to_bytes()).get("ok"):
                return
        time.sleep(0.1)
    raise SystemExit("no init reply")


def role_player(mode: str, endpoint: str, run: str, side: str, unum: int, lowlatency: bool) -> int:
    import msgpack
    import zenoh

    from common.bus import close_quietly, declare_token
    from common.keys import Keys

    session = _session(mode, endpoint, lowlatency)
    keys = Keys(run)
    pid = f"{side}{unum}"
    pub = session.declare_publisher(keys.cmd(pid), congestion_control=zenoh.CongestionControl.BLOCK)
    packb, unpackb = msgpack.packb, msgpack.unpackb

    def on_sense(sample) -> None:
        cycle = unpackb(sample.payload.to_bytes())["cycle"]
        body = ["turn", 30.0] if cycle % 10 == 0 else ["dash", 100.0, 0.0]
        pub.put(packb({"cycle": cycle, "body": body}))

    sub = session.declare_subscriber(keys.sense(pid), on_sense)
    token = declare_token(session, keys.alive(pid))
    _join(session, keys, {"protocol": 1, "client": "player", "side": side, "unum": unum, "role": "", "goalie": False})
    print("JOINED", flush=True)
    try:
        sys.stdin.read()  # until the parent closes our stdin
    finally:
        token.undeclare()
        sub.undeclare()
        close_quietly(session)
    return 0


def role_trainer(mode: str, endpoint: str, run: str, cycles: int, lowlatency: bool) -> int:
    import msgpack
    import zenoh

    from common.bus import close_quietly, declare_token
    from common.keys import Keys

    session = _session(mode, endpoint, lowlatency)
    keys = Keys(run)
    pub = session.declare_publisher(keys.trainer_cmd, congestion_control=zenoh.CongestionControl.BLOCK)
    packb, unpackb = msgpack.packb, msgpack.unpackb
    marks: dict[str, float] = {}
    state = {"first": None}
    done = threading.Event()

    def on_look(sample) -> None:
        cycle = unpackb(sample.payload.to_bytes())["cycle"]
        first = state["first"]
        if first is None:
            first = state["first"] = cycle
        if cycle == first + WARMUP:
            marks["t0"] = time.perf_counter()
            print("MARK", flush=True)
        elif cycle == first + WARMUP + cycles:
            marks["t1"] = time.perf_counter()
            done.set()
        pub.put(packb({"cycle": cycle, "cmds": []}))

    sub = session.declare_subscriber(keys.look, on_look)
    token = declare_token(session, keys.alive_trainer)
    _join(session, keys, {"protocol": 1, "client": "trainer"})
    ok = done.wait(120)
    token.undeclare()
    sub.undeclare()
    status = ""
    if ok:
        try:
            for reply in session.get(keys.status, timeout=2.0):
                if reply.ok is not None:
                    st = msgpack.unpackb(reply.ok.payload.to_bytes())
                    counters, n = st.get("counters", {}), max(1, st.get("cycle", 1))
                    status = (f" timeouts={counters.get('timeouts')} late={counters.get('late')}"
                              f" monitor_sent={counters.get('monitor_sent')}")
                    status += "".join(f" {k[3:]}={counters[k] / n:.0f}us" for k in ("us_publish", "us_put",
                                                                                     "us_wait", "us_step")
                                      if k in counters)
        except Exception:
            pass
    close_quietly(session)
    if not ok:
        print("RESULT 0", flush=True)
        return 1
    print(f"RESULT {cycles / (marks['t1'] - marks['t0']):.1f}{status}", flush=True)
    return 0


def role_bare_server(mode: str, endpoint: str, run: str, lowlatency: bool) -> int:
    """The floor: the same keys and message sizes, no simulation, no validation."""
    import msgpack
    import zenoh

    from common.bus import BusConfig, close_quietly, open_session
    from common.keys import Keys
    from common.runtime import stop_event

    if mode == "client":
        cfg = BusConfig(mode="client", connect=[endpoint], lowlatency=lowlatency)
    else:
        cfg = BusConfig(mode=mode, listen=[endpoint], lowlatency=lowlatency)
    session = open_session(cfg, wait_s=20)
    keys = Keys(run)
    stop = stop_event()
    block = zenoh.CongestionControl.BLOCK
    ids = [f"{s}{u}" for s, u in PLAYERS]
    sense_pubs = [session.declare_publisher(keys.sense(pid), congestion_control=block) for pid in ids]
    look_pub = session.declare_publisher(keys.look, congestion_control=block)
    lock = threading.Lock()
    state = {"cycle": 0, "answered": set(), "joined": set()}
    ready = threading.Event()
    # message bodies of the sizes sim_server sends (a sense with 3 players seen; a look of 4 players)
    sense = {"cycle": 0, "mode": "play_on", "self": {"x": 1.0, "y": 2.0, "body": 3.0, "neck": 0.0, "stamina": 8000.0,
                                                      "effort": 1.0, "speed": 0.5, "speed_dir": 10.0, "view": "normal"},
             "players": [{"goalie": False, "dist": 10.1, "dir": 12, "side": "r", "unum": 2, "body": 3}] * 3,
             "ball": {"dist": 5.5, "dir": 3, "dist_chg": 0.1, "dir_chg": 0.2}, "hear": []}
    player = {"id": "l1", "side": "l", "unum": 1, "role": "", "goalie": False, "x": 1.0, "y": 2.0, "vx": 0.1,
              "vy": 0.2, "body": 10.0, "neck": 0.0, "stamina": 8000.0}
    look = {"cycle": 0, "mode": "play_on", "score": {"l": 0, "r": 0}, "ball": {"x": 0.0, "y": 0.0, "vx": 0.0, "vy": 0.0},
            "players": [player] * 4, "events": []}

    def on_cmd(sample) -> None:
        key = str(sample.key_expr)
        msg = msgpack.unpackb(sample.payload.to_bytes())
        with lock:
            if msg.get("cycle") == state["cycle"]:
                state["answered"].add(key)
                if len(state["answered"]) == 5:
                    ready.set()

    def on_init(query) -> None:
        req = msgpack.unpackb(query.payload.to_bytes())
        pid = "trainer" if req.get("client") == "trainer" else f"{req.get('side')}{req.get('unum')}"
        with lock:
            state["joined"].add(pid)
        query.reply(keys.init, msgpack.packb({"ok": True, "id": pid, "cycle": state["cycle"], "server_params": {}}))

    def on_status(query) -> None:
        query.reply(keys.status, msgpack.packb({"run": run, "cycle": state["cycle"], "mode": "play_on", "synch": True,
                                                "participants": [], "counters": {"timeouts": state.get("timeouts", 0),
                                                                                 "us_put": state.get("us_put", 0)}}))

    ents = [session.declare_subscriber(keys.cmd_every, on_cmd),   # one callback thread, as the sim_server
            session.declare_queryable(keys.init, on_init), session.declare_queryable(keys.status, on_status)]
    print(f"READY {run}", flush=True)
    while not stop.is_set() and len(state["joined"]) < 5:
        stop.wait(0.05)
    timeouts = 0
    while not stop.is_set():
        with lock:
            t = state["cycle"]
            state["answered"] = set()
            ready.clear()
        sense["cycle"] = look["cycle"] = t
        out = [msgpack.packb(sense) for _ in sense_pubs]
        data = msgpack.packb(look)
        t_put = time.perf_counter()
        for pub, payload in zip(sense_pubs, out, strict=True):
            pub.put(payload)
        look_pub.put(data)
        state["us_put"] = state.get("us_put", 0) + int((time.perf_counter() - t_put) * 1e6)
        if not ready.wait(1.0):
            timeouts += 1
            state["timeouts"] = timeouts
        with lock:
            state["cycle"] = t + 1
    for e in ents:
        e.undeclare()
    close_quietly(session)
    return 0


# --------------------------------------------------------------------------------------------
# the in-process micro benchmark (``--micro N``): one server cycle's Python work, no zenoh
# --------------------------------------------------------------------------------------------
class _StandInPub:
    def __init__(self, key: str, log: list) -> None:
        self.key, self.log = key, log

    def put(self, data) -> None:
        self.log.append((self.key, time.perf_counter()))

    def undeclare(self) -> None:
        pass

    def declare_matching_listener(self, cb):
        return self


class _StandInSession:
    """Just enough of a zenoh session for SimServer: publishers note when they were put."""

    def __init__(self) -> None:
        self.log: list = []

    def declare_publisher(self, key, **kw) -> _StandInPub:
        return _StandInPub(str(key), self.log)

    def declare_subscriber(self, *a, **kw) -> _StandInPub:
        return _StandInPub("", [])

    declare_queryable = declare_subscriber

    def liveliness(self):
        return self


def role_micro(repo: str, cycles: int) -> int:
    """SimServer with 4 players and the trainer on a stand-in session, fed the benchmark's cmds
    through its callbacks' code (decode + store; the last one steps and publishes).  Prints, in µs,
    the critical path (the last cmd handed in -> the last sense/look put) and the whole cycle (the 5
    cmds in), as min / p10 / median over the cycles after 100 of warm-up."""
    sys.path.insert(0, repo)
    import msgpack

    from common.protocol import InitRequest
    from sim_server.params import ServerParams
    from sim_server.server import TRAINER, SimServer
    from sim_server.wire import decode_player_cmd, decode_trainer_cmd

    session = _StandInSession()
    srv = SimServer(session, "micro", ServerParams({"half_time": -1}), seed=3)
    pids = [f"{s}{u}" for s, u in PLAYERS]
    with srv.sim_lock, srv.lock:
        srv._join(InitRequest(protocol=1, client="trainer"))
        for side, unum in PLAYERS:
            srv._join(InitRequest(protocol=1, client="player", side=side, unum=unum, role="", goalie=False))
        srv.alive.update([TRAINER, *pids])
        for pid in pids[1::2]:  # as when they join in different cycles: half of them see each cycle
            srv.sim.world.players[pid].view_since = 1
        srv._running = True
    with srv.sim_lock:
        srv._publish()
    packb, clock = msgpack.packb, time.perf_counter
    crit, whole = [], []
    for _ in range(WARMUP + cycles):
        c = srv.cycle
        body = ["turn", 30.0] if c % 10 == 0 else ["dash", 100.0, 0.0]  # what the benchmark's players send
        payloads = [packb({"cycle": c, "body": body}) for _ in pids]
        tpayload = packb({"cycle": c, "cmds": []})
        session.log.clear()
        t0 = clock()
        for pid, data in zip(pids, payloads, strict=True):
            srv._store(pid, decode_player_cmd(data))
        t1 = clock()
        srv._store(TRAINER, decode_trainer_cmd(tpayload))
        t2 = clock()
        crit.append((max(t for k, t in session.log if k.endswith(("/sense", "/look"))) - t1) * 1e6)
        whole.append((t2 - t0) * 1e6)
    srv.close()

    def q(v: list[float]) -> str:
        v = sorted(v[WARMUP:])
        return f"{v[0]:.1f} / {v[len(v) // 10]:.1f} / {statistics.median(v):.1f}"

    print(f"MICRO critical {q(crit)}  whole {q(whole)}", flush=True)
    return 0


def run_micro(cycles: int, repo: Path = REPO) -> str:
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "_micro", str(repo), str(cycles)],
                         capture_output=True, text=True, env=_env(repo), cwd=repo, check=True, timeout=600)
    return next(line for line in out.stdout.splitlines() if line.startswith("MICRO"))[6:]


# --------------------------------------------------------------------------------------------
# the orchestration
# --------------------------------------------------------------------------------------------
def _env(repo: Path = REPO) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(repo) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _wait_line(proc: subprocess.Popen, token: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([proc.stdout], [], [], min(left, 0.5))
        if ready:
            line = proc.stdout.readline()
            if line.startswith(token):
                return line.strip()
            if not line and proc.poll() is not None:
                break
        elif proc.poll() is not None:
            break
    raise RuntimeError(f"no {token} from {proc.args!r} (exit {proc.poll()}): {proc.stderr.read() if proc.stderr else ''}")


def _cpu_seconds(pid: int) -> float:
    """user + system CPU time of a process so far (Linux /proc), 0 when unavailable."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds per thread name of a process (Linux /proc/PID/task)."""
    out: dict[str, float] = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            name = Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip()
            fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
            out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            continue
    return out


def run_trivial_lockstep(topology: str, cycles: int, bare: bool = False, lowlatency: bool = False,
                         profile: str | None = None, verbose: bool = False, server_repo: Path | None = None) -> float:
    """Cycles per second of the six-process lockstep (``bare``: the no-simulation floor; ``server_repo``:
    run the sim_server of another checkout, e.g. the commit before a change, with the same clients)."""
    from common.bus import free_tcp_port

    if topology not in TOPOLOGIES:
        raise ValueError(f"unknown topology {topology!r}: use one of {', '.join(TOPOLOGIES)}")
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    run = f"bench{os.getpid()}{topology}{'bare' if bare else 'sim'}"
    me = [sys.executable, str(Path(__file__).resolve())]
    ll = ["--lowlatency"] if lowlatency else []
    procs: list[subprocess.Popen] = []

    def start(args: list[str], stdin=None, repo: Path = REPO) -> subprocess.Popen:
        p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=stdin, text=True,
                             env=_env(repo), cwd=repo)
        procs.append(p)
        return p

    try:
        if topology == "router":
            _wait_line(start([sys.executable, "-m", "common.router", "--listen", endpoint, *ll]), "READY", 20)
            server_mode, client_mode = "client", "client"
        elif topology == "hosted":
            server_mode, client_mode = "router", "client"
        else:
            server_mode, client_mode = "peer", "peer"
        if bare:
            server_args = [*me, "_bare", server_mode, endpoint, run, *ll]
        else:
            bus = ["--connect", endpoint] if server_mode == "client" else ["--mode", server_mode, "--listen", endpoint]
            prof = [sys.executable, "-m", "cProfile", "-o", profile] if profile else [sys.executable]
            server_args = [*prof, "-m", "sim_server", "--run", run, *bus, *ll, "--param", "half_time=-1"]
        _wait_line(start(server_args, repo=REPO if bare or server_repo is None else server_repo), "READY", 30)
        players = []
        for side, unum in PLAYERS:
            players.append(start([*me, "_player", client_mode, endpoint, run, side, str(unum), *ll],
                                 stdin=subprocess.PIPE))
        for p in players:
            _wait_line(p, "JOINED", 30)
        trainer = start([*me, "_trainer", client_mode, endpoint, run, str(cycles), *ll])
        _wait_line(trainer, "MARK", 120)
        server_pid = procs[1 if topology == "router" else 0].pid
        cpu0, threads0 = [_cpu_seconds(p.pid) for p in procs], _thread_cpu(server_pid)
        line = _wait_line(trainer, "RESULT", 120 + cycles / 100)
        cpu1, threads1 = [_cpu_seconds(p.pid) for p in procs], _thread_cpu(server_pid)
        per = [(b - a) / cycles * 1e6 for a, b in zip(cpu0, cpu1, strict=True)]
        names = (["router"] if topology == "router" else []) + ["server"] + ["player"] * 4 + ["trainer"]
        cpu = dict.fromkeys(names, 0.0)
        for name, us in zip(names, per, strict=True):
            cpu[name] += us
        if verbose:
            cpu_text = " ".join(f"{k}={v:.0f}" for k, v in cpu.items())
            print(f"  {topology:7s} {'bare' if bare else 'sim ':4s} {line}  cpu us/cycle: {cpu_text} "
                  f"total={sum(per):.0f}", flush=True)
            busy = sorted(((threads1[k] - threads0.get(k, 0.0)) / cycles * 1e6, k) for k in threads1)
            print("          server threads us/cycle: " + " ".join(f"{k}={v:.0f}" for v, k in reversed(busy) if v >= 5),
                  flush=True)
        return float(line.split()[1])
    finally:
        stop_processes(reversed(procs), wait_s=10.0)


def trivial_rate(cycles: int = 2000, topology: str = "peer", lowlatency: bool = False) -> float:
    """``run_trivial_lockstep(topology, cycles)`` under the name benchmarks/episodes.py looks for."""
    return run_trivial_lockstep(topology, cycles, lowlatency=lowlatency)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "_player":
        mode, ep, run, side, unum, *rest = argv[1:]
        return role_player(mode, ep, run, side, int(unum), "--lowlatency" in rest)
    if argv and argv[0] == "_trainer":
        mode, ep, run, cycles, *rest = argv[1:]
        return role_trainer(mode, ep, run, int(cycles), "--lowlatency" in rest)
    if argv and argv[0] == "_micro":
        return role_micro(argv[1], int(argv[2]))
    if argv and argv[0] == "_bare":
        mode, ep, run, *rest = argv[1:]
        return role_bare_server(mode, ep, run, "--lowlatency" in rest)
    ap = ArgumentParser(prog="benchmarks/lockstep.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--topologies", default=",".join(TOPOLOGIES))
    ap.add_argument("--lowlatency", action="store_true", help="zenoh lowlatency transport on every process")
    ap.add_argument("--profile", default=None, help="run the sim_server under cProfile, writing this file "
                                                    "(the last topology's run)")
    ap.add_argument("--repeat", type=int, default=1, help="alternate bare/sim runs this many times")
    ap.add_argument("--compare", metavar="DIR", default=None,
                    help="also run the sim_server of another checkout (e.g. `git archive` of the commit before a "
                         "change) in each repeat, alternating the order, and report both")
    ap.add_argument("--micro", type=int, metavar="N", default=0,
                    help="only the in-process micro benchmark of one server cycle (N cycles; with --compare "
                         "alternating with the other checkout --repeat times)")
    try:
        ns = ap.parse_args(argv)
    except UsageError as exc:   # one line, exit 2 (common.runtime's error path)
        print_error(exc.prog or ap.prog, exc)
        return 2
    other = Path(ns.compare).resolve() if ns.compare else None
    if ns.micro:
        for _ in range(ns.repeat):
            print(f"micro this  (min / p10 / median us): {run_micro(ns.micro)}", flush=True)
            if other is not None:
                print(f"micro other (min / p10 / median us): {run_micro(ns.micro, other)}", flush=True)
        return 0
    tops = [t.strip() for t in ns.topologies.split(",") if t.strip()]
    bad = [t for t in tops if t not in TOPOLOGIES]
    if bad or ns.cycles <= 0 or ns.repeat <= 0:
        print(f"benchmarks/lockstep.py: error: unknown topologies {bad} (use {', '.join(TOPOLOGIES)}); --cycles and --repeat "
              "must be positive", file=sys.stderr)
        return 2
    print(f"{ns.cycles} cycles per run after {WARMUP} warm-up; server + trainer + 4 players as 6 processes"
          f"{' (lowlatency)' if ns.lowlatency else ''}; machine shared, numbers noisy", flush=True)
    rows = []
    for top in tops:
        floors, sims, others = [], [], []
        for i in range(ns.repeat):
            floors.append(run_trivial_lockstep(top, ns.cycles, bare=True, lowlatency=ns.lowlatency, verbose=True))
            runs = [(sims, None), (others, other)] if other is not None else [(sims, None)]
            for results, repo in (runs if i % 2 == 0 else runs[::-1]):
                if repo is not None:
                    print(f"  ({top} other: {repo})", flush=True)
                results.append(run_trivial_lockstep(top, ns.cycles, lowlatency=ns.lowlatency, verbose=True,
                                                    profile=ns.profile if top == tops[-1] and repo is None else None,
                                                    server_repo=repo))
        ratios = [s / f if f else 0.0 for f, s in zip(floors, sims, strict=True)]
        row = [top, statistics.median(floors), statistics.median(sims), statistics.median(ratios), min(ratios),
               max(ratios)]
        if other is not None:
            oratios = [s / f if f else 0.0 for f, s in zip(floors, others, strict=True)]
            row += [statistics.median(others), statistics.median(oratios), min(oratios), max(oratios)]
        rows.append(row)
    print(f"medians of {ns.repeat} alternating bare/sim {'/other ' if other else ''}runs; sim/floor is the median of "
          "the runs' ratios")
    head = f"{'topology':8s} {'floor c/s':>10s} {'sim c/s':>9s} {'sim/floor':>9s} {'range':>11s}"
    print(head + (f" {'other c/s':>10s} {'other/floor':>11s} {'range':>11s}" if other else ""))
    for row in rows:
        top, floor, sim, ratio, lo, hi = row[:6]
        line = f"{top:8s} {floor:10.0f} {sim:9.0f} {ratio:9.0%} {lo:5.0%}-{hi:.0%}"
        if other is not None:
            osim, oratio, olo, ohi = row[6:]
            line += f" {osim:10.0f} {oratio:11.0%} {olo:5.0%}-{ohi:.0%}"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
