"""Closed loop without the simulator: two Learners, placements from services.trainer.episode, a toy
outcome rule, weights said every 10 episodes.  Checks that the pieces fit together and learn."""

import numpy as np

from services.learning import CELL_CENTRES, Learner
from services.learning.heuristics import u1
from services.trainer.episode import sample_placement


def toy_episode(k, r, rng):
    p = sample_placement(rng)
    s = p.situation()
    a, b = k.begin_episode(s), r.begin_episode(s)
    ca, cb = CELL_CENTRES[a], CELL_CENTRES[b]
    # toy rule: the pass arrives when both chose neighbouring targets not shadowed by an opponent
    passed = np.abs(ca - cb).sum() <= 5.0 and u1(s, ca[None])[0] == 10.0
    reward = k.config.reward(passed, False)
    k.end_episode(reward)
    r.end_episode(reward)
    return passed


def test_learners_coordinate_in_closed_loop():
    k = Learner("kicker", 3, seed=1)
    r = Learner("receiver", 3, seed=2)
    rng = np.random.default_rng(0)
    said = 0
    results = []
    for ep in range(800):
        if k.config.should_say(ep):
            for m in k.weights_messages():
                r.hear_teammate(m, "l1")
            for m in r.weights_messages():
                k.hear_teammate(m, "l2")
            said += 1
        results.append(toy_episode(k, r, rng))
    assert said == 80 and k.teammate.updates == 80 and r.teammate.updates == 80
    first, last = np.mean(results[:200]), np.mean(results[-200:])
    assert last > first + 0.1, (first, last)
    assert all(np.isfinite(w) for w in k.weights if w is not None)
