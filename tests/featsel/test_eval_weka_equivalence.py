"""Our CFS / consistency selections, MDL discretisation and CV predictions equal real Weka 3.6's.

Runs the Weka jar (Debian package ``weka``).  When it is missing the tests skip with a
reason, except under CI (env CI=true), where they fail: .ci/run installs Weka.
"""

from __future__ import annotations

import csv
import os
import re

import numpy as np
import pytest

from featsel.evaluate import class_indices
from featsel.io import load_dataset
from featsel.rivals.cfs import CFS
from featsel.rivals.consistency import Consistency
from featsel.rivals.discretize import mdl_discretize
from featsel.weka import (
    CLASS_ORDER,
    cross_validate_weka,
    parse_weka_selection,
    parse_weka_weighted,
    run_weka,
    weka_jar,
    write_arff,
)

DATASETS = ["sonar", "ionosphere", "ecoli"]
BEST_FIRST = "weka.attributeSelection.BestFirst -D 1 -N 5"


class WekaRunner:
    """Runs Weka once per (command, data set) and keeps the output for the session."""

    def __init__(self, tmpdir, data_dir) -> None:
        self.tmp = tmpdir
        self.data_dir = data_dir
        self.cache: dict = {}

    def arff(self, name: str):
        path = self.tmp / f"{name}.arff"
        if not path.exists():
            X, y, names = load_dataset(name, self.data_dir)
            write_arff(path, X, y, names, CLASS_ORDER[name], relation=name)
        return path

    def run(self, key: str, name: str, args: list[str]) -> str:
        if (key, name) not in self.cache:
            self.cache[(key, name)] = run_weka(args, timeout=120)
        return self.cache[(key, name)]

    def selection(self, evaluator: str, name: str) -> str:
        return self.run(evaluator, name, [f"weka.attributeSelection.{evaluator}", "-s", BEST_FIRST,
                                          "-i", str(self.arff(name))])

    def discretized(self, name: str):
        out = self.tmp / f"{name}_disc.arff"
        self.run("disc", name, ["weka.filters.supervised.attribute.Discretize", "-E", "-c", "last",
                                "-i", str(self.arff(name)), "-o", str(out)])
        rows, in_data = [], False
        for line in out.read_text().splitlines():
            line = line.strip()
            if line.lower() == "@data":
                in_data = True
            elif in_data and line:
                rows.append(next(csv.reader([line], quotechar="'", escapechar="\\")))
        return np.array(rows)

    def cv(self, classifier: str, name: str, extra: list[str]) -> str:
        args = [classifier, *extra, "-t", str(self.arff(name)), "-x", "10", "-s", "1"]
        return self.run(classifier, name, args)


@pytest.fixture(scope="session")
def weka(tmp_path_factory, shared_datasets):
    if weka_jar() is None:
        msg = "Weka 3.6 not installed (apt-get install weka, or set WEKA_JAR)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg + " -- required under CI")
        pytest.skip(msg)
    return WekaRunner(tmp_path_factory.mktemp("weka"), shared_datasets)


def _data(name, shared_datasets):
    X, y_raw, _ = load_dataset(name, shared_datasets)
    y, classes = class_indices(name, y_raw)
    return X, y, len(classes)


@pytest.mark.parametrize("name", DATASETS)
@pytest.mark.parametrize("evaluator,cls", [("CfsSubsetEval", CFS), ("ConsistencySubsetEval", Consistency)])
def test_selection_equals_weka(weka, shared_datasets, name, evaluator, cls):
    out = weka.selection(evaluator, name)
    X, y, k = _data(name, shared_datasets)
    res = cls(X, y, k).select()
    assert [i + 1 for i in res.subset] == parse_weka_selection(out)
    # the same search path: Weka's count of evaluated subsets and its best merit (3 decimals)
    assert res.n_evaluated == int(re.search(r"Total number of subsets evaluated:\s*(\d+)", out).group(1))
    merit = float(re.search(r"Merit of best subset found:\s*([-0-9.]+)", out).group(1))
    assert abs(res.merit - merit) <= 0.0005 + 1e-12


