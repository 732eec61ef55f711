"""Batched Gaussian KDE on a grid and blockwise pairwise MSE between PDFs.

The selector compares the estimated PDFs of all features with each other.  Two
pieces of numerical work dominate, and both live here:

1. :func:`grid_kde` (and :func:`binned_kde` for data already in [0, 1]) -- one
   Gaussian KDE per feature, evaluated on a common regular grid over [0, 1].
   The data are min-max scaled to grid positions in float64 and rounded once to
   float32, feature-major; *linearly binned* onto the grid (each value splits its
   unit weight between the two neighbouring grid points in proportion to
   closeness; two float32 scatter-adds); and the bin counts are convolved with
   the sampled Gaussian kernel by a float32 FFT whose kernel spectrum is the
   closed form of the sampled Gaussian's DFT.  Features go in batches of about
   2^17 values, so the temporaries stay in cache and are reused instead of
   being fresh pages.  Cost O(N n + n G log G) instead of O(N n G).  The result
   approximates ``scipy.stats.gaussian_kde(x)(grid)`` (same bandwidth rules)
   with an error of order (grid spacing / bandwidth)^2.

2. :func:`similar_pairs` -- all pairs (i, j), i < j, whose mean squared
   difference ``MSE_ij = mean_g (p_i[g] - p_j[g])^2`` is at most ``eps``.  It
   uses ``MSE_ij >= |c_i - c_j|^2`` on the first k orthonormal DCT coefficients
   ``c`` of the rows (Bessel; computed by one float32 matrix product, whose
   rounding is bounded and added to the threshold), rows sorted by a 1-Lipschitz
   key so that a block of rows meets only a window of columns, and one float32
   matrix product per block of rows with a rigorous rounding margin.  At most
   one ``block x n`` slab of the n x n matrix exists at a time.  Every candidate
   is then recomputed exactly in float64 from the PDF differences, so the pairs
   and their MSE values are those of the dense float64 matrix and do not depend
   on float32 rounding or BLAS.
"""

from __future__ import annotations

import functools
import math
import numbers

import numpy as np
import scipy.sparse as sp
from scipy import fft as sp_fft

__all__ = [
    "bandwidth_factor",
    "kde_bandwidths",
    "binned_kde",
    "grid_kde",
    "pairwise_mse",
    "similar_pairs",
    "pair_mse",
    "DEFAULT_MEMORY_BUDGET",
]

_SQRT_2PI = np.sqrt(2.0 * np.pi)
try:  # the kernel behind csr_array(...).toarray(), without its per-call checks (~30 us)
    from scipy.sparse._sparsetools import csr_todense as _csr_todense
except ImportError:  # pragma: no cover - private scipy API moved: the public path below
    _csr_todense = None
_BATCH_VALUES = 2**17  # values per KDE batch (see grid_kde)

#: default memory budget of the pair screen's working set (bytes)
DEFAULT_MEMORY_BUDGET = 1 << 30
#: bytes of working memory per entry of a screening slab when every entry is a candidate: the float32
#: slab (4) and hit mask (1), the candidates' flat, row and column indices (3 x 8), their global indices
#: (2 x 8), exact MSE (8), the pairs kept (2 x 4 + 8) and the temporaries of their selection (16)
BYTES_PER_SLAB_ENTRY = 80


def bandwidth_factor(rule: str, n_samples: int) -> float:
    """scipy.stats.gaussian_kde's one-dimensional bandwidth factor.

    ``'scott'``: ``n ** (-1/5)``; ``'silverman'``: ``(3 n / 4) ** (-1/5)``.
    The kernel standard deviation is ``factor * std(x, ddof=1)``.
    """
    if rule == "scott":
        return float(n_samples) ** (-0.2)
    if rule == "silverman":
        return (n_samples * 3.0 / 4.0) ** (-0.2)
    raise ValueError(f"unknown bandwidth rule {rule!r}; expected 'scott', 'silverman' or a positive number")


