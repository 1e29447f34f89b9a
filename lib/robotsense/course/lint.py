"""What the grader refuses in a notebook: a static check of the student's code cells.

``course grade`` reads every code cell that will run in the student's kernel (each code
cell that is not a test cell or a locked cell of the release: those are the instructor's
and are restored by nbgrader) on the trusted side, before the notebook runs, and refuses
the meta-programming that forged grades need and honest solutions never use: changing a
function's code in place, reaching the interpreter's frames, threads, tracing hooks,
loading a private copy of the library, patching modules or classes, IPython's machinery.
Each cell is read as IPython would run it (its magics turned into Python by
:class:`IPython.core.inputtransformer2.TransformerManager`) and parsed with :mod:`ast`;
nothing is run.

A notebook with a finding is graded as usual, but every test cell gets first the error
``Tampering: <rule> in cell N line L (<reason>)`` and scores 0; what the test printed stays
below it, so an instructor who decides that the finding is harmless can grade by hand.

Students run the same check before they hand in::

    python -m robotsense.course.lint 01_sensors.ipynb

It prints each finding with its reason, or that the notebook passes, and exits 1 or 0.

The rules (:data:`RULES`, one table):

===================== =====================================================================
rule                  refused
===================== =====================================================================
dunder-attribute      ``x.__code__``, ``f.__defaults__``, ``m.__dict__`` (only
                      ``__name__``, ``__qualname__``, ``__doc__``, ``__init__`` may be read)
dunder-name           ``__builtins__``, ``__import__``, ``__loader__`` as names; a class
                      setting a dunder other than ``__slots__``/``__hash__``; defining
                      ``__array_interface__`` and the other raw-memory protocols
private-attribute     ``m._field`` (``self._x`` and ``cls._x`` in methods are fine)
builtin               ``getattr``, ``setattr``, ``eval``, ``exec``, ``compile``, ``open``,
                      ``id``, ...
import                a module outside :data:`ALLOWED_MODULES`
import-grader         ``robotsense.grading``, ``robotsense.course``, private modules
reach-attribute       an attribute that reaches a refused module or a frame through an
                      allowed one (``np.ctypeslib``, ``.sys``, ``.os``, ``f_locals``, ...)
attribute-assignment  assigning or deleting an attribute of anything but ``self`` in
                      ``__init__``/``__post_init__`` and ``cls`` in a classmethod
                      (``json.JSONEncoder.encode = f``, ``f.__code__ = g.__code__``; a
                      method called through its class gets any object as ``self``)
magic                 IPython magics and shell escapes (``%%time``, ``!ls``,
                      ``get_ipython()``), except ``%matplotlib``
pickle                loading pickled objects (``allow_pickle=...``)
format-attribute      format strings that read attributes (``"{0.__class__}".format(x)``)
dunder-string         a string naming an internal (``update_wrapper(f, g, ("__code__",))``)
library-answer        anywhere in the notebook, the library's function of a graded task's name,
                      or what the grading kernel withholds with it (the other functions and
                      the tables of its module, ``sensors.classify_sensor``,
                      ``sensors.SENSOR_CLASSES``, ``sensors.quadrature_signals``): answers
                      computed with it in another cell and looked up later are the
                      library's work, and in the grader it raises ``Withheld``
library-module        a module of the library passed on (``x = sensors``, ``f(sensors)``):
                      only ``module.name`` can be read statically
library-function      a function of the library used as a value (``[sensors.tof_time]``,
                      ``partial(calibration.rms)``), not called: it could be called later
                      from a graded function without its name in the function's code
graded-rebind         the name of a graded function bound other than by one plain ``def``
                      at the top level: a decorator, ``name = ...``, a ``for``/``with``/
                      ``match`` target, ``import ... as name``, ``global name``, a class;
                      the tests then call something other than the ``def`` that is read
unreadable            a cell IPython's transformer cannot read
too-large             more than :data:`MAX_CODE_BYTES` of code in the student's cells in all
                      (not read: parsing megabytes of code takes the grader's memory)
===================== =====================================================================

What this is not: a proof. It is a deny list over Python's reflective features plus an
allow list of modules, which closes the known ways (issue 11) of making the code that runs
differ from the code the grader reads; a function may still compute its answers however it
likes with the allowed modules, and the tests still decide whether they are right.
"""

from __future__ import annotations

import ast
import functools
import importlib
import json
import pkgutil
import re
import sys
import types
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, is_dataclass
from pathlib import Path
from typing import Any

