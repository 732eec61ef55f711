"""The distribution-based feature selector of PAPER-featsel.md, as scikit-learn estimators.

Method (unsupervised): min-max scale every feature to [0, 1]; estimate each
feature's PDF with a Gaussian KDE on a common grid; two features are *similar*
when the mean squared error between their PDFs is at most ``threshold``
(epsilon); every similar pair raises both features' similarity counters; then
features with high counters are removed (step 4, see ``removal``) until no
similar pair is left among the kept features.

:class:`ClassConditionalDistributionSelector` is the paper's "future work": the
PDFs are estimated per class and the MSE of a pair is the weighted mean of the
per-class MSEs.

See docs/featsel.md for the full description with a worked example.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.feature_selection import SelectorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from featsel.errors import (
    FeatselInputError,
    FeatselWarning,
    check_bandwidth,
    check_choice,
    check_grid_size,
    check_memory_budget,
    check_threshold,
    resolve_n_keep,
)
from featsel.kde import DEFAULT_MEMORY_BUDGET, grid_kde, kde_bandwidths, pair_mse, similar_pairs

__all__ = ["DistributionSelector", "ClassConditionalDistributionSelector", "removal_order"]

REMOVAL_RULES = ("recount", "static", "pairwise")
TIE_BREAKS = ("last", "first", "closest")

# Above this many non-constant features, n_keep searches epsilon with blockwise passes
# instead of holding every pair's MSE.
_ALL_PAIRS_LIMIT = 3000

# The few-rows warning: fewer rows than features, and more than this many similar pairs per feature
# (estimated from a sample of pairs before the screen when epsilon is given, counted after it otherwise)
_CROWDED_PAIRS_PER_FEATURE = 64
_SAMPLE_PAIRS = 4096


def _sample_pairs(live: np.ndarray, size: int = _SAMPLE_PAIRS):
    """A deterministic sample of distinct pairs of the features ``live`` (seed 0)."""
    rng = np.random.default_rng(0)
    a = live[rng.integers(0, len(live), size)]
    b = live[rng.integers(0, len(live), size)]
    return a[a != b], b[a != b]


def _warn_if_crowded(n_samples: int, n_live: int, n_pairs: float, *, estimated: bool) -> None:
    """Warn when few rows make many PDFs alike (the pair screen's time and result grow with them)."""
    if n_samples >= n_live or n_pairs <= _CROWDED_PAIRS_PER_FEATURE * n_live:
        return
    total = n_live * (n_live - 1) / 2
    how = "about " if estimated else ""
    warnings.warn(
        f"{n_samples} rows for {n_live} features: too few rows, {how}{n_pairs:.3g} of the {total:.3g} pairs "
        f"({100.0 * n_pairs / total:.2g}%) have alike PDFs; the pair screen's time and its result "
        f"(about {24 * n_pairs / 2**20:.0f} MB) grow with them (a smaller epsilon, or more rows)",
        FeatselWarning, stacklevel=3)


# --------------------------------------------------------------------------- step 4


def _grouped(key: np.ndarray, values: list[np.ndarray], n: int):
    """CSR of ``values`` grouped by ``key`` (int, in [0, n)): (indptr, grouped values...).

    When ``key`` is already non-decreasing (the pairs of :func:`featsel.kde.similar_pairs` are sorted
    by i) the values are used as they are, without a copy; otherwise one stable sort.
    """
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(key, minlength=n), out=indptr[1:])
    if len(key) < 2 or bool(np.all(key[1:] >= key[:-1])):
        return indptr, values
    order = np.argsort(key, kind="stable")
    return indptr, [v[order] for v in values]