def kde_bandwidths(X: np.ndarray, bandwidth="scott") -> np.ndarray:
    """Kernel standard deviation per column of ``X``.

    Parameters
    ----------
    X : ndarray of shape (N, n)
        Data, one feature per column (already scaled).
    bandwidth : {'scott', 'silverman'} or float
        A rule (as scipy.stats.gaussian_kde, std with ddof=1) or a fixed positive
        bandwidth in the units of ``X``.

    Returns
    -------
    h : ndarray of shape (n,), float64
        Columns with zero spread (or fewer than 2 rows) get 0 under a rule.
    """
    X = np.asarray(X, dtype=np.float64)
    n_samples, n_features = X.shape
    if isinstance(bandwidth, numbers.Real) and not isinstance(bandwidth, bool):
        return np.full(n_features, float(bandwidth))
    factor = bandwidth_factor(bandwidth, max(n_samples, 1))
    if n_samples < 2:
        return np.zeros(n_features)
    # one pass over the data (the columns are scaled to [0, 1], so no cancellation worth the name)
    mean = X.mean(axis=0)
    sq = np.einsum("ij,ij->j", X, X)
    var = np.maximum(sq - n_samples * mean * mean, 0.0) / (n_samples - 1)
    return np.sqrt(var) * factor


def _scaled(X: np.ndarray, lo: np.ndarray, span: np.ndarray, grid_size: int) -> np.ndarray:
    """Grid positions ``(X - lo) / span * (G - 1)`` in float64, sample-major like ``X``.

    Computed in float64 and later rounded once to float32, so that an affine copy of a feature
    gets the same positions (and the same PDF) but for a rare last-bit tie.
    """
    out = np.subtract(X, lo)
    out *= (grid_size - 1) / span
    return out


def _positions(scaled: np.ndarray, grid_size: int) -> np.ndarray:
    """Feature-major float32 copy of (a column slice of) :func:`_scaled`, clipped to [0, G - 1]."""
    pos = np.empty((scaled.shape[1], scaled.shape[0]), dtype=np.float32)
    np.copyto(pos, scaled.T, casting="unsafe")
    return np.clip(pos, 0.0, grid_size - 1, out=pos)


def _rule_sigma(pos: np.ndarray, rule: str) -> np.ndarray:
    """Bandwidth rule on grid positions: kernel std in grid units, float64 (0 for constant rows).

    Pairwise float32 sums along each row (numpy sums a contiguous axis pairwise, relative error
    ~log2(N) u): first the mean, then the squared deviations from it -- all terms positive, so no
    cancellation whatever the offset of the data.  Relative error about 1e-6 at any N.
    """
    n_samples = pos.shape[1]
    if n_samples < 2:
        return np.zeros(len(pos))
    mean = pos.sum(axis=1) / np.float32(n_samples)
    dev = pos - mean[:, None]
    np.square(dev, out=dev)
    var = dev.sum(axis=1).astype(np.float64) / (n_samples - 1)
    # a constant row can leave a rounding residue (its float32 mean need not be its value):
    # rows with a tiny variance are checked for being exactly constant
    tiny = np.flatnonzero(var < 1e-6)
    if len(tiny):
        var[tiny[np.all(pos[tiny] == pos[tiny, :1], axis=1)]] = 0.0
    return np.sqrt(var) * bandwidth_factor(rule, n_samples)


def _bin_counts(pos: np.ndarray, grid_size: int, length: int) -> np.ndarray:
    """Linear binning of each row of ``pos`` (grid positions in [0, G - 1], float32).

    Each value splits its unit weight between the grid points floor(pos) and floor(pos) + 1
    in proportion to closeness.  Returns float32 counts of shape (n, length) with the bins at
    0..G-1 and zeros after them (the zero padding of the FFT that follows).  The two scatters
    are sums of duplicate entries of a one-row sparse matrix (scipy's csr -> dense conversion
    adds up duplicates): about twice as fast as np.bincount, which makes a pass over the indices
    for their range and always returns float64.  Clobbers ``pos``.  The indices are in range by
    construction (0 <= floor(pos) <= G - 1).
    """
    n, n_samples = pos.shape
    floor = np.floor(pos)
    frac = np.subtract(pos, floor, out=pos)  # weight of the upper neighbour
    idx = floor.astype(np.int32)
    del floor
    idx += (np.arange(n, dtype=np.int32) * np.int32(length))[:, None]
    flat = idx.ravel()
    indptr = np.array([0, flat.size], dtype=np.int32 if flat.size < 2**31 else np.int64)
    size = n * length
    if _csr_todense is not None:
        # scipy's C++ kernel adds into the buffer: the upper shares go to a view shifted by one
        # bin (a value at the last grid point G - 1 has an upper share of 0, in the padding)
        out = np.zeros(size + 1, dtype=np.float32)
        _csr_todense(1, size, indptr, flat, frac.ravel(), out[1:])
        _csr_todense(1, size, indptr, flat, np.subtract(1.0, frac, out=frac).ravel(), out[:-1])
        return out[:-1].reshape(n, length)
    upper = sp.csr_array((frac.ravel(), flat, indptr), shape=(1, size)).toarray().reshape(n, length)
    lower = np.subtract(1.0, frac, out=frac)
    counts = sp.csr_array((lower.ravel(), flat, indptr), shape=(1, size)).toarray().reshape(n, length)
    counts[:, 1:grid_size] += upper[:, :grid_size - 1]
    return counts


