"""Calling the student's function and the reference: the one place that does it.

:func:`_run_student` is the only call of a student's function in the checkers: the
reference (or the whole library) trapped, warnings recorded and stderr sent to stdout
(nbgrader zeroes a test cell that writes to stderr), a call of a trapped function turned
into a failure, the student's ``NotImplementedError`` (an unanswered task) passed on
unchanged, and any other exception returned for the checker to judge.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import pickle
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .core import DelegationTrap, GradingError, _split_case
from .messages import _call_text, _show, _trapped_text
from .traps import _library_trapped


@contextlib.contextmanager
def _quiet() -> Iterator[list[warnings.WarningMessage]]:
    """Record warnings and send stderr to stdout (nbgrader zeroes cells with stderr)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with contextlib.redirect_stderr(sys.stdout):
            yield caught


def _call(func: Callable, case: Any) -> Any:
    args, kwargs = _split_case(copy.deepcopy(case))
    return func(*args, **kwargs)


@dataclasses.dataclass
class _Run:
    """What one call of the student's function did."""

    returned: Any
    raised: BaseException | None
    caught: list[warnings.WarningMessage]


def _run_student(
    invoke: Callable[[], Any],
    *,
    name: str,
    call: str,
    trapped: Sequence[Callable] = (),
    whole_library: bool = False,
    catch: tuple[type[BaseException], ...] = (Exception,),
    unanswered_ok: bool = False,
) -> _Run:
    """Run ``invoke()`` (the student's call) with ``trapped`` (and, with ``whole_library``,
    every library function) trapped and the warnings recorded.

    A trapped call raises ``AssertionError`` naming it (``call`` is the call as text); a
    ``NotImplementedError`` propagates (with ``unanswered_ok`` it is returned like the
    others); an exception of ``catch`` is returned in :attr:`_Run.raised`; any other
    propagates.
    """
    __tracebackhide__ = True  # noqa: F841 - IPython and pytest show the student's frames only
    caught: list[warnings.WarningMessage] = []
    try:
        with _library_trapped(trapped, whole_library=whole_library), _quiet() as caught:
            returned = invoke()
    except DelegationTrap as trap:
        raise AssertionError(_trapped_text(name, call, trap)) from None
    except NotImplementedError as exc:
        if not unanswered_ok:
            raise
        return _Run(None, exc, caught)
    except catch as exc:
        return _Run(None, exc, caught)
    return _Run(returned, None, caught)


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


def _snapshot(case: Any) -> tuple[bool, Any]:
    """An immutable copy of a case (pickled bytes), or a deep copy if it cannot be pickled."""
    try:
        return True, pickle.dumps(case, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - e.g. a lambda among the arguments
        return False, copy.deepcopy(case)


def _restore(snapshot: tuple[bool, Any]) -> Any:
    pickled, data = snapshot
    return pickle.loads(data) if pickled else copy.deepcopy(data)  # noqa: S301 - our own bytes
