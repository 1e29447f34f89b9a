"""What every part of the grading package shares: its names, errors, hints and cases.

The library's and the package's own module names (what counts as "the library" a student
must not hand the work to), the two exceptions, :class:`Hint`, and the convention for a
case: a tuple of positional arguments, a dict of keyword arguments, or one value.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

_LIBRARY = "robotsense"
#: "robotsense.grading": the one part of the library students may use (this package).
_GRADING = __name__.rsplit(".", 1)[0]
#: The instructor's tooling (the ``course`` command, the trusted grader): not the library a
#: student could hand the work to, and never trapped (the trusted grader runs while traps
#: are set).
_COURSE = _LIBRARY + ".course"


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


def _is_library_module_name(module: str | None) -> bool:
    """A module of the library a student could delegate to (not grading, not the tooling)."""
    if not module:
        return False
    in_library = module == _LIBRARY or module.startswith(_LIBRARY + ".")
    tooling = module == _COURSE or module.startswith(_COURSE + ".")
    grading = module == _GRADING or module.startswith(_GRADING + ".")
    return in_library and not grading and not tooling
