"""Comparison of a returned value with the reference's, without running the value's code.

:func:`_compare` dispatches on the type of the expected value through :data:`_COMPARERS`
(dataclass, tuple or list, string, None, bool, integer, in this order; anything else is
compared as numbers).

Only plain values count: where a number is expected the function must return an ``int``,
a ``float``, a numpy integer or float, a ``numpy.ndarray`` of them (not a subclass) or a
list of them; a bool, a complex number, an object with ``__array__``, ``__float__`` or
``__index__``, a subclass of float or of ``ndarray``, an object whose ``==`` always holds
are refused with a message naming what was returned (:func:`_not_real`; no code of the
returned object runs). Tuples and lists are read with the built-in ``tuple``/``list``
methods, dataclass fields from the object's storage (not properties).
"""

from __future__ import annotations

import dataclasses
import inspect
import operator
import types
import warnings
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from .core import GradingError, _split_case
from .messages import _numbers_text, _shape_text, _show


@dataclasses.dataclass(frozen=True)
class _Mismatch:
    where: str  # e.g. "element 1 of the tuple: " or ""
    problem: str
    expected: Any  # the leaf values that differ
    returned: Any


# ----------------------------------------------------------------------------- plain values
def _as_float_array(value: Any) -> np.ndarray | None:
    """``value`` as a plain float ndarray, or None if it is not numeric."""
    if value is None or isinstance(value, (str, bytes, Mapping, set, frozenset)):
        return None
    if isinstance(value, (types.GeneratorType, Iterator)):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arr = np.array(value, dtype=float, copy=True, subok=False)
    except Exception:  # noqa: BLE001 - anything that is not numbers
        return None
    if type(arr) is not np.ndarray:
        return None
    return arr


_NUMPY_KINDS = {"b": "bools", "c": "complex numbers", "O": "Python objects (dtype=object)"}


def _plain_items(value: Any) -> list | None:
    """The items a tuple or list really holds (its own ``__iter__``/``__len__`` ignored)."""
    if isinstance(value, tuple):
        return list(tuple.__iter__(value))
    if isinstance(value, list):
        return list(list.__iter__(value))
    return None


def _not_real_scalar(value: Any, kind: type) -> str | None:
    """:func:`_not_real` for numpy scalars, arrays, complex numbers and number subclasses;
    ``""`` for any other value (not decided here)."""
    if isinstance(value, np.generic):
        if kind.__module__ != "numpy":
            return (
                f"an object of type {kind.__name__}, a subclass of numpy.{kind.__mro__[1].__name__}"
                " (return a plain number, e.g. float(...))"
            )
        if value.dtype.kind in "iuf":
            return None
        return f"a numpy value of type {kind.__name__}, not a real number"
    if isinstance(value, np.ndarray):
        if kind is not np.ndarray:
            return (
                f"an object of type {kind.__name__}, a subclass of numpy.ndarray (return a "
                "plain numpy array, e.g. np.asarray(...))"
            )
        if value.dtype.kind in "iuf":
            return None
        what = _NUMPY_KINDS.get(value.dtype.kind, f"values of dtype {value.dtype}")
        return f"an array of {what}, not of real numbers"
    if isinstance(value, complex):
        return f"the complex number {_show(value, 60)}"
    if isinstance(value, (int, float)):
        base = "float" if isinstance(value, float) else "int"
        return (
            f"an object of type {kind.__name__}, a subclass of {base} (return a plain {base}, "
            f"e.g. {base}(...))"
        )
    return ""


