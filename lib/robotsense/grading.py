"""Checkers for the test cells of the graded assignments.

A test cell of an assignment calls one of these checkers with the student's function and
the library's reference implementation. The checkers compare *meaning*, not text: they
call both functions on the same fixed cases, compare the results with numpy-aware
tolerances, and on a mismatch raise :class:`AssertionError` with the input, the expected
and the returned value and, where they recognise a typical mistake, a hint. They never
crash on odd return values (``None``, a string, a wrong shape, an object whose ``==`` is
always true): values are compared after conversion to float arrays, never with ``==``, and
only plain numbers and arrays count as numbers (an object that could compute or fake its
value when converted is refused, see :func:`check_function`).

nbgrader facts the checkers are built around (DESIGN.md, "nbgrader facts"):

- a test cell scores 0 as soon as it writes to stderr, so warnings raised while the
  student's code runs are caught and reported on stdout, and anything the student code
  writes to stderr is redirected to stdout;
- a test cell scores 0 when it raises, full points otherwise; a cell whose last
  expression is a number would be read as partial credit, so every checker returns
  ``None``;
- the student's ``NotImplementedError`` (the stub of the release notebook) is never
  wrapped: an unanswered task fails on it, not on a grader error.

Checkers
--------
:func:`check_function`
    compare a deterministic function with the reference on a list of cases.
:func:`check_raises`
    the function must raise ``ValueError`` (or another exception) for bad input.
:func:`check_not_delegating`
    the function must not call the library (inspection of its code, then a run with every
    library function trapped).
:func:`check_signature`
    the parameters must be named as in the library.
:func:`check_sampler`
    a random sampler: shapes, use of the ``rng`` argument, moments and a KS test at a
    stated false-failure probability.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import dis
import functools
import inspect
import math
import operator
import pickle
import re
import sys
import textwrap
import types
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "DelegationTrap",
    "GradingError",
    "Hint",
    "check_function",
    "check_not_delegating",
    "check_raises",
    "check_sampler",
    "check_signature",
    "result_kind",
]

_LIBRARY = "robotsense"
_GRADING = __name__  # "robotsense.grading": the one part of the library students may use
_MAX_REPR = 400


class GradingError(RuntimeError):
    """The grader itself is broken (e.g. the reference raised on a test case).

    Never the student's fault: raised so that a badly written test cell is noticed by
    the instructor's own tests instead of silently costing students points.
    """


class DelegationTrap(BaseException):
    """Raised by a trapped library function while :func:`check_not_delegating` runs.

    A ``BaseException`` so that a student's ``except Exception`` does not swallow it.
    """


@dataclasses.dataclass(frozen=True)
class Hint:
    """A typical mistake and the value it produces.

    Parameters
    ----------
    message : str
        What to tell the student when the returned value matches the mistake, e.g.
        ``"the time of flight is a round trip: divide by 2"``.
    transform : callable
        ``transform(expected, args)`` returns the value the mistaken implementation
        would return for this case: ``expected`` is the reference's result, ``args``
        the case (a tuple of positional arguments or a dict of keyword arguments).
        It may raise; the hint is then skipped for that case.
    """

    message: str
    transform: Callable[[Any, Any], Any]


# ----------------------------------------------------------------------------- display
def _plain(value: Any, depth: int = 0) -> Any:
    """Numpy scalars as Python numbers (also inside short lists and tuples), for display."""
    if isinstance(value, np.generic) and type(value).__module__ == "numpy":
        return value.item()
    if depth < 2 and type(value) in (list, tuple) and len(value) <= 1000:
        return type(value)(_plain(v, depth + 1) for v in value)
    return value


def _show(value: Any, limit: int = _MAX_REPR) -> str:
    """A short, never failing, one-line representation of any value."""
    try:
        with np.printoptions(threshold=12, edgeitems=3, precision=8, linewidth=90):
            if isinstance(value, np.ndarray) and type(value) is np.ndarray:
                text = f"array({np.array2string(value, separator=', ')}, shape={value.shape})"
            else:
                text = repr(_plain(value))
    except Exception as exc:  # noqa: BLE001 - a student's object may break repr
        text = f"<{type(value).__name__} object (repr failed: {type(exc).__name__})>"
    if not isinstance(text, str):
        text = f"<{type(value).__name__} object>"
    text = re.sub(r"\s*\n\s*", " ", text)  # one line; blanks inside strings are kept
    # memory addresses (`Generator(PCG64) at 0x7F...`, `<function f at 0x...>`) differ
    # from run to run and say nothing to the student
    text = re.sub(r" at 0x[0-9A-Fa-f]+", "", text)
    if len(text) > limit:
        text = text[: limit - 4] + " ..."
    return text


def _call_text(name: str, case: Any) -> str:
    """``name(1.0, speed=343.0)`` for a case."""
    args, kwargs = _split_case(case)
    parts = [_show(a, 120) for a in args] + [f"{k}={_show(v, 120)}" for k, v in kwargs.items()]
    return f"{name}({', '.join(parts)})"


def _split_case(case: Any) -> tuple[tuple, dict]:
    """A case is a tuple of positional arguments, a dict of keyword arguments or one value."""
    if isinstance(case, tuple):
        return case, {}
    if isinstance(case, Mapping):
        return (), dict(case)
    return (case,), {}


def _name_of(func: Any, name: str | None) -> str:
    if name:
        return name
    return getattr(func, "__name__", None) or "the function"


# ----------------------------------------------------------------------------- feedback
#: Longest line of a failure as the student sees it: ``nbgrader validate`` indents the
#: error by 4 characters and cuts every line at 87, JupyterLab wraps at about 80.
DISPLAY_WIDTH = 79
#: Most lines a failure shows (the message only: no traceback frames).
DISPLAY_LINES = 15
#: Most display lines of one field of a failure; the message itself keeps all of it.
_FIELD_LINES = {"input": 3, "expected": 2, "returned": 2, "raised": 2, "where": 2}
_LABEL = re.compile(r"^(\s+)([a-z]+):(\s+)")
_RED, _RESET = "\x1b[0;31m", "\x1b[0m"


def _wrap_line(line: str, width: int = DISPLAY_WIDTH) -> list[str]:
    """One message line wrapped to ``width``; continuations align under the value."""
    if len(line) <= width:
        return [line]
    label = _LABEL.match(line)
    if label:
        first = line[: label.end()]
        rest = " " * len(first)
        body = line[label.end() :]
    else:
        lead = len(line) - len(line.lstrip())
        first, rest, body = line[:lead], " " * (lead + 2), line[lead:]
    return textwrap.wrap(
        body,
        width=width,
        initial_indent=first,
        subsequent_indent=rest,
        break_on_hyphens=False,
        drop_whitespace=True,
    ) or [line[:width]]


def _cut(lines: list[str], keep: int) -> list[str]:
    """The first ``keep`` lines, the last one ending in `` ...``."""
    kept = lines[:keep]
    last = kept[-1]
    if len(last) + 4 > DISPLAY_WIDTH:
        last = last[: DISPLAY_WIDTH - 4].rstrip()
    kept[-1] = last + " ..."
    return kept


def display_lines(message: str) -> list[str]:
    """A failure message as the student sees it (in JupyterLab, nbgrader and feedback).

    Every line is at most :data:`DISPLAY_WIDTH` characters (long values are wrapped, the
    continuation lines aligned under the value), and there are at most
    :data:`DISPLAY_LINES` lines: the input, expected, returned and raised values are
    shortened first (ending in `` ...``); the first line, the problem and the hint are
    kept whole where possible. ``str()`` of the exception keeps the whole message.
    """
    groups: list[list[str]] = []
    labels: list[str | None] = []
    for line in message.rstrip("\n").split("\n"):
        label = _LABEL.match(line)
        labels.append(label.group(2) if label else None)
        groups.append(_wrap_line(line))
    for label, limit in _FIELD_LINES.items():
        for i, name in enumerate(labels):
            if name == label and len(groups[i]) > limit:
                groups[i] = _cut(groups[i], limit)
    while sum(len(g) for g in groups) > DISPLAY_LINES:
        i = max(range(len(groups)), key=lambda k: (len(groups[k]), k != 0))
        if len(groups[i]) > 1:
            groups[i] = _cut(groups[i], len(groups[i]) - 1)
        else:  # many one-line groups: keep the first lines
            kept = [g for g in groups if g][: DISPLAY_LINES - 1]
            groups = [*kept, ["  ..."]]
    return [line for group in groups for line in group]


def _student_line(exc: BaseException | None) -> str | None:
    """Where in the student's own code ``exc`` was raised: ``line 3: return x[5]``."""
    if exc is None or exc.__traceback__ is None:
        return None
    import traceback

    frames = [
        f
        for f in traceback.extract_tb(exc.__traceback__)
        if "site-packages" not in f.filename
        and f.filename not in (__file__, "<robotsense.grading trap>")
        and "/lib/python3" not in f.filename
    ]
    if not frames:
        return None
    frame = frames[-1]
    code = (frame.line or "").strip()
    return f"line {frame.lineno} of {frame.name}" + (f": {code}" if code else "")