def _kernel_spectrum(sigma: np.ndarray, n_samples: int, grid_size: int, length: int) -> np.ndarray:
    """Real DFT (length ``length``) of the sampled Gaussian kernels, float32, shape (n, n_freq).

    The kernel of row i is ``phi(l / sigma_i) / (sigma_i N delta)`` at integer lags l (grid
    units; ``delta = 1 / (G - 1)``), so that the convolution with the bin counts is the KDE at
    the grid points.  For ``3 <= sigma <= (length - G + 1) / 8`` the DFT of the lags
    ``|l| <= G - 1`` equals, to below 1e-14 of its peak, the closed form of the DFT of the whole
    sampled Gaussian (Poisson summation), ``(G - 1) / N * exp(-2 pi^2 sigma^2 nu^2)`` with
    ``nu = k / length``: the aliased terms are below exp(-44) there, the lags beyond G - 1 below
    exp(-32).  Other rows (very narrow or very wide kernels) get the DFT of the sampled kernel.
    Only the first ``n_freq <= length // 2 + 1`` frequencies are returned: those where some row's
    spectrum is above exp(-80) ~ 2e-35 of its peak (the rest is zero to float32 precision).
    """
    odd = (sigma < 3.0) | (sigma > (length - grid_size + 1) / 8.0)
    n_freq = length // 2 + 1
    if not odd.all():
        # exp(-2 pi^2 sigma^2 nu^2) < exp(-80) for nu > sqrt(80 / (2 pi^2)) / sigma
        n_freq = min(n_freq, int(math.ceil(2.02 * length / float(np.min(sigma[~odd])))) + 1)
        if odd.any():
            n_freq = length // 2 + 1
    nu2 = (np.arange(n_freq, dtype=np.float32) / np.float32(length)) ** 2
    coef = (2.0 * np.pi**2 * sigma * sigma).astype(np.float32)[:, None]
    arg = coef * nu2
    np.minimum(arg, 80.0, out=arg)  # exp(-80) ~ 2e-35: no denormals (slow, and meaningless)
    spec = np.exp(-arg, out=arg)
    spec *= np.float32((grid_size - 1) / n_samples)
    odd = np.flatnonzero(odd)
    if len(odd):
        lags = np.zeros(length)
        lags[:grid_size] = np.arange(grid_size)
        lags[length - grid_size + 1:] = -np.arange(grid_size - 1, 0, -1)
        s = sigma[odd, None]
        kern = np.exp(-0.5 * (lags[None, :] / s) ** 2) * ((grid_size - 1) / (_SQRT_2PI * n_samples) / s)
        kern[:, grid_size:length - grid_size + 1] = 0.0
        spec[odd] = sp_fft.rfft(kern, axis=1).real  # symmetric kernel: real spectrum
    return spec


def _kde_rows(pos: np.ndarray, sigma: np.ndarray, grid_size: int) -> np.ndarray:
    """KDE of each row of grid positions with kernel std ``sigma`` (grid units): float32 (n, G).

    Linear binning, then a circular FFT convolution of length L >= 2G - 1 (no wrap-around on
    the outputs 0..G-1), in float32 (relative error ~3e-7 of the peak, far below the binning
    error ~1e-4).  Clobbers ``pos``.
    """
    n_samples = pos.shape[1]
    length = sp_fft.next_fast_len(2 * grid_size - 1, real=True)
    counts = _bin_counts(pos, grid_size, length)
    spec = sp_fft.rfft(counts, axis=1, overwrite_x=True)
    kern = _kernel_spectrum(sigma, n_samples, grid_size, length)
    spec = spec[:, :kern.shape[1]]
    spec *= kern
    out = sp_fft.irfft(spec, n=length, axis=1)[:, :grid_size]  # zero-pads the cut frequencies
    return np.maximum(out, 0.0, out=out)  # FFT round-off can leave tiny negatives


