"""Faults injected into real training runs, and what reached the episode log.

    python benchmarks/faults.py [--episodes 120] [--cases kill-kicker,router-outage,...] [--outage 2]
                                [--window 3] [--floods 8] [--payloads 100000] [--keep DIR]

Cases (each a fresh experiment-1 run; the fault is injected once a third of the episodes is logged):

* ``kill-kicker``, ``kill-receiver``, ``kill-defender``, ``kill-goalie``: ``freekick train`` (the
  embedded topology), the role's process SIGKILLed; the launcher restarts it and it rejoins;
* ``kill-trainer``, ``kill-server``: ``freekick train``, the process SIGKILLed; the run stops with an
  error (checked: one line naming the signal), and the same command run again resumes the run;
* ``router-outage``: the hand-spawned topology (a router process, the server, the trainer and the four
  players each started by hand): the router SIGKILLed and started again on the same port after
  ``--outage`` seconds;
* ``server-restart``: the hand-spawned topology, the server SIGKILLed and started again at once;
* ``flood``: the hand-spawned topology (an open router: the bus admits the flooder), ``--floods`` floods,
  ``--window`` s apart, each of ``--payloads`` malformed payloads on the cmd keys the server reads
  (every player's and the trainer's, in turn) put as fast as one client process can, without a join
  token.  Besides its row, a table per flood: the server's cycle rate (its status, sampled every 50 ms;
  a window runs from the last sample before it to the first after) in the window before the flooder
  process was started and from its first put to the last payload the server counted, their ratio
  (target >= 0.80: a flood costs at most 20%), the same ratio for a process that only spins one CPU as
  long (``hog ratio``: what any busy process costs the run on this machine, the floor a flood can be
  held to), and the server's RSS before and after (flat through the floods: zenoh shared memory is
  off).  The run is stopped (SIGTERM) after the floods.  With ``--apart`` the run's processes (router,
  server, trainer, players) are pinned to the first CPU and the flooder and its hog to the last: a
  flooder that does not share the run's cores, as one on another machine would not (the run then has
  one CPU, so its rate is a pinned run's, as a study's).
* ``flood-observer``: the same on a secured bus (per-run credentials, the router's ACL), the flooder
  presenting the run's observer credentials: the router never tells it of the server's cmd subscriber,
  so its zenoh drops the puts in its own process (and the router's ACL would drop any that came).

For each it prints the rows logged, lost (episodes missing), duplicated, junk (an empty
kicker_cell/receiver_cell, more than 50 cycles, or an outcome not among the judge's), the episodes
aborted and replayed (summary.json, every session of the run), the player restarts, the stall (from
the fault to the next row logged, seconds), and the cycle rate in the ``--window`` seconds after the
fault against the window before it (from the first row on, not the start-up).  The rate is that of the logged episodes (their cycles plus the
setup cycles, per second of wall time), the same measure whatever the topology.  Target: 0 lost,
0 duplicated, 0 junk rows in every case.  On the shared 2-core machine the times are noisy.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common.auth import OBSERVER, RUN_ROLES, CredentialStore  # noqa: E402
from common.bus import free_tcp_port  # noqa: E402
from services.run_config import RunConfig  # noqa: E402
from services.study.launcher import PLAYERS, TrainingConfig, child_env, child_pids, commands  # noqa: E402
from services.trainer.episode import OUTCOMES  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CASES = ("kill-kicker", "kill-receiver", "kill-defender", "kill-goalie", "kill-trainer", "kill-server",
         "router-outage", "server-restart", "flood", "flood-observer")
SETUP_CYCLES = 2
MAX_CYCLES = 50
FLOOD_EPISODES = 4000   # the flood case's episodes at least (8 floods, their hogs and windows: about 60 s)

#: ``--apart``: (the CPU of the run's processes, the CPU of the flooder and its hog); None: nothing pinned
APART: tuple[int, int] | None = None


def pinned(cpu_index: int) -> list[str]:
    """The command prefix pinning a process to APART[cpu_index] (``taskset`` execs the command: the pid is
    the process's own), or nothing without ``--apart``."""
    return [] if APART is None else ["taskset", "-c", str(APART[cpu_index])]


# ------------------------------------------------------------------------------------ the log
def read_rows(out: Path) -> list[dict]:
    try:
        with open(out / "episodes.csv", newline="") as fh:
            return list(csv.DictReader(fh))
    except (FileNotFoundError, csv.Error):
        return []


def is_junk(row: dict) -> bool:
    try:
        cycles = int(row["cycles"])
    except (KeyError, ValueError):
        return True
    return not row.get("kicker_cell") or not row.get("receiver_cell") or cycles > MAX_CYCLES \
        or row.get("outcome") not in OUTCOMES


class LogWatch(threading.Thread):
    """Samples episodes.csv: (time, rows, logged cycles) every ``period`` seconds."""

    def __init__(self, out: Path, period: float = 0.05):
        super().__init__(daemon=True)
        self.out, self.period = out, period
        self.samples: list[tuple[float, int, int]] = []
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            rows = read_rows(self.out)
            cycles = sum(int(r["cycles"]) + SETUP_CYCLES for r in rows if r.get("cycles", "").isdigit())
            self.samples.append((time.monotonic(), len(rows), cycles))
            self._halt.wait(self.period)

    def rows(self) -> int:
        return self.samples[-1][1] if self.samples else 0

    def wait_rows(self, n: int, alive, timeout: float = 300.0) -> bool:
        deadline = time.monotonic() + timeout
        while self.rows() < n and time.monotonic() < deadline and alive():
            time.sleep(0.05)
        return self.rows() >= n

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=2)

    def _cycles_at(self, t: float) -> int:
        best = 0
        for ts, _, c in self.samples:
            if ts > t:
                break
            best = c
        return best

    def rate(self, t0: float, t1: float) -> float:
        return (self._cycles_at(t1) - self._cycles_at(t0)) / (t1 - t0) if t1 > t0 else 0.0

    def stall(self, t_fault: float) -> float | None:
        """Seconds from the fault to the first row logged after it."""
        at = next((n for ts, n, _ in self.samples if ts >= t_fault), None)
        if at is None:
            return None
        return next((ts - t_fault for ts, n, _ in self.samples if ts >= t_fault and n > at), None)