@dataclass(frozen=True)
class _SimilarityGraph:
    """The similar pairs among the features not excluded, as removal_order's three rules read them.

    The partners of f are stored in two halves without duplicating the pairs: the pairs (f, j)
    grouped by their first member and the pairs (i, f) grouped by their second.
    """

    n: int
    i: np.ndarray          # the pairs (int64), both members not excluded
    j: np.ndarray
    mse: np.ndarray
    alive: np.ndarray      # bool, the features not excluded (a rule that marks removals copies it)
    out_ptr: np.ndarray    # the pairs (f, .): partners out_dst[out_ptr[f]:out_ptr[f + 1]] at MSE out_w[...]
    out_dst: np.ndarray
    out_w: np.ndarray
    in_ptr: np.ndarray     # the pairs (., f): partners in_src[in_ptr[f]:in_ptr[f + 1]] at MSE in_w[...]
    in_src: np.ndarray
    in_w: np.ndarray
    counters: np.ndarray   # the initial similarity counters (number of similar partners)
    msesum: np.ndarray     # the sum of each feature's MSE to its partners

    @classmethod
    def build(cls, n: int, i, j, mse, exclude) -> _SimilarityGraph | None:
        """The graph, or None when no similar pair is left once ``exclude`` is applied."""
        i = np.asarray(i, dtype=np.int64)
        j = np.asarray(j, dtype=np.int64)
        mse = np.asarray(mse, dtype=np.float64)
        alive = np.ones(n, dtype=bool)
        if exclude is not None:
            alive &= ~np.asarray(exclude, dtype=bool)
            live_pair = alive[i] & alive[j]
            i, j, mse = i[live_pair], j[live_pair], mse[live_pair]
        if len(i) == 0:
            return None
        out_ptr, (out_dst, out_w) = _grouped(i, [j, mse], n)
        in_ptr, (in_src, in_w) = _grouped(j, [i, mse], n)
        # the sum over the pairs (f, .) then over the pairs (., f), each in input order: the same
        # additions, in the same order, as one bincount over the list of both members
        msesum = np.bincount(i, weights=mse, minlength=n)
        np.add.at(msesum, j, mse)
        return cls(n=n, i=i, j=j, mse=mse, alive=alive, out_ptr=out_ptr, out_dst=out_dst, out_w=out_w,
                   in_ptr=in_ptr, in_src=in_src, in_w=in_w,
                   counters=np.diff(out_ptr) + np.diff(in_ptr), msesum=msesum)

    def partners(self, f: int) -> np.ndarray:
        return np.concatenate([self.out_dst[self.out_ptr[f]:self.out_ptr[f + 1]],
                               self.in_src[self.in_ptr[f]:self.in_ptr[f + 1]]])

    def partner_mse(self, f: int) -> np.ndarray:
        return np.concatenate([self.out_w[self.out_ptr[f]:self.out_ptr[f + 1]],
                               self.in_w[self.in_ptr[f]:self.in_ptr[f + 1]]])

    def static_order(self, tie_break: str) -> np.ndarray:
        """The features with a similar partner by their initial counters (see _static_order)."""
        return _static_order(np.flatnonzero(self.alive & (self.counters > 0)), self.counters, self.msesum,
                             tie_break)


def _static_order(candidates: np.ndarray, counters: np.ndarray, msesum: np.ndarray, tie_break: str):
    """Candidates sorted by removal priority: higher counter first, then the tie-break."""
    c = counters[candidates]
    if tie_break == "last":
        keys = (-candidates, -c)
    elif tie_break == "first":
        keys = (candidates, -c)
    else:  # closest: smaller mean MSE to its partners first, then the later index
        mean = msesum[candidates] / np.maximum(c, 1)
        keys = (-candidates, mean, -c)
    return candidates[np.lexsort(keys)]


