"""What the student reads: short values, failure messages cut to the display, notes.

nbgrader's ``validate`` indents an error by 4 characters and cuts every line at 87, and
JupyterLab wraps at about 80: a failure shows at most :data:`DISPLAY_LINES` lines of at
most :data:`DISPLAY_WIDTH` characters, and no traceback frames of the grader.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import textwrap
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from .core import DelegationTrap, _name_of, _split_case

_MAX_REPR = 400
#: The folder of this package: frames there are the grader's, not the student's.
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


# ----------------------------------------------------------------------------- values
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


def _shape_text(shape: tuple) -> str:
    return "a scalar (one number)" if shape == () else f"an array of shape {shape}"


def _numbers_text(shape: tuple) -> str:
    return "a number" if shape == () else f"numbers (an array of shape {shape})"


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


def _advice(name: str) -> str:
    return (
        f"write {name} yourself with numpy (and math); the library's functions are what "
        "your function is graded against."
    )


def _trapped_text(name: str, call: str, trap: DelegationTrap) -> str:
    return (
        f"{name}: while running {call} your function called the library function "
        f"{trap.args[0] if trap.args else '?'}.\n  hint:     {_advice(name)}"
    )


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
        found = _LABEL.match(line)
        labels.append(found.group(2) if found else None)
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
        and f.filename != "<robotsense.grading trap>"
        and os.path.dirname(f.filename) != _PACKAGE_DIR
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
    that has it and shows the lines it returns as the traceback: no frames of this package.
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