#: Every rule: its short name and the one-line reason given to the student.
RULES: dict[str, str] = {
    "dunder-attribute": "reads or changes an object's interpreter internals "
    "(its code, globals, defaults or namespace)",
    "dunder-name": "reaches the interpreter's import or builtins machinery",
    "private-attribute": "uses a private attribute of a module or an object "
    "(only self._x and cls._x inside methods)",
    "builtin": "dynamic attribute access, code execution or file access "
    "(the data come from robotsense.datasets)",
    "import": "imports a module a solution does not need (introspection, processes, "
    "threads, files)",
    "import-grader": "imports the grader or a private module of the library",
    "reach-attribute": "reaches a refused module, a frame or a file through an allowed module",
    "attribute-assignment": "patches an attribute of a module, class or function "
    "(only self.x in __init__/__post_init__ and cls.x in classmethods)",
    "magic": "IPython magic, shell escape or get_ipython() (only %matplotlib is allowed)",
    "pickle": "loads pickled objects, which run code",
    "format-attribute": "a format string that reads attributes",
    "dunder-string": "a string naming an interpreter internal (to reach it by name)",
    "library-answer": "uses the library's own answer to a graded task (its function of the "
    "same name, or another function or a table of that module: the grader withholds them), "
    "anywhere in the notebook",
    "library-module": "passes a module of the library on (only `module.name` is allowed)",
    "library-function": "passes a function of the library on as a value (only calls "
    "`module.f(...)` are allowed: what a graded function calls must be visible)",
    "graded-rebind": "binds the name of a graded function other than by its plain `def` "
    "(a decorator, an assignment, a loop or match target, an import, `global`)",
    "unreadable": "IPython cannot read this cell",
    "too-large": "the notebook's cells hold more code than the grader reads (a solution is "
    "a few kilobytes)",
}

#: Modules (the first part of the dotted name) a student's cells may import.
ALLOWED_MODULES = frozenset(
    {
        "__future__",
        "abc",
        "bisect",
        "cmath",
        "collections",
        "contextlib",
        "copy",
        "dataclasses",
        "datetime",
        "decimal",
        "enum",
        "fractions",
        "functools",
        "heapq",
        "itertools",
        "math",
        "matplotlib",
        "mpl_toolkits",
        "numbers",
        "numpy",
        "pprint",
        "random",
        "re",
        "robotsense",
        "scipy",
        "statistics",
        "textwrap",
        "time",
        "typing",
        "warnings",
    }
)

#: Dotted modules allowed inside a refused package.
ALLOWED_SUBMODULES = frozenset({"IPython.display"})
#: The only names that may be taken from an allowed submodule (IPython.display's classes
#: read any file named by a string, ``Markdown(path).data``; a display object is made by
#: a class of one's own with ``_repr_png_``, ``_repr_html_``...).
SUBMODULE_NAMES = {"IPython.display": frozenset({"display"})}

#: Modules refused by name also where they are reached as an attribute (``mod.sys``).
REFUSED_MODULES = frozenset(
    {
        "ast",
        "asyncio",
        "atexit",
        "builtins",
        "code",
        "codeop",
        "concurrent",
        "copyreg",
        "ctypes",
        "dis",
        "faulthandler",
        "gc",
        "gzip",
        "importlib",
        "inspect",
        "io",
        "IPython",
        "ipykernel",
        "jupyter_client",
        "linecache",
        "marshal",
        "mmap",
        "multiprocessing",
        "operator",
        "os",
        "pathlib",
        "pickle",
        "pkgutil",
        "resource",
        "runpy",
        "select",
        "shutil",
        "signal",
        "site",
        "socket",
        "subprocess",
        "sys",
        "tempfile",
        "threading",
        "traceback",
        "tracemalloc",
        "types",
        "weakref",
        "zipfile",
        "zmq",
    }
)

#: Attribute names that reach a refused module, the interpreter's frames or files.
REACH_ATTRIBUTES = REFUSED_MODULES | frozenset(
    {
        "ctypeslib",
        "f2py",
        "distutils",
        "grading",
        "course",
        "resources",
        "Path",
        "open",
        "read_text",
        "read_bytes",
        "write_text",
        "write_bytes",
        "tofile",
        "savetxt",
        "system",
        "popen",
        "settrace",
        "setprofile",
        "get_type_hints",
        "as_strided",
        "DummyArray",
        "memmap",
        "open_memmap",
        # reading files (the library's own source holds its tables)
        "load",
        "loadtxt",
        "genfromtxt",
        "fromfile",
        "fromregex",
        "DataSource",
        "imread",
        # warnings prints the source line of any file and line it is given (linecache)
        "formatwarning",
        "showwarning",
        "warn_explicit",
        # traitlets (under ipywidgets, IPython) import any object named by a string
        "import_item",
        "traitlets",
        "Formatter",
        "get_field",
        "attrgetter",
        "methodcaller",
        "get_ipython",
        "getipython",
        "ForwardRef",
        "use",
        "switch_backend",
        "f_back",
        "f_builtins",
        "f_code",
        "f_globals",
        "f_locals",
        "f_trace",
        "gi_code",
        "gi_frame",
        "gi_yieldfrom",
        "cr_code",
        "cr_frame",
        "cr_await",
        "ag_code",
        "ag_frame",
        "tb_frame",
        "tb_next",
        "update_wrapper",
        # evaluate a function's annotations (typing.get_type_hints): a string annotation
        # held in a variable (`def g(x: ann)`) is code they run
        "singledispatch",
        "singledispatchmethod",
        "kernel",
        "shell",
        "comm",
        "session",
        "events",
    }
)
#: Methods in which ``self.x = ...`` may be written: only what runs on a new instance. (A
#: method called through its class, ``A.m(module, f)``, gets any object as ``self``.)
SELF_ASSIGNING_METHODS = frozenset({"__init__", "__post_init__"})