def _recount_order(g: _SimilarityGraph, *, last: bool) -> np.ndarray:
    """The ``'recount'`` removal order with tie-break ``'last'`` (or ``'first'``), by rounds.

    Same result as "repeatedly remove the last (first) feature with the most kept partners":
    counters only go down, so while the maximum is T the features removed are those that had
    T kept partners when the round began, visited from the last (first) one and skipped if a
    removal in this round has lowered their count.  When T = 1 every kept feature has at most one
    kept partner (a matching): the round removes the later (earlier) member of every kept pair,
    all at once.
    """
    i, j = g.i, g.j
    live = np.where(g.alive, g.counters, -1)
    removed: list[np.ndarray] = []
    while True:
        top = int(live.max())
        if top <= 0:
            break
        if top == 1:
            both = (live[i] == 1) & (live[j] == 1)
            a, b = i[both], j[both]
            # each kept feature is in at most one such pair: remove one member of each
            f = np.maximum(a, b) if last else np.minimum(a, b)
            removed.append(np.sort(f)[::-1] if last else np.sort(f))
            break
        cand = np.flatnonzero(live == top)
        done = []
        for f in (cand[::-1] if last else cand).tolist():
            if live[f] != top:
                continue
            done.append(f)
            live[g.partners(f)] -= 1
            live[f] = -1
        removed.append(np.asarray(done, dtype=np.int64))
    return np.concatenate(removed).astype(np.int64) if removed else np.empty(0, dtype=np.int64)


def removal_order(n_features: int, i, j, mse, *, rule: str = "recount", tie_break: str = "last",
                  exclude=None):
    """Step 4: the features to remove, in removal order, given the similar pairs.

    Parameters
    ----------
    n_features : int
        Number of features.
    i, j : array-like of int, shape (m,)
        The similar pairs (``i != j``; each unordered pair listed once).
    mse : array-like of float, shape (m,)
        Their MSE (used by ``tie_break='closest'``).
    rule : {'recount', 'static', 'pairwise'}, default='recount'
        ``'recount'``: repeatedly remove the kept feature with the most similar
        partners *among the kept features* (counters recounted after every
        removal) until no similar pair is left.
        ``'static'``: visit the features once in decreasing order of their
        initial counters; remove a feature if it still has a kept similar
        partner.
        ``'pairwise'``: visit the similar pairs from the most similar (smallest
        MSE, then ``(i, j)``); if both members are still kept, remove the one
        with the higher initial counter.
        (The order-free pair-by-pair reading -- remove the higher-counter member
        of *every* pair -- removes exactly the features ``'static'`` removes, in
        the same order, so it is not a separate option.)
    tie_break : {'last', 'first', 'closest'}, default='last'
        Among equal counters remove first: the later column (``'last'``, so
        earlier columns survive), the earlier column (``'first'``), or the
        feature with the smaller mean MSE to its (kept) similar partners, then
        the later column (``'closest'``; under ``'recount'`` means within a
        relative 1e-9 of each other count as equal).
    exclude : array-like of bool, shape (n_features,), optional
        Features that are already gone (never removed again, never counted).

    Returns
    -------
    removed : ndarray of int64
        Removed feature indices, in order.  The kept features are the rest;
        under every rule no similar pair is left among them.

    Example
    -------
    A chain 0-1-2-3-4 (pairs (0,1), (1,2), (2,3), (3,4) with MSE 0.1, 0.3, 0.2,
    0.4; counters 1, 2, 2, 2, 1):

    >>> from featsel.selector import removal_order
    >>> pairs = ([0, 1, 2, 3], [1, 2, 3, 4], [0.1, 0.3, 0.2, 0.4])
    >>> removal_order(5, *pairs).tolist()                     # recount: keeps 0, 2, 4
    [3, 1]
    >>> removal_order(5, *pairs, rule="static").tolist()      # keeps 0, 4
    [3, 2, 1]
    >>> removal_order(5, *pairs, rule="pairwise").tolist()    # keeps 0, 2, 4
    [1, 3]
    """
    if rule not in REMOVAL_RULES:
        raise ValueError(f"unknown removal rule {rule!r}; expected one of {', '.join(REMOVAL_RULES)}")
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"unknown tie_break {tie_break!r}; expected one of {', '.join(TIE_BREAKS)}")
    graph = _SimilarityGraph.build(n_features, i, j, mse, exclude)
    if graph is None:
        return np.empty(0, dtype=np.int64)
    if rule == "recount":
        return _recount_removals(graph, tie_break)
    if rule == "static":
        return _static_removals(graph, tie_break)
    return _pairwise_removals(graph, tie_break)


