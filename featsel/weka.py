"""Weka 3.6 evaluation protocol, reimplemented from its documented behaviour.

This module reproduces what ``java weka.classifiers.<C> -t file.arff -x 10 -s 1``
does, so that our numbers can be compared with the paper's (which used Weka):

- :class:`JavaRandom` -- the 48-bit linear congruential generator of
  ``java.util.Random`` (multiplier 0x5DEECE66D, increment 11), with
  ``nextInt(n)`` and ``nextDouble()``.
- :func:`weka_cv_folds` -- Weka's cross-validation fold assignment: copy the
  rows, shuffle them (``Instances.randomize``: for j = n-1 .. 1 swap j with
  ``nextInt(j+1)``), stratify (group the rows by class in the order the classes
  first appear, then deal them out round-robin with step ``folds``), and cut
  fold k as the contiguous block ``testCV(folds, k)``; the training part
  (``trainCV``) is the rest, shuffled again with the same generator.
- :class:`WekaNaiveBayes` -- NaiveBayes with the normal estimator: per
  attribute a precision (mean gap between adjacent distinct training values,
  default 0.01), values rounded to that precision, the standard deviation
  floored at precision/6, the likelihood taken as the normal probability of
  the interval [x - precision/2, x + precision/2], a Laplace class prior, and
  the 1e-75 underflow guard.
- :class:`WekaIB1` -- IBk with k = 1: Euclidean distance over attributes
  min-max normalised by the ranges of the training fold, the ranges widened by
  every test instance seen (Weka updates them before each prediction), all
  training instances tied at the nearest distance vote, and the predicted class
  is the first class with the most votes.
- :func:`weighted_f1`, :func:`weighted_auc` -- Weka's "Weighted Avg." F-measure
  and ROC area (class-frequency weighted; AUC by the Mann-Whitney statistic,
  ties counted one half, which is what Weka's ThresholdCurve area gives).
- ARFF writing and running the real Weka jar (:func:`run_weka`) for the checks.

All of it is our own code written from the descriptions above and checked
against the output of Weka 3.6.14 (Debian package ``weka``); see
``docs/featsel-evaluation.md``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.special import ndtr

__all__ = [
    "JavaRandom",
    "weka_cv_folds",
    "WekaNaiveBayes",
    "WekaIB1",
    "cross_validate_weka",
    "weighted_f1",
    "weighted_auc",
    "write_arff",
    "weka_jar",
    "run_weka",
    "CLASS_ORDER",
]

#: Class-value order of the ARFF headers (as Weka's own UCI ARFFs; datasets/README.md).
CLASS_ORDER = {
    "sonar": ["R", "M"],
    "ionosphere": ["b", "g"],
    "ecoli": ["cp", "im", "pp", "imU", "om", "omL", "imL", "imS"],
}

_MASK48 = (1 << 48) - 1
_MULT = 0x5DEECE66D


def _to_int32(v: int) -> int:
    v &= 0xFFFFFFFF
    return v - (1 << 32) if v & 0x80000000 else v


class JavaRandom:
    """The generator of ``java.util.Random`` (same sequence for the same seed)."""

    def __init__(self, seed: int) -> None:
        self._seed = (seed ^ _MULT) & _MASK48

    def next(self, bits: int) -> int:
        self._seed = (self._seed * _MULT + 0xB) & _MASK48
        return _to_int32(self._seed >> (48 - bits))

    def next_int(self, n: int) -> int:
        """``nextInt(n)``: uniform in [0, n)."""
        if n <= 0:
            raise ValueError("n must be positive")
        if n & (n - 1) == 0:
            return _to_int32((n * self.next(31)) >> 31)
        while True:
            bits = self.next(31)
            val = bits % n
            if _to_int32(bits - val + (n - 1)) >= 0:
                return val

    def next_double(self) -> float:
        return ((self.next(26) << 27) + self.next(27)) * (1.0 / (1 << 53))


def _randomize(order: list[int], rnd: JavaRandom) -> None:
    for j in range(len(order) - 1, 0, -1):
        k = rnd.next_int(j + 1)
        order[j], order[k] = order[k], order[j]


def _stratify(order: list[int], y: np.ndarray, folds: int) -> list[int]:
    # Group by class: walk the list, pulling every later row of the same class forward
    # (the order of Instances.stratify), then deal the rows out with step `folds`.
    order = list(order)
    n = len(order)
    index = 1
    while index < n:
        c1 = y[order[index - 1]]
        for j in range(index, n):
            if y[order[j]] == c1:
                order[index], order[j] = order[j], order[index]
                index += 1
        index += 1
    out: list[int] = []
    start = 0
    while len(out) < n:
        j = start
        while j < n:
            out.append(order[j])
            j += folds
        start += 1
    return out


def weka_cv_folds(y: Sequence, folds: int = 10, seed: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
    """Weka's stratified cross-validation split (``-x folds -s seed``).

    Parameters
    ----------
    y : sequence
        Class labels (any hashable values), rows in file order.
    folds : int
    seed : int

    Returns
    -------
    list of (train_idx, test_idx)
        Row indices into the original data, in the order Weka holds them
        (training rows already shuffled as ``trainCV`` does).
    """
    y = np.asarray(y)
    n = len(y)
    if folds < 2 or folds > n:
        raise ValueError(f"folds must be in [2, {n}]")
    rnd = JavaRandom(seed)
    order = list(range(n))
    _randomize(order, rnd)
    order = _stratify(order, y, folds)
    out = []
    for k in range(folds):
        per = n // folds
        if k < n % folds:
            per += 1
            offset = k
        else:
            offset = n % folds
        first = k * (n // folds) + offset
        test = order[first:first + per]
        train = order[:first] + order[first + per:]
        _randomize(train, rnd)
        out.append((np.asarray(train, dtype=int), np.asarray(test, dtype=int)))
    return out


def _seq_sum(a: np.ndarray, axis: int = -1) -> np.ndarray:
    """Left-to-right sum (Java's loop order), unlike numpy's pairwise sum."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape[axis] == 0:
        return np.sum(a, axis=axis)
    return np.take(np.cumsum(a, axis=axis), -1, axis=axis)


class WekaNaiveBayes:
    """Weka 3.6 ``NaiveBayes`` (normal estimator, no kernel, no discretisation).

    ``fit(X, y)`` takes rows in Weka's order (the order matters for the
    floating-point sums); ``y`` holds class indices 0..n_classes-1.
    """

    def __init__(self, n_classes: int) -> None:
        self.n_classes = n_classes

    def fit(self, X: np.ndarray, y: np.ndarray) -> WekaNaiveBayes:
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y, dtype=int)
        n, d = X.shape
        k = self.n_classes
        self.prec_ = np.full(d, 0.01)
        for a in range(d):
            vals = np.unique(X[:, a])
            if len(vals) > 1:
                self.prec_[a] = float(np.cumsum(np.diff(vals))[-1]) / (len(vals) - 1)
        self.mean_ = np.zeros((k, d))
        self.sd_ = np.tile(self.prec_ / 6.0, (k, 1))
        for c in range(k):
            rows = X[y == c]
            if len(rows) == 0:
                continue
            w = float(len(rows))
            r = np.rint(rows / self.prec_) * self.prec_
            s = np.cumsum(r, axis=0)[-1]
            sq = np.cumsum(r * r, axis=0)[-1]
            mean = s / w
            sd = np.sqrt(np.abs(sq - mean * s) / w)
            self.mean_[c] = mean
            big = sd > 1e-10
            self.sd_[c, big] = np.maximum(self.prec_[big] / 6.0, sd[big])
            # Weka keeps the estimator's previous deviation when the final one is ~0;
            # with >= 2 distinct values it never is, and otherwise it is precision/6.
        counts = np.ones(k)
        for c in y:
            counts[c] += 1.0
        self.prior_ = counts / (k + float(len(y)))
        return self

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        n, d = X.shape
        probs = np.tile(self.prior_, (n, 1))
        for a in range(d):
            p = self.prec_[a]
            x = (np.rint(X[:, a] / p) * p)[:, None]
            zl = (x - self.mean_[:, a] - p / 2) / self.sd_[:, a]
            zu = (x - self.mean_[:, a] + p / 2) / self.sd_[:, a]
            lik = np.maximum(1e-75, ndtr(zu) - ndtr(zl))
            probs = probs * lik
            mx = probs.max(axis=1)
            small = (mx > 0) & (mx < 1e-75)
            probs[small] *= 1e75
        total = _seq_sum(probs, axis=1)
        return probs / total[:, None]


