"""Supervised discretisation by Fayyad and Irani's MDL criterion (as Weka 3.6's Discretize).

Per feature: sort the rows by value; the candidate cuts are the midpoints
between adjacent distinct values; take the cut that minimises the
class-entropy of the two parts (the first one on ties); accept it if the
information gain exceeds the MDL bound

    gain > (log2(C) + log2(3**k - 2) - (k*E - k1*E1 - k2*E2)) / N

(E the class entropy of the set, k its number of classes, E1/E2 and k1/k2 those
of the two parts, N the number of rows), then recurse into both parts.  C is
the number of candidate cuts: with Weka's "better encoding" (``-E``, what
CfsSubsetEval and ConsistencySubsetEval use) the number of distinct-value
boundaries in the part, otherwise N - 1 (the textbook Fayyad-Irani form).
A value x falls in bin j = the number of cuts strictly below x (x <= cut goes
left).  Entropies are computed in the same operation order as Weka's
ContingencyTables so near-ties resolve the same way.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["mdl_cut_points", "mdl_discretize", "entropy", "entropy_conditioned_on_rows"]

_LOG2 = math.log(2.0)


def _ln_func(x: float) -> float:
    return 0.0 if x < 1e-6 else x * math.log(x)


def _eq(a: float, b: float) -> bool:
    return (a - b < 1e-6) and (b - a < 1e-6)


def entropy(counts) -> float:
    """Entropy in bits of a count vector (Weka's ContingencyTables.entropy)."""
    ret = 0.0
    total = 0.0
    for c in counts:
        ret -= _ln_func(c)
        total += c
    if _eq(total, 0.0):
        return 0.0
    return (ret + _ln_func(total)) / (total * _LOG2)


def entropy_conditioned_on_rows(matrix) -> float:
    """Class entropy conditioned on the row (Weka's entropyConditionedOnRows)."""
    ret = 0.0
    total = 0.0
    for row in matrix:
        s = 0.0
        for c in row:
            ret = ret + _ln_func(c)
            s += c
        ret = ret - _ln_func(s)
        total += s
    if _eq(total, 0.0):
        return 0.0
    return -ret / (total * _LOG2)


def _mdl_accepts(prior, best, n: float, n_cuts: int) -> bool:
    prior_e = entropy(prior)
    e = entropy_conditioned_on_rows(best)
    gain = prior_e - e
    k = sum(1 for c in prior if c > 0)
    k1 = sum(1 for c in best[0] if c > 0)
    k2 = sum(1 for c in best[1] if c > 0)
    e1 = entropy(best[0])
    e2 = entropy(best[1])
    delta = math.log(3.0 ** k - 2) / _LOG2 - ((k * prior_e) - (k2 * e2) - (k1 * e1))
    return gain > (math.log(n_cuts) / _LOG2 + delta) / n


def _cuts(values: np.ndarray, cls: np.ndarray, n_classes: int, first: int, last: int,
          better_encoding: bool) -> list[float]:
    if last - first < 2:
        return []
    right = [0.0] * n_classes
    for i in range(first, last):
        right[cls[i]] += 1.0
    n = float(last - first)
    prior = list(right)
    prior_e = entropy(prior)
    best_e = prior_e
    left = [0.0] * n_classes
    best_idx = -1
    best_cut = None
    best_counts = None
    n_cuts = 0
    for i in range(first, last - 1):
        left[cls[i]] += 1.0
        right[cls[i]] -= 1.0
        if values[i] < values[i + 1]:
            cut = (values[i] + values[i + 1]) / 2.0
            e = entropy_conditioned_on_rows((left, right))
            if e < best_e:
                best_e = e
                best_cut = cut
                best_idx = i
                best_counts = (list(left), list(right))
            n_cuts += 1
    if not better_encoding:
        n_cuts = (last - first) - 1
    if prior_e - best_e <= 0 or best_counts is None:
        return []
    if not _mdl_accepts(prior, best_counts, n, n_cuts):
        return []
    lo = _cuts(values, cls, n_classes, first, best_idx + 1, better_encoding)
    hi = _cuts(values, cls, n_classes, best_idx + 1, last, better_encoding)
    return lo + [best_cut] + hi


def mdl_cut_points(x, y, n_classes: int | None = None, better_encoding: bool = True) -> list[float]:
    """Sorted MDL cut points of one numeric feature ``x`` for class indices ``y``."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=int)
    if n_classes is None:
        n_classes = int(y.max()) + 1 if len(y) else 1
    order = np.argsort(x, kind="mergesort")
    return _cuts(x[order], y[order], n_classes, 0, len(x), better_encoding)


def mdl_discretize(X, y, n_classes: int | None = None, better_encoding: bool = True):
    """Discretise every column of X; returns (bins int array, list of cut lists)."""
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=int)
    bins = np.zeros(X.shape, dtype=int)
    cuts = []
    for a in range(X.shape[1]):
        c = mdl_cut_points(X[:, a], y, n_classes, better_encoding)
        cuts.append(c)
        if c:
            # x <= cut goes left: bin = number of cuts strictly below x
            bins[:, a] = np.searchsorted(np.asarray(c), X[:, a], side="left")
    return bins, cuts
