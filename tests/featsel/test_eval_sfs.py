"""The SFS-entropy criterion on a hand-computed tiny case, and the forward search's choices."""

from __future__ import annotations

import math

import numpy as np
import pytest

from featsel.rivals.sfs_entropy import SFSEntropy, entropy_criterion


def _h(s: float) -> float:
    return s * math.log(s) + (1 - s) * math.log(1 - s)


def test_entropy_three_points_by_hand():
    # one feature, values 0, 1, 2 -> scaled 0, .5, 1; distances .5, 1, .5; mean 2/3
    # alpha = ln 2 / (2/3); S = 2**(-0.75) for d = .5 and 2**(-1.5) for d = 1
    X = np.array([[0.0, 5.0], [1.0, 7.0], [2.0, 5.0]])
    expected = -(2 * _h(2 ** -0.75) + _h(2 ** -1.5))
    assert entropy_criterion(X, [0], alpha="subset") == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(1.99989, abs=1e-5)  # 2 * 0.675135 + 0.649622


def test_entropy_two_features_by_hand():
    # points (0,0), (1,0), (0,1) after range scaling: distances 1, 1, sqrt 2
    X = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 10.0]])
    mean = (2 + math.sqrt(2)) / 3
    alpha = math.log(2) / mean
    s1, s2 = math.exp(-alpha), math.exp(-alpha * math.sqrt(2))
    assert entropy_criterion(X, [0, 1], alpha="subset") == pytest.approx(-(2 * _h(s1) + _h(s2)), rel=1e-12)
    # the same points, feature 0 alone but alpha from both features ("full", the paper's reading):
    # distances over feature 0 are 1, 0, 1 -> S = exp(-alpha), 1, exp(-alpha); the S = 1 pair adds 0
    assert entropy_criterion(X, [0], alpha="full") == pytest.approx(-2 * _h(s1), rel=1e-12)
    assert entropy_criterion(X, [0], alpha=alpha) == pytest.approx(-2 * _h(s1), rel=1e-12)


def test_equal_distances_give_maximum_pair_entropy():
    # all pairwise distances equal the mean: S = 0.5 everywhere, each pair contributes ln 2
    X = np.array([[0.0], [1.0]])
    assert entropy_criterion(X, [0], alpha="subset") == pytest.approx(math.log(2))
    assert entropy_criterion(X, [0], alpha="full") == pytest.approx(math.log(2))


def test_forward_search_prefers_clustered_feature():
    rng = np.random.default_rng(3)
    n = 60
    clustered = np.r_[rng.normal(0, 0.01, n // 2), rng.normal(1, 0.01, n // 2)]
    uniform = rng.uniform(0, 1, n)
    X = np.column_stack([uniform, clustered, np.full(n, 4.0)])
    # alpha over the candidate set: the constant column is never a candidate
    sfs = SFSEntropy(n_keep=2, alpha="subset").fit(X)
    assert sfs.order_ == [1, 0]
    assert entropy_criterion(X, [1], alpha="subset") < entropy_criterion(X, [0], alpha="subset")
    assert SFSEntropy(n_keep=3, alpha="subset").fit(X).selected_ == [0, 1]
    # alpha from all features: a constant adds no distance, E = 0 -> it comes first, then the clusters
    full = SFSEntropy(n_keep=2, alpha="full").fit(X)
    assert full.order_ == [2, 1]
    assert full.history_[0] == 0.0


def test_sfs_rows_reproduce_paper_selection_counts(shared_datasets):
    from featsel.io import load_dataset

    X, _, _ = load_dataset("ionosphere", shared_datasets)
    order = SFSEntropy(n_keep=14).fit(X).order_
    assert order[0] == 1  # the constant f2 first (what reproduces the paper's row)
    assert len(set(order)) == 14