class WekaIB1:
    """Weka 3.6 ``IBk -K 1`` (Euclidean distance, normalised attributes).

    Predictions must be made in Weka's test order, since every test instance
    widens the attribute ranges used for the following ones.
    """

    def __init__(self, n_classes: int) -> None:
        self.n_classes = n_classes

    def fit(self, X: np.ndarray, y: np.ndarray) -> WekaIB1:
        self.X_ = np.asarray(X, dtype=np.float64)
        self.y_ = np.asarray(y, dtype=int)
        self.lo_ = self.X_.min(axis=0)
        self.hi_ = self.X_.max(axis=0)
        return self

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        n_train = len(self.X_)
        k = self.n_classes
        out = np.empty((len(X), k))
        for i, x in enumerate(X):
            self.lo_ = np.minimum(self.lo_, x)
            self.hi_ = np.maximum(self.hi_, x)
            width = self.hi_ - self.lo_
            ok = width != 0
            safe = np.where(ok, width, 1.0)
            nx = np.where(ok, (x - self.lo_) / safe, 0.0)
            nt = np.where(ok, (self.X_ - self.lo_) / safe, 0.0)
            diff = nx - nt
            dist = _seq_sum(diff * diff, axis=1)
            near = dist == dist.min()
            dist_counts = np.bincount(self.y_[near], minlength=k).astype(float)
            dist_vec = np.full(k, 1.0 / max(1, n_train)) + dist_counts
            total = k / max(1, n_train) + near.sum()
            out[i] = dist_vec / total
        return out


