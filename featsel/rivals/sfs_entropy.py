"""Unsupervised sequential forward selection with the entropy criterion of the paper.

For a candidate feature set F (every feature divided by its range; a constant
feature becomes all zeros),

    D_pq  = Euclidean distance between instances p and q over F,
    S_pq  = exp(-alpha * D_pq),
    E(F)  = - sum_{p<q} [ S_pq log S_pq + (1 - S_pq) log(1 - S_pq) ]

(natural logarithm, 0 log 0 = 0; summing over unordered pairs -- the paper's
sum over all p, q is twice this and has the same minimiser).

alpha = -ln(0.5) / mean(D).  The paper does not say over which features D is
averaged; two readings are offered:

- ``alpha="full"`` (default): mean(D) over **all** features, computed once.
  With this reading, constant features allowed as candidates, and the paper's
  feature counts, the SFS-entropy rows of the paper's table are reproduced to
  three decimals on all three data sets (docs/featsel-evaluation.md);
- ``alpha="subset"``: mean(D) over the candidate set F itself (S = 0.5 at the
  mean distance of every candidate set); constant features are then skipped,
  since a set of constants has mean(D) = 0 (E is taken as +inf there).

Low entropy means the instances fall into well-separated groups (Dash and Liu's
reading), so the search adds, one at a time, the feature whose addition gives
the lowest E (ties: the lower column index).  A constant feature adds nothing to
D, so under ``alpha="full"`` it is the cheapest addition and is picked first
(on ionosphere, column 2 -- as the paper evidently did).

Stopping: after ``n_keep`` features (the evaluation uses the paper's count), or,
with ``n_keep=None``, as soon as no addition lowers E.  Labels are never used.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["entropy_criterion", "entropy_from_distances", "sfs_entropy_select", "SFSEntropy", "ALPHA_MODES"]

_LN_HALF = -math.log(0.5)
ALPHA_MODES = ("full", "subset")


def entropy_from_distances(d: np.ndarray, alpha: float | None = None) -> float:
    """E for the pairwise distances ``d`` (alpha None: -ln 0.5 / mean(d))."""
    d = np.asarray(d, dtype=np.float64)
    if alpha is None:
        mean = float(d.mean()) if d.size else 0.0
        if not mean > 0.0:
            return math.inf
        alpha = _LN_HALF / mean
    s = np.exp(-alpha * d)
    r = 1.0 - s
    t1 = np.where(s > 0, s * np.log(np.where(s > 0, s, 1.0)), 0.0)
    t2 = np.where(r > 0, r * np.log(np.where(r > 0, r, 1.0)), 0.0)
    return float(-(t1 + t2).sum())


def _scaled(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    lo = X.min(axis=0)
    span = X.max(axis=0) - lo
    live = span > 0
    Xs = np.zeros_like(X)
    Xs[:, live] = (X[:, live] - lo[live]) / span[live]
    return Xs, live


def _distances(Xs: np.ndarray, cols) -> np.ndarray:
    p, q = np.triu_indices(len(Xs), k=1)
    cols = list(cols)
    diff = Xs[p][:, cols] - Xs[q][:, cols]
    return np.sqrt((diff * diff).sum(axis=1))


def full_alpha(X) -> float:
    """alpha = -ln 0.5 / mean(D) with D over all (range-scaled) features of X."""
    Xs, _ = _scaled(X)
    mean = float(_distances(Xs, range(Xs.shape[1])).mean())
    return _LN_HALF / mean if mean > 0 else math.inf


def entropy_criterion(X, features, alpha: str | float = "subset") -> float:
    """E of the paper for the columns ``features`` of X (each scaled by its range).

    ``alpha``: ``"subset"`` (mean distance over ``features``), ``"full"`` (over
    all columns of X), or a number.
    """
    Xs, _ = _scaled(X)
    d = _distances(Xs, features)
    if alpha == "subset":
        return entropy_from_distances(d)
    if alpha == "full":
        return entropy_from_distances(d, full_alpha(X))
    return entropy_from_distances(d, float(alpha))


class SFSEntropy:
    """Forward selection minimising E; ``fit(X)`` sets ``selected_``, ``order_`` and ``history_``."""

    def __init__(self, n_keep: int | None = None, alpha: str = "full") -> None:
        self.n_keep = n_keep
        self.alpha = alpha

    def fit(self, X, y=None) -> SFSEntropy:
        if self.alpha not in ALPHA_MODES:
            raise ValueError(f"alpha must be one of {ALPHA_MODES}, got {self.alpha!r}")
        Xs, live = _scaled(X)
        n, d = Xs.shape
        p, q = np.triu_indices(n, k=1)
        fixed = full_alpha(X) if self.alpha == "full" else None
        candidates = np.ones(d, dtype=bool) if self.alpha == "full" else live
        d2 = np.zeros(len(p))
        chosen: list[int] = []
        history: list[float] = []
        current = math.inf
        limit = int(candidates.sum())
        target = limit if self.n_keep is None else min(int(self.n_keep), limit)
        while len(chosen) < target:
            best_e, best_f = math.inf, -1
            for f in range(d):
                if not candidates[f] or f in chosen:
                    continue
                df = Xs[p, f] - Xs[q, f]
                e = entropy_from_distances(np.sqrt(d2 + df * df), fixed)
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


def sfs_entropy_select(X, n_keep: int | None = None, alpha: str = "full") -> list[int]:
    """0-based indices chosen by the entropy SFS (sorted)."""
    return SFSEntropy(n_keep, alpha).fit(X).selected_
