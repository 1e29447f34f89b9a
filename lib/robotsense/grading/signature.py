"""The checker of a function's parameters: :func:`check_signature`."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from .calling import _require_callable
from .compare import _matches
from .core import _name_of
from .messages import _student_facing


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
