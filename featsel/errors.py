"""Errors raised by featsel for bad user input.

Every problem with a file, a column or a parameter that the user can fix is
raised as :class:`FeatselInputError`.  Its message is one line that names the
problem; the ``featsel`` CLI prints it as ``featsel: error: <message>`` (the one
error format of every command, common.runtime) and exits with code 2, never with
a traceback.
"""

from __future__ import annotations

import math
import numbers

__all__ = [
    "FeatselInputError",
    "check_threshold",
    "resolve_n_keep",
    "check_bandwidth",
    "check_grid_size",
    "check_choice",
    "check_memory_budget",
    "FeatselWarning",
]


class FeatselInputError(ValueError):
    """Bad input (file, column, value or parameter) that the user can fix.

    A subclass of :class:`ValueError`, so code that catches ``ValueError``
    (as scikit-learn's input validation does) keeps working.

    Parameters
    ----------
    message : str
        One line naming the problem, e.g. ``"data.csv: column 'f3' is not
        numeric (row 4: 'abc')"``.

    Example
    -------
    >>> from featsel.errors import FeatselInputError
    >>> try:
    ...     raise FeatselInputError("x.csv: no such file")
    ... except ValueError as err:
    ...     print(err)
    x.csv: no such file
    """

    def __init__(self, message: str) -> None:
        # Keep the message on one line whatever the caller passed in.
        super().__init__(" ".join(str(message).split()))


class FeatselWarning(UserWarning):
    """A fit that works but is likely not what the user wants (too few rows for the features).

    The ``featsel`` CLI prints it as one line ``featsel: warning: <message>`` on stderr.
    """


# Parameter checks shared by the selector and the CLI (no heavy imports, so the CLI can
# reject bad parameters before scikit-learn is loaded).  Each raises FeatselInputError.


def check_threshold(value):
    """Epsilon: a finite number >= 0 (returned as float)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
        raise FeatselInputError(f"threshold must be a finite number >= 0, got {value!r}")
    return float(value)


def resolve_n_keep(value, n_features: int) -> int:
    """``n_keep`` as a count: an int in [1, n_features] or a fraction in (0, 1] (rounded, >= 1)."""
    if isinstance(value, bool):
        raise FeatselInputError(f"n_keep must be an int >= 1 or a float in (0, 1], got {value!r}")
    if isinstance(value, numbers.Integral):
        if value < 1:
            raise FeatselInputError(f"n_keep must be at least 1, got {value}")
        if value > n_features:
            raise FeatselInputError(f"n_keep={value} exceeds the number of features ({n_features})")
        return int(value)
    if isinstance(value, numbers.Real) and math.isfinite(value) and 0 < value <= 1:
        return max(1, int(round(float(value) * n_features)))
    raise FeatselInputError(f"n_keep must be an int >= 1 or a float in (0, 1], got {value!r}")


def check_bandwidth(value):
    """``'scott'``, ``'silverman'`` or a finite positive number."""
    if isinstance(value, str):
        if value in ("scott", "silverman"):
            return value
        raise FeatselInputError(f"bandwidth must be 'scott', 'silverman' or a positive number, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
        raise FeatselInputError(f"bandwidth must be 'scott', 'silverman' or a positive number, got {value!r}")
    return float(value)


def check_grid_size(value):
    """An int >= 2."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 2:
        raise FeatselInputError(f"grid_size must be an int >= 2, got {value!r}")
    return int(value)


def check_choice(name, value, choices):
    """``value`` must be one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise FeatselInputError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


_UNITS = {"": 1, "B": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
#: the smallest memory budget accepted (one block of one row must fit for the usual sizes)
MIN_MEMORY_BUDGET = 1 << 20


def check_memory_budget(value) -> int:
    """A memory budget in bytes: an int, or a string such as ``'1G'``, ``'512M'``, ``'1.5G'`` (K, M, G, T
    are powers of 1024; a trailing ``B`` or ``iB`` is allowed).  At least 1 MiB."""
    text = value
    if isinstance(value, str):
        t = value.strip().upper().removesuffix("IB").removesuffix("B")
        unit = t[-1:] if t[-1:] in _UNITS else ""
        number = t[:-1] if unit else t
        try:
            amount = float(number)
        except ValueError:
            amount = math.nan
        value = amount * _UNITS[unit] if math.isfinite(amount) else math.nan
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) \
            or value < MIN_MEMORY_BUDGET:
        raise FeatselInputError(f"memory_budget must be a size of at least 1M (bytes, or with a unit K, M, G, "
                                f"e.g. '1G'), got {text!r}")
    return int(value)
