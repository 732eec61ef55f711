"""rng_from gives the generator numpy's default_rng makes of the same list of integers."""

import numpy as np
import pytest

from common.seeding import rng_from


@pytest.mark.parametrize("words", [(0, 0, 1, 5), (3, 9, 2, 1999), (2**32 - 1, 0, 1, 2), (2**40, 1, 2, 3), (7,)])
def test_same_generator_as_default_rng_of_the_list(words) -> None:
    a, b = rng_from(*words), np.random.default_rng(list(words))
    assert a.bit_generator.state == b.bit_generator.state
    assert a.integers(0, 1000, 5).tolist() == b.integers(0, 1000, 5).tolist()


def test_negative_words_are_refused_as_numpy_refuses_them() -> None:
    with pytest.raises(ValueError):
        rng_from(-1, 2)
