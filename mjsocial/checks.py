"""Type tests for values that come from users, files and task_kwargs: Python or numpy scalars alike; and
a JSON reader for the files users write, which refuses a key given twice.

`bool` (and ``numpy.bool_``) is never a number here, though Python counts ``True`` as the integer 1: a
flag passed where a count or a distance belongs is a mistake, not a 1.
"""

from __future__ import annotations

import json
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


def real_array(name: str, value) -> np.ndarray:
    """``value`` as a float64 array, or a ValueError naming ``name`` unless it holds real numbers only:
    ``np.asarray(value, dtype=float)`` would turn strings and flags into numbers, and fail on complex or
    ragged input with numpy's own message, which names nothing."""
    try:
        array = np.asarray(value)
    except (ValueError, TypeError):   # ragged nesting
        raise ValueError(f"{name} must be an array of numbers, got {value!r:.80}") from None
    if array.dtype.kind == "O" and array.size and all(is_real(v) for v in array.ravel()):
        return array.astype(float)   # Python integers past 64 bits
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers, got {array.dtype.name} values: {value!r:.80}")
    return array.astype(float)


def loads_json(text: str):
    """`json.loads`, but an object that gives one key twice is a ValueError naming the key: json.loads
    keeps the last value silently, so a hand-edited file's first value would be lost unseen."""
    return json.loads(text, object_pairs_hook=_object_with_unique_keys)


def _object_with_unique_keys(pairs: list) -> dict:
    obj = {}
    for key, value in pairs:
        if key in obj:
            raise ValueError(f"key {key!r} appears twice in one object ({_short(obj[key])}, then {_short(value)})")
        obj[key] = value
    return obj


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."