def grid_kde(X: np.ndarray, lo: np.ndarray, span: np.ndarray, bandwidth="scott", grid_size: int = 256, *,
             fallback: np.ndarray | None = None, batch_size: int = 2048):
    """Gaussian KDE of every min-max scaled column of ``X`` on ``linspace(0, 1, grid_size)``.

    Parameters
    ----------
    X : ndarray of shape (N, n)
        Raw data; column k is scaled as ``(X[:, k] - lo[k]) / span[k]`` (values outside [0, 1]
        after scaling are clipped onto the grid ends).
    lo, span : ndarray of shape (n,)
        The min-max scaling (``span > 0``).
    bandwidth : {'scott', 'silverman'}, float or ndarray of shape (n,)
        A rule applied to each scaled column (scipy.stats.gaussian_kde's rules, std with ddof=1),
        or kernel standard deviations in scaled units.
    grid_size : int, default=256
        Number of grid points G.
    fallback : ndarray of shape (n,), optional
        Bandwidths (scaled units) for the columns whose rule gives 0 (fewer than 2 rows, or
        constant on these rows).
    batch_size : int, default=2048
        Columns processed at once (bounds the working memory).

    Returns
    -------
    grid : ndarray of shape (G,)
    pdfs : ndarray of shape (n, G), float64
        The KDE at the grid points (values are float32 numbers).
    h : ndarray of shape (n,), float64
        The kernel standard deviations used (scaled units).
    """
    X = np.asarray(X)
    lo = np.asarray(lo, dtype=np.float64)
    span = np.asarray(span, dtype=np.float64)
    n_samples, n_features = X.shape
    if grid_size < 2:
        raise ValueError(f"grid_size must be at least 2, got {grid_size}")
    rule = isinstance(bandwidth, str)
    if not rule:
        h_all = np.broadcast_to(np.asarray(bandwidth, dtype=np.float64), (n_features,))
        if np.any(~(h_all > 0)):
            raise ValueError("bandwidths must be positive, one per feature")
    pdfs = np.empty((n_features, grid_size))
    h = np.empty(n_features)
    # ~2^17 values per batch: the temporaries (about 512 KiB each) stay in cache and are reused
    # by the allocator instead of being fresh pages (page faults cost as much as the arithmetic)
    length = sp_fft.next_fast_len(2 * grid_size - 1, real=True)
    batch = int(min(batch_size, max(32, _BATCH_VALUES // max(n_samples, length)), 2**30 // max(1, n_samples)))
    batch = max(1, batch)
    # the float64 scaling is done on slabs of about 2^20 values (a strided column slice of X per
    # small batch is much slower), the float32 transposing copy per small batch
    slab_cols = max(batch, (2**20 // max(1, n_samples)) // batch * batch)
    scaled = None
    for a in range(0, n_features, batch):
        b = min(a + batch, n_features)
        if a % slab_cols == 0:
            s0 = a
            s1 = min(a + slab_cols, n_features)
            scaled = _scaled(X[:, s0:s1], lo[s0:s1], span[s0:s1], grid_size)
        pos = _positions(scaled[:, a - s0:b - s0], grid_size)
        if rule:
            sigma = _rule_sigma(pos, bandwidth)
            if fallback is not None:
                sigma = np.where(sigma > 0, sigma, np.asarray(fallback[a:b], dtype=np.float64) * (grid_size - 1))
            if np.any(~(sigma > 0)):
                raise ValueError("bandwidths must be positive, one per feature (constant column?)")
        else:
            sigma = h_all[a:b] * (grid_size - 1)
        h[a:b] = sigma / (grid_size - 1)
        pdfs[a:b] = _kde_rows(pos, sigma, grid_size)
    return np.linspace(0.0, 1.0, grid_size), pdfs, h


def binned_kde(X01: np.ndarray, h: np.ndarray, grid_size: int = 256, batch_size: int = 2048):
    """Gaussian KDE of every column of ``X01`` on a regular grid over [0, 1].

    Parameters
    ----------
    X01 : ndarray of shape (N, n)
        Data scaled to [0, 1] (values outside are clipped onto the grid ends).
    h : ndarray of shape (n,)
        Kernel standard deviation per column, positive (see :func:`kde_bandwidths`).
    grid_size : int, default=256
        Number of grid points G (including both ends), at least 2.
    batch_size : int, default=2048
        Number of features transformed at once (bounds the FFT buffers).

    Returns
    -------
    grid : ndarray of shape (G,)
        ``linspace(0, 1, G)``.
    pdfs : ndarray of shape (n, G), float64
        ``pdfs[i, g] ~= (1/N) sum_k phi_h((grid[g] - x_ki)) `` with the Gaussian
        density ``phi_h``, i.e. the KDE evaluated at the grid points.

    Example
    -------
    >>> import numpy as np
    >>> from featsel.kde import binned_kde
    >>> x = np.linspace(0, 1, 101)[:, None]
    >>> grid, p = binned_kde(x, np.array([0.1]), grid_size=65)
    >>> p.shape
    (1, 65)
    """
    X01 = np.asarray(X01, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    n_features = X01.shape[1]
    if h.shape != (n_features,) or np.any(~(h > 0)):
        raise ValueError("bandwidths must be positive, one per feature")
    grid, pdfs, _ = grid_kde(X01, np.zeros(n_features), np.ones(n_features), h, grid_size,
                             batch_size=batch_size)
    return grid, pdfs


def pairwise_mse(P: np.ndarray) -> np.ndarray:
    """Dense n x n matrix of ``mean_g (P[i, g] - P[j, g])^2`` (float64, for small n and tests).

    Uses the same difference formula as :func:`pair_mse` (bit-identical values),
    without any screening.
    """
    P = np.asarray(P, dtype=np.float64)
    n = len(P)
    a, b = np.divmod(np.arange(n * n), n)
    return pair_mse(P, a, b).reshape(n, n)


def pair_mse(P: np.ndarray, i: np.ndarray, j: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Exact float64 MSE of the listed pairs ``(i[k], j[k])``, computed from differences.

    Small chunks keep the gathered rows in cache (256 pairs: about twice as fast as 8192).
    """
    out = np.empty(len(i))
    for a in range(0, len(i), chunk):
        d = P[i[a:a + chunk]] - P[j[a:a + chunk]]
        out[a:a + chunk] = np.einsum("ij,ij->i", d, d) / P.shape[1]
    return out


@functools.lru_cache(maxsize=16)
def _dct_basis(m: int, k: int, dtype) -> np.ndarray:
    """The first ``k`` orthonormal DCT-II basis vectors of length ``m``, over ``sqrt(m)``: (m, k).

    ``p @ W`` are the first k coefficients of ``p / sqrt(m)`` in an orthonormal basis, so
    ``|(p_i - p_j) @ W|^2 <= mean((p_i - p_j)^2)`` (Bessel).  Cached, read-only.
    """
    g = np.arange(m, dtype=np.float64)[:, None]
    j = np.arange(k, dtype=np.float64)[None, :]
    W = np.cos(np.pi * j * (2.0 * g + 1.0) / (2.0 * m)) * (math.sqrt(2.0) / m)
    W[:, 0] = 1.0 / m
    W = W.astype(dtype)
    W.flags.writeable = False
    return W


def _screen_coefficients(Pd: np.ndarray, s: np.ndarray, eps: float):
    """Low-frequency DCT coefficients of the rows for the pair screen, by one matrix product.

    With the orthonormal DCT-II ``c = D p / sqrt(m)`` (Parseval: ``mean((p_i - p_j)^2) =
    |c_i - c_j|^2``), the squared distance over the first ``k`` coefficients is a lower bound of
    the MSE, so screening on it misses no similar pair; the exact check that follows removes the
    false candidates.  KDE curves are smooth, so a few dozen coefficients usually hold nearly all
    the energy: ``k`` is the smallest multiple of 8 whose left-out energy ``s - |c[:k]|^2`` is at
    most ``eps / 100`` for every row (false candidates then have MSE below about 1.44 eps), but
    not below the resolution of the screen (16 u max(s)).  Only ``K = 64`` coefficients are
    computed first, more (x4) if that is not enough.

    Returns ``(Q, K)``: the coefficients (rows of ``Pd @ W``, first k columns) in the dtype of
    ``Pd`` and the number K of coefficients that were computed (for the rounding bound).
    """
    m_cols = Pd.shape[1]
    u = float(np.finfo(Pd.dtype).eps) / 2.0
    target = max(eps / 100.0, 16.0 * u * float(s.max()))
    K = min(m_cols, 64)
    while True:
        Q = Pd @ _dct_basis(m_cols, K, Pd.dtype)
        if K == m_cols:
            break
        # energy kept by the first 8, 16, ... coefficients (float32 group sums: only picks k)
        sq = np.square(Q[:, :K // 8 * 8]).reshape(len(Q), K // 8, 8).sum(axis=2, dtype=np.float64)
        tail_max = np.max(s[:, None] - np.cumsum(sq, axis=1), axis=0)
        ok = np.flatnonzero(tail_max <= target)
        if len(ok):
            return np.ascontiguousarray(Q[:, :8 * (int(ok[0]) + 1)]), K
        K = min(m_cols, 4 * K)
    # all coefficients: the smallest multiple of 8 (or all) whose tail is small enough
    energy = np.cumsum(np.square(Q, dtype=np.float64), axis=1)
    tail_max = np.max(s[:, None] - energy, axis=0)
    for t in range(8, m_cols, 8):
        if tail_max[t - 1] <= target:
            return np.ascontiguousarray(Q[:, :t]), K
    return Q, K


def _window_area(key: np.ndarray, reach: float, block: int) -> int:
    """Number of slab entries the blockwise screen computes with rows sorted by ``key``."""
    starts = np.arange(0, len(key), block)
    ends = np.minimum(starts + block, len(key))
    his = np.searchsorted(key, key[ends - 1] + reach, side="right")
    return int(np.sum((ends - starts) * (his - starts)))


def similar_pairs(P: np.ndarray, eps: float, *, dtype=np.float32, block_bytes: int = 64 << 20,
                  exclude: np.ndarray | None = None, block_rows: int = 256,
                  memory_budget: int = DEFAULT_MEMORY_BUDGET):
    """All pairs i < j with ``mean_g (P[i, g] - P[j, g])^2 <= eps``, blockwise.

    Parameters
    ----------
    P : ndarray of shape (n, G)
        The rows (PDFs on a grid, or stacked weighted per-class PDFs).
    eps : float
        Threshold (inclusive).
    dtype : numpy float dtype, default=float32
        Precision of the screening matrix products.
    block_bytes : int, default=64 MiB
        Size budget of the one ``block x n`` slab held at a time.
    exclude : ndarray of bool of shape (n,) or None
        Rows to leave out entirely (e.g. constant features).
    block_rows : int, default=256
        At most this many rows per block (a 256 x n float32 slab stays in cache for n ~ 2,000).
    memory_budget : int, default=1 GiB
        Bytes the working memory of one block may take: the slab, its hit mask, the candidates
        and their exact recheck (about :data:`BYTES_PER_SLAB_ENTRY` bytes per slab entry when
        every entry is a candidate).  Blocks get fewer rows when ``n`` is large; the budget does
        not cover the result (the similar pairs found, 16 bytes each while the screen runs, 24
        in the arrays returned), whose size is set by the data and ``eps``.

    Returns
    -------
    i, j : ndarray of int64, shape (m,)
        The similar pairs, ``i < j``, sorted by (i, j).
    mse : ndarray of float64, shape (m,)
        Their exact MSE.

    Notes
    -----
    Screen: the first k DCT coefficients ``Q = fl(P_d @ W)`` of every row (:func:`_dct_basis`)
    in ``dtype``, and one matrix product per block of rows giving ``|Q_i - Q_j|^2`` lowered by
    a bound of its own rounding.  The rounding of ``Q`` itself (P and W rounded to dtype, a
    length-G dot product) is at most ``e r_i`` with ``r_i = |p_i| / sqrt(G)`` and
    ``e = u (1 + sqrt(K)) + sqrt(K) gamma_G`` (norm-wise, any summation order), so a similar pair
    has a screen value of at most ``(sqrt(eps) + e (r_i + r_j))^2``: that is the screen
    threshold, and no similar pair is missed.  Rows are sorted by a 1-Lipschitz key, so that a
    block of rows meets only the window of columns whose key is within reach: either ``r``
    (``|r_i - r_j| <= sqrt(MSE_ij)``) or the coefficient ``t = Q[:, c]`` with the largest
    variance (``|t_i - t_j| <= |Q_i - Q_j|``), whichever leaves the smaller windows (the norms of
    nearly uniform PDFs are all alike; their low-frequency coefficients are not).  Every candidate is
    then recomputed exactly in float64 from the differences of the rows, block by block, so that
    only the similar pairs found are kept from one block to the next.
    """
    P = np.asarray(P, dtype=np.float64)
    n, G = P.shape
    dtype = np.dtype(dtype).type
    keep = np.arange(n) if exclude is None else np.flatnonzero(~np.asarray(exclude, dtype=bool))
    empty = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0))
    m = len(keep)
    if m < 2:
        return empty
    Pk = P if m == n else P[keep]
    s = np.einsum("ij,ij->i", Pk, Pk) / G
    if not math.isfinite(eps):  # every pair (the n_keep search on few features)
        ci, cj = np.triu_indices(m, 1)
        return _exact_sorted(P, keep, ci, cj, eps, n)
    Q, K = _screen_coefficients(Pk.astype(dtype), s, eps)
    del Pk
    k = Q.shape[1]
    r = np.sqrt(s)
    r_max = float(r.max())
    u = float(np.finfo(dtype).eps) / 2.0
    gamma = G * u / (1.0 - G * u) if G * u < 0.5 else np.inf
    e_rel = (u * (1.0 + math.sqrt(K)) + math.sqrt(K) * gamma) * (1.0 + 1e-6)
    root = math.sqrt(eps)
    block = int(max(1, min(m, block_rows, block_bytes // (np.dtype(dtype).itemsize * m),
                           int(memory_budget) // (BYTES_PER_SLAB_ENTRY * m))))
    # sort key: r, or the first principal projection of Q (reach widened by the rounding of Q);
    # slack for the float64 rounding of the keys, so the window never cuts a pair
    key, reach = np.sort(r), root * (1.0 + 1e-9) + 1e-12 * r_max
    order = np.argsort(r, kind="stable")
    if m >= 4 * block:
        # the coefficient with the largest spread (nearly as good as the first principal axis)
        t = Q[:, int(np.argmax(Q.var(axis=0)))].astype(np.float64)
        t_order = np.argsort(t, kind="stable")
        t_key = t[t_order]
        t_reach = (root + 2.0 * e_rel * r_max) * (1.0 + 1e-9) + 1e-12 * r_max
        if _window_area(t_key, t_reach, block) < _window_area(key, reach, block):
            key, reach, order = t_key, t_reach, t_order
    keep = keep[order]
    Ps = P[keep]  # the rows in screening order, for the exact recheck of each block's candidates
    Q = Q[order]
    r = r[order]
    # One product gives the whole screening value: [-2q_i, s_i', 1] . [q_j, 1, s_j'] =
    # s_i' + s_j' - 2<q_i, q_j> with s' = (1 - tol) |q|^2.  Its float rounding (any summation
    # order, k + 2 terms, s' rounded to dtype) is at most 2 (k + 10) u (|q_i|^2 + |q_j|^2); using
    # s' = (1 - tol) |q|^2 lowers the value by more than that, so it never exceeds |q_i - q_j|^2.
    tol = 2.0 * (k + 10) * u
    s_low = (1.0 - tol) * np.einsum("ij,ij->i", Q, Q, dtype=np.float64)
    A = np.empty((m, k + 2), dtype=dtype)
    BT = np.empty((k + 2, m), dtype=dtype)
    np.multiply(Q, -2.0, out=A[:, :k])
    A[:, k] = s_low
    A[:, k + 1] = 1.0
    BT[:k] = Q.T
    BT[k] = 1.0
    BT[k + 1] = s_low
    del Q
    buf = np.empty(block * m, dtype=dtype)
    hit_buf = np.empty(block * m, dtype=bool)
    found = _PairAccumulator(n)
    for a in range(0, m, block):
        b = min(a + block, m)
        hi = int(np.searchsorted(key, key[b - 1] + reach, side="right"))
        rows, cols = b - a, hi - a
        slab = np.matmul(A[a:b], BT[:, a:hi], out=buf[:rows * cols].reshape(rows, cols))
        bound = (root + e_rel * 2.0 * float(r[a:hi].max())) ** 2 * (1.0 + 1e-12)
        thr = dtype(bound)
        while float(thr) < bound:  # never round the threshold down
            thr = np.nextafter(thr, dtype(np.inf))
        hit = np.less_equal(slab, thr, out=hit_buf[:rows * cols].reshape(rows, cols))
        # j > i only (the block's diagonal square holds both orders)
        hit[np.tril_indices(rows, 0, cols)] = False
        f = np.flatnonzero(hit)
        if len(f):
            ii, jj = np.divmod(f, cols)
            del f
            ii += a
            jj += a
            mse = _candidate_mse(Ps, ii, jj)
            found.add(keep[ii], keep[jj], mse, eps)
    return found.result()


def _candidate_mse(Ps: np.ndarray, ii: np.ndarray, jj: np.ndarray) -> np.ndarray:
    """Exact MSE of the candidate pairs ``(ii[k], jj[k])`` (rows of ``Ps``), grouped by row.

    The candidates come row-major from one block: for each row ``i`` the differences to its
    candidate partners are taken against one copy of ``Ps[i]``, from a contiguous slice of ``Ps``
    when the partners fill at least a quarter of their span (no gather), else from the gathered
    rows.  Every value is ``einsum(d, d) / G`` of the row difference, exactly as :func:`pair_mse`
    computes it (the sign of ``d`` does not change its square), so the values are the same bits.
    """
    G = Ps.shape[1]
    out = np.empty(len(ii))
    width = int(np.max(jj) - np.min(ii)) + 1 if len(ii) else 0
    buf = np.empty((min(width, len(Ps)), G))  # reused: fresh pages per row would cost more than the work
    starts = np.flatnonzero(np.r_[True, ii[1:] != ii[:-1]])
    ends = np.r_[starts[1:], len(ii)]
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        i = int(ii[s])
        js = jj[s:e]
        j0, j1 = int(js[0]), int(js[-1]) + 1
        if 4 * (e - s) >= j1 - j0:
            d = np.subtract(Ps[j0:j1], Ps[i], out=buf[:j1 - j0])
            out[s:e] = (np.einsum("ij,ij->i", d, d) / G)[js - j0]
        else:
            d = np.take(Ps, js, axis=0, out=buf[:e - s])
            d -= Ps[i]
            out[s:e] = np.einsum("ij,ij->i", d, d) / G
    return out


class _PairAccumulator:
    """The similar pairs found block by block: exact recheck, compact storage, one sort at the end."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.index_dtype = np.int32 if n < 2**31 else np.int64
        self.lo: list[np.ndarray] = []
        self.hi: list[np.ndarray] = []
        self.mse: list[np.ndarray] = []

    def add(self, gi: np.ndarray, gj: np.ndarray, exact: np.ndarray, eps: float) -> None:
        """Keep the candidates ``(gi, gj)`` (row indices) whose exact MSE is within ``eps``."""
        ok = np.flatnonzero(exact <= eps)
        gi, gj = gi[ok], gj[ok]
        self.lo.append(np.minimum(gi, gj).astype(self.index_dtype))
        self.hi.append(np.maximum(gi, gj).astype(self.index_dtype))
        self.mse.append(exact[ok])

    def result(self):
        """``(i, j, mse)`` sorted by (i, j): int64, int64, float64."""
        if not self.lo:
            return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0)
        lo = np.concatenate(self.lo)
        self.lo = []
        hi = np.concatenate(self.hi)
        self.hi = []
        mse = np.concatenate(self.mse)
        self.mse = []
        srt = np.argsort(lo.astype(np.int64) * np.int64(self.n) + hi)  # distinct keys: no need for a stable sort
        return lo[srt].astype(np.int64), hi[srt].astype(np.int64), mse[srt]


def _exact_sorted(P, keep, ci, cj, eps, n):
    """Exact float64 recheck of the candidates (positions in ``keep``); pairs sorted by (i, j)."""
    found = _PairAccumulator(n)
    gi, gj = keep[ci], keep[cj]
    found.add(gi, gj, pair_mse(P, gi, gj), eps)
    return found.result()
