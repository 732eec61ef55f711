"""A random policy on the free-kick env: every agent samples its action space.

    python -m services.rl.examples.random_policy [--episodes 20] [--level cells|low] [--seed 0]
"""

from __future__ import annotations

from collections import Counter

from common.runtime import ArgumentParser, run_cli
from services.rl import FreeKickEnv


def run(episodes: int = 20, level: str = "cells", seed: int = 0) -> Counter[str]:
    """Play ``episodes`` episodes with random actions; the judge's outcomes counted."""
    env = FreeKickEnv(action_level=level)
    outcomes: Counter[str] = Counter()
    try:
        for i in range(episodes):
            env.reset(seed=seed if i == 0 else None)
            for pid in env.agents:
                env.action_space(pid).seed(seed + i * 10 + int(pid[1:]))
            while env.agents:
                actions = {pid: env.action_space(pid).sample() for pid in env.agents}
                _, _, _, _, infos = env.step(actions)
            outcomes[infos["l1"]["outcome"] or "ABORTED"] += 1
    finally:
        env.close()
    return outcomes


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m services.rl.examples.random_policy", description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--level", choices=("cells", "low"), default="cells")
    p.add_argument("--seed", type=int, default=0)

    def body() -> int:
        ns = p.parse_args(argv)
        print(dict(run(ns.episodes, ns.level, ns.seed)))
        return 0

    return run_cli("python -m services.rl.examples.random_policy", body)


if __name__ == "__main__":
    raise SystemExit(main())