def _recount_removals(g: _SimilarityGraph, tie_break: str) -> np.ndarray:
    """``'recount'``: repeatedly remove the kept feature with the most kept similar partners."""
    if tie_break != "closest":
        return _recount_order(g, last=tie_break == "last")
    # live[f] = number of kept similar partners of a kept f, negative once f is removed;
    # ms[f] = the sum of its MSE to the kept partners
    live = g.counters.copy()
    live[~g.alive] = -1
    ms = g.msesum.copy()
    removed: list[int] = []
    while True:
        top = live.max()
        if top <= 0:
            break
        cands = np.flatnonzero(live == top)
        f = int(cands[0])
        if len(cands) > 1:
            # smallest sum of MSE to the kept partners (equal counters: smallest mean); sums
            # within 1e-9 (relative) count as equal, so subtraction round-off cannot decide
            m = ms[cands]
            f = int(cands[np.flatnonzero(m <= m.min() + 1e-9 * (abs(m.min()) + 1e-300))[-1]])
        removed.append(f)
        nb = g.partners(f)
        live[nb] -= 1
        live[f] = -1
        ms[nb] -= g.partner_mse(f)
    return np.asarray(removed, dtype=np.int64)


def _static_removals(g: _SimilarityGraph, tie_break: str) -> np.ndarray:
    """``'static'``: visit the features once by their initial counters; remove one that still has a
    kept similar partner."""
    cnt = g.counters.copy()
    removed: list[int] = []
    for f in g.static_order(tie_break):
        if cnt[f] > 0:
            removed.append(int(f))
            cnt[g.partners(f)] -= 1
    return np.asarray(removed, dtype=np.int64)


def _pairwise_removals(g: _SimilarityGraph, tie_break: str) -> np.ndarray:
    """``'pairwise'``: pairs from the most similar (smallest MSE, then (i, j)); a pair whose members are
    both still kept loses the member with the higher initial counter (the static order's tie-break)."""
    order = g.static_order(tie_break)
    rank = np.full(g.n, g.n, dtype=np.int64)
    rank[order] = np.arange(len(order))
    alive = g.alive.copy()
    removed: list[int] = []
    for k in np.lexsort((g.j, g.i, g.mse)):
        a, b = g.i[k], g.j[k]
        if alive[a] and alive[b]:
            f = int(a if rank[a] < rank[b] else b)
            alive[f] = False
            removed.append(f)
    return np.asarray(removed, dtype=np.int64)


# --------------------------------------------------------------------------- the estimator


