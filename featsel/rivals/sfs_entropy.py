"""Unsupervised sequential forward selection with the entropy criterion of the paper.

For a candidate feature set F (each feature divided by its range),

    D_pq  = Euclidean distance between instances p and q over F,
    alpha = -ln(0.5) / mean(D)           (so S = 0.5 at the mean distance),
    S_pq  = exp(-alpha * D_pq),
    E(F)  = - sum_{p<q} [ S_pq log S_pq + (1 - S_pq) log(1 - S_pq) ]

(natural logarithm, 0 log 0 = 0; summing over unordered pairs -- the paper's
sum over all p, q is twice this and has the same minimiser).  Low entropy
means the instances fall into well-separated groups (Dash and Liu's reading),
so the search adds, one at a time, the feature whose addition gives the
lowest E.  When every distance is 0 (mean(D) = 0) the set carries no
structure; E is then defined as +inf so such sets are never preferred.
Constant features (range 0) are never candidates.

Stopping: after ``n_keep`` features (the evaluation uses the paper's count),
or, with ``n_keep=None``, as soon as no addition lowers E.  Ties: the lower
column index.  The labels are never used.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["entropy_criterion", "sfs_entropy_select", "SFSEntropy"]

_LN_HALF = -math.log(0.5)


def _entropy_from_dist(d: np.ndarray) -> float:
    mean = float(d.mean()) if d.size else 0.0
    if not mean > 0.0:
        return math.inf
    alpha = _LN_HALF / mean
    s = np.exp(-alpha * d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(s > 0, s * np.log(np.where(s > 0, s, 1.0)), 0.0)
        r = 1.0 - s
        t2 = np.where(r > 0, r * np.log(np.where(r > 0, r, 1.0)), 0.0)
    return float(-(t1 + t2).sum())


def _pair_index(n: int):
    return np.triu_indices(n, k=1)


def _scaled(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    span = X.max(axis=0) - X.min(axis=0)
    live = span > 0
    Xs = np.zeros_like(X)
    Xs[:, live] = (X[:, live] - X.min(axis=0)[live]) / span[live]
    return Xs, live


def entropy_criterion(X, features) -> float:
    """E of the paper for the columns ``features`` of X (each scaled by its range)."""
    Xs, _ = _scaled(X)
    cols = list(features)
    p, q = _pair_index(len(Xs))
    diff = Xs[p][:, cols] - Xs[q][:, cols]
    d = np.sqrt((diff * diff).sum(axis=1))
    return _entropy_from_dist(d)


class SFSEntropy:
    """Forward selection minimising E; ``fit(X)`` sets ``selected_`` and ``history_``."""

    def __init__(self, n_keep: int | None = None) -> None:
        self.n_keep = n_keep

    def fit(self, X, y=None) -> SFSEntropy:
        Xs, live = _scaled(X)
        n, d = Xs.shape
        p, q = _pair_index(n)
        d2 = np.zeros(len(p))
        chosen: list[int] = []
        history: list[float] = []
        current = math.inf
        target = d if self.n_keep is None else min(int(self.n_keep), int(live.sum()))
        while len(chosen) < target:
            best_e, best_f = math.inf, -1
            for f in range(d):
                if not live[f] or f in chosen:
                    continue
                df = Xs[p, f] - Xs[q, f]
                e = _entropy_from_dist(np.sqrt(d2 + df * df))
                if e < best_e:
                    best_e, best_f = e, f
            if best_f < 0:
                break
            if self.n_keep is None and chosen and not best_e < current:
                break
            df = Xs[p, best_f] - Xs[q, best_f]
            d2 = d2 + df * df
            chosen.append(best_f)
            history.append(best_e)
            current = best_e
        self.order_ = list(chosen)
        self.selected_ = sorted(chosen)
        self.history_ = history
        return self


def sfs_entropy_select(X, n_keep: int | None = None) -> list[int]:
    """0-based indices chosen by the entropy SFS (sorted)."""
    return SFSEntropy(n_keep).fit(X).selected_
