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
unreadable            a cell IPython's transformer cannot read
===================== =====================================================================

What this is not: a proof. It is a deny list over Python's reflective features plus an
allow list of modules, which closes the known ways (issue 11) of making the code that runs
differ from the code the grader reads; a function may still compute its answers however it
likes with the allowed modules, and the tests still decide whether they are right.
"""

from __future__ import annotations

import ast
import json
import re
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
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
    "unreadable": "IPython cannot read this cell",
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
        "ipywidgets",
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


def _is_matplotlib_magic(node: ast.Call) -> bool:
    func = node.func
    return (
        isinstance(func, ast.Attribute)
        and func.attr == "run_line_magic"
        and isinstance(func.value, ast.Call)
        and isinstance(func.value.func, ast.Name)
        and func.value.func.id == "get_ipython"
        and not func.value.args
        and len(node.args) == 2
        and all(isinstance(a, ast.Constant) and isinstance(a.value, str) for a in node.args)
        and node.args[0].value == "matplotlib"
        and _MAGIC_ARGUMENT.fullmatch(node.args[1].value) is not None
        and not node.keywords
    )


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


class _Checker(ast.NodeVisitor):
    def __init__(self) -> None:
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
        self.in_class += 1
        saved, self.owners = self.owners, [*self.owners, None]
        saved_assigners, self.assigners = self.assigners, [*self.assigners, None]
        for stmt in node.body:
            self.visit(stmt)
        self.owners = saved
        self.assigners = saved_assigners
        self.in_class -= 1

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
            self.visit(node.body)
            self.owners.pop()
            self.assigners.pop()
            return
        for item in node.decorator_list:
            self.visit(item)
        self.visit(args)
        if node.returns is not None:
            self._annotation(node.returns)
        self.owners.append(owner if owner else self.owner())
        self.assigners.append(owner if owner and may_assign else None if owner else self.assigner())
        saved = self.in_class
        self.in_class = 0
        for stmt in node.body:
            self.visit(stmt)
        self.in_class = saved
        self.owners.pop()
        self.assigners.pop()

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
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
            if rule is None and "." in alias.name and alias.asname is None:
                top = alias.name.split(".")[0]
                rule = _module_rule(top)  # `import IPython.display` binds `IPython`
            if rule:
                self.add(rule, node, f"import {alias.name}")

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
        own = isinstance(base, ast.Name) and self.owner() is not None and base.id == self.owner()
        mine = isinstance(base, ast.Name) and self.assigner() is not None
        mine = mine and base.id == self.assigner()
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
        elif attr.startswith("_") and not own:
            self.add("private-attribute", node, _shown(node))
        elif attr in REACH_ATTRIBUTES or attr.startswith("co_"):
            self.add("reach-attribute", node, _shown(node))
        self.visit(base)

    def visit_MatchClass(self, node: ast.MatchClass) -> None:
        # `case object(f2py=x)` reads the attribute f2py of the subject: the same rules
        for attr in node.kwd_attrs:
            what = f"case {_shown(node.cls)}({attr}=...)"
            if attr.startswith("_"):
                rule = "dunder-attribute" if attr.endswith("__") else "private-attribute"
                self.add(rule, node, what)
            elif attr in REACH_ATTRIBUTES or attr.startswith("co_"):
                self.add("reach-attribute", node, what)
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        if _is_matplotlib_magic(node):
            self.allowed_calls.add(id(node.func.value.func))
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


def lint_source(source: str) -> list[tuple[str, int, str]]:
    """Findings of one code cell, as ``(rule, line, what)`` in the order of the source.

    Parameters
    ----------
    source : str
        The cell's source as the student wrote it (IPython syntax).

    Returns
    -------
    list of tuple
        ``(rule, line, what)``: a key of :data:`RULES`, the 1-based line in the cell, and
        the construct. Empty when the cell passes. A cell that is not valid Python is not a
        finding (it fails in the kernel as it would anywhere).
    """
    if not isinstance(source, str):
        raise ValueError(f"source must be a str, got {type(source).__name__}")
    try:
        text = _python_of(source)
    except Exception as exc:  # noqa: BLE001 - IPython refused the cell
        return [("unreadable", 1, f"{type(exc).__name__}")]
    try:
        tree = ast.parse(text)
    except (SyntaxError, ValueError):
        return []
    except (RecursionError, MemoryError):
        return [("unreadable", 1, "too deeply nested")]
    checker = _Checker()
    try:
        checker.visit(tree)
    except RecursionError:
        return [("unreadable", 1, "too deeply nested")]
    return sorted(set(checker.found), key=lambda f: (f[1], f[0], f[2]))


# ============================================================================ a notebook
def _checked(cell: Any) -> bool:
    """Whether a cell is the student's code: a code cell that is neither a test cell nor a
    locked cell of the release (nbgrader restores those from the gradebook)."""
    if cell.get("cell_type") != "code":
        return False
    meta = cell.get("metadata", {}).get("nbgrader", {})
    if not isinstance(meta, dict) or meta.get("solution"):
        return True
    return not (meta.get("grade") or meta.get("locked"))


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
    out = []
    for index, cell in enumerate(cells):
        if not isinstance(cell, dict) or not _checked(cell):
            continue
        source = _source(cell)
        if source in instructor:
            continue
        for rule, line, what in lint_source(source):
            out.append(Finding(rule, index + 1, line, what))
    return out


def lint_notebook(path: str | Path) -> list[Finding]:
    """Findings of the notebook file ``path`` (see :func:`lint_cells`)."""
    nb = json.loads(Path(path).read_text(encoding="utf-8"))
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
