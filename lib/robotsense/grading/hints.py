"""Hints: which typical mistake a wrong value or an exception points to.

A task's own :class:`Hint` objects are tried first, then the generic ones (a forgotten
``return``, the wrong order, the sign, a factor 2, degrees for radians, a square or a
square root); an exception is matched against the typical errors of scalar code run on
arrays.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np

from .calling import _quiet
from .compare import _dataclass_fields, _matches, _Mismatch
from .core import Hint


def _generic_hints(
    expected: Any, returned: Any, mismatch: _Mismatch, rtol: float, atol: float
) -> str | None:
    """Hints for mistakes of any function, tried after the task's own hints."""
    if returned is None:
        return "your function returned None: did you forget the `return` statement?"
    fields = _dataclass_fields(expected)
    whole = tuple(getattr(expected, f) for f in fields) if fields else expected
    if (
        isinstance(whole, (tuple, list))
        and isinstance(returned, (tuple, list))
        and len(whole) == len(returned) > 1
    ):
        if _matches(tuple(reversed(whole)), tuple(returned), rtol, atol):
            return "the values are in the wrong order"
    exp, got = mismatch.expected, mismatch.returned
    if got is None:
        return "a value is None: did you forget to compute or return it?"
    if isinstance(exp, (str, bool, np.bool_, int, np.integer, tuple, list)):
        return None
    if _dataclass_fields(exp) is not None:
        return None
    try:
        e = np.asarray(exp, dtype=float)
    except Exception:  # noqa: BLE001
        return None
    if e.dtype.kind != "f":
        return None
    for value, message in _value_mistakes(e):
        if not np.all(np.isfinite(value) | ~np.isfinite(e)):
            continue
        if _matches(value if value.ndim else float(value), got, rtol, atol):
            return message
    return None


def _value_mistakes(e: np.ndarray) -> list[tuple[np.ndarray, str]]:
    """What the typical mistakes make of the expected float values ``e``."""
    candidates = [
        (-e, "the sign is flipped"),
        (2 * e, "your value is twice the expected one"),
        (e / 2, "your value is half the expected one"),
        (np.degrees(e), "your value looks like degrees where radians are expected"),
        (np.radians(e), "your value looks like radians where degrees are expected"),
        (
            e**2,
            "your value is the square of the expected one: did you compute a variance "
            "where a standard deviation is expected?",
        ),
    ]
    with np.errstate(all="ignore"):
        candidates.append(
            (
                np.sqrt(e),
                "your value is the square root of the expected one: did you compute a "
                "standard deviation where a variance is expected?",
            )
        )
    return candidates


def _find_hint(
    hints: Sequence[Hint],
    expected: Any,
    returned: Any,
    case: Any,
    mismatch: _Mismatch,
    rtol: float,
    atol: float,
) -> str | None:
    for hint in hints:
        try:
            with _quiet():
                wrong = hint.transform(copy.deepcopy(expected), copy.deepcopy(case))
        except Exception:  # noqa: BLE001 - a hint that does not apply to this case
            continue
        if _matches(wrong, returned, rtol, atol):
            return hint.message
    try:
        return _generic_hints(expected, returned, mismatch, rtol, atol)
    except Exception:  # noqa: BLE001
        return None


#: Typical exceptions of scalar code run on arrays: (words of the message, hint).
_EXCEPTION_HINTS = (
    (
        ("only length-1 arrays", "only 0-dimensional arrays", "only size-1 arrays"),
        "a math.* function or float() got an array: use the numpy function (np.sqrt, "
        "np.abs, ...) so that arrays work elementwise",
    ),
    (
        ("truth value of an array",),
        "`if` or `and`/`or` got an array: use np.any/np.all for checks and np.where "
        "for elementwise choices",
    ),
    (
        ("could not be broadcast",),
        "the array shapes do not broadcast: check which axis you reduce or index",
    ),
)


def _exception_hint(exc: BaseException) -> str | None:
    text = str(exc)
    for words, hint in _EXCEPTION_HINTS:
        if any(w in text for w in words):
            return hint
    return None
