"""Episodes and cycles per second of one real training run, beside the bare lockstep rate.

    python benchmarks/episodes.py [--episodes 300] [--repeat N] [--topology embedded|router|peer] [--fullstate]

Runs ``services.study.launcher.run_training`` (router/server/trainer/four players, each its own OS
process on loopback) for a short experiment-1 run and prints the trainer's measured rates (from
the first episode's setup to the last verdict), then the trivial-client lockstep rate of
``benchmarks/lockstep.py`` measured in the same invocation, so the two numbers share the machine's
current load.  Target: >= 1,000 cycles/s with the real agents.  On the shared 2-core machine the
numbers are noisy: read them as ranges and rerun.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.run_config import RunConfig  # noqa: E402
from services.study.launcher import TOPOLOGIES, TrainingConfig, run_training  # noqa: E402

#: launcher topology -> the lockstep benchmark's name for the same bus layout
LOCKSTEP_TOPOLOGY = {"embedded": "hosted", "router": "router", "peer": "peer"}


def trivial_lockstep_rate(cycles: int, topology: str) -> tuple[float | None, str]:
    """The sim's own benchmark with trivial clients (benchmarks/lockstep.py ``trivial_rate``)."""
    try:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import lockstep  # type: ignore[import-not-found]
    except ImportError as exc:
        return None, f"benchmarks/lockstep.py not importable ({exc})"
    fn = getattr(lockstep, "trivial_rate", None)
    if not callable(fn):
        return None, "benchmarks/lockstep.py has no trivial_rate()"
    name = LOCKSTEP_TOPOLOGY[topology]
    try:
        return float(fn(cycles=cycles, topology=name)), f"benchmarks/lockstep.py, topology {name}"
    except Exception as exc:  # a benchmark helper failing must not hide our own figure
        return None, f"lockstep.trivial_rate failed: {exc}"