def _render(lines: list[str]) -> list[str]:
    return [f"{_RED}{lines[0]}{_RESET}", *lines[1:]] if lines else []


def _show_as_message(exc: BaseException, lines: list[str]) -> None:
    """Make IPython show ``lines`` for ``exc`` instead of a traceback.

    IPython (JupyterLab, nbgrader's kernel) calls ``_render_traceback_()`` of an exception
    that has it and shows the lines it returns as the traceback: no frames of this module.
    The exception keeps its type (``AssertionError``, ``NotImplementedError``) and message.
    """
    with contextlib.suppress(Exception):  # an exception that refuses attributes
        exc._render_traceback_ = functools.partial(_render, lines)  # type: ignore[attr-defined]


def _student_facing(checker: Callable) -> Callable:
    """Failures of ``checker`` show their message only (at most 15 lines < 80 characters).

    An ``AssertionError`` (a failed check) is shown as :func:`display_lines` of its message,
    with the line of the student's code that raised where there is one; the student's
    ``NotImplementedError`` (an unanswered task) as one short sentence.
    """

    @functools.wraps(checker)
    def run(*args: Any, **kwargs: Any) -> None:
        __tracebackhide__ = True  # noqa: F841 - read by pytest and IPython
        try:
            return checker(*args, **kwargs)
        except AssertionError as exc:
            text = str(exc)
            where = _student_line(exc.__cause__)
            if where and "\n  hint:" in text:
                head, hint = text.split("\n  hint:", 1)
                text = f"{head}\n  where:    {where}\n  hint:{hint}"
            elif where:
                text = f"{text}\n  where:    {where}"
            _show_as_message(exc, display_lines(text))
            raise
        except NotImplementedError as exc:
            student = args[0] if args else kwargs.get("student")
            name = _name_of(student, kwargs.get("name"))
            text = (
                f"NotImplementedError: {name} is not written yet: replace "
                f"`raise NotImplementedError()` in its cell with your code, run that "
                f"cell, then this one."
            )
            if str(exc):
                text += f"\n  raised:   NotImplementedError: {exc}"
            _show_as_message(exc, display_lines(text))
            raise

    return run


