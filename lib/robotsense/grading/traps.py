"""Traps: library functions that raise :class:`DelegationTrap` while a student's code runs.

A trapped function keeps its identity (the same object, found by any route: an import, the
stack, ``sys.modules``, the garbage collector); only its code is swapped for one that
raises, and swapped back afterwards.
"""

from __future__ import annotations

import contextlib
import functools
import sys
import types
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .core import _GRADING, DelegationTrap, _is_library_module_name


def _qualified(obj: Any) -> str:
    module = getattr(obj, "__module__", None) or "?"
    qual = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None) or "?"
    return f"{module}.{qual}"


@functools.cache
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


def _stand_in_for(value: Any) -> Callable[..., Any]:
    """What a library module's closure function is replaced by while the traps are set."""

    def stand_in(*args: Any, _q: str = _qualified(value), **kwargs: Any) -> Any:
        raise DelegationTrap(_q)

    # the trusted grader (robotsense.course.trusted) recognises a stand-in by this module
    stand_in.__module__ = _GRADING
    return stand_in


def _library_functions() -> tuple[dict[int, types.FunctionType], list[tuple[Any, str, Any]]]:
    """Every function of the loaded library modules (by ``id``), and those with closures
    as ``(module, attribute, function)``: their code cannot be swapped, so their module
    attribute is."""
    functions: dict[int, types.FunctionType] = {}
    patched: list[tuple[Any, str, Any]] = []
    for modname, module in list(sys.modules.items()):
        if not _is_library_module_name(modname) or module is None:
            continue
        for attr, value in list(vars(module).items()):
            if isinstance(value, types.FunctionType) and _is_library_module_name(value.__module__):
                functions[id(value)] = value
                wrapped = getattr(value, "__wrapped__", None)
                if isinstance(wrapped, types.FunctionType):
                    functions[id(wrapped)] = wrapped
                if value.__closure__:
                    patched.append((module, attr, value))
    return functions, patched


@contextlib.contextmanager
def _library_trapped(extra: Sequence[Callable], whole_library: bool = True) -> Iterator[None]:
    """Swap the code of every library function (but the grading package's) for a trap.

    ``extra`` functions are trapped too; with ``whole_library=False`` only they are.
    """
    trap = _make_trap_code()
    swapped: list[tuple[types.FunctionType, types.CodeType]] = []
    functions, patched = _library_functions() if whole_library else ({}, [])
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
            setattr(module, attr, _stand_in_for(value))
        yield
    finally:
        for func, code in swapped:
            func.__code__ = code
        for module, attr, value in patched:
            setattr(module, attr, value)