def _not_real(value: Any, depth: int = 0) -> str | None:
    """Why ``value`` is not plain real numbers, or None if it is.

    Plain: ``int`` and ``float`` (not ``bool``, not subclasses), numpy's own integer and
    float scalars, a ``numpy.ndarray`` itself (not a subclass) of integers or floats, and
    lists and tuples of those. Anything else could compute its value only when the grader
    converts it (``__array__``, ``__float__``), compare as it likes (``__eq__``) or stand for
    a different type (a bool for a number), so it is refused with this text.
    """
    kind = type(value)
    if kind is int or kind is float:
        return None
    if value is None:
        return "None"
    if isinstance(value, (bool, np.bool_)):
        return f"the bool {bool(value)} (a number is expected, not True/False)"
    scalar = _not_real_scalar(value, kind)
    if scalar != "":
        return scalar
    items = _plain_items(value)
    if items is not None and depth < 32:
        for item in items:
            problem = _not_real(item, depth + 1)
            if problem is not None:
                return f"a {type(value).__name__} holding {problem}"
        return None
    if isinstance(value, (str, bytes, Mapping, set, frozenset)) or depth:
        return _show(value, 120)
    return f"an object of type {kind.__name__}, not a number or a numpy array"


def _plain_int(value: Any) -> bool:
    """An ``int``, numpy's own integer scalar, or a 0-d integer ``numpy.ndarray``."""
    if type(value) is int:
        return True
    if isinstance(value, np.integer):
        return type(value).__module__ == "numpy"
    return type(value) is np.ndarray and value.ndim == 0 and value.dtype.kind in "iu"


def _stored_field(value: Any, name: str) -> tuple[bool, Any]:
    """``(True, value)`` of a field the object stores (in its ``__dict__`` or a slot).

    ``(False, reason)`` when the object has no such field or computes it (a property or
    ``__getattr__``): no code of the returned object runs.
    """
    try:
        found = inspect.getattr_static(value, name)
    except AttributeError:
        return False, f"has no field {name!r}"
    if isinstance(found, types.MemberDescriptorType):
        try:
            return True, found.__get__(value, type(value))
        except AttributeError:
            return False, f"has no value in its field {name!r}"
    if hasattr(type(found), "__get__"):
        return False, f"computes {name!r} ({type(found).__name__}) instead of storing it"
    return True, found


def _dataclass_fields(value: Any) -> list[str] | None:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return [f.name for f in dataclasses.fields(value)]
    return None


# ----------------------------------------------------------------------------- comparers
def _compare_dataclass(expected: Any, returned: Any, rtol: float, atol: float, where: str):
    """A dataclass matches a tuple or list of its fields in order, or an object storing them."""
    fields = _dataclass_fields(expected) or []
    values = [getattr(expected, f) for f in fields]
    listed = ", ".join(fields)
    items = _plain_items(returned)
    if items is not None:
        if len(items) != len(fields):
            return _Mismatch(
                where,
                f"expected {len(fields)} values ({listed}), got a "
                f"{type(returned).__name__} of {len(items)}",
                expected,
                returned,
            )
        got = items
    else:
        got = []
        for f in fields:
            stored, value = _stored_field(returned, f)
            if not stored:
                return _Mismatch(
                    where,
                    f"expected the tuple ({listed}), got {_show(returned, 120)}, which {value}",
                    expected,
                    returned,
                )
            got.append(value)
    for field, e, g in zip(fields, values, got, strict=True):
        bad = _compare(e, g, rtol, atol, f"{where}{field}: ")
        if bad is not None:
            return bad
    return None


def _compare_sequence(expected: Any, returned: Any, rtol: float, atol: float, where: str):
    kind = "tuple" if isinstance(expected, tuple) else "list"
    items = _plain_items(returned)
    if items is None:
        return _Mismatch(
            where,
            f"expected a {kind} of {len(expected)} values, got {_show(returned, 120)}",
            expected,
            returned,
        )
    if len(items) != len(expected):
        return _Mismatch(
            where,
            f"expected a {kind} of {len(expected)} values, got {len(items)} values",
            expected,
            returned,
        )
    for i, (e, g) in enumerate(zip(expected, items, strict=True)):
        bad = _compare(e, g, rtol, atol, f"{where}element {i} of the {kind}: ")
        if bad is not None:
            return bad
    return None


def _compare_str(expected: Any, returned: Any, rtol: float, atol: float, where: str):
    if not isinstance(returned, str):
        return _Mismatch(
            where,
            f"expected the string {expected!r}, got {_show(returned, 120)}",
            expected,
            returned,
        )
    if str.__eq__(str.__str__(returned), expected) is not True:
        return _Mismatch(
            where,
            f"expected {expected!r}, got {str.__str__(returned)!r}",
            expected,
            returned,
        )
    return None


