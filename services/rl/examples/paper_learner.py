"""The paper's learner (services.learning.Learner: heuristics U1..U4, Boltzmann choice over the 35
cells, the policy-gradient update) written against the env at the cell level, for the kicker and
the receiver.  It is seeded as ``freekick train`` seeds its learners (the same initial weights and
the same per-episode draws, services.players.learning_player.learner_seed / cell_rng) and decides
from the env's ``infos["situation"]`` (the agent's world model at "go", what the built-in learner
decides from), so the episodes it plays are those of ``freekick train`` at the same seed.

    python -m services.rl.examples.paper_learner [--episodes 300] [--experiment 1] [--seed 0] [--compare]

``--compare`` also runs ``freekick train`` with the same experiment, seed and episodes and prints
both pass rates.  Experiments 1 and 3 only: in 2 and 4 the heuristic U5 needs the teammate's said
weights, and the env's cell-level agents say their built-in learner's weights, not these.
"""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path

from common.runtime import ArgumentParser, run_cli
from services.learning import Learner, get_experiment
from services.players.learning_player import cell_rng, learner_seed
from services.rl import FreeKickEnv

ROLE = {"l1": "kicker", "l2": "receiver"}
TEAMMATE = {"l1": "l2", "l2": "l1"}


def run(episodes: int = 300, experiment: int = 1, seed: int = 0, trial: int = 0) -> list[dict]:
    """Learn for ``episodes`` episodes; one dict per episode (episode, outcome, pass, shot, cells)."""
    exp = get_experiment(experiment)
    if any(exp.uses_u5(r) for r in ROLE.values()):
        raise ValueError(f"experiment {experiment} uses U5 (the teammate's said weights): use 1 or 3")
    learners = {pid: Learner(role, exp, seed=learner_seed(seed, trial, role), teammate_id=TEAMMATE[pid])
                for pid, role in ROLE.items()}
    env = FreeKickEnv(experiment=experiment, seed=seed, trial=trial)
    rows = []
    try:
        for i in range(episodes):
            _, infos = env.reset(seed=seed if i == 0 else None)
            ep = infos["l1"]["episode"]
            cells = {pid: lr.begin_episode(infos[pid]["situation"], rng=cell_rng(seed, trial, ROLE[pid], ep))
                     for pid, lr in learners.items()}
            _, rewards, _, _, infos = env.step(cells)
            for pid, lr in learners.items():
                lr.end_episode(rewards[pid])
            info = infos["l1"]
            rows.append({"episode": ep, "outcome": info["outcome"], "pass": info["pass"], "shot": info["shot"],
                         "kicker_cell": cells["l1"], "receiver_cell": cells["l2"]})
    finally:
        env.close()
    return rows


def train_rows(episodes: int, experiment: int, seed: int, trial: int = 0) -> list[dict]:
    """The episodes of ``freekick train`` with the same parameters (its episodes.csv)."""
    from services.run_config import RunConfig
    from services.study.launcher import TrainingConfig, run_training

    with tempfile.TemporaryDirectory(prefix="freekick-compare-") as tmp:
        cfg = TrainingConfig(run=RunConfig(experiment=experiment, episodes=episodes, trial=trial, seed=seed),
                             out=Path(tmp), progress=0, timeout=max(120.0, episodes * 2.0))
        out = run_training(cfg)
        with open(out / "episodes.csv", newline="") as f:
            return [{"episode": int(r["episode"]), "outcome": r["outcome"], "pass": int(r["pass"]),
                     "shot": int(r["shot"]), "kicker_cell": int(r["kicker_cell"]) if r["kicker_cell"] else None,
                     "receiver_cell": int(r["receiver_cell"]) if r["receiver_cell"] else None}
                    for r in csv.DictReader(f)]


def rate(rows: list[dict], key: str) -> float:
    return sum(r[key] for r in rows) / len(rows) if rows else 0.0


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m services.rl.examples.paper_learner", description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--experiment", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--compare", action="store_true", help="also run freekick train and compare")

    def body() -> int:
        ns = p.parse_args(argv)
        rows = run(ns.episodes, ns.experiment, ns.seed)
        print(f"env + paper learner: {len(rows)} episodes, pass {rate(rows, 'pass'):.1%}, score {rate(rows, 'shot'):.1%}")
        if ns.compare:
            ref = train_rows(ns.episodes, ns.experiment, ns.seed)
            same = sum(a == b for a, b in zip(rows, ref, strict=False))
            print(f"freekick train:      {len(ref)} episodes, pass {rate(ref, 'pass'):.1%}, score {rate(ref, 'shot'):.1%}; "
                  f"{same} of {len(rows)} episodes identical (outcome, pass, shot, both cells)")
        return 0

    return run_cli("python -m services.rl.examples.paper_learner", body)


if __name__ == "__main__":
    raise SystemExit(main())
