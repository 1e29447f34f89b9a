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

Modules
-------
``core``
    the package's names, :class:`GradingError`, :class:`DelegationTrap`, :class:`Hint`
    and the convention for a case.
``messages``
    short values, failure messages cut to the display (:func:`display_lines`), notes.
``compare``
    :func:`_compare` (a table of comparers by the expected value's type), plain values,
    :func:`result_kind`.
``hints``
    the typical mistakes a wrong value or an exception points to.
``traps``
    library functions swapped for traps while a student's code runs.
``calling``
    the one call of the student's function (:func:`_run_student`) and of the reference.
``delegation``
    the static search for the library in a function's code, :func:`check_not_delegating`.
``checks``, ``signature``, ``sampler``
    :func:`check_function` and :func:`check_raises`, :func:`check_signature`,
    :func:`check_sampler`.

Every name is importable from ``robotsense.grading`` itself (also the private ones that
tests and the trusted grader use); the public ones say ``robotsense.grading`` as their
module.
"""

from __future__ import annotations

# Every name below is imported to be importable from here (the package's interface,
# private names included: tests, the trusted grader and old notebooks use them).
# ruff: noqa: F401
from .calling import (
    _call,
    _call_reference,
    _quiet,
    _require_callable,
    _restore,
    _Run,
    _run_student,
    _snapshot,
)
from .checks import check_function, check_raises
from .compare import (
    _COMPARERS,
    _NUMPY_KINDS,
    _as_float_array,
    _changed_inputs,
    _compare,
    _dataclass_fields,
    _matches,
    _Mismatch,
    _not_real,
    _number_kind,
    _plain_int,
    _plain_items,
    _stored_field,
    result_kind,
)
from .core import (
    _COURSE,
    _GRADING,
    _LIBRARY,
    DelegationTrap,
    GradingError,
    Hint,
    _is_library_module_name,
    _name_of,
    _split_case,
)
from .delegation import (
    _DATA_TYPES,
    _Chain,
    _library_data,
    _refuse_library,
    _Scanner,
    _source_view,
    _unwrap,
    check_not_delegating,
)
from .hints import _EXCEPTION_HINTS, _exception_hint, _find_hint, _generic_hints
from .messages import (
    _FIELD_LINES,
    _LABEL,
    _MAX_REPR,
    _RED,
    _RESET,
    DISPLAY_LINES,
    DISPLAY_WIDTH,
    _advice,
    _call_text,
    _cut,
    _kind_text,
    _numbers_text,
    _plain,
    _render,
    _report_warnings,
    _shape_text,
    _show,
    _show_as_message,
    _student_facing,
    _student_line,
    _trapped_text,
    _wrap_line,
    display_lines,
)
from .sampler import check_sampler
from .signature import _parameters_text, check_signature
from .traps import _library_trapped, _make_trap_code, _qualified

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

# The public objects say where they are used from (reprs, pickles, the trusted grader's
# wire): robotsense.grading, not the module of the package that defines them.
for _public in (*__all__, "display_lines"):
    globals()[_public].__module__ = __name__
del _public