def _compare_none(expected: Any, returned: Any, rtol: float, atol: float, where: str):
    if returned is not None:
        return _Mismatch(where, f"expected None, got {_show(returned, 120)}", expected, returned)
    return None


def _compare_bool(expected: Any, returned: Any, rtol: float, atol: float, where: str):
    if not isinstance(returned, (bool, np.bool_)):
        return _Mismatch(
            where,
            f"expected {bool(expected)} (a bool), got {_show(returned, 120)}",
            expected,
            returned,
        )
    if bool(returned) is not bool(expected):
        return _Mismatch(
            where, f"expected {bool(expected)}, got {bool(returned)}", expected, returned
        )
    return None


def _compare_int(expected: Any, returned: Any, rtol: float, atol: float, where: str):
    if isinstance(returned, (bool, np.bool_)):
        return _Mismatch(
            where,
            f"expected the integer {int(expected)}, got the bool {bool(returned)}",
            expected,
            returned,
        )
    try:
        if not _plain_int(returned):
            raise TypeError("not a plain integer")
        value = operator.index(returned)
    except Exception:  # noqa: BLE001
        if (
            type(returned) is float
            or (isinstance(returned, np.floating) and type(returned).__module__ == "numpy")
        ) and float(returned).is_integer():
            problem = (
                f"expected the integer {int(expected)}, got the float "
                f"{float(returned)!r}: return an int (e.g. int(...))"
            )
        else:
            problem = _not_real(returned) or _show(returned, 120)
            problem = f"expected the integer {int(expected)}, got {problem}"
        return _Mismatch(where, problem, expected, returned)
    if int(value) != int(expected):
        return _Mismatch(where, f"expected {int(expected)}, got {int(value)}", expected, returned)
    return None


def _shape_problem(exp: np.ndarray, got: np.ndarray) -> str:
    problem = f"expected {_shape_text(exp.shape)}, got {_shape_text(got.shape)}"
    if exp.ndim == got.ndim == 1 and abs(exp.size - got.size) == 1:
        problem += " (one element too many)" if got.size > exp.size else (" (one element too few)")
    elif exp.shape == ():
        problem += " (for a scalar input return a float, e.g. float(...))"
    elif got.shape == ():
        problem += " (use numpy operations on the whole array, not math.* or if)"
    return problem


def _elements_differ(
    exp: np.ndarray, got: np.ndarray, rtol: float, atol: float
) -> tuple[np.ndarray, str]:
    """Which elements differ (integers exactly, floats within the tolerances, NaN and
    ±inf at the same places), and the rule as text."""
    expf = exp.astype(float)
    if exp.dtype.kind in "biu":
        return ~(got == expf), "exactly"
    nan_e, nan_g = np.isnan(expf), np.isnan(got)
    inf_e, inf_g = np.isinf(expf), np.isinf(got)
    fin = ~(nan_e | inf_e) & ~(nan_g | inf_g)
    with np.errstate(all="ignore"):
        close = np.zeros(expf.shape, dtype=bool)
        close[fin] = np.abs(got[fin] - expf[fin]) <= atol + rtol * np.abs(expf[fin])
    same_special = (nan_e & nan_g) | (inf_e & inf_g & (np.sign(got) == np.sign(expf)))
    return ~(close | same_special), f"within rtol={rtol:g}, atol={atol:g}"