# ------------------------------------------------------------------------------------ results
@dataclass
class Result:
    case: str
    episodes: int
    rows: list[dict] = field(default_factory=list)
    aborted: int = 0
    replayed: int = 0
    restarts: dict = field(default_factory=dict)
    stall: float | None = None
    rate_before: float = 0.0
    rate_during: float = 0.0
    note: str = ""
    floods: list = field(default_factory=list)   # the flood case's Flood records

    def counts(self) -> tuple[int, int, int, int]:
        eps = [int(r["episode"]) for r in self.rows if r.get("episode", "").isdigit()]
        lost = len(set(range(self.episodes)) - set(eps))
        return len(self.rows), lost, len(eps) - len(set(eps)), sum(is_junk(r) for r in self.rows)


def add_summary(res: Result, out: Path, since: float) -> None:
    """Add one session's summary.json (if it wrote one after ``since``)."""
    path = out / "summary.json"
    try:
        if path.stat().st_mtime < since:
            return
        s = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    res.aborted += sum(s.get("aborted", {}).values())
    res.replayed += int(s.get("replayed", 0))
    for role, n in s.get("restarts", {}).items():
        res.restarts[role] = res.restarts.get(role, 0) + int(n)


# ------------------------------------------------------------------------------------ the runs
class Run:
    """One case's processes: ``freekick train`` or the hand-spawned topology."""

    def __init__(self, out: Path, run_id: str, episodes: int, secured: bool = False):
        self.out, self.run_id, self.episodes = out, run_id, episodes
        #: per-run credentials and the router's ACL (common.auth), or an open bus
        self.auth = CredentialStore.create(out / "auth", {run_id: (*RUN_ROLES, OBSERVER)}) if secured else None
        self.procs: dict[str, subprocess.Popen] = {}
        (out / "logs").mkdir(parents=True, exist_ok=True)

    def spawn(self, name: str, args: list[str], stdout=None) -> subprocess.Popen:
        log = open(self.out / "logs" / f"{name}.log", "a")
        p = subprocess.Popen([*pinned(0), sys.executable, *args], cwd=REPO, env=child_env(), stdin=subprocess.DEVNULL,
                             stdout=stdout or log, stderr=log, text=True)
        log.close()
        self.procs[name] = p
        return p

    def train(self) -> subprocess.Popen:
        """``freekick train`` as a process of its own (its stderr kept for the error line)."""
        args = ["-m", "services.cli", "train", "--experiment", "1", "--episodes", str(self.episodes), "--seed", "3",
                "--out", str(self.out), "--run-id", self.run_id, "--progress", "0", "--timeout", "600"]
        p = subprocess.Popen([sys.executable, *args], cwd=REPO, env=child_env(), stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.procs["train"] = p
        return p

    def router(self, endpoint: str) -> None:
        serve = [] if self.auth is None else self.auth.flags(self.run_id, None, serve=True)
        p = self.spawn("router", ["-m", "common.router", "--listen", endpoint, *serve], stdout=subprocess.PIPE)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            line = p.stdout.readline()
            if line.startswith("READY"):
                return
            if not line and p.poll() is not None:
                raise RuntimeError("the router did not start")
        raise RuntimeError("the router was not ready in 30 s")

    def by_hand(self, endpoint: str) -> dict[str, list[str]]:
        cfg = TrainingConfig(RunConfig(experiment=1, episodes=self.episodes, seed=3), out=self.out,
                             connect=endpoint, run_id=self.run_id, progress=0)
        cmds = commands(cfg, endpoint, auth=self.auth)
        for name, args in cmds.items():
            self.spawn(name, args)
        return cmds

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.terminate()
        for p in self.procs.values():
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


def flood_child(endpoint: str, run_id: str, payloads: int, auth_file: str | None = None) -> int:
    """``faults.py --flood-child ENDPOINT RUN N [AUTH_FILE]``: put N malformed payloads on every cmd key
    the server reads (every player's and the trainer's), in turn and as fast as one client can, with no
    join token (a client the bus admits that did not join: any client of an open bus, or the run's
    observer with AUTH_FILE); prints when its first put and its last one were made (time.monotonic)."""
    import zenoh

    from common.auth import load_bus_auth
    from common.bus import BusConfig, close_quietly, open_session
    from common.keys import Keys

    keys = Keys(run_id)
    session = open_session(BusConfig(mode="client", connect=[endpoint], auth=load_bus_auth(auth_file, None)))
    targets = [keys.trainer_cmd, *(keys.cmd(p) for p in ("l1", "l2", "r1", "r2"))]
    pubs = [session.declare_publisher(k, congestion_control=zenoh.CongestionControl.DROP) for k in targets]
    junk = [b"", b"\xc1", b"\x92\x01", b"\x81\xa5cycle\xcb\x7f\xf0\x00\x00\x00\x00\x00\x00", b"\xff" * 64]
    t0 = time.monotonic()   # the clock the parent's status samples use (system-wide on Linux)
    try:
        for n in range(payloads):
            pubs[n % len(pubs)].put(junk[n % len(junk)])
        print(f"{t0:.6f} {time.monotonic():.6f}", flush=True)
    finally:
        for pub in pubs:
            pub.undeclare()
        close_quietly(session)
    return 0


def hog_child(seconds: float) -> int:
    """``faults.py --hog-child SECONDS``: spin one CPU for SECONDS and touch no bus (what any busy process
    of the machine costs the run, the reference for a flood); prints when it started and stopped."""
    t0 = time.monotonic()
    while time.monotonic() < t0 + seconds:
        pass
    print(f"{t0:.6f} {time.monotonic():.6f}", flush=True)
    return 0


def rss_mb(pid: int) -> float:
    """A process's resident set size, MB (Linux /proc)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


class StatusWatch(threading.Thread):
    """Samples the server's status every ``period`` s: (time, cycle, payloads it dropped or refused:
    forged + unjoined + malformed)."""

    def __init__(self, endpoint: str, run_id: str, auth: CredentialStore | None = None, period: float = 0.05):
        super().__init__(daemon=True)
        from common.auth import load_bus_auth
        from common.bus import BusConfig, open_session
        from common.keys import Keys

        self.keys, self.period = Keys(run_id), period
        # on a secured bus as the observer: may query the status, may not put a cmd
        bus_auth = None if auth is None else load_bus_auth(str(auth.auth_file(run_id, OBSERVER)), None)
        self.session = open_session(BusConfig(mode="client", connect=[endpoint], auth=bus_auth))
        self.samples: list[tuple[float, int, int]] = []
        self._halt = threading.Event()

    def run(self) -> None:
        from common.cmd_token import CMD_PRIORITY
        from common.protocol import StatusReply, decode

        while not self._halt.is_set():   # at the cmds' priority: not queued behind a flood
            for reply in self.session.get(self.keys.status, timeout=1.0, priority=CMD_PRIORITY):
                st = decode(reply.ok.payload.to_bytes(), StatusReply) if reply.ok is not None else None
                if st:
                    c = st.counters
                    self.samples.append((time.monotonic(), st.cycle,
                                         c.get("forged", 0) + c.get("unjoined", 0) + c.get("malformed", 0)))
            self._halt.wait(self.period)

    def stop(self) -> None:
        from common.bus import close_quietly

        self._halt.set()
        self.join(timeout=3)
        close_quietly(self.session)

    def rate(self, t0: float, t1: float) -> float:
        """Cycles/s from the last sample at or before ``t0`` to the first at or after ``t1`` (so a window
        shorter than the sampling period still has two samples around it)."""
        before = [(t, c) for t, c, _ in self.samples if t <= t0]
        after = [(t, c) for t, c, _ in self.samples if t >= t1]
        if not before or not after or after[0][0] <= before[-1][0]:
            return 0.0
        return (after[0][1] - before[-1][1]) / (after[0][0] - before[-1][0])

    def drained(self, t0: float) -> float:
        """The time of the last sample after ``t0`` at which the server had counted more dropped payloads."""
        base = next((d for t, _, d in self.samples if t >= t0), 0)
        last = t0
        for t, _, d in self.samples:
            if t >= t0 and d > base:
                base, last = d, t
        return last


@dataclass
class Flood:
    """One flood of a ``flood`` case: the cycle rate (server status) in the window before the flooder
    was started and from its first put to the last payload the server counted; then the same for a
    process that only spins a CPU as long as the flooder put (the reference: what any busy process
    costs the run on this machine); and the server's RSS."""

    t0: float
    payloads: int
    seconds: float
    busy: float
    dropped: int
    before: float
    during: float
    rss_before: float
    rss_after: float
    hog_before: float = 0.0
    hog_during: float = 0.0

    @property
    def ratio(self) -> float:
        return self.during / self.before if self.before > 0 else 0.0

    @property
    def hog_ratio(self) -> float:
        return self.hog_during / self.hog_before if self.hog_before > 0 else 0.0


