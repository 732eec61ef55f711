"""The examples of services/rl/examples, each on a few episodes.  The paper's learner written
against the env plays the very episodes of ``freekick train`` at the same seed (the 300-episode
comparison is in docs/env.md)."""

from __future__ import annotations

from services.rl.examples import paper_learner, random_policy, reinforce_cells


def test_random_policy_both_levels():
    assert sum(random_policy.run(episodes=3, level="cells", seed=1).values()) == 3
    assert sum(random_policy.run(episodes=2, level="low", seed=1).values()) == 2


def test_reinforce_baseline_runs():
    rewards = reinforce_cells.run(episodes=5, seed=2)
    assert len(rewards) == 5 and set(rewards) <= {-30.0, 5.0, 100.0}


def test_paper_learner_plays_the_episodes_of_freekick_train():
    env_rows = paper_learner.run(episodes=8, experiment=1, seed=4)
    train = paper_learner.train_rows(episodes=8, experiment=1, seed=4)
    assert env_rows == train
