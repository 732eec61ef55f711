"""KDE accuracy against scipy on the real data sets; blockwise pairwise MSE against the dense matrix."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import gaussian_kde

from featsel.io import load_dataset
from featsel.kde import binned_kde, kde_bandwidths, pairwise_mse, similar_pairs


def _scaled(name):
    X, _, _ = load_dataset(name)
    lo, span = X.min(0), X.max(0) - X.min(0)
    ok = span > 0
    return (X[:, ok] - lo[ok]) / span[ok]


@pytest.mark.parametrize("name", ["sonar", "ionosphere", "ecoli"])
@pytest.mark.parametrize("rule", ["scott", "silverman"])
def test_binned_kde_matches_scipy_gaussian_kde(name, rule):
    X01 = _scaled(name)
    h = kde_bandwidths(X01, rule)
    grid, P = binned_kde(X01, h, grid_size=256)
    assert grid[0] == 0.0 and grid[-1] == 1.0 and P.shape == (X01.shape[1], 256)
    for k in range(X01.shape[1]):
        ref = gaussian_kde(X01[:, k], bw_method=rule)(grid)
        # binning error ~ (spacing / h)^2: well under 0.1 % of the peak at G = 256
        assert np.max(np.abs(P[k] - ref)) <= 1e-3 * ref.max(), (name, rule, k)


def test_binned_kde_fixed_bandwidth_and_coarse_grid_degrade_gracefully():
    X01 = _scaled("sonar")[:, :5]
    grid, P = binned_kde(X01, kde_bandwidths(X01, 0.05), grid_size=32)
    for k in range(5):
        ref = gaussian_kde(X01[:, k], bw_method=0.05 / X01[:, k].std(ddof=1))(grid)
        err = np.max(np.abs(P[k] - ref)) / ref.max()
        assert 1e-5 < err < 0.05  # coarser grid: visible but small binning error


def test_binned_kde_rejects_bad_bandwidth():
    with pytest.raises(ValueError, match="positive"):
        binned_kde(np.random.default_rng(0).random((10, 2)), np.array([0.1, 0.0]))


@pytest.mark.parametrize("name", ["sonar", "ionosphere"])
def test_blockwise_similar_pairs_equal_dense(name):
    X01 = _scaled(name)
    _, P = binned_kde(X01, kde_bandwidths(X01, "scott"), grid_size=128)
    D = pairwise_mse(P)
    np.testing.assert_allclose(D, np.mean((P[:, None, :] - P[None, :, :]) ** 2, axis=2), rtol=1e-12, atol=1e-15)
    assert np.all(np.diag(D) == 0) and np.array_equal(D, D.T)
    iu = np.triu_indices(len(P), 1)
    for q in (0.0, 0.02, 0.3, 1.0):
        eps = float(np.quantile(D[iu], q))
        want = {(a, b) for a, b in zip(*iu, strict=True) if D[a, b] <= eps}
        # a tiny block budget forces many row blocks
        i, j, m = similar_pairs(P, eps, block_bytes=4 * len(P) * 7)
        assert set(zip(i.tolist(), j.tolist(), strict=True)) == want
        assert np.all(i < j)
        np.testing.assert_allclose(m, D[i, j], rtol=1e-12, atol=1e-15)


def test_float32_screen_does_not_miss_pairs_at_the_threshold():
    # Nearly equal PDFs whose MSE sits exactly at epsilon: float32 cancellation is large relative
    # to the MSE, the rounding margin plus the exact recheck must still decide exactly.
    rng = np.random.default_rng(1)
    base = rng.random(256) * 10
    P = np.vstack([base + rng.normal(scale=1e-4, size=256) for _ in range(40)])
    D = pairwise_mse(P)
    iu = np.triu_indices(len(P), 1)
    for eps in np.quantile(D[iu], [0.1, 0.5, 0.9]):
        eps = float(eps)
        i, j, m = similar_pairs(P, eps, dtype=np.float32)
        assert len(i) == int((D[iu] <= eps).sum())
        assert np.all(m <= eps)


def test_exclude_drops_rows():
    rng = np.random.default_rng(2)
    P = rng.random((6, 16))
    P[3] = P[1]
    excl = np.zeros(6, dtype=bool)
    i, j, _ = similar_pairs(P, 0.0)
    assert list(zip(i, j, strict=True)) == [(1, 3)]
    excl[3] = True
    i, j, _ = similar_pairs(P, 0.0, exclude=excl)
    assert len(i) == 0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 40), G=st.sampled_from([8, 24, 64, 256]),
       smooth=st.floats(0.5, 30.0), q=st.floats(0.0, 1.0))
def test_similar_pairs_equal_dense_on_random_smooth_rows(seed, n, G, smooth, q):
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, G)
    centres = rng.random((n, 1))
    P = np.exp(-0.5 * ((x[None, :] - centres) * smooth) ** 2) * smooth + rng.random((n, 1))
    P[rng.random(n) < 0.3] = P[0]  # exact duplicates: MSE 0
    D = pairwise_mse(P)
    iu = np.triu_indices(n, 1)
    eps = float(np.quantile(D[iu], q)) if n > 1 else 0.0  # an exact pair value: the hardest case
    i, j, m = similar_pairs(P, eps, block_bytes=4 * n * 3)
    want = [(a, b) for a, b in zip(*iu, strict=True) if D[a, b] <= eps]
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == want
    np.testing.assert_array_equal(m, D[i, j])


def test_near_duplicates_at_tiny_epsilon_are_found():
    rng = np.random.default_rng(5)
    base = np.exp(-0.5 * ((np.linspace(0, 1, 256) - 0.4) / 0.1) ** 2) * 4
    P = np.vstack([base * (1 + 1e-9 * rng.normal()) + 1e-9 * rng.random(256) for _ in range(30)])
    D = pairwise_mse(P)
    iu = np.triu_indices(30, 1)
    for eps in np.quantile(D[iu], [0.05, 0.5]):
        i, j, _ = similar_pairs(P, float(eps))
        assert len(i) == int((D[iu] <= eps).sum()) > 0


# ----------------------------------------------------------------- the pieces of the fast KDE


def test_linear_binning_equals_a_plain_scatter():
    from featsel.kde import _bin_counts

    rng = np.random.default_rng(3)
    G, L = 33, 80
    pos = rng.random((7, 200)) * (G - 1)
    pos[:, :5] = [0.0, G - 1, 1.0, 16.0, G - 1.5]  # both ends and exact grid points
    pos = pos.astype(np.float32)
    want = np.zeros((7, L))
    for f in range(7):
        lo = np.minimum(np.floor(pos[f]).astype(int), G - 1)
        w = pos[f].astype(np.float64) - lo
        np.add.at(want[f], lo, 1.0 - w)
        np.add.at(want[f], np.minimum(lo + 1, G - 1), np.where(lo + 1 <= G - 1, w, 0.0))
    got = _bin_counts(pos.copy(), G, L)
    assert got.dtype == np.float32 and got.shape == (7, L)
    np.testing.assert_allclose(got, want, atol=2e-5)
    assert np.all(got[:, G:] == 0)
    np.testing.assert_allclose(got.sum(axis=1), 200, rtol=1e-6)


@pytest.mark.parametrize("sigma", [3.0, 4.7, 12.0, 31.9])
def test_closed_form_kernel_spectrum_equals_the_sampled_kernel(sigma):
    from scipy import fft as sp_fft

    from featsel.kde import _kernel_spectrum

    G, L, N = 256, 512, 100
    lags = np.r_[np.arange(G), np.zeros(L - 2 * G + 1), -np.arange(G - 1, 0, -1)]
    kern = np.exp(-0.5 * (lags / sigma) ** 2) * (G - 1) / (np.sqrt(2 * np.pi) * N * sigma)
    kern[G:L - G + 1] = 0.0
    want = sp_fft.rfft(kern).real
    got = _kernel_spectrum(np.array([sigma]), N, G, L)[0]
    assert len(got) <= L // 2 + 1
    np.testing.assert_allclose(got, want[:len(got)], rtol=0, atol=1e-6 * want[0])
    assert np.all(np.abs(want[len(got):]) <= 1e-6 * want[0])
    # narrow and wide kernels take the sampled-kernel path: the same spectrum
    both = _kernel_spectrum(np.array([sigma, 1.5, 40.0]), N, G, L)
    np.testing.assert_allclose(both[0, :len(got)], got, rtol=1e-6, atol=1e-9 * want[0])


def test_grid_kde_scales_like_binned_kde_and_affine_copies_share_their_pdf():
    from featsel.kde import grid_kde

    X, _, _ = load_dataset("sonar")
    X = np.column_stack([X, 3.0 * X[:, 0] - 2.0, 1e6 + X[:, 1]])  # affine copies of f1, f2
    lo, span = X.min(0), X.max(0) - X.min(0)
    grid, P, h = grid_kde(X, lo, span, "scott", 256, batch_size=7)  # many batches
    X01 = (X - lo) / span
    np.testing.assert_allclose(h, kde_bandwidths(X01, "scott"), rtol=1e-5)
    _, ref = binned_kde(X01, kde_bandwidths(X01, "scott"), 256)
    assert np.max(np.abs(P - ref)) <= 1e-4 * ref.max()
    assert np.max(np.abs(P[-2] - P[0])) <= 1e-6 * P[0].max()
    assert np.max(np.abs(P[-1] - P[1])) <= 1e-6 * P[1].max()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), q=st.floats(0.0, 0.2), block=st.sampled_from([8, 16, 32]))
def test_similar_pairs_sorted_by_a_coefficient_equal_dense(seed, q, block):
    # rows of equal norm: the norm window prunes nothing, so the screen sorts by the coefficient
    # with the largest spread instead (used when there are at least 4 blocks of rows)
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, 48)
    P = np.exp(-0.5 * ((x[None, :] - rng.normal(0.5, 0.05, (150, 1))) / 0.2) ** 2)
    P /= np.linalg.norm(P, axis=1, keepdims=True) / 7.0
    P[rng.random(150) < 0.05] = P[3]
    D = pairwise_mse(P)
    iu = np.triu_indices(150, 1)
    eps = float(np.quantile(D[iu], q))
    i, j, m = similar_pairs(P, eps, block_rows=block)
    want = [(a, b) for a, b in zip(*iu, strict=True) if D[a, b] <= eps]
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == want
    np.testing.assert_array_equal(m, D[i, j])
