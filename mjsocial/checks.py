"""Type tests for values that come from users, files and task_kwargs: Python or numpy scalars alike.

`bool` (and ``numpy.bool_``) is never a number here, though Python counts ``True`` as the integer 1: a
flag passed where a count or a distance belongs is a mistake, not a 1.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def is_bool(value) -> bool:
    """True or False, as a Python or numpy bool."""
    return isinstance(value, (bool, np.bool_))


def is_integer(value) -> bool:
    """An integer (Python or numpy), not a bool."""
    return isinstance(value, numbers.Integral) and not is_bool(value)


def is_real(value) -> bool:
    """A real number (Python or numpy int or float), not a bool; possibly NaN or infinite."""
    return isinstance(value, numbers.Real) and not is_bool(value)


def is_finite(value) -> bool:
    """A real number that is finite: not NaN, not ±inf, not an integer beyond float's range."""
    if not is_real(value):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # a Python int of more than ~309 digits
        return False