#: Builtins refused as names (called or passed on).
REFUSED_BUILTINS = frozenset(
    {
        "getattr",
        "setattr",
        "delattr",
        "vars",
        "globals",
        "locals",
        "eval",
        "exec",
        "compile",
        "breakpoint",
        "open",
        "input",
        "help",
        "memoryview",
        "id",
    }
)

#: Dunder attributes that may be read (never assigned).
ALLOWED_DUNDERS = frozenset({"__name__", "__qualname__", "__doc__", "__init__"})
#: Dunder names that may be used as names.
ALLOWED_DUNDER_NAMES = frozenset({"__name__", "__doc__"})
#: Dunder names a class body may set (``__slots__ = ...``, ``__hash__ = None``).
CLASS_DUNDERS = frozenset({"__slots__", "__hash__"})
#: Protocols that hand numpy raw memory: never defined by a student's class.
MEMORY_PROTOCOLS = frozenset(
    {
        "__array_interface__",
        "__array_struct__",
        "__cuda_array_interface__",
        "__dlpack__",
        "__dlpack_device__",
        "__buffer__",
        "__release_buffer__",
    }
)
#: Dunder words a string may hold (``"__main__"``); any other names an internal.
STRING_DUNDERS = frozenset({"__main__", "__name__", "__doc__", "__init__", "__qualname__"})
_DUNDER_WORD = re.compile(r"__[A-Za-z]\w*?__")

_FORMAT_ATTRIBUTE = re.compile(r"\{[^{}]*\.\s*_")


@dataclass(frozen=True)
class Finding:
    """One refused construct: the rule, the notebook cell (1-based) and the line in it."""

    rule: str
    cell: int
    line: int
    what: str

    @property
    def reason(self) -> str:
        return RULES[self.rule]

    def message(self) -> str:
        """The text of the ``Tampering`` error the grader gives every test cell."""
        return f"{self.rule} in cell {self.cell} line {self.line} ({self.reason}: {self.what})"


# ============================================================================ one cell
def _python_of(source: str) -> str:
    """The cell as IPython runs it (magics become ``get_ipython()`` calls)."""
    from IPython.core.inputtransformer2 import TransformerManager

    return TransformerManager().transform_cell(source)


def _matplotlib_magic_getter(node: ast.Call) -> ast.Name | None:
    """The ``get_ipython`` of a ``get_ipython().run_line_magic("matplotlib", ARG)`` call
    with an allowed ARG, else None."""
    func = node.func
    if not (isinstance(func, ast.Attribute) and isinstance(func.value, ast.Call)):
        return None
    getter = func.value.func
    args = node.args
    magic = (
        func.attr == "run_line_magic"
        and isinstance(getter, ast.Name)
        and getter.id == "get_ipython"
        and not func.value.args
        and len(args) == 2
        and isinstance(args[0], ast.Constant)
        and args[0].value == "matplotlib"
        and isinstance(args[1], ast.Constant)
        and isinstance(args[1].value, str)
        and _MAGIC_ARGUMENT.fullmatch(args[1].value) is not None
        and not node.keywords
    )
    return getter if magic and isinstance(getter, ast.Name) else None


#: What ``%matplotlib`` may be given: a backend's plain name (IPython expands ``{...}`` and
#: ``$name`` in a magic's arguments, which would run code; ``module://`` imports by name).
_MAGIC_ARGUMENT = re.compile(r"[A-Za-z0-9_ -]*")


def _module_rule(name: str) -> str | None:
    """The rule an import of the dotted module ``name`` breaks, or None."""
    parts = name.split(".")
    if any(name == m or name.startswith(m + ".") for m in ALLOWED_SUBMODULES):
        return "reach-attribute" if any(p in REACH_ATTRIBUTES for p in parts[2:]) else None
    if parts[0] == "robotsense" and len(parts) > 1 and parts[1] in ("grading", "course"):
        return "import-grader"
    if any(p.startswith("_") for p in parts if p != "__future__"):
        return "import-grader" if parts[0] == "robotsense" else "import"
    if parts[0] not in ALLOWED_MODULES:
        return "import"
    if any(p in REACH_ATTRIBUTES for p in parts[1:]):
        return "reach-attribute"
    return None


# ==================================================================== library answers
#: The library's tooling, never a student's answer (refused by ``import-grader`` anyway).
_TOOLING = frozenset({"grading", "course"})


@functools.lru_cache(maxsize=1)
def _library_modules() -> dict[str, types.ModuleType]:
    """The library's public modules by dotted name (its package included)."""
    import robotsense

    found = {"robotsense": robotsense}
    for info in pkgutil.iter_modules(robotsense.__path__, "robotsense."):
        last = info.name.rsplit(".", 1)[1]
        if last.startswith("_") or last in _TOOLING:
            continue
        try:
            found[info.name] = importlib.import_module(info.name)
        except Exception:  # noqa: BLE001 - a module that cannot load answers nothing
            continue
    return found


def _is_table(value: Any) -> bool:
    if isinstance(value, (Mapping, tuple, list, set, frozenset)):
        return len(value) > 0
    if type(value).__module__ == "numpy" and hasattr(value, "shape"):
        return True
    return is_dataclass(value) and not isinstance(value, type)


