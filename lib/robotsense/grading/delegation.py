"""Delegation: the student's function must compute its result, not hand it to the library.

The static check (:class:`_Scanner`) resolves every name, attribute chain, closure variable,
default argument and import of the function's code, recursively through the user functions
and classes it uses; :func:`check_not_delegating` adds a run with the library trapped
(:mod:`.traps`).
"""

from __future__ import annotations

import dataclasses
import dis
import functools
import inspect
import sys
import types
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .calling import _call, _require_callable, _run_student
from .core import _GRADING, _is_library_module_name, _name_of
from .messages import _advice, _call_text, _student_facing
from .traps import _qualified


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
    _refuse_library(student, forbidden, name, allow)
    cases = list(cases)
    for case in cases:
        # exceptions other than the trap are graded by the other checks
        _run_student(
            functools.partial(_call, student, case),
            name=name,
            call=_call_text(name, case),
            trapped=forbidden,
            whole_library=not allow,
        )
    if verbose:
        extra = f" (and calls none of it on {len(cases)} case(s))" if cases else ""
        print(f"ok: {name} does not refer to the robotsense library{extra}.")