def _predict_class(proba: np.ndarray) -> np.ndarray:
    # Evaluation: the first class with the strictly largest probability (> 0).
    return np.argmax(proba, axis=1)


def weighted_f1(y_true: np.ndarray, y_pred: np.ndarray, n_classes: int) -> float:
    """Weka's weighted-average F-measure (per-class F1 weighted by class size)."""
    y_true = np.asarray(y_true, dtype=int)
    y_pred = np.asarray(y_pred, dtype=int)
    total = 0.0
    for c in range(n_classes):
        tp = float(np.sum((y_true == c) & (y_pred == c)))
        n_pred = float(np.sum(y_pred == c))
        n_true = float(np.sum(y_true == c))
        prec = tp / n_pred if n_pred > 0 else 0.0
        rec = tp / n_true if n_true > 0 else 0.0
        f = 0.0 if prec + rec == 0 else 2 * prec * rec / (prec + rec)
        total += f * n_true
    return total / len(y_true)


def _auc_one(scores: np.ndarray, positive: np.ndarray) -> float:
    pos = scores[positive]
    neg = scores[~positive]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    allv = np.concatenate([pos, neg])
    order = np.argsort(allv, kind="mergesort")
    ranks = np.empty(len(allv))
    sv = allv[order]
    i = 0
    while i < len(sv):
        j = i
        while j + 1 < len(sv) and sv[j + 1] == sv[i]:
            j += 1
        ranks[order[i:j + 1]] = (i + j) / 2.0 + 1.0
        i = j + 1
    r_pos = ranks[: len(pos)].sum()
    return (r_pos - len(pos) * (len(pos) + 1) / 2.0) / (len(pos) * len(neg))


def weighted_auc(y_true: np.ndarray, scores: np.ndarray, n_classes: int) -> float:
    """Weka's weighted-average ROC area (one-vs-rest per class, weighted by class size).

    ``scores`` is (n, n_classes): class probabilities, or one-hot hard
    predictions (the paper's 1-NN AUC). Classes absent from ``y_true`` are skipped.
    """
    y_true = np.asarray(y_true, dtype=int)
    total = 0.0
    for c in range(n_classes):
        pos = y_true == c
        a = _auc_one(scores[:, c], pos)
        if not np.isnan(a):
            total += a * pos.sum()
    return total / len(y_true)