class CpuSampler(threading.Thread):
    """CPU seconds (user + system) of every descendant process, by role, sampled from /proc.

    A child's last sample before it exits is kept, so up to one sampling period of its CPU is lost
    at the end; the period (0.2 s) is small beside a run of tens of seconds."""

    def __init__(self, period: float = 0.2):
        super().__init__(daemon=True)
        self.period = period
        self.cpu: dict[int, tuple[str, float]] = {}
        self.stop = threading.Event()
        self.tick = os.sysconf("SC_CLK_TCK")

    @staticmethod
    def _role(pid: int) -> str:
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            return "?"
        for a in argv:
            if a.startswith((b"services.", b"sim_server", b"common.")):
                return a.decode().split(".")[-1] if a.startswith(b"services.") else a.decode()
        return "other"

    def _stat(self, pid: int) -> tuple[int, float] | None:
        """(parent pid, CPU seconds) of ``pid``, None when it is gone."""
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            return None
        return int(fields[1]), (int(fields[11]) + int(fields[12])) / self.tick

    def _discover(self) -> None:
        """Find new descendants (a scan of every process: done once a second, not every sample)."""
        me = os.getpid()
        parents = {}
        for d in os.listdir("/proc"):
            if d.isdigit() and (st := self._stat(int(d))) is not None:
                parents[int(d)] = st[0]
        for pid in parents:
            p, hops = parents.get(pid), 0
            while p not in (None, 0, 1, me) and hops < 10:
                p, hops = parents.get(p), hops + 1
            if p == me and pid not in self.cpu:
                self.cpu[pid] = (self._role(pid), 0.0)

    def _sample(self) -> None:
        for pid, (role, _) in list(self.cpu.items()):
            st = self._stat(pid)
            if st is not None:
                self.cpu[pid] = (role, st[1])

    def run(self) -> None:
        n = 0
        while not self.stop.wait(self.period):
            if n % 5 == 0:
                self._discover()
            self._sample()
            n += 1

    def by_role(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for role, t in self.cpu.values():
            out[role] = out.get(role, 0.0) + t
        return out


TARGET_CYCLES_PER_S = 1000.0   # issue 4: at least 1,000 cycles/s with the real agents


def one_run(ns) -> tuple[float, float | None]:
    """One training run and its trivial lockstep; prints both; returns (cycles/s, trivial cycles/s)."""
    with tempfile.TemporaryDirectory() as tmp:
        sampler = CpuSampler()
        sampler.start()
        own0 = os.times()
        t0 = time.monotonic()
        run = RunConfig(experiment=1, episodes=ns.episodes, fullstate=ns.fullstate)
        out = run_training(TrainingConfig(run, out=Path(tmp), topology=ns.topology, lowlatency=ns.lowlatency,
                                          progress=0, run_id="bench", timeout=600, cpu=ns.cpu))
        wall = time.monotonic() - t0
        own1 = os.times()
        sampler.stop.set()
        sampler.join()
        s = json.loads((out / "summary.json").read_text())
    pinned = f", pinned to CPU {ns.cpu}" if ns.cpu is not None else ""
    print(f"training run ({ns.topology}{', fullstate' if ns.fullstate else ''}{pinned}): {s['episodes']} episodes, "
          f"{s['cycles']} cycles in {s['wall_s']:.1f} s -> {s['episodes_per_s']:.1f} episodes/s, "
          f"{s['cycles_per_s']:.0f} cycles/s ({s['cycles'] / max(1, s['episodes']):.1f} cycles/episode incl. setup); "
          f"whole launch {wall:.1f} s; pass {s['pass_rate']:.0%}, score {s['score_rate']:.0%}")
    cycles = max(1, s["cycles"])
    roles = sampler.by_role()
    roles["launcher (this process)"] = (own1.user - own0.user) + (own1.system - own0.system)
    total = sum(roles.values())
    print(f"CPU per cycle over the whole launch ({wall:.1f} s wall, {total / wall:.2f} cores busy on average):")
    for role, t in sorted(roles.items(), key=lambda kv: -kv[1]):
        print(f"  {role:24s} {1e6 * t / cycles:7.0f} us/cycle  ({t:6.1f} s)")
    print(f"  {'total':24s} {1e6 * total / cycles:7.0f} us/cycle")
    rate, how = (None, "skipped (--lockstep-cycles 0)") if ns.lockstep_cycles <= 0 else \
        trivial_lockstep_rate(ns.lockstep_cycles, ns.topology)
    if rate is None:
        print(f"trivial-client lockstep: not measured: {how}")
    else:
        print(f"trivial-client lockstep: {rate:.0f} cycles/s ({how}); real agents reach "
              f"{s['cycles_per_s'] / rate:.0%} of it")
    return float(s["cycles_per_s"]), rate


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--topology", choices=TOPOLOGIES, default="embedded")
    p.add_argument("--fullstate", action="store_true")
    p.add_argument("--lowlatency", action=argparse.BooleanOptionalAction, default=None)
    p.add_argument("--lockstep-cycles", type=int, default=3000, help="trivial lockstep cycles per run (0: skip it)")
    p.add_argument("--cpu", type=int, default=None, help="pin every process of the run to this CPU")
    p.add_argument("--repeat", type=int, default=1, metavar="N",
                   help="N runs one after the other, then their range and median against the target")
    ns = p.parse_args(argv)
    if ns.episodes < 1 or ns.repeat < 1:
        p.error("--episodes and --repeat must be at least 1")
    rates = []
    for i in range(ns.repeat):
        if ns.repeat > 1:
            print(f"-- run {i + 1}/{ns.repeat} ({time.strftime('%H:%M:%S')})", flush=True)
        rates.append(one_run(ns))
    if ns.repeat > 1:
        real = sorted(r for r, _ in rates)
        ratios = sorted(r / t for r, t in rates if t)
        median = statistics.median(real)
        hit = sum(r >= TARGET_CYCLES_PER_S for r in real)
        print(f"{ns.repeat} runs: {real[0]:.0f}-{real[-1]:.0f} cycles/s, median {median:.0f}; "
              f"{hit} of {ns.repeat} at or above the target {TARGET_CYCLES_PER_S:.0f}"
              + (f"; real / trivial lockstep {ratios[0]:.0%}-{ratios[-1]:.0%}" if ratios else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