def _library_answers(graded: Iterable[str]) -> dict[int, str]:
    """``id`` -> dotted name of what a graded task may not use: what the grading kernel's
    library withholds for it (:func:`.redact.withheld`: the library's function of each
    graded name, the other functions and the tables of its module, and their twins)."""
    return {id(value): dotted for dotted, value in _withheld_objects(frozenset(graded))}


@functools.lru_cache(maxsize=8)
def _withheld_objects(graded: frozenset[str]) -> tuple[tuple[str, Any], ...]:
    """What the grading kernel's library withholds for ``graded`` (:mod:`.redact`), as
    ``(dotted name, object)``: using it would work at home and fail in the grader."""
    from .redact import package_dir, withheld

    found = []
    for modname, name in sorted(withheld(graded, package_dir())):
        module = _library_modules().get(modname) or sys.modules.get(modname)
        value = getattr(module, name, None) if module is not None else None
        if callable(value) or _is_table(value):
            found.append((f"{modname}.{name}", value))
    return tuple(found)


def _is_library_function(value: Any) -> bool:
    """A plain function (not a class) defined in the library."""
    module = getattr(value, "__module__", None)
    return (
        isinstance(value, (types.FunctionType, types.BuiltinFunctionType, functools.partial))
        and isinstance(module, str)
        and (module == "robotsense" or module.startswith("robotsense."))
    )


def graded_names(cells: Sequence[Any]) -> set[str]:
    """The names the test cells (the instructor's code) take from the notebook: the
    free names of each test cell that name a public function of the library."""
    library: set[str] = set()
    for module in _library_modules().values():
        library.update(n for n, v in vars(module).items() if not n.startswith("_") and callable(v))
    found: set[str] = set()
    for cell in cells:
        if not isinstance(cell, dict) or cell.get("cell_type") != "code":
            continue
        if not is_test_cell(cell):
            continue
        try:
            tree = ast.parse(_python_of(_source(cell)))
        except Exception:  # noqa: BLE001 - an unreadable test cell names nothing
            continue
        bound: set[str] = set()
        loaded: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Name):
                (loaded if isinstance(node.ctx, ast.Load) else bound).add(node.id)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                bound.add(node.name)
            elif isinstance(node, ast.alias):
                bound.add((node.asname or node.name).split(".")[0])
            elif isinstance(node, ast.arg):
                bound.add(node.arg)
        found |= (loaded - bound) & library
    return found


@dataclass
class _Library:
    """What the checker knows of the library across a notebook's cells."""

    answers: dict[int, str] = field(default_factory=dict)
    modules: dict[str, types.ModuleType] = field(default_factory=dict)  # alias -> module
    bound: dict[str, str] = field(default_factory=dict)  # name -> the answer it holds
    graded: set[str] = field(default_factory=set)  # the names the tests take
    functions: dict[str, str] = field(default_factory=dict)  # name -> library function

    def record(self, tree: ast.AST, answers_too: bool = True) -> None:
        """Add the names ``tree`` binds to the library's modules (and, with
        ``answers_too``, to its answers) by an import, at any depth."""
        modules = _library_modules()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    dotted = alias.name if alias.asname else alias.name.split(".")[0]
                    if dotted in modules:
                        self.modules[alias.asname or dotted] = modules[dotted]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                base = node.module or ""
                if base not in modules:
                    continue
                for alias in node.names:
                    target = alias.asname or alias.name
                    if f"{base}.{alias.name}" in modules:
                        self.modules[target] = modules[f"{base}.{alias.name}"]
                        continue
                    value = vars(modules[base]).get(alias.name, self)
                    if answers_too and id(value) in self.answers:
                        self.bound[target] = self.answers[id(value)]
                    elif _is_library_function(value):
                        self.functions[target] = f"{base}.{alias.name}"

    def resolve(self, node: ast.AST) -> Any:
        """The library object ``a.b.c`` names statically, or None."""
        if isinstance(node, ast.Name):
            return self.modules.get(node.id)
        if isinstance(node, ast.Attribute):
            base = self.resolve(node.value)
            if isinstance(base, types.ModuleType):
                sub = _library_modules().get(f"{base.__name__}.{node.attr}")
                if sub is not None:
                    return sub
                return vars(base).get(node.attr)
        return None


