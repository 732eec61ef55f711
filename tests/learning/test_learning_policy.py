import numpy as np
import pytest

from services.learning import EXPERIMENTS, Learner, Situation
from services.learning.experiments import DEFAULT_CONFIG, get_experiment
from services.learning.policy import boltzmann, log_prob, softmax_probs, update


def _random_problem(rng, n_h=5):
    U = rng.uniform(0, 10, (35, n_h))
    w = rng.uniform(-40, 60, n_h)
    return U, w


def test_update_equals_eps_r_grad_log_pi_finite_differences():
    rng = np.random.default_rng(0)
    for _ in range(10):
        U, w = _random_problem(rng)
        pi = boltzmann(U, w, 10.0)
        a = int(rng.integers(35))
        r = float(rng.choice([-30.0, 5.0, 100.0]))
        dw = update(U, pi, a, r, eps=0.1, temperature=10.0)
        h = 1e-5
        grad = np.array([(log_prob(U, w + h * e, a) - log_prob(U, w - h * e, a)) / (2 * h) for e in np.eye(5)])
        assert dw == pytest.approx(0.1 * r * grad, rel=1e-5, abs=1e-8)


def test_update_sign_moves_probability_of_chosen_action():
    rng = np.random.default_rng(1)
    U, w = _random_problem(rng)
    pi = boltzmann(U, w)
    a = int(np.argmin(pi))
    for r, direction in ((100.0, 1), (-30.0, -1)):
        w2 = w + update(U, pi, a, r)
        assert direction * (boltzmann(U, w2)[a] - pi[a]) > 0


def test_softmax_stable_for_huge_weights():
    U = np.random.default_rng(2).uniform(0, 10, (35, 4))
    for w in (np.full(4, 1e6), np.full(4, -1e6), np.array([1e300, 0, 0, 0])):
        pi = boltzmann(U, w)
        assert np.all(np.isfinite(pi)) and pi.sum() == pytest.approx(1.0) and pi.min() >= 0.0
    assert softmax_probs(np.array([1000.0, 1000.0])) == pytest.approx([0.5, 0.5])
    with pytest.raises(ValueError):
        softmax_probs(np.array([np.inf, 0.0]))


def test_boltzmann_temperature_and_energy_sign():
    U = np.array([[10.0], [0.0]])
    w = np.array([1.0])
    # pi(a) ∝ exp(sum w U / T): U=10 with w=1 at T=10 is e times as likely as U=0
    pi = boltzmann(U, w, 10.0)
    assert pi[0] / pi[1] == pytest.approx(np.e)


def test_experiment_table():
    assert EXPERIMENTS[1].kicker == (1, 2, 3, 4) and not EXPERIMENTS[1].uses_u5("receiver")
    assert EXPERIMENTS[2].uses_u5("kicker") and EXPERIMENTS[2].uses_u5("receiver")
    assert EXPERIMENTS[3].kicker == (1, 2, 3) and EXPERIMENTS[3].receiver == (2, 3, 4)
    assert EXPERIMENTS[4].kicker == (1, 2, 3, 5) and EXPERIMENTS[4].receiver == (2, 3, 4, 5)
    with pytest.raises(ValueError):
        get_experiment(5)
    c = DEFAULT_CONFIG
    assert (c.eps, c.temperature, c.episodes, c.max_cycles, c.say_period) == (0.1, 10.0, 2000, 50, 10)
    assert (c.reward(False, False), c.reward(True, False), c.reward(True, True)) == (-30.0, 5.0, 100.0)
    assert c.reward(False, True) == -30.0
    assert [c.should_say(e) for e in (0, 1, 9, 10, 20)] == [True, False, False, True, True]


SIT = Situation(kicker=(28.0, 3.0), receiver=(40.0, 8.0), opponents=[(51.0, 1.0), (44.0, 2.0)])


def test_learner_initial_weights_seeded_and_in_range():
    a, b = Learner("kicker", 1, seed=7), Learner("kicker", 1, seed=7)
    assert a.weights == b.weights
    assert all(10.0 <= w <= 30.0 for w in a.weights[:4]) and a.weights[4] is None
    k3 = Learner("kicker", 3, seed=1)
    assert k3.weights[3] is None and k3.weights[4] is None
    r4 = Learner("receiver", 4, seed=1)
    assert r4.weights[0] is None and r4.weights[4] is not None


def test_learner_episode_update_matches_rule():
    k = Learner("kicker", 2, seed=3)
    w0 = np.array(k.weights)
    cell = k.begin_episode(SIT)
    d = k.decision
    assert d.cell == cell and d.U.shape == (35, 5) and d.predicted_teammate is not None
    assert d.pi == pytest.approx(k.policy(SIT))
    dw = k.end_episode(100.0)
    expected = 0.1 * 100.0 / 10.0 * (d.U[cell] - d.pi @ d.U)
    assert dw == pytest.approx(expected)
    assert np.array(k.weights) == pytest.approx(w0 + expected)
    assert k.end_episode(100.0) is None  # no pending decision -> no second update
    assert k.episodes == 1


def test_learner_sampling_follows_policy():
    k = Learner("receiver", 1, seed=0, weights=[1.0, 2.0, 0.5, 3.0, None])
    pi = k.policy(SIT)
    rng = np.random.default_rng(5)
    counts = np.bincount([k.begin_episode(SIT, rng) for _ in range(3000)], minlength=35)
    assert np.abs(counts / 3000 - pi).max() < 0.04


def test_learner_u5_column_uses_teammate_prediction():
    k = Learner("kicker", 4, seed=0)
    k.begin_episode(SIT)
    d = k.decision
    pred = k.teammate.predict(SIT)
    from services.learning.cells import CELL_CENTRES
    from services.learning.heuristics import u5
    assert d.predicted_teammate == pred
    assert d.U[:, -1] == pytest.approx(u5(CELL_CENTRES[pred]))


def test_learning_improves_reward_on_toy_problem():
    """Fixed situation, reward 100 only for the receiver's own cell: its probability rises."""
    from services.learning.cells import cell_of

    k = Learner("kicker", 1, seed=11)
    good = cell_of(40.0, 8.0)
    p0 = k.policy(SIT)[good]
    for _ in range(300):
        c = k.begin_episode(SIT)
        k.end_episode(100.0 if c == good else -30.0)
    assert k.policy(SIT)[good] > p0 + 0.2


def test_learner_state_round_trip_and_validation():
    import json

    k = Learner("kicker", 4, seed=3)
    k.begin_episode(SIT)
    k.end_episode(5.0)
    k.teammate.restore([None, 1.0, 2.0, 3.0])
    st = json.loads(json.dumps(k.state_dict()))
    k2 = Learner("kicker", 4, seed=99)
    k2.load_state_dict(st)
    assert k2.weights == k.weights and k2.teammate.weights == k.teammate.weights and k2.episodes == 1
    assert k2.teammate.known
    assert k2.policy(SIT) == pytest.approx(k.policy(SIT))
    with pytest.raises(ValueError):
        Learner("receiver", 4).load_state_dict(st)
    with pytest.raises(ValueError):
        k2.teammate.restore([1.0, 1.0, 2.0, 3.0])  # the receiver does not use U1 in exp 4
    with pytest.raises(ValueError):
        k2.set_weights([1.0, float("nan"), 1.0, 1.0, 1.0])
    k3 = Learner("kicker", 3, weights=[1.0, 2.0, 3.0, None, None])
    assert k3.weights == [1.0, 2.0, 3.0, None, None]
