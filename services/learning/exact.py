"""The learners' floating-point arithmetic, with results that do not depend on the CPU.

A run must replay from its seed on any machine, byte for byte.  Two kinds of numpy call do not give
the same bits everywhere, and the learners used both (found when the committed study, made on an
AVX2 host, did not replay on an AVX-512 one):

* **Transcendental ufuncs** (``np.exp``, ``np.log``, ``np.arccos``, ...): on a CPU with AVX-512,
  numpy dispatches float64 ``exp``, ``log`` and the inverse trigonometric functions to its own SIMD
  implementations, which differ from the C library's in the last bit for some inputs (measured on
  an AMD EPYC with AVX-512: 4.7% of 100,000 arguments of ``exp``, 9.3% of ``arccos``, 0.3% of
  ``log``; none with ``NPY_DISABLE_CPU_FEATURES`` set to the AVX-512 features).  Here they are the
  C library's (``math``), one element at a time.
* **Matrix products** (``@``, ``np.dot``): numpy hands them to OpenBLAS, which picks a kernel by
  CPU (Haswell, SkylakeX, Sandybridge, ...); the kernels sum in different orders and with or
  without fused multiply-adds (measured: three different digests of the same 35 x 5 products with
  ``OPENBLAS_CORETYPE`` set to Prescott, Haswell and SkylakeX).  Here a product is elementwise
  multiplications and additions in a fixed order, and a sum of many terms is ``math.fsum`` (the
  correctly rounded sum: no order at all).

Elementwise ``+ - * /`` and ``np.sqrt`` are correctly rounded by IEEE 754 on every CPU, so they
stay numpy's.  What is left to the platform is the C library's ``exp``/``log``/``acos`` (glibc's,
on x86-64 the same routine on every CPU with FMA; docs/reproduce.md, "Replaying on another machine").
The arrays here are small (35 cells x at most 5 heuristics), so the element loops cost microseconds
per episode.
"""

from __future__ import annotations

import math

import numpy as np


def _each(fn, v: np.ndarray) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return np.fromiter(map(fn, a.ravel().tolist()), dtype=float, count=a.size).reshape(a.shape)


def exp(v: np.ndarray) -> np.ndarray:
    """``exp`` of every element, by the C library."""
    return _each(math.exp, v)


def log(v: np.ndarray) -> np.ndarray:
    """``log`` of every element (each > 0), by the C library."""
    return _each(math.log, v)


def arccos(v: np.ndarray) -> np.ndarray:
    """``acos`` of every element (each in [-1, 1]), by the C library."""
    return _each(math.acos, v)


def fsum(v: np.ndarray) -> float:
    """The correctly rounded sum of every element."""
    return math.fsum(np.asarray(v, dtype=float).ravel().tolist())


def matvec(U: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``U @ w`` for an (n, m) matrix and m weights: ``U[:, 0] w0 + U[:, 1] w1 + ...``, left to right,
    each product and sum rounded on its own (no BLAS, no fused multiply-add)."""
    n, m = U.shape
    if m == 0:
        return np.zeros(n)
    acc = U[:, 0] * w[0]
    for j in range(1, m):
        acc = acc + U[:, j] * w[j]
    return acc


def vecmat(p: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``p @ U`` for n weights and an (n, m) matrix: each column's correctly rounded sum of ``p * U[:, j]``."""
    prod = p[:, None] * U
    return np.array([math.fsum(prod[:, j].tolist()) for j in range(U.shape[1])], dtype=float)
