"""DistributionSelector and its class-conditional variant: estimator contract, step-4 rules, paper counts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.utils.estimator_checks import check_estimator

from featsel.errors import FeatselInputError
from featsel.io import load_dataset
from featsel.kde import pairwise_mse
from featsel.selector import (
    ClassConditionalDistributionSelector,
    DistributionSelector,
    removal_order,
)

# ----------------------------------------------------------------- estimator contract


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.SkipTestWarning")  # array-API check needs SCIPY_ARRAY_API
@pytest.mark.parametrize("est", [DistributionSelector(), ClassConditionalDistributionSelector()],
                         ids=lambda e: type(e).__name__)
def test_check_estimator_passes(est):
    results = check_estimator(est, on_fail=None)
    failed = [(r["check_name"], repr(r["exception"])[:200]) for r in results if r["status"] == "failed"]
    assert len(results) > 40
    assert failed == []


def test_fitted_attributes_are_consistent_on_sonar():
    X, _, names = load_dataset("sonar")
    sel = DistributionSelector(threshold=0.05).fit(X)
    n = X.shape[1]
    assert sel.grid_.shape == (256,) and sel.pdfs_.shape == (n, 256)
    # each PDF is a density on [0, 1]: integrates to about 1 (a little mass lies beyond the ends)
    mass = np.trapezoid(sel.pdfs_, sel.grid_, axis=1)
    assert np.all((mass > 0.8) & (mass < 1.0 + 1e-9))
    D = pairwise_mse(sel.pdfs_)
    iu = np.triu_indices(n, 1)
    assert len(sel.similar_pairs_) == int((D[iu] <= 0.05).sum())
    i, j = sel.similar_pairs_.T
    np.testing.assert_allclose(sel.pair_mse_, D[i, j])
    np.testing.assert_array_equal(sel.counters_, ((D <= 0.05).sum(1) - 1))
    assert sorted(sel.removed_.tolist() + np.flatnonzero(sel.support_).tolist()) == list(range(n))
    assert np.array_equal(sel.get_support(), sel.support_)
    kept = np.flatnonzero(sel.support_)
    # no two kept features are similar (all three rules guarantee it)
    assert np.all(D[np.ix_(kept, kept)][np.triu_indices(len(kept), 1)] > 0.05)
    assert sel.transform(X).shape == (X.shape[0], len(kept))


def test_fit_is_deterministic_and_order_of_rows_irrelevant():
    X, _, _ = load_dataset("ionosphere")
    a = DistributionSelector(threshold=0.03).fit(X)
    b = DistributionSelector(threshold=0.03).fit(X[::-1])
    np.testing.assert_array_equal(a.removed_, b.removed_)
    np.testing.assert_array_equal(a.counters_, b.counters_)


# ----------------------------------------------------------------- constant features


def test_constant_feature_rule_on_ionosphere():
    X, _, names = load_dataset("ionosphere")
    assert names[1] == "f2" and np.ptp(X[:, 1]) == 0
    sel = DistributionSelector(threshold=1e-9).fit(X)
    assert sel.constant_.tolist() == [k == 1 for k in range(34)]
    assert sel.removed_[0] == 1 and not sel.support_[1]
    assert sel.counters_[1] == 0 and np.all(sel.pdfs_[1] == 0) and sel.bandwidths_[1] == 0
    assert not np.any(sel.similar_pairs_ == 1)


def test_all_constant_features_is_an_input_error():
    with pytest.raises(FeatselInputError, match="all 3 features are constant"):
        DistributionSelector().fit(np.ones((10, 3)))


def test_duplicated_feature_is_removed_keeping_the_first():
    rng = np.random.default_rng(0)
    a = rng.normal(size=200)
    X = np.column_stack([a, rng.exponential(size=200), 3 * a - 2])  # column 2 = affine copy of 0
    sel = DistributionSelector(threshold=1e-12).fit(X)
    assert sel.similar_pairs_.tolist() == [[0, 2]]
    assert sel.pair_mse_[0] < 1e-20
    assert sel.removed_.tolist() == [2]
    sel = DistributionSelector(threshold=1e-12, tie_break="first").fit(X)
    assert sel.removed_.tolist() == [0]


# ----------------------------------------------------------------- step-4 rules on hand-made graphs

CHAIN = ([0, 1, 2, 3], [1, 2, 3, 4], [0.1, 0.3, 0.2, 0.4])  # path 0-1-2-3-4, counters 1 2 2 2 1


@pytest.mark.parametrize(
    "rule, tie_break, expected",
    [
        ("recount", "last", [3, 1]),     # tie {1,2,3}: 3; then 0-1-2 has 1 as the hub
        ("recount", "first", [1, 3]),
        ("recount", "closest", [1, 3]),  # mean MSE: 1 -> 0.2, 2 -> 0.25, 3 -> 0.3
        ("static", "last", [3, 2, 1]),   # visit 3, 2, 1, 4, 0; 2 and 1 still have kept partners
        ("static", "first", [1, 2, 3]),
        ("pairwise", "last", [1, 3]),    # pairs by MSE: (0,1)->1, (2,3)->3, (1,2) and (3,4) settled
        ("pairwise", "first", [1, 2, 3]),
    ],
)
def test_removal_rules_on_a_chain(rule, tie_break, expected):
    assert removal_order(5, *CHAIN, rule=rule, tie_break=tie_break).tolist() == expected


def test_star_with_a_tail_and_the_chain_difference():
    # star 0-{1,2,3} plus 3-4-5: counters 3,1,1,2,2,1. Both rules remove the hub 0, then 4 (a tie
    # with 3 at counter 2, broken towards the later column); 3 and 5 are then free.
    i, j = [0, 0, 0, 3, 4], [1, 2, 3, 4, 5]
    m = [0.1] * 5
    assert removal_order(6, i, j, m, rule="recount").tolist() == [0, 4]
    assert removal_order(6, i, j, m, rule="static").tolist() == [0, 4]
    # on the chain, recount keeps 3 features and static only 2: static does not notice that
    # removing 3 left 2 with a single partner
    assert 5 - len(removal_order(5, *CHAIN, rule="recount")) == 3
    assert 5 - len(removal_order(5, *CHAIN, rule="static")) == 2


def test_exclude_and_empty_graphs():
    assert removal_order(3, [], [], []).tolist() == []
    assert removal_order(3, [0], [1], [0.1], exclude=[False, True, False]).tolist() == []
    with pytest.raises(ValueError, match="unknown removal rule"):
        removal_order(3, [0], [1], [0.1], rule="greedy")


def _random_graph(n, edges):
    pairs = sorted({(min(a, b), max(a, b)) for a, b in edges if a != b and a < n and b < n})
    i = np.array([p[0] for p in pairs], dtype=np.int64)
    j = np.array([p[1] for p in pairs], dtype=np.int64)
    m = np.array([((a * 7 + b * 13) % 11) / 10 for a, b in pairs])
    return i, j, m


@settings(max_examples=80, deadline=None)
@given(n=st.integers(2, 12),
       edges=st.lists(st.tuples(st.integers(0, 11), st.integers(0, 11)), max_size=40),
       tie_break=st.sampled_from(["last", "first", "closest"]))
def test_rules_leave_no_similar_pair_and_static_equals_order_free_pairwise(n, edges, tie_break):
    i, j, m = _random_graph(n, edges)
    for rule in ("recount", "static", "pairwise"):
        removed = removal_order(n, i, j, m, rule=rule, tie_break=tie_break)
        assert len(set(removed.tolist())) == len(removed)
        kept = np.ones(n, dtype=bool)
        kept[removed] = False
        assert not np.any(kept[i] & kept[j]), "a similar pair survived"
        # only features that are in some similar pair are ever removed
        for f in removed:
            assert np.any((i == f) | (j == f))
        np.testing.assert_array_equal(removed, removal_order(n, i, j, m, rule=rule, tie_break=tie_break))
    # order-free pairwise reading: remove the higher-priority member of every pair
    counters = np.bincount(np.concatenate([i, j]), minlength=n)
    static = removal_order(n, i, j, m, rule="static", tie_break=tie_break)
    if tie_break != "closest" and len(i):
        sign = 1 if tie_break == "last" else -1
        prio = {f: (counters[f], sign * f) for f in range(n)}
        losers = {a if prio[a] > prio[b] else b for a, b in zip(i.tolist(), j.tolist(), strict=True)}
        assert set(static.tolist()) == losers


def test_recount_removes_the_feature_with_most_kept_partners_each_step():
    rng = np.random.default_rng(3)
    n = 15
    pairs = [(a, b) for a, b in itertools.combinations(range(n), 2) if rng.random() < 0.3]
    i, j = map(np.array, zip(*pairs, strict=True))
    m = rng.random(len(i))
    removed = removal_order(n, i, j, m, rule="recount", tie_break="last")
    alive = np.ones(n, dtype=bool)
    for f in removed:
        deg = np.array([np.sum(alive[j[i == v]]) + np.sum(alive[i[j == v]]) if alive[v] else -1 for v in range(n)])
        assert deg[f] == deg.max() > 0 and f == np.flatnonzero(deg == deg.max())[-1]
        alive[f] = False


# ----------------------------------------------------------------- parameters


@pytest.mark.parametrize(
    "params, match",
    [
        ({"threshold": -0.1}, "threshold must be a finite number >= 0"),
        ({"threshold": float("nan")}, "threshold"),
        ({"threshold": "0.1"}, "threshold"),
        ({"bandwidth": "wide"}, "bandwidth must be"),
        ({"bandwidth": 0.0}, "bandwidth must be"),
        ({"grid_size": 1}, "grid_size must be an int >= 2"),
        ({"grid_size": 10.5}, "grid_size"),
        ({"removal": "greedy"}, "removal must be one of"),
        ({"tie_break": "random"}, "tie_break must be one of"),
        ({"n_keep": 0}, "n_keep must be at least 1"),
        ({"n_keep": 1.5}, "n_keep must be an int >= 1 or a float in"),
        ({"n_keep": 7}, "n_keep=7 exceeds the number of features"),
    ],
)
def test_bad_parameters_raise_with_a_message(params, match):
    X = np.random.default_rng(0).random((20, 6))
    with pytest.raises(ValueError, match=match):
        DistributionSelector(**params).fit(X)


@pytest.mark.parametrize("removal", ["recount", "static", "pairwise"])
def test_n_keep_keeps_exactly_that_many(removal):
    X, _, _ = load_dataset("sonar")
    for k in (1, 5, 14, 30, 60):
        sel = DistributionSelector(n_keep=k, removal=removal).fit(X)
        assert sel.support_.sum() == k
    sel = DistributionSelector(n_keep=0.25, removal=removal).fit(X)
    assert sel.support_.sum() == 15
    X, _, _ = load_dataset("ionosphere")  # 33 non-constant features
    assert DistributionSelector(n_keep=34).fit(X).support_.sum() == 33


def test_n_keep_matches_the_threshold_it_reports():
    X, _, _ = load_dataset("sonar")
    sel = DistributionSelector(n_keep=14).fit(X)
    again = DistributionSelector(threshold=sel.threshold_).fit(X)
    assert again.support_.sum() <= 14
    np.testing.assert_array_equal(sel.similar_pairs_, again.similar_pairs_)


# ----------------------------------------------------------------- the paper's counts

PAPER = {"ionosphere": 12, "ecoli": 6, "sonar": 14}
# epsilon (default rule 'recount', tie-break 'last', scott, G=256) that gives the paper's count
PAPER_EPS = {"ionosphere": 0.024, "ecoli": 0.1, "sonar": 0.08}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_feature_counts_are_reached(name):
    X, _, _ = load_dataset(name)
    sel = DistributionSelector(threshold=PAPER_EPS[name]).fit(X)
    assert sel.support_.sum() == PAPER[name]
    for removal in ("recount", "static", "pairwise"):
        found = DistributionSelector(n_keep=PAPER[name], removal=removal).fit(X)
        check = DistributionSelector(threshold=found.threshold_, removal=removal).fit(X)
        assert check.support_.sum() == PAPER[name], (name, removal, found.threshold_)


# ----------------------------------------------------------------- class-conditional variant


def test_class_conditional_with_one_class_equals_unsupervised():
    X, _, _ = load_dataset("sonar")
    a = DistributionSelector(threshold=0.05).fit(X)
    b = ClassConditionalDistributionSelector(threshold=0.05).fit(X, np.zeros(len(X)))
    np.testing.assert_array_equal(a.removed_, b.removed_)
    np.testing.assert_allclose(a.pair_mse_, b.pair_mse_, rtol=1e-10)
    assert b.pdfs_.shape == (1, 60, 256)


@pytest.mark.parametrize("class_weight", ["uniform", "prior"])
def test_class_conditional_mse_is_the_weighted_mean_of_per_class_mse(class_weight):
    X, y, _ = load_dataset("ecoli")
    sel = ClassConditionalDistributionSelector(threshold=1.0, class_weight=class_weight).fit(X, y)
    assert list(sel.classes_) == sorted(set(y))
    w = sel.class_weights_
    if class_weight == "prior":
        np.testing.assert_allclose(w, [np.mean(y == c) for c in sel.classes_])
    else:
        np.testing.assert_allclose(w, 1 / 8)
    combined = sum(wc * pairwise_mse(sel.pdfs_[c]) for c, wc in enumerate(w))
    i, j = sel.similar_pairs_.T
    np.testing.assert_allclose(sel.pair_mse_, combined[i, j], rtol=1e-9)
    iu = np.triu_indices(7, 1)
    assert len(i) == int((combined[iu] <= 1.0).sum())
    # imL and imS have 2 rows; lip/chg are constant in most classes: fallback bandwidths are positive
    assert np.all(sel.bandwidths_ > 0)


def test_class_conditional_requires_y():
    X, _, _ = load_dataset("ecoli")
    with pytest.raises(ValueError, match="requires y"):
        ClassConditionalDistributionSelector().fit(X)


def test_n_keep_search_for_many_features_brackets_epsilon(monkeypatch):
    # above _ALL_PAIRS_LIMIT the search samples pairs and widens epsilon instead of holding all pairs
    import featsel.selector as mod

    X, _, _ = load_dataset("sonar")
    monkeypatch.setattr(mod, "_ALL_PAIRS_LIMIT", 10)
    for k in (3, 14, 40):
        sel = DistributionSelector(n_keep=k).fit(X)
        assert sel.support_.sum() == k
        assert np.all(sel.pair_mse_ <= sel.threshold_)
        assert DistributionSelector(threshold=sel.threshold_).fit(X).support_.sum() <= k


def _recount_reference(n, i, j, tie_break):
    """'recount' as written in docs/featsel.md: one argmax over all features per removal."""
    live = np.bincount(np.r_[i, j], minlength=n).astype(int)
    nbrs = [[] for _ in range(n)]
    for a, b in zip(i, j, strict=True):
        nbrs[a].append(b)
        nbrs[b].append(a)
    out = []
    while live.max() > 0:
        top = np.flatnonzero(live == live.max())
        f = int(top[-1] if tie_break == "last" else top[0])
        out.append(f)
        live[f] = -1
        for g in nbrs[f]:
            if live[g] > 0:
                live[g] -= 1
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 40), density=st.floats(0.0, 1.0),
       tie_break=st.sampled_from(["last", "first"]))
def test_recount_by_rounds_equals_the_one_at_a_time_rule(seed, n, density, tie_break):
    rng = np.random.default_rng(seed)
    iu = np.array(np.triu_indices(n, 1))
    pick = rng.random(iu.shape[1]) < density
    i, j = iu[0][pick], iu[1][pick]
    got = removal_order(n, i, j, rng.random(len(i)), tie_break=tie_break)
    assert got.tolist() == _recount_reference(n, i, j, tie_break)