def _compare_numbers(expected: Any, returned: Any, rtol: float, atol: float, where: str):
    """Numbers and arrays: plain values only, the same shape, the elements close."""
    exp = np.asarray(expected)
    if exp.dtype.kind not in "biuf":
        raise GradingError(f"grader error: cannot compare a reference value {_show(expected)}")
    problem = _not_real(returned)
    got = _as_float_array(returned) if problem is None else None
    if got is None:
        if problem is None:  # plain numbers that make no array (e.g. ragged lists)
            problem = _show(returned, 120)
        hint = " (did you forget `return`?)" if returned is None else ""
        return _Mismatch(
            where,
            f"expected {_numbers_text(exp.shape)}, got {problem}{hint}",
            expected,
            returned,
        )
    if got.shape != exp.shape:
        return _Mismatch(where, _shape_problem(exp, got), expected, returned)
    bad, reason = _elements_differ(exp, got, rtol, atol)
    if not bad.any():
        return None
    if exp.shape == ():
        problem = f"expected {_show(expected, 120)}, got {_show(returned, 120)} (not {reason})"
        return _Mismatch(where, problem, expected, returned)
    expf = exp.astype(float)
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    idx = index[0] if len(index) == 1 else index
    problem = (
        f"{int(bad.sum())} of {bad.size} elements differ (not {reason}); first at index "
        f"{idx}: expected {float(expf[index])!r}, got {float(got[index])!r}"
    )
    return _Mismatch(where, problem, expected, returned)


_Comparer = Callable[[Any, Any, float, float, str], "_Mismatch | None"]

#: ``(applies to the expected value, comparer)``, tried in order; the first that applies
#: compares. An expected value none applies to is compared as numbers.
_COMPARERS: tuple[tuple[Callable[[Any], bool], _Comparer], ...] = (
    (lambda expected: _dataclass_fields(expected) is not None, _compare_dataclass),
    (lambda expected: isinstance(expected, (tuple, list)), _compare_sequence),
    (lambda expected: isinstance(expected, str), _compare_str),
    (lambda expected: expected is None, _compare_none),
    (lambda expected: isinstance(expected, (bool, np.bool_)), _compare_bool),
    (lambda expected: isinstance(expected, (int, np.integer)), _compare_int),
)


def _compare(expected: Any, returned: Any, rtol: float, atol: float, where: str = ""):
    """None if ``returned`` matches ``expected``, else a :class:`_Mismatch`."""
    for applies, compare in _COMPARERS:
        if applies(expected):
            return compare(expected, returned, rtol, atol, where)
    return _compare_numbers(expected, returned, rtol, atol, where)


def _matches(expected: Any, returned: Any, rtol: float, atol: float) -> bool:
    try:
        return _compare(expected, returned, rtol, atol) is None
    except Exception:  # noqa: BLE001
        return False


def _changed_inputs(before: Any, after: Any) -> bool:
    try:
        b_args, b_kw = _split_case(before)
        a_args, a_kw = _split_case(after)
        for b, a in list(zip(b_args, a_args, strict=True)) + [(b_kw[k], a_kw[k]) for k in b_kw]:
            if isinstance(b, (np.ndarray, list)) and _compare(b, a, 0.0, 0.0) is not None:
                return True
    except Exception:  # noqa: BLE001
        return False
    return False


# ----------------------------------------------------------------------------- result kinds
def result_kind(value: Any) -> Any:
    """What kind of result ``value`` is: ``"float"``, ``"int"``, ``"numpy array"``, a
    tuple of kinds (also for a dataclass: its fields in order), or the type's name
    (``"list"``, ``"str"``, ``"bool"``, ``"NoneType"``...).

    Python and numpy floats are ``"float"``, Python and numpy integers ``"int"`` (a bool
    is ``"bool"``); only exactly ``numpy.ndarray`` is an array and only exactly ``tuple``
    a tuple (a 0-d array is an array, not a float; a namedtuple is its type's name).
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = tuple(getattr(value, f.name, None) for f in dataclasses.fields(value))
    if type(value) is tuple:
        return tuple(result_kind(v) for v in value)
    if type(value) is np.ndarray:
        return "numpy array"
    if isinstance(value, (float, np.floating)) and not isinstance(value, np.ndarray):
        return "float"
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        return "int"
    return type(value).__name__


def _number_kind(kind: Any) -> Any:
    """The kind with ints and floats as one (an int is a number where a float is due)."""
    if isinstance(kind, tuple):
        return tuple(_number_kind(k) for k in kind)
    return "number" if kind in ("int", "float") else kind