class DistributionSelector(SelectorMixin, BaseEstimator):
    """Unsupervised feature selection by the similarity of the features' distributions.

    Each feature is min-max scaled to [0, 1] and its PDF estimated with a
    Gaussian kernel density estimate on a common grid of ``grid_size`` points.
    Features ``i`` and ``j`` are *similar* when
    ``MSE_ij = mean_g (pdf_i(g) - pdf_j(g))^2 <= threshold``.  A feature's
    similarity counter is its number of similar partners.  Features are then
    removed by the rule ``removal`` until no two kept features are similar.
    The labels ``y`` are not used.

    Parameters
    ----------
    threshold : float, default=0.01
        Epsilon, the (inclusive) MSE below which two PDFs are similar; finite,
        >= 0.  Ignored when ``n_keep`` is given.  PDFs are densities on [0, 1],
        so MSE values are in density^2 units (on the UCI sets of the paper the
        pairwise MSEs range from about 1e-3 to 10).
    n_keep : int, float or None, default=None
        Alternative to ``threshold``: keep exactly this many features (int >= 1)
        or this fraction of them (float in (0, 1], rounded, at least 1).
        Epsilon is then the smallest pairwise MSE value at which the removal
        rule leaves at most ``n_keep`` features (found by bisection over the
        observed MSE values; stored in ``threshold_``); the removal sequence at
        that epsilon is cut after ``n_features - n_keep`` removals.  Constant
        features count as removed, so fewer than ``n_keep`` features remain when
        there are fewer non-constant ones.
    bandwidth : {'scott', 'silverman'} or float, default='scott'
        Kernel standard deviation: scipy.stats.gaussian_kde's rule applied to
        each scaled feature (``std(ddof=1) * N**(-1/5)`` for Scott), or a fixed
        positive value in scaled [0, 1] units (should exceed the grid spacing
        ``1/(grid_size-1)``).
    grid_size : int, default=256
        Number of points of the grid over [0, 1] on which the PDFs are
        estimated (linear binning + FFT convolution) and compared.
    removal : {'recount', 'static', 'pairwise'}, default='recount'
        Reading of the paper's step 4 ("among similar features, remove the one
        with the higher similarity counter"):

        - ``'recount'``: repeatedly remove the feature with the most similar
          partners among the features still kept; recount after each removal;
          stop when no similar pair is left.
        - ``'static'``: counters computed once; visit features in decreasing
          counter order and remove a feature if it still has a kept similar
          partner.
        - ``'pairwise'``: visit the similar pairs from the smallest MSE up; if
          both members are still kept, remove the one with the higher initial
          counter.  (Removing the higher-counter member of every pair,
          regardless of order, gives exactly the ``'static'`` result.)
    tie_break : {'last', 'first', 'closest'}, default='last'
        Which of several features with equally high counters goes first: the
        later column (earlier columns survive), the earlier column, or the one
        with the smallest mean MSE to its similar partners (then the later
        column; see :func:`removal_order`).
    memory_budget : int or str, default=1 GiB
        Working memory of the pair screen, in bytes or as ``'512M'``, ``'1G'``
        (at least 1M): its blocks of rows are sized so that one block's slab,
        candidates and their exact recheck fit in it.  It bounds the memory
        beyond the input, the PDFs and the result (the similar pairs, 24 bytes
        each); it never changes the result.

    Warns
    -----
    FeatselWarning
        When there are fewer rows than (non-constant) features and more than
        64 similar pairs per feature (estimated from a sample of 4,096 pairs
        before the screen when ``threshold`` is given): PDFs estimated from few
        rows are alike, and the pair screen's time and result grow with them.

    Attributes
    ----------
    n_features_in_ : int
        Number of features seen in ``fit``.
    feature_names_in_ : ndarray of str
        Column names, when ``X`` had string column names.
    data_min_, data_range_ : ndarray of shape (n_features_in_,)
        Per-feature minimum and range used for the min-max scaling.
    constant_ : ndarray of bool, shape (n_features_in_,)
        Constant features (range 0).  They have no PDF on [0, 1], carry no
        information and are always removed first (in column order); they take
        part in no pair and their counter is 0.
    bandwidths_ : ndarray of shape (n_features_in_,)
        Kernel standard deviation per feature in scaled units (0 for constants).
    grid_ : ndarray of shape (grid_size,)
        The evaluation grid ``linspace(0, 1, grid_size)``.
    pdfs_ : ndarray of shape (n_features_in_, grid_size)
        Estimated PDFs on ``grid_`` (zeros for constant features).
    threshold_ : float
        The epsilon actually used (``threshold``, or the one found for ``n_keep``).
    similar_pairs_ : ndarray of int, shape (n_pairs, 2)
        The similar pairs ``(i, j)``, ``i < j``, MSE <= ``threshold_``; the
        sparse part of the n x n MSE matrix that the method needs.
    pair_mse_ : ndarray of shape (n_pairs,)
        MSE of each similar pair (exact, float64).
    counters_ : ndarray of int, shape (n_features_in_,)
        Similarity counters of step 3 (number of similar partners, before any
        removal).
    removed_ : ndarray of int
        Removed feature indices in removal order (constants first).
    support_ : ndarray of bool, shape (n_features_in_,)
        Kept features (also ``get_support()``).

    See Also
    --------
    ClassConditionalDistributionSelector : supervised variant with per-class PDFs.

    Example
    -------
    >>> import numpy as np
    >>> from featsel.selector import DistributionSelector
    >>> rng = np.random.default_rng(0)
    >>> a = rng.normal(size=300)
    >>> X = np.column_stack([a, 2 * a + 1, rng.exponential(size=300)])
    >>> sel = DistributionSelector(threshold=1e-6).fit(X)
    >>> sel.counters_.tolist(), sel.get_support().tolist()
    ([1, 1, 0], [True, False, True])
    """

    def __init__(self, threshold=0.01, *, n_keep=None, bandwidth="scott", grid_size=256,
                 removal="recount", tie_break="last", memory_budget=DEFAULT_MEMORY_BUDGET):
        self.threshold = threshold
        self.n_keep = n_keep
        self.bandwidth = bandwidth
        self.grid_size = grid_size
        self.removal = removal
        self.tie_break = tie_break
        self.memory_budget = memory_budget

    # -- hooks overridden by the supervised variant

    def _validate_input(self, X, y):
        X = validate_data(self, X, dtype=[np.float64, np.float32], ensure_min_samples=2)
        return np.asarray(X, dtype=np.float64), None

    def _signatures(self, X, y, lo, span, constant, bandwidth, grid_size):
        """PDF estimates and the rows whose mean squared differences are the MSEs."""
        live = ~constant
        if live.all():
            grid, pdfs, h = grid_kde(X, lo, span, bandwidth, grid_size)
        else:
            pdfs = np.zeros((X.shape[1], grid_size))
            h = np.zeros(X.shape[1])
            grid, pdfs[live], h[live] = grid_kde(X[:, live], lo[live], span[live], bandwidth, grid_size)
        return grid, pdfs, h, pdfs

    # -- fitting

    def fit(self, X, y=None):
        """Estimate the PDFs, find the similar pairs and remove redundant features.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training data (finite numbers, at least 2 rows).
        y : ignored by the unsupervised selector (class labels for the
            class-conditional variant).

        Returns
        -------
        self : object
            The fitted selector.
        """
        threshold = check_threshold(self.threshold) if self.n_keep is None else None
        bandwidth = check_bandwidth(self.bandwidth)
        grid_size = check_grid_size(self.grid_size)
        removal = check_choice("removal", self.removal, REMOVAL_RULES)
        tie_break = check_choice("tie_break", self.tie_break, TIE_BREAKS)
        budget = check_memory_budget(self.memory_budget)
        X, y = self._validate_input(X, y)
        n_samples, n_features = X.shape
        n_keep = None if self.n_keep is None else resolve_n_keep(self.n_keep, n_features)

        lo = X.min(axis=0)
        span = X.max(axis=0) - lo
        constant = ~(span > 0)
        if constant.all():
            raise FeatselInputError(f"all {n_features} features are constant; nothing to select")
        self.data_min_ = lo
        self.data_range_ = span
        self.constant_ = constant

        grid, pdfs, h, sig = self._signatures(X, y, lo, span, constant, bandwidth, grid_size)
        self.grid_ = grid
        self.pdfs_ = pdfs
        self.bandwidths_ = h

        const_idx = np.flatnonzero(constant)
        live = np.flatnonzero(~constant)
        if n_keep is None:
            eps = threshold
            if 2 <= n_samples < len(live):  # the warning's first condition (cheap) before its sample
                a, b = _sample_pairs(live)
                share = float(np.mean(pair_mse(sig, a, b) <= eps)) if len(a) else 0.0
                _warn_if_crowded(n_samples, len(live), share * len(live) * (len(live) - 1) / 2, estimated=True)
            pi, pj, pm = similar_pairs(sig, eps, exclude=constant, memory_budget=budget)
            removed = removal_order(n_features, pi, pj, pm, rule=removal, tie_break=tie_break)
        else:
            eps, pi, pj, pm, removed = self._search_epsilon(sig, constant, n_keep, removal, tie_break, budget)
            _warn_if_crowded(n_samples, len(live), len(pi), estimated=False)
        self.threshold_ = float(eps)
        self.similar_pairs_ = np.column_stack([pi, pj]).astype(np.int64).reshape(-1, 2)
        self.pair_mse_ = pm
        self.counters_ = (np.bincount(pi, minlength=n_features)
                          + np.bincount(pj, minlength=n_features)).astype(np.int64)
        self.removed_ = np.concatenate([const_idx, removed]).astype(np.int64)
        support = np.ones(n_features, dtype=bool)
        support[self.removed_] = False
        self.support_ = support
        return self

    def _search_epsilon(self, sig, constant, n_keep, removal, tie_break, budget):
        n_features = len(constant)
        n_live = int((~constant).sum())
        n_remove = max(0, n_live - n_keep)
        if n_remove == 0:
            pi, pj, pm = similar_pairs(sig, 0.0, exclude=constant, memory_budget=budget)
            return 0.0, pi, pj, pm, np.empty(0, dtype=np.int64)

        def kept(i, j, m):
            return n_live - len(removal_order(n_features, i, j, m, rule=removal, tie_break=tie_break))

        if n_live <= _ALL_PAIRS_LIMIT:
            pi, pj, pm = similar_pairs(sig, np.inf, exclude=constant)
        else:
            # bracket epsilon from a deterministic sample of pairs, then widen by factors of 4
            a, b = _sample_pairs(np.flatnonzero(~constant))
            sample = pair_mse(sig, a, b)
            eps_hi = float(np.quantile(sample, min(1.0, 4.0 * n_live / max(1, n_live ** 2 / 2))))
            eps_hi = max(eps_hi, 1e-12)
            while True:
                pi, pj, pm = similar_pairs(sig, eps_hi, exclude=constant, memory_budget=budget)
                if kept(pi, pj, pm) <= n_keep or len(pi) == n_live * (n_live - 1) // 2:
                    break
                eps_hi *= 4.0
        values = np.unique(pm)
        lo_t, hi_t = 0, len(values) - 1  # kept(values[hi_t]) <= n_keep holds (complete graph at worst)
        while lo_t < hi_t:
            mid = (lo_t + hi_t) // 2
            sel = pm <= values[mid]
            if kept(pi[sel], pj[sel], pm[sel]) <= n_keep:
                hi_t = mid
            else:
                lo_t = mid + 1
        eps = float(values[hi_t])
        sel = pm <= eps
        pi, pj, pm = pi[sel], pj[sel], pm[sel]
        removed = removal_order(n_features, pi, pj, pm, rule=removal, tie_break=tie_break)[:n_remove]
        return eps, pi, pj, pm, removed

    def _get_support_mask(self):
        check_is_fitted(self, "support_")
        return self.support_

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        return tags


