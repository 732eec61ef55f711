"""The cost of authentication and access control: ``freekick train`` on the open bus
(``--insecure-bus``), with usrpwd and the ACL (the default) and on mutual TLS per role (``--tls``),
alternately in one invocation.

    python benchmarks/auth.py [--topologies embedded,router,peer] [--modes open,usrpwd,tls]
                              [--episodes 200] [--rounds 3] [--cpu N]

Each round runs every mode once per topology, the order rotated by one mode a round (open, usrpwd,
tls; then usrpwd, tls, open; ...), so that a drift of the machine's load falls on every mode alike.
Two figures per run: the trainer's ``cycles_per_s`` of ``summary.json`` (cycles of the run over its
wall time), and the CPU time of all the run's processes per cycle (their rusage), which a busy
machine disturbs less than the wall-clock rate.  It prints every run, then per topology the median
of each mode and its ratios to the open bus; the target is a rate ratio of at least 0.9.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from services.run_config import RunConfig  # noqa: E402
from services.study.launcher import TOPOLOGIES, LaunchError, TrainingConfig, run_training  # noqa: E402

MODES = ("open", "usrpwd", "tls")


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def one_run(topology: str, mode: str, episodes: int, out: Path, cpu: int | None) -> tuple[float, float]:
    """(cycles/s, CPU ms per cycle of all the run's processes) of one ``freekick train`` run on ``mode``'s bus."""
    cfg = TrainingConfig(RunConfig(episodes=episodes), out=out, topology=topology, run_id=f"bench-{topology}",
                         insecure_bus=mode == "open", tls=mode == "tls", progress=0, fresh=True, cpu=cpu,
                         timeout=600)
    before = _children_cpu()
    run_training(cfg)
    used = _children_cpu() - before
    summary = json.loads((out / "summary.json").read_text())
    return float(summary["cycles_per_s"]), 1000.0 * used / max(1, int(summary["cycles"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--topologies", default=",".join(TOPOLOGIES))
    ap.add_argument("--modes", default=",".join(MODES), help="buses to compare (open is the reference, always run)")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cpu", type=int, default=None, help="pin every run to this CPU")
    ns = ap.parse_args(argv)
    topologies = [t.strip() for t in ns.topologies.split(",") if t.strip()]
    given = [m.strip() for m in ns.modes.split(",") if m.strip()]
    modes = [m for m in MODES if m == "open" or m in given]
    bad = [t for t in topologies if t not in TOPOLOGIES] + [m for m in given if m not in MODES]
    if bad or ns.episodes < 1 or ns.rounds < 1:
        print(f"auth.py: error: topologies among {', '.join(TOPOLOGIES)}, modes among {', '.join(MODES)}, "
              "--episodes and --rounds >= 1", file=sys.stderr)
        return 2

    rates: dict[tuple[str, str], list[float]] = {(t, m): [] for t in topologies for m in modes}
    cpus: dict[tuple[str, str], list[float]] = {(t, m): [] for t in topologies for m in modes}
    failures = 0
    with tempfile.TemporaryDirectory(prefix="fk-bench-auth-") as tmp:
        for r in range(ns.rounds):
            for topology in topologies:
                for mode in modes[r % len(modes):] + modes[:r % len(modes)]:   # rotated by one mode a round
                    try:
                        rate, cpu_ms = one_run(topology, mode, ns.episodes, Path(tmp) / f"{topology}-{mode}", ns.cpu)
                    except LaunchError as exc:   # counted, not fatal: the medians are over the runs that ran
                        failures += 1
                        print(f"round {r + 1} {topology:8s} {mode:6s} FAILED: {str(exc)[:300]}", flush=True)
                        continue
                    rates[(topology, mode)].append(rate)
                    cpus[(topology, mode)].append(cpu_ms)
                    print(f"round {r + 1} {topology:8s} {mode:6s} {rate:7.0f} cycles/s  {cpu_ms:6.3f} CPU ms/cycle",
                          flush=True)
    print(f"\n{ns.episodes} episodes a run, {ns.rounds} runs per topology and mode; medians, ratio to the open bus:")
    worst = float("inf")
    for topology in topologies:
        if not all(rates[(topology, m)] for m in modes):
            print(f"  {topology:8s} no result in one of the modes")
            continue
        med = {m: statistics.median(rates[(topology, m)]) for m in modes}
        cpu = {m: statistics.median(cpus[(topology, m)]) for m in modes}
        for m in modes:
            ratio = med[m] / med["open"] if med["open"] > 0 else float("nan")
            if m != "open":
                worst = min(worst, ratio)
            print(f"  {topology:8s} {m:6s} {med[m]:7.0f} cycles/s  ratio {ratio:.3f}   "
                  f"{cpu[m]:.3f} CPU ms/cycle  ratio {cpu[m] / cpu['open']:.3f}")
    print(f"worst rate ratio {worst:.3f} (target >= 0.900): {'met' if worst >= 0.9 else 'NOT met'}; "
          f"{failures} failed runs")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