class _Checker(ast.NodeVisitor):
    def __init__(self, library: _Library | None = None) -> None:
        self.library = library if library is not None else _Library()
        self.attribute_bases: set[int] = set()
        self.called: set[int] = set()  # nodes that are the function of a call
        self.depth = 0  # 0: the cell's top level (the notebook's global scope)
        self.found: list[tuple[str, int, str]] = []
        self.owners: list[str | None] = []  # per function scope: its self/cls name, or None
        # per function scope: the self/cls name whose attributes it may assign, or None
        self.assigners: list[str | None] = []
        self.in_class = 0
        self.allowed_calls: set[int] = set()

    def add(self, rule: str, node: ast.AST, what: str) -> None:
        self.found.append((rule, getattr(node, "lineno", 1), what))

    def owner(self) -> str | None:
        return self.owners[-1] if self.owners else None

    def assigner(self) -> str | None:
        return self.assigners[-1] if self.assigners else None

    # -------------------------------------------------------------- scopes
    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        for item in (*node.decorator_list, *node.bases, *node.keywords):
            self.visit(item)
        if self.depth == 0 and node.name in self.library.graded:
            self.add("graded-rebind", node, f"class {node.name}")
        self.depth += 1
        self.in_class += 1
        saved, self.owners = self.owners, [*self.owners, None]
        saved_assigners, self.assigners = self.assigners, [*self.assigners, None]
        for stmt in node.body:
            self.visit(stmt)
        self.owners = saved
        self.assigners = saved_assigners
        self.in_class -= 1
        self.depth -= 1

    def _function(self, node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda) -> None:
        method = self.in_class and self.owners and self.owners[-1] is None
        args = node.args
        first = (args.posonlyargs + args.args)[:1]
        owner = first[0].arg if method and first and first[0].arg in ("self", "cls") else None
        name = getattr(node, "name", "")
        if owner == "self":
            may_assign = name in SELF_ASSIGNING_METHODS
        elif owner == "cls":
            may_assign = name in ("__new__", "__init_subclass__") or any(
                isinstance(d, ast.Name) and d.id == "classmethod"
                for d in getattr(node, "decorator_list", [])
            )
        else:
            may_assign = False
        if isinstance(node, ast.Lambda):
            self.visit(args)
            self.owners.append(self.owner())
            self.assigners.append(self.assigner())
            self.depth += 1
            self.visit(node.body)
            self.depth -= 1
            self.owners.pop()
            self.assigners.pop()
            return
        if self.depth == 0 and name in self.library.graded and node.decorator_list:
            self.add("graded-rebind", node, f"@{_shown(node.decorator_list[0])} over def {name}")
        for item in node.decorator_list:
            self.visit(item)
        self.visit(args)
        if node.returns is not None:
            self._annotation(node.returns)
        self.owners.append(owner if owner else self.owner())
        self.assigners.append(owner if owner and may_assign else None if owner else self.assigner())
        saved = self.in_class
        self.in_class = 0
        self.depth += 1
        for stmt in node.body:
            self.visit(stmt)
        self.depth -= 1
        self.in_class = saved
        self.owners.pop()
        self.assigners.pop()

    def visit_FunctionDef(self, node: ast.FunctionDef | ast.AsyncFunctionDef) -> None:
        if node.name in MEMORY_PROTOCOLS:
            self.add("dunder-name", node, f"def {node.name}")
        self._function(node)

    visit_AsyncFunctionDef = visit_FunctionDef
    visit_Lambda = _function

    def visit_arguments(self, node: ast.arguments) -> None:
        for default in (*node.defaults, *(d for d in node.kw_defaults if d is not None)):
            self.visit(default)
        for arg in (*node.posonlyargs, *node.args, *node.kwonlyargs, node.vararg, node.kwarg):
            if arg is not None and arg.annotation is not None:
                self._annotation(arg.annotation)

    def visit_AnnAssign(self, node: ast.AnnAssign) -> None:
        self.visit(node.target)
        self._annotation(node.annotation)
        if node.value is not None:
            self.visit(node.value)

    def _annotation(self, node: ast.expr) -> None:
        """Annotations are code (``typing.get_type_hints`` evaluates strings): string ones
        are parsed and checked as expressions."""
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            try:
                tree = ast.parse(node.value, mode="eval")
            except SyntaxError:
                return  # a string that is not an expression cannot be evaluated either
            for sub in ast.walk(tree):
                if hasattr(sub, "lineno"):
                    sub.lineno = node.lineno
            self.visit(tree.body)
        else:
            self.visit(node)

    # -------------------------------------------------------------- imports
    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            rule = _module_rule(alias.name)
            if alias.name in SUBMODULE_NAMES:  # only `from IPython.display import display`
                rule = "import"
            if rule is None and "." in alias.name and alias.asname is None:
                top = alias.name.split(".")[0]
                rule = _module_rule(top)  # `import IPython.display` binds `IPython`
            if rule:
                self.add(rule, node, f"import {alias.name}")
            self.visit(alias)

    def _bind_from(self, module: str, alias: ast.alias, node: ast.AST) -> None:
        """Findings of ``from <library module> import name`` (the names it binds are
        recorded by :meth:`_Library.record`)."""
        modules = _library_modules()
        if module not in modules or f"{module}.{alias.name}" in modules:
            return
        names = vars(modules[module])
        if alias.name == "*":
            public = names.get("__all__", [n for n in names if not n.startswith("_")])
            hits = sorted(
                str(n)
                for n in public
                if isinstance(n, str) and id(names.get(n)) in self.library.answers
            )
            if hits:
                self.add("library-answer", node, f"from {module} import * ({', '.join(hits)})")
        elif id(names.get(alias.name, self)) in self.library.answers:
            self.add("library-answer", node, f"from {module} import {alias.name}")

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        module = node.module or ""
        if node.level:
            self.add("import", node, f"from {'.' * node.level}{module} import ...")
            return
        rule = _module_rule(module)
        inside = [f"{module}.{a.name}" for a in node.names]
        if rule and not all(_module_rule(m) is None for m in inside):
            self.add(rule, node, f"from {module} import ...")
            return
        for alias in node.names:
            self.visit(alias)
            self._bind_from(module, alias, node)
            names = SUBMODULE_NAMES.get(module)
            if names is not None and alias.name not in names:
                self.add("import", node, f"from {module} import {alias.name}")
                continue
            if alias.name == "*":
                continue
            rule = _module_rule(f"{module}.{alias.name}")
            if rule is None and alias.name.startswith("__") and alias.name.endswith("__"):
                rule = "dunder-name"
            if rule:
                self.add(rule, node, f"from {module} import {alias.name}")

    # -------------------------------------------------------------- names, attributes
    def visit_Name(self, node: ast.Name) -> None:
        name = node.id
        if isinstance(node.ctx, ast.Load):
            if name in self.library.bound:
                self.add("library-answer", node, f"{name} ({self.library.bound[name]})")
            elif name in self.library.modules and id(node) not in self.attribute_bases:
                self.add("library-module", node, name)
            elif name in self.library.functions and id(node) not in self.called:
                self.add("library-function", node, f"{name} ({self.library.functions[name]})")
        elif self.depth == 0 and name in self.library.graded:
            verb = "del" if isinstance(node.ctx, ast.Del) else "assigns"
            self.add("graded-rebind", node, f"{verb} {name}")
        if name == "get_ipython":
            if id(node) not in self.allowed_calls:
                self.add("magic", node, "get_ipython")
        elif name.startswith("__") and name.endswith("__") and name not in ALLOWED_DUNDER_NAMES:
            # a class body may set a few of its own (``__slots__ = ...``)
            if not (isinstance(node.ctx, ast.Store) and self.in_class and name in CLASS_DUNDERS):
                self.add("dunder-name", node, name)
        elif name in REFUSED_BUILTINS and isinstance(node.ctx, ast.Load):
            self.add("builtin", node, name)

    def visit_Attribute(self, node: ast.Attribute) -> None:
        attr = node.attr
        base = node.value
        base_name = base.id if isinstance(base, ast.Name) else None
        own = base_name is not None and self.owner() is not None and base_name == self.owner()
        mine = base_name is not None and self.assigner() is not None
        mine = mine and base_name == self.assigner()
        if isinstance(node.ctx, (ast.Store, ast.Del)) and not mine:
            verb = "del" if isinstance(node.ctx, ast.Del) else "assigns"
            where = " outside __init__ or a classmethod" if own else ""
            self.add("attribute-assignment", node, f"{verb} {_shown(node)}{where}")
        if attr.startswith("__") and attr.endswith("__"):
            if attr not in ALLOWED_DUNDERS or not isinstance(node.ctx, ast.Load):
                self.add("dunder-attribute", node, _shown(node))
            elif attr == "__init__" and not (own or _is_super_call(base)):
                # A.__init__(module, f) would run __init__ with any object as self
                self.add("dunder-attribute", node, _shown(node))
        elif not (own and attr.startswith("_")):
            rule = _attribute_rule(attr)
            if rule:
                self.add(rule, node, _shown(node))
        value = self.library.resolve(node)
        if value is not None and id(value) in self.library.answers:
            self.add("library-answer", node, f"{_shown(node)} ({self.library.answers[id(value)]})")
        elif _is_library_function(value) and id(node) not in self.called:
            self.add("library-function", node, _shown(node))
        if isinstance(base, ast.Name):
            self.attribute_bases.add(id(base))
        self.visit(base)

    def visit_Global(self, node: ast.Global) -> None:
        for name in node.names:
            if name in self.library.graded:
                self.add("graded-rebind", node, f"global {name}")

    def visit_alias(self, node: ast.alias) -> None:
        bound = node.asname or node.name.split(".")[0]
        if self.depth == 0 and bound in self.library.graded:
            self.add("graded-rebind", node, f"import ... as {bound}")

    def visit_MatchAs(self, node: ast.MatchAs) -> None:
        if self.depth == 0 and node.name in self.library.graded:
            self.add("graded-rebind", node, f"case {node.name}")
        self.generic_visit(node)

    def visit_MatchStar(self, node: ast.MatchStar) -> None:
        if self.depth == 0 and node.name in self.library.graded:
            self.add("graded-rebind", node, f"case *{node.name}")
        self.generic_visit(node)

    def visit_MatchMapping(self, node: ast.MatchMapping) -> None:
        if self.depth == 0 and node.rest in self.library.graded:
            self.add("graded-rebind", node, f"case {{**{node.rest}}}")
        self.generic_visit(node)

    def _comprehension(self, node: ast.AST) -> None:
        # its targets are the comprehension's own (a `:=` inside still binds outside)
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_ListComp = visit_SetComp = visit_DictComp = visit_GeneratorExp = _comprehension

    def visit_NamedExpr(self, node: ast.NamedExpr) -> None:
        # `(f := g)` binds in the enclosing function or module, also from a comprehension
        if isinstance(node.target, ast.Name) and node.target.id in self.library.graded:
            self.add("graded-rebind", node, f"{node.target.id} := ...")
        self.visit(node.value)

    def visit_MatchClass(self, node: ast.MatchClass) -> None:
        # `case object(f2py=x)` reads the attribute f2py of the subject: the same rules
        for attr in node.kwd_attrs:
            rule = _attribute_rule(attr)
            if rule:
                self.add(rule, node, f"case {_shown(node.cls)}({attr}=...)")
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        self.called.add(id(node.func))
        getter = _matplotlib_magic_getter(node)
        if getter is not None:
            self.allowed_calls.add(id(getter))
        for kw in node.keywords:
            if kw.arg in ("allow_pickle", "fix_imports"):
                self.add("pickle", node, f"{kw.arg}=")
            if kw.arg in ("assigned", "updated"):  # functools.wraps: sets named attributes
                self.add("attribute-assignment", node, f"{_shown(node.func)}({kw.arg}=...)")
        func = node.func
        if (
            isinstance(func, ast.Attribute)
            and func.attr in ("format", "format_map")
            and not (isinstance(func.value, ast.Constant) and isinstance(func.value.value, str))
        ):  # a format string built at run time can read any attribute: "{0." + "_" ...
            self.add("format-attribute", node, f"{_shown(func)} of a string built at run time")
        if isinstance(func, ast.Attribute) and func.attr == "load" and len(node.args) >= 3:
            self.add("pickle", node, f"{_shown(func)} with allow_pickle as an argument")
        self.generic_visit(node)

    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, str) and _FORMAT_ATTRIBUTE.search(node.value):
            self.add("format-attribute", node, repr(node.value[:40]))
        if isinstance(node.value, str):
            words = set(_DUNDER_WORD.findall(node.value)) - STRING_DUNDERS
            if words:
                self.add("dunder-string", node, ", ".join(sorted(words))[:60])


