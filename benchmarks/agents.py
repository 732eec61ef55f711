"""Each role's Python cost per cycle, hot: decode + decide + encode, no zenoh.

    python benchmarks/agents.py [--episodes 300] [--experiment 1] [--fullstate] [--repeat 3]

Plays an in-process game (services/study/offline_game.py: the real trainer and agents on the server's
Simulation, every message through the wire codecs) and prints, per role, the microseconds per cycle
spent in ``decode(sense) -> act -> encode(cmd)`` (the trainer: ``decode(look) -> on_look -> encode``),
the best of ``--repeat`` games.  In a real run each of these processes also pays zenoh's receive and
send and a cold cache, about 100 us per cycle more (docs/benchmarks.md), so these figures are the
part a faster agent can win back, not the whole per-process cost.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.study.offline_game import ROLES, play_game  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmarks/agents.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--experiment", type=int, default=1, choices=(1, 2, 3, 4))
    ap.add_argument("--fullstate", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ns = ap.parse_args(argv)
    if ns.episodes < 1 or ns.repeat < 1:
        ap.error("--episodes and --repeat must be at least 1")
    best: dict[str, float] = {}
    for i in range(ns.repeat):
        t0 = time.perf_counter()
        r = play_game(episodes=ns.episodes, experiment=ns.experiment, fullstate=ns.fullstate, seed=i)
        wall = time.perf_counter() - t0
        per = {k: v / r.cycles * 1e6 for k, v in r.seconds.items()}
        for k, v in per.items():
            best[k] = min(best.get(k, v), v)
        print(f"game {i + 1}: {r.episodes} episodes, {r.cycles} cycles in {wall:.2f} s; us/cycle "
              + " ".join(f"{k}={per[k]:.1f}" for k in ROLES), flush=True)
    print(f"best of {ns.repeat} (experiment {ns.experiment}{', fullstate' if ns.fullstate else ''}), "
          "us per cycle, decode + decide + encode:")
    for k in ROLES:
        print(f"  {k:9s} {best[k]:6.1f}")
    print(f"  {'total':9s} {sum(best.values()):6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
