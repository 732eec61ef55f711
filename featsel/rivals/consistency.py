"""Consistency-based subset evaluation (Liu and Setiono; as Weka 3.6's ConsistencySubsetEval).

The features are discretised by Fayyad-Irani MDL (better encoding, as Weka).
For a subset S, rows with the same discretised values on S form a pattern;
the inconsistency count of a pattern is its size minus its majority-class count.
The merit is the consistency 1 - (sum of inconsistency counts) / N (the empty set
scores the majority-class fraction).  Search: best-first forward
(``featsel.rivals.search``); there is no post-processing.
"""

from __future__ import annotations

import numpy as np

from featsel.rivals.discretize import mdl_discretize
from featsel.rivals.search import SearchResult, best_first_forward

__all__ = ["Consistency", "consistency_select", "inconsistency_rate"]


def inconsistency_rate(codes: np.ndarray, y: np.ndarray) -> float:
    """Inconsistency rate of the patterns given by the rows of ``codes`` (n, k)."""
    n = len(y)
    if codes.shape[1] == 0:
        keys = np.zeros(n, dtype=np.int64)
    else:
        _, keys = np.unique(codes, axis=0, return_inverse=True)
        keys = keys.ravel()
    n_cls = int(y.max()) + 1
    table = np.zeros((int(keys.max()) + 1, n_cls))
    np.add.at(table, (keys, y), 1.0)
    bad = float(np.sum(table.sum(axis=1) - table.max(axis=1)))
    return bad / n


class Consistency:
    """Consistency evaluator on (X, y) with y class indices."""

    def __init__(self, X, y, n_classes: int | None = None) -> None:
        y = np.asarray(y, dtype=int)
        self.n_classes = int(n_classes if n_classes is not None else y.max() + 1)
        self.bins, self.cuts = mdl_discretize(X, y, self.n_classes, better_encoding=True)
        self.y = y
        self.n_features = self.bins.shape[1]

    def merit(self, subset) -> float:
        cols = sorted(subset)
        return 1.0 - inconsistency_rate(self.bins[:, cols], self.y)

    def select(self, max_stale: int = 5) -> SearchResult:
        return best_first_forward(self.n_features, self.merit, max_stale=max_stale)


def consistency_select(X, y, n_classes: int | None = None) -> list[int]:
    """0-based indices of the subset (Weka 3.6 ConsistencySubsetEval + BestFirst -D 1 -N 5)."""
    return Consistency(X, y, n_classes).select().subset