def _attribute_rule(attr: str) -> str | None:
    """The rule that reading the attribute ``attr`` of an object breaks, or None (the
    allowed dunders and ``self._x`` in methods are decided by the caller)."""
    if attr.startswith("__") and attr.endswith("__"):
        return "dunder-attribute"
    if attr.startswith("_"):
        return "private-attribute"
    if attr in REACH_ATTRIBUTES or attr.startswith("co_"):
        return "reach-attribute"
    return None


def _is_super_call(node: ast.AST) -> bool:
    return (
        isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "super"
    )


def _shown(node: ast.AST) -> str:
    try:
        text = ast.unparse(node)
    except Exception:  # noqa: BLE001 - only for the message
        text = "..."
    return text if len(text) <= 60 else text[:57] + "..."


def lint_source(source: str, library: _Library | None = None) -> list[tuple[str, int, str]]:
    """Findings of one code cell, as ``(rule, line, what)`` in the order of the source.

    Parameters
    ----------
    source : str
        The cell's source as the student wrote it (IPython syntax).
    library : optional
        What the notebook's cells bind to the library and its answers to graded tasks
        (:func:`lint_cells` makes it); None: only this cell's imports, no answers.

    Returns
    -------
    list of tuple
        ``(rule, line, what)``: a key of :data:`RULES`, the 1-based line in the cell, and
        the construct. Empty when the cell passes. A cell that is not valid Python is not a
        finding (it fails in the kernel as it would anywhere).
    """
    if not isinstance(source, str):
        raise ValueError(f"source must be a str, got {type(source).__name__}")
    tree = _parse(source)
    if not isinstance(tree, ast.AST):
        return tree
    if library is None:
        library = _Library()
        library.record(tree)
    return _check(tree, library)


