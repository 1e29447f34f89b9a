"""The checkers of deterministic functions: :func:`check_function`, :func:`check_raises`.

In :func:`check_function` the student's function must not use the library: it is refused
if it is the reference or a library function, or if its code refers to one (the static
check of :func:`check_not_delegating`); while it runs, the reference is trapped (calling
it fails), and it runs before the reference, so no expected value exists yet for it to
find (e.g. in the grader's stack frames). The reference runs on a copy of the case taken
before the student's call.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from .calling import (
    _call,
    _call_reference,
    _quiet,
    _require_callable,
    _restore,
    _run_student,
    _snapshot,
)
from .compare import _changed_inputs, _compare, _Mismatch, _number_kind, result_kind
from .core import GradingError, Hint, _name_of, _split_case
from .delegation import _refuse_library
from .hints import _exception_hint, _find_hint
from .messages import _call_text, _kind_text, _report_warnings, _show, _student_facing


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

    Only plain values count (an ``int``, a ``float``, numpy's own numbers, a plain
    ``numpy.ndarray`` of them, lists and tuples of those); anything else is refused with a
    message naming what was returned, and no code of the returned object runs
    (:mod:`robotsense.grading.compare`).

    The function must not use the library (the static check of :func:`check_not_delegating`,
    and the reference trapped while it runs: :mod:`robotsense.grading.checks`).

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
    task = _Task(student, reference, name, len(cases), rtol, atol, tuple(hints), exact_types)
    for number, case in enumerate(cases, start=1):
        _check_case(task, number, case, verbose)
    if verbose:
        print(f"ok: {name} matches the reference on {len(cases)} case(s).")


@dataclasses.dataclass(frozen=True)
class _Task:
    """What :func:`check_function` compares, with which tolerances and hints."""

    student: Callable
    reference: Callable
    name: str
    count: int
    rtol: float
    atol: float
    hints: tuple[Hint, ...]
    exact_types: bool


def _check_case(task: _Task, number: int, case: Any, verbose: bool) -> None:
    """Check one case (with ``verbose``, print its input and result if it matches)."""
    __tracebackhide__ = True  # noqa: F841 - IPython and pytest show the student's frames only
    name, reference = task.name, task.reference
    call = _call_text(name, case)
    # The student's function runs first, on its own copy, with the reference trapped:
    # no expected value exists yet in any frame it could inspect, and calling the
    # reference (found through the stack, gc or sys.modules) raises DelegationTrap.
    # The reference then runs on a copy of the case taken before (the student cannot
    # change the inputs it is run on).
    pristine = _snapshot(case)
    student_case = copy.deepcopy(case)
    args, kwargs = _split_case(student_case)
    run = _run_student(
        functools.partial(task.student, *args, **kwargs), name=name, call=call, trapped=[reference]
    )
    expected = _call_reference(reference, _restore(pristine), name)
    if run.raised is not None:
        hint = _exception_hint(run.raised)
        raise AssertionError(
            f"{name}: case {number} of {task.count} raised an exception.\n"
            f"  input:    {call}\n"
            f"  expected: {_show(expected)}\n"
            f"  raised:   {type(run.raised).__name__}: {run.raised}"
            + (f"\n  hint:     {hint}" if hint else "")
        ) from run.raised
    _report_warnings(name, run.caught, call)
    if _changed_inputs(_restore(pristine), student_case):
        print(
            f"note: {call} changed its input arguments; functions here should "
            "leave their inputs unchanged (work on a copy)."
        )
    _check_value(task, number, call, case, expected, run.returned)
    if verbose:
        print(f"  ok  {call} -> {_show(run.returned, 120)}")


def _check_value(task: _Task, number: int, call: str, case: Any, expected: Any, returned: Any):
    """AssertionError if ``returned`` does not match ``expected`` (values, then kinds)."""
    name = task.name
    try:
        mismatch = _compare(expected, returned, task.rtol, task.atol)
    except GradingError:
        raise
    except Exception as exc:  # noqa: BLE001 - never crash on odd values
        mismatch = _Mismatch(
            "", f"could not compare the returned value ({exc})", expected, returned
        )
    if mismatch is not None:
        hint = _find_hint(task.hints, expected, returned, case, mismatch, task.rtol, task.atol)
        lines = [
            f"{name}: case {number} of {task.count} does not match the reference.",
            f"  input:    {call}",
            f"  expected: {_show(expected)}",
            f"  returned: {_show(returned)}",
            f"  problem:  {mismatch.where}{mismatch.problem}",
        ]
        if hint:
            lines.append(f"  hint:     {hint}")
        raise AssertionError("\n".join(lines))
    if task.exact_types and _number_kind(result_kind(returned)) != _number_kind(
        result_kind(expected)
    ):
        raise AssertionError(
            f"{name}: case {number} of {task.count} returns the right values as the wrong "
            "type.\n"
            f"  input:    {call}\n"
            f"  expected: {_kind_text(result_kind(expected))}\n"
            f"  returned: {_kind_text(result_kind(returned))}\n"
            "  hint:     return the type the task asks for (e.g. `float(x)` for a "
            "number, `np.asarray(x)` for an array, a tuple for several results)"
        )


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
        _reference_raises(reference, args, wanted, call)
    _require_callable(student, name)
    run = _run_student(
        functools.partial(_call, student, args),
        name=name,
        call=call,
        trapped=[reference] if reference is not None else [],
        catch=(*wanted, Exception),
        unanswered_ok=NotImplementedError in wanted,
    )
    if isinstance(run.raised, NotImplementedError) and NotImplementedError in wanted:
        return
    advice = (
        f"  hint:     check the argument yourself first and "
        f'`raise {wanted[0].__name__}("... must be ...")` with a message that names '
        "it and the rule"
    )
    if isinstance(run.raised, wanted):
        if verbose:
            print(f"  ok  {call} raised {type(run.raised).__name__}: {run.raised}")
        return
    if run.raised is not None:
        raise AssertionError(
            f"{name}: {call} should raise {wanted_text}, but raised "
            f"{type(run.raised).__name__}: {run.raised}\n{advice}"
        ) from run.raised
    _report_warnings(name, run.caught, call)
    raise AssertionError(
        f"{name}: {call} should raise {wanted_text}, but returned {_show(run.returned)}\n{advice}"
    )


def _reference_raises(
    reference: Callable, args: Any, wanted: tuple[type[BaseException], ...], call: str
) -> None:
    """GradingError unless the reference raises one of ``wanted`` (a check of the test)."""
    wanted_text = " or ".join(e.__name__ for e in wanted)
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