def cross_validate_weka(X: np.ndarray, y: np.ndarray, n_classes: int, classifier: str,
                        folds: int = 10, seed: int = 1, select=None, progress=None) -> dict:
    """Run Weka's ``-x folds -s seed`` cross-validation of NB or 1-NN.

    Parameters
    ----------
    X : (n, d) array; y : (n,) class indices.
    classifier : "nb" or "1nn"
    select : callable(X_train, y_train) -> list of column indices, or None
        Feature selection inside each training fold (None: use all columns of X).

    Returns
    -------
    dict with f1, auc (soft scores, as Weka prints), auc_hard (one-hot
    predictions), y_true, y_pred, proba (in Weka's prediction order), n_selected
    (per fold).
    """
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=int)
    y_true, y_pred, probas, n_sel = [], [], [], []
    for train, test in weka_cv_folds(y, folds, seed):
        cols = list(range(X.shape[1])) if select is None else list(select(X[train], y[train]))
        n_sel.append(len(cols))
        model = WekaNaiveBayes(n_classes) if classifier == "nb" else WekaIB1(n_classes)
        model.fit(X[train][:, cols], y[train])
        p = model.predict_proba(X[test][:, cols])
        probas.append(p)
        y_true.append(y[test])
        y_pred.append(_predict_class(p))
        if progress:
            progress()
    yt = np.concatenate(y_true)
    yp = np.concatenate(y_pred)
    pr = np.vstack(probas)
    hard = np.eye(n_classes)[yp]
    return {
        "f1": weighted_f1(yt, yp, n_classes),
        "auc": weighted_auc(yt, pr, n_classes),
        "auc_hard": weighted_auc(yt, hard, n_classes),
        "y_true": yt,
        "y_pred": yp,
        "proba": pr,
        "n_selected": n_sel,
    }


# --------------------------------------------------------------------------- real Weka


def write_arff(path: str | os.PathLike, X: np.ndarray, y_labels: Sequence[str], feature_names: Sequence[str],
               class_values: Sequence[str], relation: str = "data") -> Path:
    """Write a dense ARFF file (numeric attributes, nominal class last).

    Numbers are written with ``repr`` so Java parses back the same doubles.
    """
    path = Path(path)
    lines = [f"@relation {relation}", ""]
    for name in feature_names:
        lines.append(f"@attribute '{name}' numeric")
    lines.append("@attribute class {" + ",".join(class_values) + "}")
    lines += ["", "@data"]
    for row, lab in zip(np.asarray(X, dtype=np.float64), y_labels, strict=True):
        lines.append(",".join(repr(float(v)) for v in row) + "," + str(lab))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def weka_jar() -> Path | None:
    """The Weka jar (env WEKA_JAR, else /usr/share/java/weka.jar) if it and java exist."""
    jar = Path(os.environ.get("WEKA_JAR", "/usr/share/java/weka.jar"))
    if jar.is_file() and shutil.which("java"):
        return jar
    return None


def run_weka(args: Sequence[str], timeout: float = 120.0) -> str:
    """Run ``java -cp weka.jar ARGS`` and return its stdout (raises on failure)."""
    jar = weka_jar()
    if jar is None:
        raise RuntimeError("weka not available (install the Debian package 'weka' or set WEKA_JAR)")
    proc = subprocess.run(["java", "-Xmx512m", "-cp", str(jar), *args], capture_output=True, text=True,
                          timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"weka failed ({proc.returncode}): {proc.stderr.strip()[:300]}")
    return proc.stdout


def parse_weka_selection(output: str) -> list[int]:
    """1-based attribute numbers from the 'Selected attributes: 1,3,5 : 3' line."""
    m = re.search(r"Selected attributes:\s*([0-9,]*)\s*:\s*(\d+)", output)
    if not m:
        raise RuntimeError("no 'Selected attributes' line in the Weka output")
    return [int(t) for t in m.group(1).split(",") if t]


def parse_weka_weighted(output: str) -> dict:
    """F-measure and ROC area of the cross-validation's 'Weighted Avg.' line."""
    part = output.split("=== Stratified cross-validation ===")[-1]
    header = re.search(r"TP Rate\s+FP Rate\s+Precision\s+Recall\s+F-Measure\s+ROC Area", part)
    m = re.search(r"Weighted Avg\.\s+([-0-9.?\s]+)", part)
    if not m or not header:
        raise RuntimeError("no 'Weighted Avg.' line in the Weka output")
    vals = m.group(1).split()
    return {"f1": float(vals[4]), "auc": float(vals[5])}
