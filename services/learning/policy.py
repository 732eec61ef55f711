"""Boltzmann policy over the 35 cells and the paper's REINFORCE update.

E(a) = -sum_j w_j U_j(a)        pi(a) = exp(-E(a)/T) / sum_x exp(-E(x)/T)
dw_j = eps * r / T * (U_j(a) - sum_x U_j(x) pi(x))   (= eps * r * d log pi(a) / d w_j)

``U`` is always an (n_actions, n_heuristics) matrix, ``w`` a vector of n_heuristics weights, so the
same code serves every experiment (the U5 column is just another column).  Every product, sum and
exponential goes through :mod:`services.learning.exact`, so that a seed gives the same bits on any CPU.
"""

from __future__ import annotations

import math

import numpy as np

from . import exact


def energies(U: np.ndarray, w: np.ndarray) -> np.ndarray:
    """E(a) = -sum_j w_j U_j(a) for every action."""
    U = np.asarray(U, dtype=float)
    w = np.asarray(w, dtype=float)
    if U.ndim != 2 or w.shape != (U.shape[1],):
        raise ValueError(f"U must be (n_actions, n_h) and w (n_h,), got {U.shape} and {w.shape}")
    return -exact.matvec(U, w)


def softmax_probs(logits: np.ndarray) -> np.ndarray:
    """Numerically stable softmax (shift by the max; never overflows, sums to 1)."""
    z = np.asarray(logits, dtype=float)
    if not np.all(np.isfinite(z)):
        raise ValueError("softmax of non-finite logits")
    z = z - z.max()
    e = exact.exp(z)
    return e / exact.fsum(e)


def boltzmann(U: np.ndarray, w: np.ndarray, temperature: float = 10.0) -> np.ndarray:
    """pi(a) = softmax(-E(a) / T)."""
    return softmax_probs(-energies(U, w) / float(temperature))


def log_prob(U: np.ndarray, w: np.ndarray, a: int, temperature: float = 10.0) -> float:
    """log pi(a), computed stably (log-sum-exp)."""
    z = -energies(U, w) / float(temperature)
    m = z.max()
    return float(z[a] - m - math.log(exact.fsum(exact.exp(z - m))))


def sample(pi: np.ndarray, rng: np.random.Generator) -> int:
    """Draw one action index from pi with the given numpy Generator."""
    return int(rng.choice(len(pi), p=pi))


def greedy(U: np.ndarray, w: np.ndarray) -> int:
    """argmin_a E(a) (first index on ties): the prediction used by the teammate model."""
    return int(np.argmin(energies(U, w)))


def update(U: np.ndarray, pi: np.ndarray, a: int, reward: float, eps: float = 0.1,
           temperature: float = 10.0) -> np.ndarray:
    """dw_j = eps * r / T * (U_j(a) - E_pi[U_j]) with U and pi those of t = 0."""
    U = np.asarray(U, dtype=float)
    pi = np.asarray(pi, dtype=float)
    expected = exact.vecmat(pi, U)
    return float(eps) * float(reward) / float(temperature) * (U[int(a)] - expected)


def initial_weights(n: int, rng: np.random.Generator, low: float = 10.0, high: float = 30.0) -> np.ndarray:
    """n weights drawn uniformly from [low, high]."""
    return rng.uniform(low, high, size=int(n))
