"""The reimplemented Weka protocol reproduces the paper's rows; its building blocks behave as Java/Weka."""

from __future__ import annotations

import numpy as np
import pytest

from featsel.evaluate import PAPER, evaluate
from featsel.rivals.search import best_first_forward
from featsel.weka import JavaRandom, weighted_auc, weighted_f1, weka_cv_folds


@pytest.fixture(scope="module")
def weka_rows(shared_datasets):
    rows, info = evaluate(shared_datasets, ["sonar", "ionosphere", "ecoli"], "weka", False,
                          methods=["Baseline", "CFS", "Consistency", "SFS-entropy"], progress=lambda _m: None)
    return rows


def _key(r):
    return r["dataset"], r["method"]


@pytest.mark.parametrize("method", ["Baseline", "CFS", "Consistency", "SFS-entropy"])
@pytest.mark.parametrize("name", ["sonar", "ionosphere", "ecoli"])
def test_rows_equal_paper_to_three_decimals(weka_rows, name, method):
    row = {_key(r): r for r in weka_rows}[(name, method)]
    n, nb_f1, nb_auc, knn_f1, knn_auc = PAPER[name][method]
    assert row["n_selected"] == n
    ours = [row["nb_f1"], row["nb_auc"], row["knn_f1"], row["knn_auc"]]
    assert [round(v, 3) for v in ours] == pytest.approx([nb_f1, nb_auc, knn_f1, knn_auc], abs=1e-9)


def test_java_random_sequence():
    # values printed by OpenJDK's java.util.Random (jshell)
    r = JavaRandom(1)
    assert [r.next_int(10) for _ in range(5)] == [5, 8, 7, 3, 4]
    assert r.next_int(1 << 20) == 37995
    assert r.next_int(351) == 59
    assert r.next_double() == 0.6588672394716129
    assert r.next(32) == -1242363800
    r2 = JavaRandom(-7)
    assert (r2.next_int(208), r2.next_int(1000000007)) == (6, 935951290)


def test_folds_are_stratified_partition():
    y = np.array([0] * 13 + [1] * 7 + [2] * 2)
    folds = weka_cv_folds(y, 10, 1)
    tests = np.concatenate([t for _, t in folds])
    assert sorted(tests.tolist()) == list(range(len(y)))
    sizes = [len(t) for _, t in folds]
    assert sizes == [3, 3] + [2] * 8  # first n % folds folds get one more
    for train, test in folds:
        assert set(train.tolist()).isdisjoint(test.tolist())
        assert len(train) + len(test) == len(y)
        # round-robin dealing of the class-sorted rows: class 0 spread over every fold
        assert np.sum(y[test] == 0) in (1, 2)


def test_weighted_measures_small_case():
    y = np.array([0, 0, 0, 1, 1])
    pred = np.array([0, 0, 1, 1, 0])
    # class 0: P = 2/3, R = 2/3, F = 2/3; class 1: P = 1/2, R = 1/2, F = 1/2; weights 3, 2
    assert weighted_f1(y, pred, 2) == pytest.approx((3 * 2 / 3 + 2 * 0.5) / 5)
    hard = np.eye(2)[pred]
    # hard-prediction AUC of class 0: (TPR + TNR) / 2 = (2/3 + 1/2) / 2, same for class 1
    assert weighted_auc(y, hard, 2) == pytest.approx((2 / 3 + 0.5) / 2)
    scores = np.array([[0.9, 0.1], [0.6, 0.4], [0.4, 0.6], [0.4, 0.6], [0.2, 0.8]])
    # class 0: positives .9 .6 .4 vs negatives .4 .2 win 2 + 2 + (0.5 + 1) of 6 pairs; class 1 likewise 5.5/6
    assert weighted_auc(y, scores, 2) == pytest.approx(5.5 / 6)


def test_best_first_tie_goes_to_first_found_and_stops_when_stale():
    calls = []

    def merit(s):
        calls.append(s)
        # features 0 and 1 are equally good alone; 2 adds nothing
        return {frozenset(): 0.0, frozenset({0}): 0.5, frozenset({1}): 0.5}.get(s, 0.5 if len(s) < 3 else 0.4)

    res = best_first_forward(3, merit, max_stale=5)
    assert res.subset == [0]
    assert res.merit == 0.5
    # every subset is evaluated at most once while the table holds (3 + 1 entries before a reset)
    assert res.n_evaluated == len(calls) - 1