# ----------------------------------------------------------------------------- running
@contextlib.contextmanager
def _quiet() -> Iterator[list[warnings.WarningMessage]]:
    """Record warnings and send stderr to stdout (nbgrader zeroes cells with stderr)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with contextlib.redirect_stderr(sys.stdout):
            yield caught


def _report_warnings(name: str, caught: list[warnings.WarningMessage], call: str) -> None:
    seen = set()
    for w in caught:
        text = f"{w.category.__name__}: {w.message}"
        if text in seen:
            continue
        seen.add(text)
        print(
            f"note: {call} emitted a warning ({text}); it does not cost points here, "
            "but check whether your code divides by zero or takes the root of a "
            "negative number."
        )


def _call(func: Callable, case: Any) -> Any:
    args, kwargs = _split_case(copy.deepcopy(case))
    return func(*args, **kwargs)


def _call_reference(reference: Callable, case: Any, name: str) -> Any:
    try:
        with _quiet():
            return _call(reference, case)
    except Exception as exc:
        raise GradingError(
            f"grader error: the reference raised {type(exc).__name__}: {exc} on "
            f"{_call_text(name, case)}; this is a fault of the test, not of your code"
        ) from exc


def _require_callable(student: Any, name: str) -> None:
    if not callable(student):
        raise AssertionError(
            f"{name} is not a function (it is {_show(student, 80)}); run the cell that "
            f"defines it, and keep the line `def {name}(...)`."
        )


# ----------------------------------------------------------------------------- comparison
@dataclasses.dataclass(frozen=True)
class _Mismatch:
    where: str  # e.g. "element 1 of the tuple: " or ""
    problem: str
    expected: Any  # the leaf values that differ
    returned: Any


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


def _shape_text(shape: tuple) -> str:
    return "a scalar (one number)" if shape == () else f"an array of shape {shape}"


def _numbers_text(shape: tuple) -> str:
    return "a number" if shape == () else f"numbers (an array of shape {shape})"


def _compare(expected: Any, returned: Any, rtol: float, atol: float, where: str = ""):
    """None if ``returned`` matches ``expected``, else a :class:`_Mismatch`."""
    fields = _dataclass_fields(expected)
    if fields is not None:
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

    if isinstance(expected, (tuple, list)):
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

    if isinstance(expected, str):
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

    if expected is None:
        if returned is not None:
            return _Mismatch(
                where, f"expected None, got {_show(returned, 120)}", expected, returned
            )
        return None

    if isinstance(expected, (bool, np.bool_)):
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

    if isinstance(expected, (int, np.integer)):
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
            return _Mismatch(
                where, f"expected {int(expected)}, got {int(value)}", expected, returned
            )
        return None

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
        problem = f"expected {_shape_text(exp.shape)}, got {_shape_text(got.shape)}"
        if exp.ndim == got.ndim == 1 and abs(exp.size - got.size) == 1:
            problem += (
                " (one element too many)" if got.size > exp.size else (" (one element too few)")
            )
        elif exp.shape == ():
            problem += " (for a scalar input return a float, e.g. float(...))"
        elif got.shape == ():
            problem += " (use numpy operations on the whole array, not math.* or if)"
        return _Mismatch(where, problem, expected, returned)
    expf = exp.astype(float)
    if exp.dtype.kind in "biu":
        bad = ~(got == expf)
        reason = "exactly"
    else:
        nan_e, nan_g = np.isnan(expf), np.isnan(got)
        inf_e, inf_g = np.isinf(expf), np.isinf(got)
        fin = ~(nan_e | inf_e) & ~(nan_g | inf_g)
        with np.errstate(all="ignore"):
            close = np.zeros(expf.shape, dtype=bool)
            close[fin] = np.abs(got[fin] - expf[fin]) <= atol + rtol * np.abs(expf[fin])
        same_special = (nan_e & nan_g) | (inf_e & inf_g & (np.sign(got) == np.sign(expf)))
        bad = ~(close | same_special)
        reason = f"within rtol={rtol:g}, atol={atol:g}"
    if not bad.any():
        return None
    if exp.shape == ():
        problem = f"expected {_show(expected, 120)}, got {_show(returned, 120)} (not {reason})"
        return _Mismatch(where, problem, expected, returned)
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    idx = index[0] if len(index) == 1 else index
    problem = (
        f"{int(bad.sum())} of {bad.size} elements differ (not {reason}); first at index "
        f"{idx}: expected {float(expf[index])!r}, got {float(got[index])!r}"
    )
    return _Mismatch(where, problem, expected, returned)


def _matches(expected: Any, returned: Any, rtol: float, atol: float) -> bool:
    try:
        return _compare(expected, returned, rtol, atol) is None
    except Exception:  # noqa: BLE001
        return False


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
    for value, message in candidates:
        if not np.all(np.isfinite(value) | ~np.isfinite(e)):
            continue
        if _matches(value if value.ndim else float(value), got, rtol, atol):
            return message
    return None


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


def _snapshot(case: Any) -> tuple[bool, Any]:
    """An immutable copy of a case (pickled bytes), or a deep copy if it cannot be pickled."""
    try:
        return True, pickle.dumps(case, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - e.g. a lambda among the arguments
        return False, copy.deepcopy(case)


def _restore(snapshot: tuple[bool, Any]) -> Any:
    pickled, data = snapshot
    return pickle.loads(data) if pickled else copy.deepcopy(data)  # noqa: S301 - our own bytes


def _trapped_text(name: str, call: str, trap: DelegationTrap) -> str:
    return (
        f"{name}: while running {call} your function called the library function "
        f"{trap.args[0] if trap.args else '?'}.\n  hint:     write {name} yourself with numpy "
        "(and math); the library's functions are what your function is graded against."
    )


def _advice(name: str) -> str:
    return (
        f"write {name} yourself with numpy (and math); the library's functions are what "
        "your function is graded against."
    )


def _source_view(obj: Any) -> Any:
    """What to inspect statically in place of ``obj``, or None (inspect ``obj`` itself).

    ``course grade`` runs the test cells in a trusted process where the student's functions
    are stand-ins that call them in the student's kernel (``robotsense.course.trusted``); a
    stand-in's type has ``__grading_source__``, which gives the function's definition
    compiled from the submitted notebook's source (never run), so the static check reads
    the student's code, not what the student's interpreter says about it.
    """
    if inspect.getattr_static(type(obj), "__grading_source__", None) is None:
        return None
    return obj.__grading_source__()


def _refuse_library(
    student: Callable, reference: Any, name: str, allow: Sequence[Any] = ()
) -> None:
    """AssertionError if ``student`` is, or (statically) refers to, the library.

    The static half of :func:`check_not_delegating`, run by every checker: a function that
    hands the work to the library must not pass the visible tests either. For a function
    that runs in another process (the trusted grader's stand-in, see :func:`_source_view`)
    its definition compiled from the notebook's source is inspected instead.
    """
    view = _source_view(student)
    if view is not None:
        student = view
    advice = _advice(name)
    if isinstance(reference, list):
        forbidden = reference
    else:
        forbidden = [reference] if callable(reference) else []
    if id(student) in {id(f) for f in forbidden} or _is_library_module_name(
        getattr(student, "__module__", None)
    ):
        raise AssertionError(
            f"{name} is the library's own function {_qualified(student)}, not yours: "
            f"did you import it over your definition? {advice}"
        )
    scanner = _Scanner(student, forbidden, allow)
    scanner.recurse(student, name)
    if scanner.findings:
        found = "\n".join(f"  - {f}" for f in dict.fromkeys(scanner.findings))
        raise AssertionError(
            f"{name} must not use the robotsense library:\n{found}\n  hint:     {advice}"
        )


# ----------------------------------------------------------------------------- checkers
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


def _kind_text(kind: Any) -> str:
    if isinstance(kind, tuple):
        return (
            "a tuple ("
            + ", ".join(_kind_text(k).removeprefix("a ").removeprefix("an ") for k in kind)
            + ")"
        )
    if kind in ("int", "numpy array"):
        return "an int" if kind == "int" else "a numpy array"
    return f"a {kind}"


@_student_facing
def check_function(
    student: Callable,
    reference: Callable,
    cases: Iterable[Any],
    *,
    name: str | None = None,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    hints: Sequence[Hint] = (),
    allow: Sequence[Any] = (),
    verbose: bool = True,
    exact_types: bool = True,
) -> None:
    """Check that ``student`` returns what ``reference`` returns on every case.

    Both functions are called with a fresh deep copy of each case. Results are compared
    numpy-aware: floats and float arrays within ``|got - expected| <= atol + rtol
    |expected|`` with NaN and ±inf at the same places, shapes equal (a scalar is not a
    1-element array), integers and strings exactly, tuples and lists element by element.
    A dataclass result of the reference (e.g. ``InfraredFit(a, c)``) matches a tuple of
    its fields in order, or any object that stores the same fields.

    Only plain values count: where a number is expected the function must return an
    ``int``, a ``float``, a numpy integer or float, a ``numpy.ndarray`` of them (not a
    subclass) or a list of them; a bool, a complex number, an object with ``__array__``,
    ``__float__`` or ``__index__``, a subclass of float or of ``ndarray``, an object whose
    ``==`` always holds are refused with a message naming what was returned (no code of the
    returned object runs). Tuples and lists are read with the built-in ``tuple``/``list``
    methods, dataclass fields from the object's storage (not properties).

    The function must not use the library: it is refused if it is the reference or a
    library function, or if its code refers to one (the static check of
    :func:`check_not_delegating`); while it runs, the reference is trapped (calling it
    fails), and it runs before the reference, so no expected value exists yet for it to
    find (e.g. in the grader's stack frames). The reference runs on a copy of the case
    taken before the student's call.

    Parameters
    ----------
    student : callable
        The student's function.
    reference : callable
        The library's reference implementation (or a wrapper around it).
    cases : iterable
        Each case is a tuple of positional arguments, a dict of keyword arguments, or a
        single (non-tuple) argument.
    name : str, optional
        Name used in the messages (default ``student.__name__``).
    rtol, atol : float
        Relative and absolute tolerance for floats.
    hints : sequence of Hint
        Typical mistakes of this task, tried in order on a mismatch; generic ones (sign,
        factor 2, degrees, square, forgotten return, wrong order) are tried after them.
    allow : sequence, optional
        Library objects the student's function (or a test's wrapper around it) may refer
        to, as in :func:`check_not_delegating`.
    verbose : bool
        Print one line per case (input and result) and a summary line.
    exact_types : bool
        Also require the kind of the result the reference returns (:func:`result_kind`:
        a number, a numpy array, a tuple of kinds...), once the values match: a list or a
        0-d array where the task returns a tuple or a float fails (an int where a float is
        due passes). False: values only.

    Raises
    ------
    AssertionError
        On the first case that does not match, with the input, the expected and the
        returned value and a hint where one is recognised. Also if ``student`` raises
        (other than ``NotImplementedError``, which propagates unchanged), refers to the
        library or calls the reference.
    GradingError
        If the reference itself fails on a case (a broken test).
    """
    __tracebackhide__ = True  # IPython and pytest show the student's frames only
    name = _name_of(student, name)
    cases = list(cases)
    if not cases:
        raise GradingError("grader error: check_function needs at least one case")
    _require_callable(student, name)
    _refuse_library(student, reference, name, allow)
    for number, case in enumerate(cases, start=1):
        call = _call_text(name, case)
        # The student's function runs first, on its own copy, with the reference trapped:
        # no expected value exists yet in any frame it could inspect, and calling the
        # reference (found through the stack, gc or sys.modules) raises DelegationTrap.
        # The reference then runs on a copy of the case taken before (the student cannot
        # change the inputs it is run on).
        pristine = _snapshot(case)
        student_case = copy.deepcopy(case)
        args, kwargs = _split_case(student_case)
        try:
            with _library_trapped([reference], whole_library=False), _quiet() as caught:
                returned = student(*args, **kwargs)
        except DelegationTrap as trap:
            raise AssertionError(_trapped_text(name, call, trap)) from None
        except NotImplementedError:
            raise
        except Exception as exc:
            expected = _call_reference(reference, _restore(pristine), name)
            hint = _exception_hint(exc)
            raise AssertionError(
                f"{name}: case {number} of {len(cases)} raised an exception.\n"
                f"  input:    {call}\n"
                f"  expected: {_show(expected)}\n"
                f"  raised:   {type(exc).__name__}: {exc}"
                + (f"\n  hint:     {hint}" if hint else "")
            ) from exc
        expected = _call_reference(reference, _restore(pristine), name)
        _report_warnings(name, caught, call)
        if _changed_inputs(_restore(pristine), student_case):
            print(
                f"note: {call} changed its input arguments; functions here should "
                "leave their inputs unchanged (work on a copy)."
            )
        try:
            mismatch = _compare(expected, returned, rtol, atol)
        except GradingError:
            raise
        except Exception as exc:  # noqa: BLE001 - never crash on odd values
            mismatch = _Mismatch(
                "", f"could not compare the returned value ({exc})", expected, returned
            )
        if mismatch is not None:
            hint = _find_hint(hints, expected, returned, case, mismatch, rtol, atol)
            lines = [
                f"{name}: case {number} of {len(cases)} does not match the reference.",
                f"  input:    {call}",
                f"  expected: {_show(expected)}",
                f"  returned: {_show(returned)}",
                f"  problem:  {mismatch.where}{mismatch.problem}",
            ]
            if hint:
                lines.append(f"  hint:     {hint}")
            raise AssertionError("\n".join(lines))
        if exact_types and _number_kind(result_kind(returned)) != _number_kind(
            result_kind(expected)
        ):
            raise AssertionError(
                f"{name}: case {number} of {len(cases)} returns the right values as the wrong "
                "type.\n"
                f"  input:    {call}\n"
                f"  expected: {_kind_text(result_kind(expected))}\n"
                f"  returned: {_kind_text(result_kind(returned))}\n"
                "  hint:     return the type the task asks for (e.g. `float(x)` for a "
                "number, `np.asarray(x)` for an array, a tuple for several results)"
            )
        if verbose:
            print(f"  ok  {call} -> {_show(returned, 120)}")
    if verbose:
        print(f"ok: {name} matches the reference on {len(cases)} case(s).")


@_student_facing
def check_raises(
    student: Callable,
    args: Any,
    exception: type[BaseException] | tuple[type[BaseException], ...] = ValueError,
    *,
    name: str | None = None,
    reference: Callable | None = None,
    verbose: bool = True,
) -> None:
    """Check that ``student(*args)`` raises ``exception`` (bad input must be rejected).

    Parameters
    ----------
    student : callable
    args : tuple, dict or single value
        One case, as in :func:`check_function`.
    exception : exception class or tuple of classes
        Default ``ValueError``.
    name : str, optional
    reference : callable, optional
        If given, the reference must raise too (else :class:`GradingError`): a check of
        the test itself.

    Raises
    ------
    AssertionError
        If the function returns normally or raises a different exception.
        ``NotImplementedError`` propagates unchanged.
    """
    __tracebackhide__ = True  # IPython and pytest show the student's frames only
    name = _name_of(student, name)
    call = _call_text(name, args)
    wanted = exception if isinstance(exception, tuple) else (exception,)
    wanted_text = " or ".join(e.__name__ for e in wanted)
    if reference is not None:
        try:
            with _quiet():
                _call(reference, args)
        except wanted:
            pass
        except Exception as exc:
            raise GradingError(
                f"grader error: the reference raised {type(exc).__name__} "
                f"instead of {wanted_text} on {call}"
            ) from exc
        else:
            raise GradingError(f"grader error: the reference does not raise on {call}")
    _require_callable(student, name)
    trapped = [reference] if reference is not None else []
    try:
        with _library_trapped(trapped, whole_library=False), _quiet() as caught:
            returned = _call(student, args)
    except DelegationTrap as trap:
        raise AssertionError(_trapped_text(name, call, trap)) from None
    except NotImplementedError:
        if NotImplementedError in wanted:
            return
        raise
    except wanted as exc:
        if verbose:
            print(f"  ok  {call} raised {type(exc).__name__}: {exc}")
        return
    except Exception as exc:
        raise AssertionError(
            f"{name}: {call} should raise {wanted_text}, but raised "
            f"{type(exc).__name__}: {exc}\n"
            f"  hint:     check the argument yourself first and "
            f'`raise {wanted[0].__name__}("... must be ...")` with a message that '
            "names it and the rule"
        ) from exc
    _report_warnings(name, caught, call)
    raise AssertionError(
        f"{name}: {call} should raise {wanted_text}, but returned {_show(returned)}\n"
        f"  hint:     check the argument yourself first and "
        f'`raise {wanted[0].__name__}("... must be ...")` with a message that names '
        "it and the rule"
    )


def _parameters_text(sig: inspect.Signature) -> str:
    """``(readings, value_range, axis=-1)``: the parameters without annotations."""
    params = (p.replace(annotation=inspect.Parameter.empty) for p in sig.parameters.values())
    return "(" + ", ".join(str(p) for p in params) + ")"


@_student_facing
def check_signature(student: Callable, reference: Callable, *, name: str | None = None) -> None:
    """Check that the student's parameters have the reference's names, order and defaults.

    Raises
    ------
    AssertionError
        Naming the expected signature.
    """
    __tracebackhide__ = True  # IPython and pytest show the student's frames only
    name = _name_of(student, name)
    _require_callable(student, name)
    want = inspect.signature(reference)
    try:
        have = inspect.signature(student)
    except (TypeError, ValueError) as exc:
        raise AssertionError(f"{name}: cannot read the signature of your function") from exc

    def plain(sig: inspect.Signature) -> list[tuple[str, Any, Any]]:
        return [(p.name, p.kind, p.default) for p in sig.parameters.values()]

    def same(a: list, b: list) -> bool:
        if len(a) != len(b):
            return False
        for (n1, k1, d1), (n2, k2, d2) in zip(a, b, strict=True):
            if n1 != n2 or k1 != k2:
                return False
            if (d1 is inspect.Parameter.empty) != (d2 is inspect.Parameter.empty):
                return False
            if d1 is not inspect.Parameter.empty and not _matches(d1, d2, 0.0, 0.0):
                return False
        return True

    if not same(plain(want), plain(have)):
        raise AssertionError(
            f"{name}: the parameters must be `{name}{_parameters_text(want)}` (as in the "
            f"task), yours are `{name}{_parameters_text(have)}`"
        )
    print(f"ok: {name} has the parameters of the task.")


# ----------------------------------------------------------------------------- delegation
#: The instructor's tooling (the ``course`` command, the trusted grader): not the library a
#: student could hand the work to, and never trapped (the trusted grader runs while traps
#: are set).
_COURSE = _LIBRARY + ".course"


def _is_library_module_name(module: str | None) -> bool:
    if not module:
        return False
    in_library = module == _LIBRARY or module.startswith(_LIBRARY + ".")
    tooling = module == _COURSE or module.startswith(_COURSE + ".")
    grading = module == _GRADING or module.startswith(_GRADING + ".")
    return in_library and not grading and not tooling


def _unwrap(obj: Any) -> list[Any]:
    """The objects behind a callable wrapper (partial, bound method, np.vectorize...)."""
    inner = []
    if isinstance(obj, functools.partial):
        inner.extend([obj.func, *obj.args, *obj.keywords.values()])
    if isinstance(obj, types.MethodType):
        inner.extend([obj.__func__, obj.__self__])
    if isinstance(obj, np.vectorize):
        inner.append(obj.pyfunc)
    wrapped = getattr(obj, "__wrapped__", None) if isinstance(obj, types.FunctionType) else None
    if wrapped is not None:
        inner.append(wrapped)
    return inner


_DATA_TYPES = (Mapping, tuple, list, dict, set, frozenset, np.ndarray)


def _library_data() -> dict[int, str]:
    """Tables and constants (not scalars) of the loaded library modules, by ``id``.

    E.g. ``SENSOR_CLASSES`` or ``GRAY``: a function that looks its answer up in the
    library's own table delegates as much as one that calls the reference.
    """
    found: dict[int, str] = {}
    for modname, module in list(sys.modules.items()):
        if module is None or not _is_library_module_name(modname):
            continue
        for attr, value in list(vars(module).items()):
            if attr.startswith("__"):
                continue
            if isinstance(value, _DATA_TYPES) and len(value) == 0:
                continue  # () is a singleton: an empty table identifies nothing
            if isinstance(value, _DATA_TYPES) or (
                dataclasses.is_dataclass(value) and not isinstance(value, type)
            ):
                found.setdefault(id(value), f"{modname}.{attr}")
    return found


class _Scanner:
    """Static search of a student's function for references to the library."""

    def __init__(self, student: Callable, forbidden: Sequence[Callable], allow: Sequence[Any] = ()):
        self.allow = {id(a) for a in allow}
        self.home = getattr(student, "__module__", None)
        self.home_globals = getattr(student, "__globals__", None)
        self.forbidden = {id(f): f for f in forbidden}
        self.data = _library_data()
        self.findings: list[str] = []
        self.seen: set[int] = set()

    # what a resolved object means
    def classify(self, obj: Any, via: str) -> None:
        if id(obj) in self.allow:
            return
        if id(obj) in self.forbidden:
            self.findings.append(
                f"{via} (the library's reference {_qualified(self.forbidden[id(obj)])})"
            )
            return
        if isinstance(obj, types.ModuleType):
            if _is_library_module_name(obj.__name__):
                self.findings.append(f"{via} (the library module {obj.__name__})")
            return
        if id(obj) in self.data:
            self.findings.append(f"{via} (the library's table {self.data[id(obj)]})")
            return
        if callable(obj):
            module = getattr(obj, "__module__", None)
            if not isinstance(module, str):
                module = None
            if _is_library_module_name(module):
                self.findings.append(f"{via} (the library's {_qualified(obj)})")
                return
            self.recurse(obj, f"{via}, which")

    def recurse(self, obj: Any, via: str) -> None:
        if id(obj) in self.seen:
            return
        self.seen.add(id(obj))
        view = _source_view(obj)
        if view is not None:
            self.classify(view, via)
            return
        for inner in _unwrap(obj):
            self.classify(inner, via)
        if isinstance(obj, types.FunctionType) and self._is_user(obj):
            self.scan_function(obj, via)
        elif isinstance(obj, type) and getattr(obj, "__module__", None) == self.home:
            for attr in vars(obj).values():
                func = attr.__func__ if isinstance(attr, (staticmethod, classmethod)) else attr
                if isinstance(func, types.FunctionType):
                    self.recurse(func, f"{via}.{func.__name__}")

    def _is_user(self, func: types.FunctionType) -> bool:
        return func.__globals__ is self.home_globals or func.__module__ == self.home

    def scan_function(self, func: types.FunctionType, via: str) -> None:
        for value in (func.__defaults__ or ()) + tuple((func.__kwdefaults__ or {}).values()):
            self.classify(value, f"{via} has a default argument")
        cells = dict(zip(func.__code__.co_freevars, func.__closure__ or (), strict=True))
        self.scan_code(func.__code__, func.__globals__, cells, via)

    def scan_code(self, code: types.CodeType, globs: dict, cells: dict, via: str) -> None:
        """Resolve every name and attribute chain ``a.b.c`` the code loads."""
        builtins = globs.get("__builtins__", {})
        if isinstance(builtins, types.ModuleType):
            builtins = vars(builtins)
        missing = object()
        chain = _Chain()
        for ins in dis.get_instructions(code):
            op, arg = ins.opname, ins.argval
            if op in ("LOAD_GLOBAL", "LOAD_NAME"):
                self._flush(chain, via)
                value = globs.get(arg, missing)
                if value is missing:
                    value = builtins.get(arg, missing)
                chain.start(None if value is missing else value, arg)
            elif op in ("LOAD_DEREF", "LOAD_CLASSDEREF") and arg in cells:
                self._flush(chain, via)
                try:
                    value = cells[arg].cell_contents
                except ValueError:  # empty cell
                    value = None
                chain.start(value, arg)
            elif op in ("LOAD_ATTR", "LOAD_METHOD") and chain.active:
                chain.attribute(arg)
            elif op in ("PRECALL", "CACHE", "EXTENDED_ARG", "NOP"):
                continue
            else:
                self._flush(chain, via)
                if op == "IMPORT_NAME" and _is_library_module_name(arg):
                    self.findings.append(f"{via} imports {arg}")
        self._flush(chain, via)
        for const in code.co_consts:
            if isinstance(const, types.CodeType):
                self.scan_code(const, globs, {}, via)
            elif isinstance(const, str) and _is_library_module_name(const):
                # e.g. importlib.import_module("robotsense.sensors")
                self.findings.append(f"{via} names the module {const!r}")

    def _flush(self, chain: _Chain, via: str) -> None:
        if not chain.active:
            return
        value, text, through = chain.value, chain.text, chain.through
        through_allowed = id(chain.through_module) in self.allow
        chain.reset()
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        module = getattr(value, "__module__", None) if callable(value) else None
        from_grading = (
            isinstance(module, str)
            and not _is_library_module_name(module)
            and (module == _GRADING or module.startswith(_GRADING + "."))
        )
        if id(value) in self.allow:
            return
        if (
            through
            and not through_allowed
            and not from_grading
            and not (
                isinstance(value, types.ModuleType) and not _is_library_module_name(value.__name__)
            )
        ):
            self.findings.append(f"{via} uses `{text}` (from the library module {through})")
            return
        if value is not None:
            self.classify(value, f"{via} uses `{text}`")


class _Chain:
    """An attribute chain ``name.attr.attr`` being resolved statically."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.active = False
        self.value: Any = None
        self.text = ""
        self.through: str | None = None
        self.through_module: types.ModuleType | None = None

    def start(self, value: Any, name: str) -> None:
        self.active, self.value, self.text = True, value, name
        self.through, self.through_module = None, None
        self._note_module()

    def attribute(self, name: str) -> None:
        self.text = f"{self.text}.{name}"
        current = self.value
        if isinstance(current, types.ModuleType):
            try:
                self.value = inspect.getattr_static(current, name)
            except AttributeError:
                try:
                    self.value = getattr(current, name)
                except Exception:  # noqa: BLE001
                    self.value = None
        elif isinstance(current, type):
            try:
                self.value = inspect.getattr_static(current, name)
            except AttributeError:
                self.value = None
        else:
            self.value = None  # attributes of instances are not resolved (no code runs)
        self._note_module()

    def _note_module(self) -> None:
        if isinstance(self.value, types.ModuleType):
            modname = self.value.__name__
            library = _is_library_module_name(modname)
            self.through = modname if library else None
            self.through_module = self.value if library else None


def _qualified(obj: Any) -> str:
    module = getattr(obj, "__module__", None) or "?"
    qual = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None) or "?"
    return f"{module}.{qual}"


def _make_trap_code() -> types.CodeType:
    """Code of a trap that raises :class:`DelegationTrap` naming the trapped function.

    Its code replaces the ``__code__`` of a library function, so it runs with that
    function's globals: ``__name__`` there is the library module's name and the
    function's own name is read from the frame's code object.
    """
    source = (
        "def _trap(*args, **kwargs):\n"
        f"    raise __import__({_GRADING!r}, fromlist=['DelegationTrap']).DelegationTrap(\n"
        "        __name__ + '.' + __import__('sys')._getframe(0).f_code.co_qualname)\n"
    )
    namespace: dict[str, Any] = {}
    exec(compile(source, "<robotsense.grading trap>", "exec"), namespace)  # noqa: S102
    return namespace["_trap"].__code__


@contextlib.contextmanager
def _library_trapped(extra: Sequence[Callable], whole_library: bool = True) -> Iterator[None]:
    """Swap the code of every library function (but the grading module's) for a trap.

    ``extra`` functions are trapped too; with ``whole_library=False`` only they are.
    """
    trap = _make_trap_code()
    swapped: list[tuple[types.FunctionType, types.CodeType]] = []
    patched: list[tuple[Any, str, Any]] = []
    functions: dict[int, types.FunctionType] = {}
    for modname, module in list(sys.modules.items()):
        if not whole_library or not _is_library_module_name(modname) or module is None:
            continue
        for attr, value in list(vars(module).items()):
            if isinstance(value, types.FunctionType) and _is_library_module_name(value.__module__):
                functions[id(value)] = value
                wrapped = getattr(value, "__wrapped__", None)
                if isinstance(wrapped, types.FunctionType):
                    functions[id(wrapped)] = wrapped
                if value.__closure__:
                    patched.append((module, attr, value))
    for func in extra:
        if isinstance(func, types.FunctionType):
            functions[id(func)] = func
    try:
        for func in functions.values():
            if func.__closure__:
                continue
            swapped.append((func, func.__code__))
            func.__code__ = trap.replace(
                co_name=func.__code__.co_name, co_qualname=func.__code__.co_qualname
            )
        for module, attr, value in patched:

            def stand_in(*args: Any, _q: str = _qualified(value), **kwargs: Any) -> Any:
                raise DelegationTrap(_q)

            setattr(module, attr, stand_in)
        yield
    finally:
        for func, code in swapped:
            func.__code__ = code
        for module, attr, value in patched:
            setattr(module, attr, value)


@_student_facing
def check_not_delegating(
    student: Callable,
    forbidden: Callable | Sequence[Callable] = (),
    *,
    cases: Iterable[Any] = (),
    name: str | None = None,
    allow: Sequence[Any] = (),
    verbose: bool = True,
) -> None:
    """Check that the student's function computes its result without the library.

    Two checks:

    1. Static: every global name, attribute chain (``sensors.tof_distance``), closure
       variable, default argument and import in the function's code, in the code of its
       nested functions and, recursively, of the user functions and classes it uses, is
       resolved; a reference to ``forbidden``, to a module of :mod:`robotsense`, to a
       callable defined in one or to one of its tables (e.g. ``SENSOR_CLASSES``) fails;
       only :mod:`robotsense.grading` is allowed.
    2. At run time (if ``cases`` are given): the function is called on each case while
       every function of the loaded :mod:`robotsense` modules is replaced by a trap,
       which catches indirect calls (``getattr``, ``importlib``, ``sys.modules``).

    Parameters
    ----------
    student : callable
    forbidden : callable or sequence of callables
        The reference(s) the student's function is compared with (always forbidden,
        whatever module they come from).
    cases : iterable, optional
        Argument cases for the run-time check (as in :func:`check_function`); exceptions
        other than the trap are ignored there (other checks grade the values), except
        ``NotImplementedError``, which propagates.
    name : str, optional
    allow : sequence, optional
        Library objects the function may use (e.g. a library class whose objects the
        task passes in): never flagged by the static check; with ``allow`` the run-time
        check traps only ``forbidden`` (an allowed object's methods may call other
        library functions). Without it, cases should hold plain data (numbers, arrays,
        tuples): a library object's methods calling library functions would be reported.

    Raises
    ------
    AssertionError
        Naming what the function uses.
    """
    __tracebackhide__ = True  # IPython and pytest show the student's frames only
    name = _name_of(student, name)
    _require_callable(student, name)
    if callable(forbidden) and not isinstance(forbidden, (list, tuple)):
        forbidden = [forbidden]
    forbidden = list(forbidden)
    advice = _advice(name)
    _refuse_library(student, forbidden, name, allow)
    cases = list(cases)
    for case in cases:
        call = _call_text(name, case)
        try:
            with _library_trapped(forbidden, whole_library=not allow), _quiet():
                _call(student, case)
        except DelegationTrap as trap:
            raise AssertionError(
                f"{name}: while running {call} your function called the library "
                f"function {trap.args[0] if trap.args else '?'}.\n  hint:     {advice}"
            ) from None
        except NotImplementedError:
            raise
        except Exception:  # noqa: BLE001, S112 - values are graded by other checks
            continue
    if verbose:
        extra = f" (and calls none of it on {len(cases)} case(s))" if cases else ""
        print(f"ok: {name} does not refer to the robotsense library{extra}.")


# ----------------------------------------------------------------------------- samplers
@_student_facing
def check_sampler(
    student: Callable,
    reference: Callable | None = None,
    *,
    args: tuple = (),
    kwargs: Mapping[str, Any] | None = None,
    name: str | None = None,
    cdf: Callable[[np.ndarray], np.ndarray] | None = None,
    mean: float | None = None,
    var: float | None = None,
    size: int = 4000,
    seed: int = 2024,
    p_false: float = 1e-3,
    hints: Sequence[Hint] = (),
    verbose: bool = True,
) -> None:
    """Check a random sampler ``student(*args, size=..., rng=..., **kwargs)`` statistically.

    Checks, in order: the shapes for ``size=None`` (a scalar), an int and a tuple; that the
    samples come from the ``rng`` argument (the same seed gives the same samples, another
    seed others; no global random state); that all samples are finite; then, on ``size``
    samples drawn with ``numpy.random.default_rng(seed)``:

    - the sample mean: ``|x̄ − μ| <= z σ / sqrt(n)``;
    - the sample variance: ``|s² − σ²| <= z sqrt((μ4 − σ⁴) / n)`` (normal approximation,
      ``μ4`` the fourth central moment, estimated from a large reference sample or the
      student's sample); where μ or σ² are estimated from ``20 n`` reference samples,
      their sampling variance is added (``1/n`` becomes ``1/n + 1/(20 n)``);
    - a Kolmogorov–Smirnov test against ``cdf`` (one-sample) or, without ``cdf``, against
      ``reference`` samples (two-sample).

    The false-failure probability ``p_false`` is the probability that a correct sampler
    fails these tests for a random seed; it is split evenly (Bonferroni) between the
    tests, so each uses level ``p_false / k``. With the fixed seed the outcome is
    deterministic.

    Parameters
    ----------
    student : callable
        The student's sampler.
    reference : callable, optional
        The reference sampler (same call convention); gives μ, σ², μ4 and the
        two-sample KS test where ``mean``, ``var`` or ``cdf`` are not given.
    args, kwargs :
        Arguments of the distribution (e.g. ``(var,)``).
    cdf : callable, optional
        The exact cumulative distribution function.
    mean, var : float, optional
        The exact mean and variance.
    size : int
        Number of samples of the statistical tests (>= 100).
    seed : int
    p_false : float
        Total false-failure probability, in (0, 0.5).
    hints : sequence of Hint
        Typical mistakes of this sampler, tried in order when the mean or the variance
        test fails: ``transform(expected, args)`` gets ``expected = (mean, var)`` of the
        correct distribution and ``args`` (the positional arguments of the sampler) and
        returns the ``(mean, var)`` the mistaken sampler has. Its message is shown if the
        sample moments pass the two tests against these moments instead (same levels;
        the fourth moment is scaled as for a rescaled distribution). The built-in hints
        (a standard deviation used as variance, or the reverse) are tried after them.

    Raises
    ------
    AssertionError
        Naming the failed check, its statistic and threshold, and a hint (variance vs
        standard deviation, shifted mean, or one of ``hints``).
    GradingError
        If neither a reference nor enough exact moments are given.
    """
    __tracebackhide__ = True  # IPython and pytest show the student's frames only
    from scipy import stats  # local import: only the later chapters need scipy here

    name = _name_of(student, name)
    _require_callable(student, name)
    kwargs = dict(kwargs or {})
    if not 0 < p_false < 0.5:
        raise GradingError("grader error: p_false must be in (0, 0.5)")
    if size < 100:
        raise GradingError("grader error: size must be >= 100")
    if reference is None and (mean is None or var is None):
        raise GradingError("grader error: check_sampler needs a reference or mean and var")

    def draw(func: Callable, n: Any, s: int, who: str) -> Any:
        shown = [_show(a, 60) for a in args] + [f"{k}={_show(v, 60)}" for k, v in kwargs.items()]
        call = f"{name}({', '.join([*shown, f'size={n!r}', f'rng=default_rng({s})'])})"
        trapped = [reference] if who == "student" and reference is not None else []
        try:
            with _library_trapped(trapped, whole_library=False), _quiet() as caught:
                out = func(
                    *copy.deepcopy(args),
                    size=n,
                    rng=np.random.default_rng(s),
                    **copy.deepcopy(kwargs),
                )
        except DelegationTrap as trap:
            raise AssertionError(_trapped_text(name, call, trap)) from None
        except NotImplementedError:
            raise
        except Exception as exc:
            if who == "reference":
                raise GradingError(f"grader error: the reference raised {exc!r}") from exc
            raise AssertionError(f"{name}: {call} raised {type(exc).__name__}: {exc}") from exc
        if who == "student":
            _report_warnings(name, caught, call)
        return out, call

    # shapes
    for n, shape in ((None, ()), (5, (5,)), ((2, 3), (2, 3))):
        out, call = draw(student, n, seed, "student")
        problem = _not_real(out)
        arr = _as_float_array(out) if problem is None else None
        if arr is None or arr.shape != shape:
            got = (problem or "not numbers") if arr is None else _shape_text(arr.shape)
            raise AssertionError(
                f"{name}: {call} must return {_shape_text(shape)}, got {got} "
                f"({_show(out, 120)})\n  hint:     pass `size` on to the rng's methods"
            )
    # the rng argument is used, no global state
    first, call = draw(student, 50, seed, "student")
    second, _ = draw(student, 50, seed, "student")
    other, _ = draw(student, 50, seed + 1, "student")
    for out in (first, second, other):
        problem = _not_real(out)
        if problem is not None or _as_float_array(out) is None:
            raise AssertionError(f"{name}: {call} must return numbers, got {problem or _show(out)}")
    a, b, c = (np.asarray(_as_float_array(x)) for x in (first, second, other))
    if not np.array_equal(a, b):
        raise AssertionError(
            f"{name}: two calls with the same seed, {call}, gave different samples.\n"
            "  hint:     draw every random number from the `rng` argument "
            "(rng.uniform, rng.normal, ...), never from np.random.* or the random module"
        )
    if np.array_equal(a, c):
        raise AssertionError(
            f"{name}: calls with different seeds gave the same samples: the samples do "
            "not come from the `rng` argument"
        )
    # statistics
    x_raw, call = draw(student, size, seed, "student")
    x = _as_float_array(x_raw) if _not_real(x_raw) is None else None
    if x is None or x.shape != (size,) or not np.all(np.isfinite(x)):
        raise AssertionError(f"{name}: {call} must return {size} finite numbers")
    ref = None
    n = x.size
    n_ref = 20 * size
    if reference is not None:
        ref_raw, _ = draw(reference, n_ref, seed + 1000, "reference")
        ref = np.asarray(ref_raw, dtype=float).ravel()
    mu = float(mean) if mean is not None else float(np.mean(ref))
    sigma2 = float(var) if var is not None else float(np.var(ref))
    pool = ref if ref is not None else x
    mu4 = float(np.mean((pool - mu) ** 4))
    # an estimated reference moment adds its own sampling variance to the difference
    spread_mean = 1 / n + (1 / n_ref if mean is None else 0.0)
    spread_var = 1 / n + (1 / n_ref if var is None else 0.0)
    tests = 3 if (cdf is not None or ref is not None) else 2
    level = p_false / tests
    z = float(stats.norm.isf(level / 2))
    xbar, s2 = float(np.mean(x)), float(np.var(x))
    hint_var = ""
    if (
        sigma2 > 0
        and math.isclose(s2, sigma2**2, rel_tol=0.1)
        and not math.isclose(sigma2, 1.0, rel_tol=0.2)
    ):
        hint_var = (
            "  hint:     the sample variance is about var²: did you pass the variance "
            "where a standard deviation is expected (numpy's `scale` is sqrt(var))?"
        )
    elif (
        sigma2 > 0
        and math.isclose(s2, math.sqrt(sigma2), rel_tol=0.1)
        and not math.isclose(sigma2, 1.0, rel_tol=0.2)
    ):
        hint_var = (
            "  hint:     the sample variance is about sqrt(var): did you pass a standard "
            "deviation where a variance is expected?"
        )
    for hint in hints:
        try:
            with _quiet():
                wrong = hint.transform((mu, sigma2), copy.deepcopy(args))
            mu_w, var_w = (float(v) for v in wrong)
        except Exception:  # noqa: BLE001 - a hint that does not apply to this case
            continue
        if not (math.isfinite(mu_w) and math.isfinite(var_w) and var_w >= 0):
            continue
        mu4_w = mu4 * (var_w / sigma2) ** 2 if sigma2 > 0 else 3 * var_w**2
        near_mean = abs(xbar - mu_w) <= z * math.sqrt(var_w * spread_mean) + 1e-12
        near_var = abs(s2 - var_w) <= z * math.sqrt(max(mu4_w - var_w**2, 0.0) * spread_var) + 1e-12
        if near_mean and near_var:
            hint_var = f"  hint:     {hint.message}"
            break
    bound_mean = z * math.sqrt(sigma2 * spread_mean) if sigma2 > 0 else 1e-12
    if abs(xbar - mu) > bound_mean:
        raise AssertionError(
            f"{name}: the sample mean of {n} samples is {xbar:.6g}, expected {mu:.6g} "
            f"± {bound_mean:.3g} (false-failure probability of this test {level:.1e})"
            + ("\n" + hint_var if hint_var else "")
        )
    bound_var = z * math.sqrt(max(mu4 - sigma2**2, 0.0) * spread_var) + 1e-12
    if abs(s2 - sigma2) > bound_var:
        raise AssertionError(
            f"{name}: the sample variance of {n} samples is {s2:.6g}, expected "
            f"{sigma2:.6g} ± {bound_var:.3g} (false-failure probability of this test "
            f"{level:.1e})" + ("\n" + hint_var if hint_var else "")
        )
    if cdf is not None:
        result = stats.kstest(x, cdf)
        which = "the exact distribution"
    elif ref is not None:
        result = stats.ks_2samp(x, ref)
        which = "samples of the reference"
    else:
        result = None
    if result is not None and result.pvalue < level:
        raise AssertionError(
            f"{name}: Kolmogorov-Smirnov test against {which}: statistic "
            f"{result.statistic:.4f}, p-value {result.pvalue:.2e} < {level:.1e} "
            "(the shape of the distribution is wrong although mean and variance pass)"
        )
    if verbose:
        print(
            f"ok: {name} passes the shape, rng, mean, variance"
            f"{' and KS' if result is not None else ''} checks on {n} samples "
            f"(false-failure probability {p_false:g})."
        )