@pytest.mark.parametrize("name", DATASETS)
def test_mdl_bins_equal_weka_discretize(weka, shared_datasets, name):
    X, y, k = _data(name, shared_datasets)
    theirs = weka.discretized(name)
    bins, _ = mdl_discretize(X, y, k, better_encoding=True)
    for a in range(X.shape[1]):
        pairs = set(zip(theirs[:, a].tolist(), bins[:, a].tolist(), strict=True))
        # same partition of the rows: a one-to-one map between their bin labels and ours
        assert len(pairs) == len(set(theirs[:, a])) == len(set(bins[:, a])), f"attribute {a + 1}"


def _parse_predictions(text: str, n_classes: int):
    actual, pred, dist = [], [], []
    for line in text.splitlines():
        m = re.match(r"\s*\d+\s+(\d+):\S+\s+(\d+):\S+\s+\+?\s*(\*?[0-9.,*]+)\s*$", line)
        if m:
            actual.append(int(m.group(1)) - 1)
            pred.append(int(m.group(2)) - 1)
            dist.append([float(v.lstrip("*")) for v in m.group(3).split(",")])
    return np.array(actual), np.array(pred), np.array(dist).reshape(-1, n_classes)


@pytest.mark.parametrize("name", DATASETS)
@pytest.mark.parametrize("classifier,short,extra", [
    ("weka.classifiers.bayes.NaiveBayes", "nb", []),
    ("weka.classifiers.lazy.IBk", "1nn", ["-K", "1"]),
])
def test_cv_predictions_equal_weka(weka, shared_datasets, name, classifier, short, extra):
    X, y, k = _data(name, shared_datasets)
    ours = cross_validate_weka(X, y, k, short)
    text = weka.run(classifier + " -p", name, [classifier, *extra, "-t", str(weka.arff(name)), "-x", "10",
                                               "-s", "1", "-p", "0", "-distribution"])
    actual, pred, dist = _parse_predictions(text, k)
    assert len(actual) == len(y)
    np.testing.assert_array_equal(ours["y_true"], actual)  # same folds, same order
    np.testing.assert_array_equal(ours["y_pred"], pred)  # same predictions
    np.testing.assert_allclose(ours["proba"], dist, atol=0.0005 + 1e-9)  # Weka prints 3 decimals
    stats = parse_weka_weighted(weka.cv(classifier, name, [*extra, "-i"]))
    assert round(ours["f1"], 3) == pytest.approx(stats["f1"], abs=1e-9)
    assert round(ours["auc"], 3) == pytest.approx(stats["auc"], abs=1e-9)


_CFS_NB = ("CfsSubsetEval", "cfs", "weka.classifiers.bayes.NaiveBayes", "nb", [])
_CONS_1NN = ("ConsistencySubsetEval", "consistency", "weka.classifiers.lazy.IBk", "1nn", ["--", "-K", "1"])


# (sonar's in-fold consistency search is the slowest case; ionosphere and ecoli cover that path)
@pytest.mark.parametrize("name,evaluator,select,classifier,short,extra", [
    (name, *case) for case in (_CFS_NB, _CONS_1NN) for name in DATASETS
    if not (case is _CONS_1NN and name == "sonar")
])
def test_select_in_fold_equals_attribute_selected_classifier(weka, shared_datasets, name, evaluator, select,
                                                             classifier, short, extra):
    """--select-in-fold = Weka's AttributeSelectedClassifier: selection on every training fold."""
    from featsel.rivals.cfs import cfs_select
    from featsel.rivals.consistency import consistency_select

    X, y, k = _data(name, shared_datasets)
    fn = cfs_select if select == "cfs" else consistency_select
    ours = cross_validate_weka(X, y, k, short, select=lambda a, b: fn(a, b, k))
    text = weka.run("asc " + evaluator + classifier, name, [
        "weka.classifiers.meta.AttributeSelectedClassifier", "-E", f"weka.attributeSelection.{evaluator}",
        "-S", BEST_FIRST, "-t", str(weka.arff(name)), "-x", "10", "-s", "1", "-p", "0", "-distribution",
        "-W", classifier, *extra])
    actual, pred, dist = _parse_predictions(text, k)
    np.testing.assert_array_equal(ours["y_true"], actual)
    np.testing.assert_array_equal(ours["y_pred"], pred)
    np.testing.assert_allclose(ours["proba"], dist, atol=0.0005 + 1e-9)
