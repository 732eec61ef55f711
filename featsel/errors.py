"""Errors raised by featsel for bad user input.

Every problem with a file, a column or a parameter that the user can fix is
raised as :class:`FeatselInputError`.  Its message is one line that names the
problem; the ``featsel`` CLI prints it as ``featsel: <message>`` and exits with
code 2, never with a traceback.
"""

from __future__ import annotations

__all__ = ["FeatselInputError"]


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