def _parse(source: str) -> ast.AST | list[tuple[str, int, str]]:
    """The cell as IPython runs it, parsed; or its findings when it cannot be parsed (none
    for a syntax error, which fails in the kernel as anywhere)."""
    try:
        text = _python_of(source)
    except Exception as exc:  # noqa: BLE001 - IPython refused the cell
        return [("unreadable", 1, f"{type(exc).__name__}")]
    try:
        return ast.parse(text)
    except (SyntaxError, ValueError):
        return []
    except (RecursionError, MemoryError):
        return [("unreadable", 1, "too deeply nested")]


def _check(tree: ast.AST, library: _Library) -> list[tuple[str, int, str]]:
    checker = _Checker(library)
    try:
        checker.visit(tree)
    except RecursionError:
        return [("unreadable", 1, "too deeply nested")]
    return sorted(set(checker.found), key=lambda f: (f[1], f[0], f[2]))


# ============================================================================ a notebook
def _student_code(cells: Sequence[Any]) -> set[int]:
    """Indices of the cells that are the student's code, as ``course grade`` sees them
    after its repair (:func:`.intake.restructure`): every code cell but the first test
    cell of each grade id. A cell that says it is locked is checked (the release's own
    locked cells pass; a copy of one, or a new cell claiming it, is the student's), and so
    is a second test cell with a grade id seen before (a duplicated cell)."""
    out, seen = set(), set()
    for index, cell in enumerate(cells):
        if not isinstance(cell, dict) or cell.get("cell_type") != "code":
            continue
        if is_test_cell(cell):
            grade_id = cell.get("metadata", {}).get("nbgrader", {}).get("grade_id")
            if not isinstance(grade_id, str) or grade_id not in seen:
                seen.add(grade_id if isinstance(grade_id, str) else f"<{index}>")
                continue
        out.add(index)
    return out


def is_test_cell(cell: Any) -> bool:
    """Whether ``cell`` (a dict or a NotebookNode) is a test cell: graded, not a solution."""
    meta = cell.get("metadata", {}).get("nbgrader", {})
    return isinstance(meta, dict) and bool(meta.get("grade")) and not meta.get("solution")


