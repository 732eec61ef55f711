"""Random generators seeded from a few integers (a run's seed, trial, episode, role...)."""

from __future__ import annotations

import numpy as np


def rng_from(*words: int) -> np.random.Generator:
    """``np.random.default_rng(list(words))``, the same generator, made faster when every value fits
    one uint32 word: SeedSequence then takes the array as it is, without converting each item
    (about 3 of the 10 us the generator costs)."""
    ws = [int(w) for w in words]
    if min(ws) >= 0 and max(ws) < 1 << 32:
        return np.random.default_rng(np.array(ws, dtype=np.uint32))
    return np.random.default_rng(ws)
