"""A REINFORCE baseline on the cell actions: each of the kicker and the receiver keeps a softmax
policy over the 35 cells (no state: the episode's situation is ignored) and follows the gradient
of the episode reward, with a running-mean baseline.

    python -m services.rl.examples.reinforce_cells [--episodes 300] [--seed 0] [--lr 0.05]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.runtime import ArgumentParser, run_cli
from services.learning import N_CELLS
from services.rl import FreeKickEnv


@dataclass
class Softmax:
    """Preferences over the cells; REINFORCE update with a baseline."""

    lr: float
    prefs: np.ndarray = field(default_factory=lambda: np.zeros(N_CELLS))

    def probs(self) -> np.ndarray:
        z = np.exp(self.prefs - self.prefs.max())
        return z / z.sum()

    def update(self, cell: int, advantage: float) -> None:
        grad = -self.probs()
        grad[cell] += 1.0
        self.prefs += self.lr * advantage * grad


def run(episodes: int = 300, seed: int = 0, lr: float = 0.05) -> list[float]:
    """Train for ``episodes`` episodes; the episode rewards in order."""
    rng = np.random.default_rng(seed)
    env = FreeKickEnv()
    policies = {pid: Softmax(lr) for pid in env.possible_agents}
    baseline, rewards = 0.0, []
    try:
        for i in range(episodes):
            env.reset(seed=seed if i == 0 else None)
            cells = {pid: int(rng.choice(N_CELLS, p=pol.probs())) for pid, pol in policies.items()}
            _, rew, _, _, _ = env.step(cells)
            r = float(rew["l1"])
            for pid, pol in policies.items():
                pol.update(cells[pid], (r - baseline) / 100.0)
            baseline += 0.05 * (r - baseline)
            rewards.append(r)
    finally:
        env.close()
    return rewards


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m services.rl.examples.reinforce_cells", description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lr", type=float, default=0.05)

    def body() -> int:
        ns = p.parse_args(argv)
        rewards = run(ns.episodes, ns.seed, ns.lr)
        half = len(rewards) // 2
        print(f"mean reward: first half {np.mean(rewards[:half]):.1f}, second half {np.mean(rewards[half:]):.1f}")
        return 0

    return run_cli("python -m services.rl.examples.reinforce_cells", body)


if __name__ == "__main__":
    raise SystemExit(main())