def _child(*args: str) -> tuple[float, float]:
    """Run ``faults.py ARGS`` as its own process; (first, last) monotonic times it printed."""
    child = subprocess.run([*pinned(1), sys.executable, str(Path(__file__).resolve()), *args], cwd=REPO,
                           env=child_env(), capture_output=True, text=True, timeout=120)
    if child.returncode != 0:
        raise RuntimeError(f"{args[0]} failed: {child.stderr.strip()[-300:]}")
    first, last = child.stdout.split()[-2:]
    return float(first), float(last)


def floods(run: Run, endpoint: str, count: int, payloads: int, window: float) -> list[Flood]:
    """``count`` floods of ``payloads`` each, ``window`` s apart, against a running hand-spawned run
    (on a secured bus, from its observer: the router's ACL drops them), each followed by its CPU hog."""
    server = run.procs["server"].pid
    observer = [] if run.auth is None else [str(run.auth.auth_file(run.run_id, OBSERVER))]
    status = StatusWatch(endpoint, run.run_id, run.auth)
    status.start()
    done: list[Flood] = []
    try:
        deadline = time.monotonic() + 30
        while not status.samples and time.monotonic() < deadline:   # the first window before has samples
            time.sleep(0.05)
        for _ in range(count):
            time.sleep(window)
            rss0 = rss_mb(server)
            spawned = time.monotonic()   # the window before ends here: the flooder's start-up is no flood
            d0 = status.samples[-1][2] if status.samples else 0
            t0, t1 = _child("--flood-child", endpoint, run.run_id, str(payloads), *observer)
            time.sleep(0.5)   # the server's queue drains
            t_end = max(status.drained(t0), t1)
            d1 = status.samples[-1][2] if status.samples else 0
            flood = Flood(t0, payloads, t1 - t0, t_end - t0, d1 - d0, status.rate(spawned - window, spawned),
                          status.rate(t0, t_end), rss0, rss_mb(server))
            time.sleep(window)
            spawned = time.monotonic()
            h0, h1 = _child("--hog-child", f"{t_end - t0:.6f}")
            time.sleep(0.5)   # a status sample after it
            flood.hog_before, flood.hog_during = status.rate(spawned - window, spawned), status.rate(h0, h1)
            done.append(flood)
    finally:
        status.stop()
    return done


