"""Property checks (hypothesis) of the protocol and rival building blocks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from featsel.rivals.cfs import symmetrical_uncertainty
from featsel.rivals.consistency import Consistency
from featsel.rivals.discretize import mdl_cut_points
from featsel.weka import JavaRandom, weka_cv_folds

labels = st.lists(st.integers(0, 3), min_size=10, max_size=80)


@settings(max_examples=40, deadline=None)
@given(labels, st.integers(2, 10), st.integers(-5, 1000))
def test_folds_partition_rows(y, folds, seed):
    y = np.array(y)
    out = weka_cv_folds(y, folds, seed)
    tests = np.concatenate([t for _, t in out])
    assert sorted(tests.tolist()) == list(range(len(y)))
    sizes = [len(t) for _, t in out]
    assert max(sizes) - min(sizes) <= 1 and sizes == sorted(sizes, reverse=True)
    for train, test in out:
        assert sorted(np.concatenate([train, test]).tolist()) == list(range(len(y)))


@settings(max_examples=60, deadline=None)
@given(st.integers(-(2 ** 40), 2 ** 40), st.integers(1, 10 ** 9))
def test_next_int_in_range(seed, n):
    r = JavaRandom(seed)
    for _ in range(5):
        assert 0 <= r.next_int(n) < n
    assert 0.0 <= r.next_double() < 1.0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 9), st.integers(0, 2)), min_size=5, max_size=80))
def test_mdl_cuts_are_midpoints_inside_the_range(pairs):
    x = np.array([p[0] for p in pairs], dtype=float) / 3.0
    y = np.array([p[1] for p in pairs])
    cuts = mdl_cut_points(x, y, 3)
    assert cuts == sorted(cuts) and len(set(cuts)) == len(cuts)
    vals = np.unique(x)
    mids = set(((vals[:-1] + vals[1:]) / 2.0).tolist())
    assert all(c in mids for c in cuts)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 2)), min_size=2, max_size=60))
def test_symmetrical_uncertainty_bounds_and_symmetry(pairs):
    t = np.zeros((4, 3))
    for a, b in pairs:
        t[a, b] += 1
    su = symmetrical_uncertainty(t)
    assert -1e-12 <= su <= 1 + 1e-12
    assert abs(su - symmetrical_uncertainty(t.T)) < 1e-12


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10 ** 6))
def test_consistency_never_drops_when_features_are_added(seed):
    rng = np.random.default_rng(seed)
    n = 60
    y = rng.integers(0, 2, n)
    X = rng.normal(size=(n, 4)) + y[:, None] * rng.uniform(0, 2, 4)
    ev = Consistency(X, y, 2)
    order = rng.permutation(4)
    merits = [ev.merit(set(order[:k].tolist())) for k in range(5)]
    assert all(b >= a - 1e-12 for a, b in zip(merits, merits[1:], strict=False))
    assert abs(merits[0] - max(np.bincount(y)) / n) < 1e-12  # empty set: the majority-class fraction
