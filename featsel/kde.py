"""Batched Gaussian KDE on a grid and blockwise pairwise MSE between PDFs.

The selector compares the estimated PDFs of all features with each other.  Two
pieces of numerical work dominate, and both live here:

1. :func:`binned_kde` -- one Gaussian KDE per feature, evaluated on a common
   regular grid over [0, 1] (the features are min-max scaled first).  The data
   are *linearly binned* onto the grid (each value splits its unit weight
   between the two neighbouring grid points in proportion to closeness) and the
   bin counts are convolved with the sampled Gaussian kernel by FFT, all
   features of a batch at once.  Cost O(N n + n G log G) instead of O(N n G).
   The result approximates ``scipy.stats.gaussian_kde(x)(grid)`` (same
   bandwidth rules) with an error of order (grid spacing / bandwidth)^2.

2. :func:`similar_pairs` -- all pairs (i, j), i < j, whose mean squared
   difference ``MSE_ij = mean_g (p_i[g] - p_j[g])^2`` is at most ``eps``.  It
   uses ``MSE_ij = s_i + s_j - 2 <q_i, q_j>`` on the first k orthonormal DCT
   coefficients ``q`` of the rows (a lower bound of the MSE by Parseval, so no
   pair is missed), rows sorted by norm so that a block of rows meets only the
   window of columns whose norm is within ``sqrt(eps)`` (triangle inequality),
   and one float32 matrix product per block of rows with a rigorous rounding
   margin.  At most one ``block x n`` slab of the n x n matrix exists at a
   time.  Every candidate is then recomputed exactly in float64 from the PDF
   differences, so the pairs and their MSE values are those of the dense
   float64 matrix and do not depend on float32 rounding or BLAS.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from scipy import fft as sp_fft

__all__ = [
    "bandwidth_factor",
    "kde_bandwidths",
    "binned_kde",
    "pairwise_mse",
    "similar_pairs",
    "pair_mse",
]

_SQRT_2PI = np.sqrt(2.0 * np.pi)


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


def _linear_bin(X01: np.ndarray, grid_size: int) -> np.ndarray:
    """Linear binning of each column of ``X01`` (values in [0, 1]) onto the grid.

    Returns counts of shape (n, grid_size); every row sums to N.
    """
    n_samples, n_features = X01.shape
    pos = np.array(X01.T, dtype=np.float64, order="C")  # feature-major copy: contiguous per feature
    np.clip(pos, 0.0, 1.0, out=pos)
    pos *= grid_size - 1
    idx = pos.astype(np.intp)  # floor for non-negative values
    np.minimum(idx, grid_size - 2, out=idx)
    pos -= idx  # fractional part: the weight of the upper neighbour
    idx += (np.arange(n_features, dtype=np.intp) * grid_size)[:, None]
    flat = idx.ravel()
    total = n_features * grid_size
    upper = np.bincount(flat, weights=pos.ravel(), minlength=total).reshape(n_features, grid_size)
    counts = np.bincount(flat, minlength=total).reshape(n_features, grid_size).astype(np.float64)
    counts -= upper
    counts[:, 1:] += upper[:, :-1]
    return counts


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
    n_samples, n_features = X01.shape
    if grid_size < 2:
        raise ValueError(f"grid_size must be at least 2, got {grid_size}")
    if h.shape != (n_features,) or np.any(~(h > 0)):
        raise ValueError("bandwidths must be positive, one per feature")
    grid = np.linspace(0.0, 1.0, grid_size)
    delta = 1.0 / (grid_size - 1)
    # circular convolution of length L >= 2G-1 has no wrap-around on outputs 0..G-1
    L = sp_fft.next_fast_len(2 * grid_size - 1, real=True)
    lags = np.zeros(L, dtype=np.float32)
    lags[:grid_size] = np.arange(grid_size) * delta
    lags[L - grid_size + 1:] = -np.arange(grid_size - 1, 0, -1) * delta
    pdfs = np.empty((n_features, grid_size))
    # The convolution runs in float32 (relative error ~3e-7 of the peak, far below the binning
    # error ~1e-4): about 40 % faster than float64.
    for a in range(0, n_features, batch_size):
        b = min(a + batch_size, n_features)
        counts = _linear_bin(X01[:, a:b], grid_size).astype(np.float32)
        hb = h[a:b, None].astype(np.float32)
        kern = np.exp(-0.5 * (lags[None, :] / hb) ** 2)
        kern /= hb * np.float32(_SQRT_2PI * n_samples)
        kern[:, grid_size:L - grid_size + 1] = 0.0
        spec = sp_fft.rfft(counts, n=L, axis=1)
        spec *= sp_fft.rfft(kern, axis=1)
        pdfs[a:b] = sp_fft.irfft(spec, n=L, axis=1)[:, :grid_size]
    np.maximum(pdfs, 0.0, out=pdfs)  # FFT round-off can leave tiny negatives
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


def _screen_coefficients(Pk: np.ndarray, eps: float):
    """Low-frequency orthonormal DCT coefficients used for the pair screen.

    With the orthonormal DCT-II ``c = D p`` (Parseval: ``|p_i - p_j| = |c_i - c_j|``), the
    MSE over the first ``k`` coefficients is a lower bound of the full MSE, so screening on it
    misses no similar pair; the exact check that follows removes the false candidates.  KDE
    curves are smooth, so a few dozen coefficients usually hold nearly all the energy: ``k`` is
    the smallest multiple of 8 whose left-out energy is at most ``eps / 100`` (in MSE units) for
    every row, so false candidates have MSE below about 1.44 eps.

    Returns ``(Q, s_k, k)`` with ``Q = c[:, :k] / sqrt(G)`` and ``s_k = |Q|^2`` per row.
    """
    G = Pk.shape[1]
    if not math.isfinite(eps) or G <= 16:
        Q = Pk / np.sqrt(G)
        return Q, np.einsum("ij,ij->i", Q, Q), G
    C = sp_fft.dct(Pk, type=2, norm="ortho", axis=1)
    C /= np.sqrt(G)
    energy = C * C
    # tail[:, t] = energy left out when keeping the first t coefficients
    tail_max = np.max(np.cumsum(energy[:, ::-1], axis=1)[:, ::-1], axis=0)
    k = G
    for t in range(8, G, 8):
        if tail_max[t] <= eps / 100.0:
            k = t
            break
    Q = np.ascontiguousarray(C[:, :k])
    return Q, energy[:, :k].sum(axis=1), k


def similar_pairs(P: np.ndarray, eps: float, *, dtype=np.float32, block_bytes: int = 64 << 20,
                  exclude: np.ndarray | None = None):
    """All pairs i < j with ``mean_g (P[i, g] - P[j, g])^2 <= eps``, blockwise.

    Parameters
    ----------
    P : ndarray of shape (n, G)
        Non-negative rows (PDFs on a grid, or stacked weighted per-class PDFs).
    eps : float
        Threshold (inclusive).
    dtype : numpy float dtype, default=float32
        Precision of the screening matrix product.
    block_bytes : int, default=64 MiB
        Size budget of the one ``block x n`` slab held at a time.
    exclude : ndarray of bool of shape (n,) or None
        Rows to leave out entirely (e.g. constant features).

    Returns
    -------
    i, j : ndarray of int64, shape (m,)
        The similar pairs, ``i < j``, sorted by (i, j).
    mse : ndarray of float64, shape (m,)
        Their exact MSE.
    """
    P = np.asarray(P, dtype=np.float64)
    n, G = P.shape
    keep = np.arange(n) if exclude is None else np.flatnonzero(~np.asarray(exclude, dtype=bool))
    empty = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0))
    if len(keep) < 2:
        return empty
    s_all = np.einsum("ij,ij->i", P, P)[keep] / G
    # Rows sorted by r = sqrt(s) = |p| / sqrt(G): since sqrt(MSE_ij) >= |r_i - r_j| (triangle
    # inequality), a block of rows only needs the columns whose r lies within sqrt(eps) of its own.
    order = np.argsort(s_all, kind="stable")
    keep = keep[order]
    s = s_all[order]
    r = np.sqrt(s)
    Pk = P[keep]
    m = len(keep)
    Q, s_k, k = _screen_coefficients(Pk, eps)
    u = float(np.finfo(dtype).eps) / 2.0
    # One product gives the whole screening value: [-2q_i, s_i', 1] . [q_j, 1, s_j'] =
    # s_i' + s_j' - 2<q_i, q_j>.  Its float rounding (any summation order, k + 2 terms, inputs
    # rounded to dtype, the float64 DCT far smaller) is at most 2 (k + 10) u (s_i + s_j); using
    # s' = (1 - tol) s lowers the value by more than that, so no similar pair is missed.
    tol = 2.0 * (k + 10) * u
    s_low = (1.0 - tol) * s_k
    A = np.empty((m, k + 2), dtype=dtype)
    B = np.empty((m, k + 2), dtype=dtype)
    A[:, :k] = -2.0 * Q
    A[:, k] = s_low
    A[:, k + 1] = 1.0
    B[:, :k] = Q
    B[:, k] = 1.0
    B[:, k + 1] = s_low
    del Q
    eps_c = dtype(eps)
    if eps_c < eps:  # never round the threshold down
        eps_c = np.nextafter(eps_c, dtype(np.inf))
    # slack for the float64 rounding of r (relative ~1e-16), so the window never cuts a pair
    reach = math.sqrt(eps) * (1.0 + 1e-9) + 1e-12 * float(r[-1]) if math.isfinite(eps) else np.inf
    # at most 512 rows per block: the lower-left part of each diagonal square is wasted work
    block = int(max(1, min(m, 512, block_bytes // (np.dtype(dtype).itemsize * m))))
    out_i, out_j = [], []
    for a in range(0, m, block):
        b = min(a + block, m)
        hi = m if not np.isfinite(reach) else int(np.searchsorted(r, r[b - 1] + reach, side="right"))
        slab = A[a:b] @ B[a:hi].T  # (b-a) x (hi-a): only the upper part of the matrix
        hit = slab <= eps_c
        del slab
        hit[:, :b - a] &= ~np.tri(b - a, dtype=bool)  # j > i inside the diagonal square
        ii, jj = np.nonzero(hit)
        del hit
        if len(ii):
            out_i.append(ii + a)
            out_j.append(jj + a)
    if not out_i:
        return empty
    ci = np.concatenate(out_i)
    cj = np.concatenate(out_j)
    exact = pair_mse(Pk, ci, cj)
    ok = exact <= eps
    gi, gj, mse = keep[ci[ok]], keep[cj[ok]], exact[ok]
    lo_, hi_ = np.minimum(gi, gj), np.maximum(gi, gj)
    srt = np.argsort(lo_ * np.int64(n) + hi_, kind="stable")
    return lo_[srt], hi_[srt], mse[srt]