def print_floods(fl: list[Flood]) -> None:
    print(f"{'flood':>5} {'payloads':>9} {'put s':>6} {'busy s':>7} {'counted':>8} {'cyc/s before':>12} "
          f"{'during':>7} {'ratio':>6} {'hog ratio':>9} {'RSS MB before':>13} {'after':>6}")
    for i, f in enumerate(fl, 1):
        print(f"{i:>5} {f.payloads:>9} {f.seconds:>6.2f} {f.busy:>7.2f} {f.dropped:>8} {f.before:>12.0f} "
              f"{f.during:>7.0f} {f.ratio:>6.2f} {f.hog_ratio:>9.2f} {f.rss_before:>13.1f} {f.rss_after:>6.1f}")
    if fl:
        worst = min(f.ratio for f in fl)
        ratios = sorted(f.ratio for f in fl)
        hogs = sorted(f.hog_ratio for f in fl)
        print(f"worst ratio {worst:.2f}, median {ratios[len(ratios) // 2]:.2f} (target >= 0.80); a CPU hog as long: "
              f"median {hogs[len(hogs) // 2]:.2f}; RSS {fl[0].rss_before:.1f} -> {fl[-1].rss_after:.1f} MB")


def run_case(case: str, episodes: int, base: Path, outage: float, window: float, n_floods: int,
             payloads: int) -> Result:
    out = base / case
    at = max(1, episodes // 3)
    flooded = case.startswith("flood")
    if flooded:   # the run must outlast every flood and its window before: it is stopped after them
        episodes = max(episodes, FLOOD_EPISODES)
    shutil.rmtree(out, ignore_errors=True)
    run = Run(out, f"bench-{case}", episodes, secured=case == "flood-observer")
    res = Result(case, episodes)
    watch = LogWatch(out)
    watch.start()
    t_session = time.time()
    try:
        if case.startswith("kill-"):
            role = case[len("kill-"):]
            train = run.train()
            if not watch.wait_rows(at, lambda: train.poll() is None):
                raise RuntimeError(f"no {at} rows: {train.stderr.read()[-500:]}")
            pids = child_pids(out)
            t_fault = time.monotonic()
            os.kill(pids[role], signal.SIGKILL)
            _, err = train.communicate(timeout=600)
            if role in PLAYERS:
                if train.returncode != 0:
                    res.note = f"train exited {train.returncode}: {err.strip().splitlines()[-1:]}"
            else:
                last = (err.strip().splitlines() or [""])[-1]
                res.note = f"stopped (exit {train.returncode}): {last[:110]}"
                add_summary(res, out, t_session)
                t_session = time.time()
                again = run.train()   # the same command: it resumes
                _, err2 = again.communicate(timeout=600)
                if again.returncode != 0:
                    res.note += f"; rerun exited {again.returncode}: {err2.strip()[-200:]}"
        else:
            endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
            run.router(endpoint)
            cmds = run.by_hand(endpoint)
            trainer = run.procs["trainer"]
            if not watch.wait_rows(at, lambda: trainer.poll() is None):
                raise RuntimeError(f"no {at} rows")
            t_fault = time.monotonic()
            if case == "router-outage":
                run.procs["router"].kill()
                run.procs["router"].wait(timeout=10)
                time.sleep(outage)
                run.router(endpoint)
                res.note = f"router down {outage:g} s"
            elif case == "server-restart":
                run.procs["server"].kill()
                run.procs["server"].wait(timeout=10)
                run.spawn("server", cmds["server"])
            elif flooded:
                res.floods = floods(run, endpoint, n_floods, payloads, window)
                t_fault = res.floods[0].t0 if res.floods else t_fault
                res.note = f"{n_floods} floods of {payloads} malformed payloads (table below); stopped after them"
                trainer.terminate()   # SIGTERM: the rows whose reports are in are logged, a resume plays the rest
            trainer.wait(timeout=600)
            if trainer.returncode != 0:
                res.note += f"; trainer exited {trainer.returncode}"
        add_summary(res, out, t_session)
        res.stall = watch.stall(t_fault)
        first = next((ts for ts, n, _ in watch.samples if n > 0), t_fault)   # not the start-up
        res.rate_before = watch.rate(max(first, t_fault - window), t_fault)
        res.rate_during = watch.rate(t_fault, t_fault + window)
    finally:
        run.close()
        watch.stop()
    res.rows = read_rows(out)
    if flooded:   # stopped after the floods: the episodes up to the last one logged must all be there
        res.episodes = 1 + max((int(r["episode"]) for r in res.rows if r.get("episode", "").isdigit()), default=-1)
    return res


def print_table(results: list[Result]) -> None:
    head = (f"{'case':<15} {'rows':>5} {'lost':>5} {'dup':>4} {'junk':>5} {'abort':>6} {'replay':>6} {'restarts':>9} "
            f"{'stall s':>8} {'cyc/s before':>12} {'during':>7}  note")
    print(head)
    print("-" * len(head))
    for r in results:
        rows, lost, dup, junk = r.counts()
        stall = "-" if r.stall is None else f"{r.stall:.2f}"
        restarts = ",".join(f"{k}:{v}" for k, v in sorted(r.restarts.items())) or "0"
        print(f"{r.case:<15} {rows:>5} {lost:>5} {dup:>4} {junk:>5} {r.aborted:>6} {r.replayed:>6} {restarts:>9} "
              f"{stall:>8} {r.rate_before:>12.0f} {r.rate_during:>7.0f}  {r.note}")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--flood-child"]:   # the flooder's own process (flood_child)
        return flood_child(argv[1], argv[2], int(argv[3]), argv[4] if len(argv) > 4 else None)
    if argv[:1] == ["--hog-child"]:     # the reference: a process that only spins (hog_child)
        return hog_child(float(argv[1]))
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=120, help="episodes per case (default 120)")
    p.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of {', '.join(CASES)}")
    p.add_argument("--outage", type=float, default=2.0, help="router outage in seconds (default 2)")
    p.add_argument("--floods", type=int, default=8, help="floods in the flood case (default 8)")
    p.add_argument("--payloads", type=int, default=100_000, help="malformed payloads per flood (default 100000)")
    p.add_argument("--window", type=float, default=3.0, help="rate window before/after the fault (default 3 s)")
    p.add_argument("--apart", action="store_true",
                   help="pin the hand-spawned run to the first CPU, the flooder and its hog to the last")
    p.add_argument("--keep", default=None, metavar="DIR", help="keep every case's output in DIR")
    ns = p.parse_args(argv)
    cases = [c.strip() for c in ns.cases.split(",") if c.strip()]
    bad = [c for c in cases if c not in CASES]
    if bad or ns.episodes < 3:
        p.error(f"unknown case(s) {bad}" if bad else "--episodes must be at least 3")
    if ns.apart:
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) < 2 or shutil.which("taskset") is None:
            p.error("--apart needs two CPUs and taskset (util-linux)")
        global APART
        APART = (cpus[0], cpus[-1])
        print(f"# --apart: the run on CPU {APART[0]}, the flooder and its hog on CPU {APART[1]}", flush=True)
    base = Path(ns.keep) if ns.keep else Path(tempfile.mkdtemp(prefix="fk-faults-"))
    results = []
    try:
        for case in cases:
            t0 = time.monotonic()
            try:
                results.append(run_case(case, ns.episodes, base, ns.outage, ns.window, ns.floods, ns.payloads))
            except Exception as exc:   # one case failing must not hide the others
                results.append(Result(case, ns.episodes, note=f"FAILED: {exc}"))
            print(f"# {case}: {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
    finally:
        if not ns.keep:
            shutil.rmtree(base, ignore_errors=True)
    print_table(results)
    for r in results:
        if r.floods:
            print(f"\n{r.case}: the server's cycle rate before and while it handles each flood, and its RSS")
            print_floods(r.floods)
    return 0 if all(r.counts()[1:] == (0, 0, 0) and not r.note.startswith("FAILED") for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
