"""CFS: Hall's correlation-based feature-subset merit (as Weka 3.6's CfsSubsetEval).

- The features are discretised by Fayyad-Irani MDL (Weka's supervised Discretize
  with better encoding), on the data the evaluator is built on.
- Correlation between two discretised variables = symmetrical uncertainty
  SU = 2 * IG / (H(A) + H(B)), computed from the contingency table in Weka's
  operation order and stored as a 32-bit float (Weka keeps a float matrix).
  If SU is 0 (to 1e-6) the correlation is 0 when the class is involved and
  **1** between two features (Weka's rule: a feature with no information,
  e.g. a single bin, counts as fully redundant with every other feature).
- Merit of a subset S of k features: sum_{f in S} r_cf / sqrt(k + 2 sum_{f<g in S} r_fg),
  0 for the empty set.
- Search: best-first forward (``featsel.rivals.search``), then Weka's default
  "locally predictive" post-processing: visit the remaining features in
  decreasing r_cf (first index on ties); add one when its correlation with
  every feature already in the final set is at most its own r_cf.
"""

from __future__ import annotations

import math

import numpy as np

from featsel.rivals.discretize import mdl_discretize
from featsel.rivals.search import SearchResult, best_first_forward

__all__ = ["symmetrical_uncertainty", "CFS", "cfs_select"]


def _ln_func(x: float) -> float:
    return 0.0 if x < 1e-6 else x * math.log(x)


def _eq(a: float, b: float) -> bool:
    return (a - b < 1e-6) and (b - a < 1e-6)


def symmetrical_uncertainty(table) -> float:
    """SU of a contingency table (rows: values of A, columns: values of B)."""
    m = np.asarray(table, dtype=np.float64)
    total = 0.0
    col_e = 0.0
    for j in range(m.shape[1]):
        s = 0.0
        for i in range(m.shape[0]):
            s += m[i, j]
        col_e += _ln_func(s)
        total += s
    col_e -= _ln_func(total)
    row_e = 0.0
    cond = 0.0
    for i in range(m.shape[0]):
        s = 0.0
        for j in range(m.shape[1]):
            s += m[i, j]
            cond += _ln_func(m[i, j])
        row_e += _ln_func(s)
    cond -= row_e
    row_e -= _ln_func(total)
    gain = col_e - cond
    if _eq(col_e, 0.0) or _eq(row_e, 0.0):
        return 0.0
    return 2.0 * (gain / (col_e + row_e))


def _table(a: np.ndarray, b: np.ndarray, na: int, nb: int) -> np.ndarray:
    # Weka sizes the table with one extra row/column for missing values (always empty here).
    t = np.zeros((na + 1, nb + 1))
    np.add.at(t, (a, b), 1.0)
    return t


class CFS:
    """Correlation-based feature-subset evaluation on (X, y) with y class indices."""

    def __init__(self, X, y, n_classes: int | None = None, locally_predictive: bool = True) -> None:
        y = np.asarray(y, dtype=int)
        self.n_classes = int(n_classes if n_classes is not None else y.max() + 1)
        self.bins, self.cuts = mdl_discretize(X, y, self.n_classes, better_encoding=True)
        self.y = y
        self.n_features = self.bins.shape[1]
        self.n_values = [len(c) + 1 for c in self.cuts]
        self.locally_predictive = locally_predictive
        self._ff: dict = {}
        self._cf: dict = {}

    def class_corr(self, i: int) -> float:
        if i not in self._cf:
            su = symmetrical_uncertainty(_table(self.bins[:, i], self.y, self.n_values[i], self.n_classes))
            self._cf[i] = 0.0 if _eq(su, 0.0) else float(np.float32(su))
        return self._cf[i]

    def feat_corr(self, i: int, j: int) -> float:
        key = (i, j) if i > j else (j, i)
        if key not in self._ff:
            a, b = key  # Weka's matrix is indexed [larger][smaller]; the table is att_larger x att_smaller
            su = symmetrical_uncertainty(_table(self.bins[:, a], self.bins[:, b], self.n_values[a], self.n_values[b]))
            self._ff[key] = 1.0 if _eq(su, 0.0) else float(np.float32(su))
        return self._ff[key]

    def merit(self, subset) -> float:
        idx = sorted(subset)
        num = 0.0
        for i in idx:
            num += self.class_corr(i)
        denom = 0.0
        for p, i in enumerate(idx):
            denom += 1.0
            for j in idx[:p]:
                denom += 2.0 * self.feat_corr(i, j)
        if denom < 0.0:
            denom = -denom
        if denom == 0.0:
            return 0.0
        merit = num / math.sqrt(denom)
        return -merit if merit < 0.0 else merit

    def add_locally_predictive(self, subset) -> list[int]:
        best = set(subset)
        temp = set(subset)
        while True:
            temp_best = -1.0
            j = -1
            for i in range(self.n_features):
                if i not in temp and self.class_corr(i) > temp_best:
                    temp_best = self.class_corr(i)
                    j = i
            if temp_best == -1.0:
                break
            temp.add(j)
            if all(self.feat_corr(i, j) <= temp_best for i in best):
                best.add(j)
        return sorted(best)

    def select(self, max_stale: int = 5) -> SearchResult:
        res = best_first_forward(self.n_features, self.merit, max_stale=max_stale)
        if self.locally_predictive:
            res.subset = self.add_locally_predictive(res.subset)
        return res


def cfs_select(X, y, n_classes: int | None = None) -> list[int]:
    """0-based indices of the CFS subset (Weka 3.6 CfsSubsetEval + BestFirst -D 1 -N 5)."""
    return CFS(X, y, n_classes).select().subset
