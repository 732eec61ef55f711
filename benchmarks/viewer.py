"""What watching costs: a training run's cycles/s with and without a headless browser on the viewer.

    python benchmarks/viewer.py [--phase-s 10] [--phases 6] [--experiment 1]

One real run (a router, ``freekick train --connect`` with its six processes) and one viewer
(``freekick view --run``) for the whole measurement; a headless chromium (selenium, the flags of
the browser tests) opens the page and leaves it (about:blank) in turn, ``--phases`` phases of
``--phase-s`` seconds, starting without.  The rate of each phase is the server's cycle counter
(``server/status``, queried only at the phase boundaries) over the phase's wall time.  Prints each
phase (with the CPU seconds per second that the run's processes, the viewer and the browser used,
and the run's CPU per cycle), the mean of each condition and the ratio (target: a browser costs at
most 5%).  The run's CPU per cycle is what watching costs the lockstep itself; the cycles/s also lose
what the viewer and the browser take from the shared CPUs.  Without a browser the viewer asks and
subscribes to nothing per cycle; with one it asks the server for its recent records (server/recent)
once per frame and pushes at most ``--fps`` frames/s (default: the viewer's).  On the
shared 2-core machine the browser's own rendering competes with the run's six processes for the
CPUs, which is part of what is measured.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from common.bus import BusConfig, close_quietly, free_tcp_port, open_session  # noqa: E402
from common.keys import Keys  # noqa: E402
from common.protocol import StatusReply, decode  # noqa: E402
from common.runtime import stop_processes  # noqa: E402
from services.study.launcher import child_env  # noqa: E402
from services.viewer.app import FPS  # noqa: E402

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1560,1000")


def _ready(proc: subprocess.Popen, token: str, timeout: float = 30.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith(token):
            return line.strip()
        if not line and proc.poll() is not None:
            raise SystemExit(f"viewer benchmark: {proc.args[2:4]} exited with code {proc.returncode}")
    raise SystemExit(f"viewer benchmark: no {token} line within {timeout:g} s")


_TICK = os.sysconf("SC_CLK_TCK")


def _stat(pid: int) -> tuple[int, float] | None:
    """(parent pid, CPU seconds) of a process, from /proc (None once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / _TICK


def tree_cpu(root: int) -> float:
    """CPU seconds used so far by ``root`` and every process below it (Linux /proc)."""
    stats = {}
    for d in os.listdir("/proc"):
        if d.isdigit() and (st := _stat(int(d))) is not None:
            stats[int(d)] = st
    children: dict[int, list[int]] = {}
    for pid, (ppid, _) in stats.items():
        children.setdefault(ppid, []).append(pid)
    total, todo = 0.0, [root]
    while todo:
        pid = todo.pop()
        if pid in stats:
            total += stats[pid][1]
        todo += children.get(pid, [])
    return total


def _browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium") or shutil.which("chromium-browser")
    for f in FLAGS:
        opts.add_argument(f)
    opts.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='fk-bench-chromium-')}")
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phase-s", type=float, default=10.0)
    ap.add_argument("--phases", type=int, default=6)
    ap.add_argument("--experiment", type=int, default=1)
    ap.add_argument("--fps", type=float, default=FPS, help=f"the viewer's --fps (default {FPS:g}, the viewer's)")
    ap.add_argument("--pin-run", type=int, default=None, metavar="CPU",
                    help="pin the run and its router to CPU (freekick train --cpu), the viewer and the browser to "
                         "the other CPUs, as a pinned study trial sits beside a watcher")
    ns = ap.parse_args(argv)
    if ns.pin_run is not None:
        others = os.sched_getaffinity(0) - {ns.pin_run}
        if ns.pin_run not in os.sched_getaffinity(0) or not others:
            raise SystemExit(f"viewer benchmark: --pin-run {ns.pin_run} needs that CPU and at least one other")
    else:
        others = None
    run = "benchview"
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    py, env = sys.executable, child_env()
    procs: list[subprocess.Popen] = []

    def start(*args: str, stdout=subprocess.DEVNULL) -> subprocess.Popen:
        p = subprocess.Popen([py, "-m", *args], cwd=REPO, env=env, stdout=stdout, stderr=subprocess.DEVNULL,
                             stdin=subprocess.DEVNULL, text=True)
        procs.append(p)
        return p

    out = Path(tempfile.mkdtemp(prefix="fk-bench-view-"))
    driver = session = None
    try:
        router = start("common.router", "--listen", endpoint, "--lowlatency", stdout=subprocess.PIPE)
        if ns.pin_run is not None:
            os.sched_setaffinity(router.pid, {ns.pin_run})
        _ready(router, "READY")
        viewer = start("services.viewer", "--run", run, "--connect", endpoint, "--lowlatency", "--port", "0",
                       "--fps", str(ns.fps), stdout=subprocess.PIPE)
        if others is not None:
            os.sched_setaffinity(viewer.pid, others)
        url = _ready(viewer, "VIEW").split()[1]
        train = start("services.cli", "train", "--connect", endpoint, "--lowlatency", "--run-id", run, "--episodes",
              "1000000", "--experiment", str(ns.experiment), "--out", str(out), "--progress", "0", "--fresh",
              *(["--cpu", str(ns.pin_run)] if ns.pin_run is not None else []))
        session = open_session(BusConfig(connect=[endpoint], lowlatency=True))
        keys = Keys(run)

        def cycle(wait_s: float = 60.0) -> int:
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline:
                if train.poll() is not None:
                    raise SystemExit(f"viewer benchmark: freekick train exited with code {train.returncode}")
                for reply in session.get(keys.status, timeout=2.0):
                    st = decode(reply.ok.payload.to_bytes(), StatusReply) if reply.ok is not None else None
                    if st:
                        return st.cycle
                time.sleep(0.2)
            raise SystemExit(f"viewer benchmark: the server did not answer status within {wait_s:g} s")

        start_c = cycle()
        while cycle() - start_c < 300:   # the run is going (players joined, episodes under way)
            time.sleep(0.2)
        if others is not None:   # the browser's processes inherit this (train pinned itself already)
            os.sched_setaffinity(0, others)
        driver = _browser()
        driver.get("about:blank")
        time.sleep(2.0)
        rates: dict[bool, list[float]] = {False: [], True: []}
        per_cycle: dict[bool, list[float]] = {False: [], True: []}   # the run's CPU ms per cycle
        for i in range(ns.phases):
            attached = i % 2 == 1
            if attached:
                driver.get(url)
            else:
                driver.get("about:blank")
            time.sleep(1.0)   # settle: the page connects (or leaves) and the viewer's questions follow
            roots = (train.pid, viewer.pid, driver.service.process.pid)
            cpu0 = [tree_cpu(r) for r in roots]
            c0, t0 = cycle(), time.monotonic()
            time.sleep(ns.phase_s)
            c1, t1 = cycle(), time.monotonic()
            cpu = [(tree_cpu(r) - c) / (t1 - t0) for r, c in zip(roots, cpu0, strict=True)]
            if attached:
                shown = driver.find_element("id", "cycle").text
                assert shown.isdigit(), f"the page shows no cycle ({shown!r})"
            rate = (c1 - c0) / (t1 - t0)
            rates[attached].append(rate)
            per_cycle[attached].append(1000 * cpu[0] / rate if rate > 0 else float("nan"))
            print(f"phase {i + 1}: {'browser attached' if attached else 'no browser     '}  {rate:7.1f} cycles/s"
                  f"   CPU (s/s): run {cpu[0]:.2f} ({per_cycle[attached][-1]:.2f} ms/cycle), viewer {cpu[1]:.2f}, "
                  f"browser {cpu[2]:.2f}", flush=True)
        off, on = (sum(rates[k]) / len(rates[k]) for k in (False, True))
        ms_off, ms_on = (sum(per_cycle[k]) / len(per_cycle[k]) for k in (False, True))
        print(f"RESULT without browser {off:.1f} cycles/s, with browser {on:.1f} cycles/s, "
              f"ratio {on / off:.3f} (cost {100 * (1 - on / off):+.1f}%); the run's own CPU per cycle "
              f"{ms_off:.3f} ms without, {ms_on:.3f} ms with ({100 * (ms_on / ms_off - 1):+.1f}%)")
    finally:
        if driver is not None:
            driver.quit()
        close_quietly(session)
        stop_processes(reversed(procs))
        shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