def _source(cell: Any) -> str:
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else str(source)


def lint_cells(cells: Sequence[Any], release_sources: Iterable[str] = ()) -> list[Finding]:
    """Findings of the student's code cells of a notebook.

    Parameters
    ----------
    cells : sequence of dict
        The notebook's cells (nbformat 4 dicts or NotebookNodes), in order.
    release_sources : iterable of str, optional
        Sources of the release's cells: a cell identical to one of them is the
        instructor's and is not checked.

    Returns
    -------
    list of Finding
        In notebook order; ``cell`` is the 1-based index among all cells.
    """
    instructor = set(release_sources)
    code = [
        (index, cell)
        for index, cell in enumerate(cells)
        if isinstance(cell, dict) and cell.get("cell_type") == "code"
    ]
    # A function's body reads its names when it is called, after every cell ran: what any
    # cell that runs in the kernel binds to the library counts in every cell (the test
    # cells run in the trusted process: what they import is not in the kernel).
    student = _student_code(cells)
    size = sum(len(_source(cells[i])) for i in student if _source(cells[i]) not in instructor)
    if size > MAX_CODE_BYTES:
        first = min(i for i in student if _source(cells[i]) not in instructor)
        return [Finding("too-large", first + 1, 1, f"{size} characters of code")]
    graded = graded_names(cells)
    library = _Library(answers=_library_answers(graded), graded=graded)
    trees = {index: _parse(_source(cell)) for index, cell in code if index in student}
    for index, cell in code:
        parsed = trees.get(index)
        if isinstance(parsed, ast.AST):  # an unreadable cell binds nothing
            library.record(parsed, answers_too=_source(cell) not in instructor)
    out: list[Finding] = []
    for index, cell in code:
        if index not in student or _source(cell) in instructor:
            continue
        tree = trees[index]
        found = _check(tree, library) if isinstance(tree, ast.AST) else tree
        out.extend(Finding(rule, index + 1, line, what) for rule, line, what in found)
    return out


#: The largest notebook file the command reads.
MAX_NOTEBOOK_BYTES = 64 * 1024 * 1024
#: The most code (characters, over the student's cells) that is parsed and checked.
MAX_CODE_BYTES = 1024 * 1024


def lint_notebook(path: str | Path) -> list[Finding]:
    """Findings of the notebook file ``path`` (see :func:`lint_cells`).

    Raises ValueError (naming ``path`` and the rule) for what is not a readable notebook:
    not a regular file (a FIFO would block), over :data:`MAX_NOTEBOOK_BYTES`, not UTF-8
    JSON, nested too deeply to read, or without a list of cells.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path: {path} is not a regular file")
    size = path.stat().st_size
    if size > MAX_NOTEBOOK_BYTES:
        raise ValueError(f"path: {path} has {size} bytes (at most {MAX_NOTEBOOK_BYTES})")
    try:
        nb = json.loads(path.read_text(encoding="utf-8"))
    except RecursionError:
        raise ValueError(
            f"path: {path} is nested too deeply to read (course grade repairs the "
            "metadata from the release; start again from a fresh copy of the notebook)"
        ) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"path: {path} is not a notebook (not UTF-8 JSON: {exc})") from None
    cells = nb.get("cells") if isinstance(nb, dict) else None
    if not isinstance(cells, list):
        raise ValueError(f"path: {path} is not a notebook of format 4 (no list of cells)")
    return lint_cells(cells)


def refusal(findings: Sequence[Finding]) -> str:
    """The ``Tampering`` error text of a refused notebook (first finding, and how many)."""
    if not findings:
        raise ValueError("findings must not be empty")
    more = f" and {len(findings) - 1} more" if len(findings) > 1 else ""
    return (
        f"{findings[0].message()}{more}. The grader refuses this construct in any code cell "
        "and scores every test 0; run `python -m robotsense.course.lint NOTEBOOK.ipynb` to "
        "see every finding"
    )


def report(findings: Sequence[Finding], name: str) -> str:
    """What ``python -m robotsense.course.lint`` prints."""
    if not findings:
        return f"{name}: passes: the grader refuses nothing in it."
    lines = [
        f"{name}: {len(findings)} finding(s). The grader refuses these constructs: with any of "
        "them, every test cell of the notebook scores 0 (Tampering).",
    ]
    for f in findings:
        lines.append(f"  cell {f.cell} line {f.line}: {f.rule}: {f.what}\n      ({f.reason})")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m robotsense.course.lint NOTEBOOK.ipynb ...``: 0 when all pass, 1 if not."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or any(a in ("-h", "--help") for a in args):
        print("usage: python -m robotsense.course.lint NOTEBOOK.ipynb [...]")
        print("Prints what `course grade` refuses in each notebook (see the README).")
        return 0 if args else 2
    status = 0
    for arg in args:
        try:
            findings = lint_notebook(arg)
        except (OSError, ValueError) as exc:
            print(f"{arg}: cannot be read ({exc})")
            status = max(status, 2)
            continue
        print(report(findings, arg))
        if findings:
            status = max(status, 1)
    return status


if __name__ == "__main__":
    sys.exit(main())