class ClassConditionalDistributionSelector(DistributionSelector):
    """Supervised variant: feature PDFs estimated per class (the paper's future work).

    The features are min-max scaled on all rows (so the per-class PDFs of a
    feature share one axis).  For every class ``c`` each feature's PDF is
    estimated from the rows of class ``c`` only; the MSE of a pair is the
    weighted mean over classes ``MSE_ij = sum_c w_c MSE_ij^(c)`` with weights
    ``w_c`` summing to one.  Everything else (threshold, counters, removal
    rules, constant features) is as in :class:`DistributionSelector`.

    A class with fewer than 2 rows, or in which a feature is constant, has no
    bandwidth by the rule; that feature's bandwidth on all rows is used instead
    (so a single-row class contributes one kernel bump).

    Parameters
    ----------
    threshold, n_keep, bandwidth, grid_size, removal, tie_break, memory_budget
        As in :class:`DistributionSelector`.
    class_weight : {'uniform', 'prior'}, default='uniform'
        ``'uniform'``: every class weighs ``1 / n_classes`` -- minority classes
        count as much as the majority, in the spirit of the paper's imbalanced
        data; ``'prior'``: ``w_c = n_c / N``.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
        The class labels.
    class_weights_ : ndarray of shape (n_classes,)
        The weights ``w_c``.
    pdfs_ : ndarray of shape (n_classes, n_features_in_, grid_size)
        Per-class PDFs on ``grid_``.
    bandwidths_ : ndarray of shape (n_classes, n_features_in_)
        Per-class kernel standard deviations (scaled units).
    grid_, threshold_, similar_pairs_, pair_mse_, counters_, removed_, support_, constant_,
    data_min_, data_range_, n_features_in_, feature_names_in_
        As in :class:`DistributionSelector` (``pair_mse_`` is the combined MSE).

    Example
    -------
    >>> import numpy as np
    >>> from featsel.selector import ClassConditionalDistributionSelector
    >>> rng = np.random.default_rng(0)
    >>> y = np.repeat([0, 1], 100)
    >>> a = rng.normal(size=200) + 3 * y
    >>> X = np.column_stack([a, a + 1, rng.normal(size=200)])
    >>> sel = ClassConditionalDistributionSelector(threshold=1e-6).fit(X, y)
    >>> sel.get_support().tolist()
    [True, False, True]
    """

    def __init__(self, threshold=0.01, *, n_keep=None, bandwidth="scott", grid_size=256,
                 removal="recount", tie_break="last", memory_budget=DEFAULT_MEMORY_BUDGET,
                 class_weight="uniform"):
        super().__init__(threshold=threshold, n_keep=n_keep, bandwidth=bandwidth, grid_size=grid_size,
                         removal=removal, tie_break=tie_break, memory_budget=memory_budget)
        self.class_weight = class_weight

    def _validate_input(self, X, y):
        check_choice("class_weight", self.class_weight, ("uniform", "prior"))
        if y is None:
            raise ValueError(
                f"{type(self).__name__} requires y to be passed, but the target y is None"
            )
        X, y = validate_data(self, X, y, dtype=[np.float64, np.float32], ensure_min_samples=2)
        return np.asarray(X, dtype=np.float64), np.asarray(y)

    def _signatures(self, X, y, lo, span, constant, bandwidth, grid_size):
        classes, y_idx, sizes = np.unique(y, return_inverse=True, return_counts=True)
        n_classes = len(classes)
        if self.class_weight == "prior":
            weights = sizes / sizes.sum()
        else:
            weights = np.full(n_classes, 1.0 / n_classes)
        self.classes_ = classes
        self.class_weights_ = weights
        n_features = X.shape[1]
        live = ~constant
        Xl, lo_l, span_l = X[:, live], lo[live], span[live]
        if isinstance(bandwidth, str):  # the rule on all rows: fallback for classes without a spread
            h_all = kde_bandwidths((Xl - lo_l) / span_l, bandwidth)
        else:
            h_all = np.full(len(lo_l), float(bandwidth))
        pdfs = np.zeros((n_classes, n_features, grid_size))
        hs = np.zeros((n_classes, n_features))
        grid = np.linspace(0.0, 1.0, grid_size)
        for c in range(n_classes):
            grid, pdfs[c][live], hs[c][live] = grid_kde(Xl[y_idx == c], lo_l, span_l, bandwidth, grid_size,
                                                        fallback=h_all)
        # mean over the C*G stacked columns of sqrt(C w_c) * pdf_c equals sum_c w_c MSE^(c)
        scale = np.sqrt(n_classes * weights)[:, None, None]
        sig = np.transpose(pdfs * scale, (1, 0, 2)).reshape(n_features, n_classes * grid_size)
        return grid, pdfs, hs, sig

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        return tags
