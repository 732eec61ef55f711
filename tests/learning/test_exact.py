"""The learners' arithmetic gives the same bits whatever the CPU (services/learning/exact.py).

The committed study, made on an AVX2 host, did not replay on an AVX-512 one: numpy's SIMD ``exp`` and
``arccos`` and OpenBLAS's CPU-chosen kernels gave other last bits, and after hundreds of episodes
other rows.  A CPU cannot be swapped in a test, but what numpy and OpenBLAS choose by CPU can be
forced: ``OPENBLAS_CORETYPE`` picks OpenBLAS's kernel (Prescott, an SSE3 one, runs on every
x86-64; the default here is Haswell, SkylakeX or Zen), and ``NPY_DISABLE_CPU_FEATURES`` turns off
numpy's AVX-512 paths (nothing to turn off on a CPU without them).  The same inputs through the
real heuristics, policy and update must hash the same in every such process.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np

from services.learning import exact
from services.learning.policy import boltzmann, log_prob, softmax_probs, update
from tests.conftest import REPO, child_env

#: the learners' math over random situations (with and without a U5 column), hashed to the bit
PROBE = r"""
import hashlib
import numpy as np
from services.learning import policy
from services.learning.heuristics import Situation, base_matrix, u5
from services.players.learning_player import policy_concentration
rng = np.random.default_rng(3)
h = hashlib.sha256()
for i in range(1500):
    s = Situation(kicker=(rng.uniform(20, 35), rng.uniform(-20, 20)), receiver=(rng.uniform(25, 45), rng.uniform(-20, 20)),
                  opponents=[(rng.uniform(35, 52), rng.uniform(-10, 10)) for _ in range(2)])
    U = base_matrix(s)
    if i % 2:
        U = np.column_stack([U[:, 1:], u5((rng.uniform(30, 50), rng.uniform(-15, 15)))])
    w = rng.uniform(-50, 50, U.shape[1])
    pi = policy.boltzmann(U, w)
    a = int(rng.integers(35))
    for part in (U, pi, policy.update(U, pi, a, float(rng.choice([-30.0, -1.0, 100.0])))):
        h.update(part.tobytes())
    h.update(repr((policy.greedy(U, w), policy.log_prob(U, w, a), policy_concentration(pi))).encode())
print(h.hexdigest())
"""

AVX512 = "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR X86_V4"
SETTINGS = {
    "default": {},
    "openblas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "no-avx512": {"NPY_DISABLE_CPU_FEATURES": AVX512},
    "both": {"OPENBLAS_CORETYPE": "Prescott", "NPY_DISABLE_CPU_FEATURES": AVX512},
}


def _probe(extra: dict[str, str]) -> str:
    env = child_env()
    for k in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES"):
        env.pop(k, None)
    env.update(extra)
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout.strip().splitlines()[-1]


def test_the_learners_math_has_the_same_bits_whatever_numpy_and_openblas_pick_for_the_cpu():
    digests = {name: _probe(extra) for name, extra in SETTINGS.items()}
    assert len(set(digests.values())) == 1, digests


def test_products_and_sums_are_the_fixed_order_ones():
    rng = np.random.default_rng(1)
    for _ in range(200):
        U = rng.uniform(-10, 10, (35, 5))
        w = rng.uniform(-50, 50, 5)
        p = rng.dirichlet(np.ones(35))
        want = [(((U[k, 0] * w[0] + U[k, 1] * w[1]) + U[k, 2] * w[2]) + U[k, 3] * w[3]) + U[k, 4] * w[4] for k in range(35)]
        assert exact.matvec(U, w).tolist() == want
        assert exact.vecmat(p, U).tolist() == [math.fsum((p * U[:, j]).tolist()) for j in range(5)]
    assert exact.matvec(np.zeros((3, 0)), np.zeros(0)).tolist() == [0.0, 0.0, 0.0]


def test_the_policy_is_the_c_librarys_exp_and_log():
    rng = np.random.default_rng(2)
    for _ in range(200):
        z = rng.uniform(-40, 40, 35)
        e = [math.exp(v - z.max()) for v in z]
        assert softmax_probs(z).tolist() == [v / math.fsum(e) for v in e]
        U, w = rng.uniform(0, 10, (35, 4)), rng.uniform(-50, 50, 4)
        logits = exact.matvec(U, w) / 10.0   # -E / T
        m = logits.max()
        assert log_prob(U, w, 7) == float(logits[7] - m - math.log(math.fsum(math.exp(v - m) for v in logits)))
        pi = boltzmann(U, w)
        assert math.isclose(math.fsum(pi.tolist()), 1.0, abs_tol=1e-12)
        assert np.allclose(update(U, pi, 3, 100.0), 1.0 * (U[3] - pi @ U), rtol=1e-9, atol=1e-9)
    assert exact.arccos(np.array([1.0, 0.5, -1.0])).tolist() == [math.acos(1.0), math.acos(0.5), math.acos(-1.0)]
