"""The library the student's kernel imports while its notebook is graded: ``robotsense``
without the answers to the notebook's graded tasks.

The tests run in the trusted process with the real library (:mod:`.trusted`); the
student's kernel needs the library only for what the notebook's given cells call (data
sets, simulators, parameter classes). So ``course grade`` gives the kernel a copy of the
package in which, for the functions the instructor's test cells check (their *graded
names*, :func:`.lint.graded_names`), nothing of the answer is left:

- each library function of a graded name, and its plain twin ``<name>_reference``, keeps
  its name and docstring, but takes anything and only raises :class:`Withheld`;
- so does every other function of a module holding a graded function (its simulators and
  inverses could answer by search: ``quadrature_signals`` for ``quadrature_decode``), and
  the private function of another module whose result a graded function returns
  (``wrap_angle`` returns ``_se2.wrap(...)``); helpers shared across modules are otherwise
  kept, since other library functions a student may call need them, and so are the
  functions a class uses, directly or not (checks of a parameter class's fields): the
  public classes and scalar constants of every module stay, and its private classes unless
  a public one uses them;
- the tables (mappings, sequences, arrays, dataclass instances) of the modules holding a
  graded function, and the private tables the withheld functions read, become values on
  which every operation raises :class:`Withheld`.

What calls a withheld function raises too, so no other library function answers in its
place. The source text of the copy is the rewritten one: reading the library's files from
the kernel (by whatever means a static check missed) finds no answer either. In the
``bwrap`` sandbox the copy is mounted over the package's own folder, which the kernel then
cannot see at all; with ``limits`` only, it comes first on the kernel's ``PYTHONPATH``
(the original files stay readable: that mode is no boundary, see docs/instructors.md).
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib
import os
import shutil
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

#: Modules copied unchanged: the grader's own code and the checkers (no answer is in them:
#: the checkers call the references, which are withheld) and the checks of arguments,
#: which every function shares and which answer nothing.
_UNCHANGED = ("robotsense.course", "robotsense.grading", "robotsense._validate")

_WITHHELD_MODULE = '''"""Stand-ins of the library's withheld parts (robotsense.course.redact)."""


class Withheld(NotImplementedError):
    """Raised by a part of the library withheld while a notebook is graded."""

    def __init__(self, name):
        super().__init__(
            f"{name} is withheld while this notebook is graded: it is part of the answers "
            "to the notebook's graded tasks. Use your own functions."
        )


class WithheldValue:
    """A withheld table: every use raises Withheld."""

    __slots__ = ("_name",)

    def __init__(self, name):
        object.__setattr__(self, "_name", name)

    def __repr__(self):
        return f"<withheld {object.__getattribute__(self, '_name')}>"

    def _refuse(self, *args, **kwargs):
        raise Withheld(object.__getattribute__(self, "_name"))

    __getattr__ = __setattr__ = __delattr__ = __call__ = _refuse
    __getitem__ = __setitem__ = __delitem__ = __contains__ = _refuse
    __iter__ = __len__ = __bool__ = __array__ = __index__ = __float__ = __int__ = _refuse
    __eq__ = __ne__ = __lt__ = __le__ = __gt__ = __ge__ = __hash__ = _refuse
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _refuse
    __truediv__ = __rtruediv__ = __floordiv__ = __rfloordiv__ = __mod__ = __rmod__ = _refuse
    __pow__ = __rpow__ = __matmul__ = __rmatmul__ = __neg__ = __pos__ = __abs__ = _refuse
    __reduce__ = __reduce_ex__ = __format__ = __fspath__ = _refuse
'''


# ===================================================================== the index
@dataclass
class _Definition:
    """A top-level function, class or value of a library module."""

    module: str
    name: str
    kind: str  # "function", "class" or "value"
    node: ast.stmt
    refs: set[tuple[str, str]] = field(default_factory=set)  # unresolved (module, name)


@dataclass
class _Module:
    name: str
    path: Path
    source: str
    defs: dict[str, _Definition] = field(default_factory=dict)
    aliases: dict[str, tuple[str, str]] = field(default_factory=dict)  # local -> (mod, name)
    modules: dict[str, str] = field(default_factory=dict)  # local -> module

    def ref_of(self, node: ast.AST) -> tuple[str, str] | None:
        """``(module, name)`` of the library definition ``node`` reads: a name of this
        module or one it imported, or ``module.name`` of an imported library module."""
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
            if node.id in self.defs:
                return (self.name, node.id)
            return self.aliases.get(node.id)
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in self.modules
        ):
            return (self.modules[node.value.id], node.attr)
        return None


def _module_name(package_dir: Path, path: Path) -> str:
    parts = [package_dir.name, *path.relative_to(package_dir).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _absolute(module: _Module, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.name.split(".")
    if module.path.name != "__init__.py":
        base = base[:-1]
    if node.level > 1:
        base = base[: -(node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _read_module(package_dir: Path, path: Path, known: set[str]) -> _Module:
    source = path.read_text(encoding="utf-8")
    module = _Module(_module_name(package_dir, path), path, source)
    tree = ast.parse(source, filename=str(path))
    root = package_dir.name
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            base = _absolute(module, node)
            if base != root and not base.startswith(root + "."):
                continue
            for alias in node.names:
                local = alias.asname or alias.name
                full = f"{base}.{alias.name}"
                if full in known:
                    module.modules[local] = full
                else:
                    module.aliases[local] = (base, alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == root or alias.name.startswith(root + "."):
                    module.modules[alias.asname or alias.name] = alias.name
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            module.defs[node.name] = _Definition(module.name, node.name, "function", node)
        elif isinstance(node, ast.ClassDef):
            module.defs[node.name] = _Definition(module.name, node.name, "class", node)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if len(targets) == 1 and isinstance(targets[0], ast.Name):
                name = targets[0].id
                module.defs[name] = _Definition(module.name, name, "value", node)
    for definition in module.defs.values():
        for sub in ast.walk(definition.node):
            ref = module.ref_of(sub)
            if ref is not None and ref != (module.name, definition.name):
                definition.refs.add(ref)
    return module


class _Index:
    """The library's modules, their top-level definitions and what each one uses."""

    def __init__(self, package_dir: Path) -> None:
        self.package_dir = package_dir
        paths = sorted(package_dir.rglob("*.py"))
        known = {_module_name(package_dir, p) for p in paths}
        self.modules: dict[str, _Module] = {}
        for path in paths:
            name = _module_name(package_dir, path)
            if any(name == u or name.startswith(u + ".") for u in _UNCHANGED):
                continue
            if "__pycache__" in path.parts:
                continue
            self.modules[name] = _read_module(package_dir, path, known)

    def resolve(self, ref: tuple[str, str], depth: int = 0) -> _Definition | None:
        """The definition a name of a module stands for, through re-exports."""
        module = self.modules.get(ref[0])
        if module is None or depth > 10:
            return None
        if ref[1] in module.defs:
            return module.defs[ref[1]]
        if ref[1] in module.aliases:
            return self.resolve(module.aliases[ref[1]], depth + 1)
        return None


def _is_private(definition: _Definition) -> bool:
    last = definition.module.rsplit(".", 1)[-1]
    return definition.name.startswith("_") or last.startswith("_")


def _is_table(module: str, name: str) -> bool:
    """Whether the library's ``module.name`` is a table, by :func:`.lint._is_table`."""
    from .lint import _is_table as is_table

    try:
        value = getattr(importlib.import_module(module), name)
    except Exception:  # noqa: BLE001 - what cannot be read holds no table
        return False
    return is_table(value)


def _returned(index: _Index, definition: _Definition) -> list[_Definition]:
    """The private functions of other modules whose result ``definition`` returns (its
    twin: ``wrap_angle`` returns ``_se2.wrap(...)``)."""
    module = index.modules[definition.module]
    found = []
    for node in ast.walk(definition.node):
        if not isinstance(node, ast.Return) or node.value is None:
            continue
        for call in ast.walk(node.value):
            if not isinstance(call, ast.Call):
                continue
            ref = module.ref_of(call.func)
            used = index.resolve(ref) if ref else None
            if used is not None and used.kind == "function" and _is_private(used):
                if used.module != definition.module:
                    found.append(used)
    return found


def _used_by_classes(index: _Index) -> set[tuple[str, str]]:
    """``(module, name)`` of every function a class uses, directly or through other
    functions (the checks of a parameter class's fields: free cells build those)."""
    found: set[tuple[str, str]] = set()
    todo = [
        ref
        for module in index.modules.values()
        for definition in module.defs.values()
        if definition.kind == "class"
        for ref in definition.refs
    ]
    while todo:
        used = index.resolve(todo.pop())
        if used is None or (used.module, used.name) in found:
            continue
        found.add((used.module, used.name))
        if used.kind == "function":
            todo.extend(used.refs)
    return found


def withheld(graded: Iterable[str], package_dir: Path) -> set[tuple[str, str]]:
    """``(module, name)`` of every definition the kernel's library withholds for tasks
    whose graded names are ``graded`` (see the module's docstring for the rules)."""
    index = _Index(package_dir)
    graded = set(graded)
    wanted = graded | {f"{g}_reference" for g in graded}
    found: set[tuple[str, str]] = set()
    hosts: set[str] = set()
    todo: list[_Definition] = []
    for module in index.modules.values():
        for definition in module.defs.values():
            if definition.kind == "function" and definition.name in wanted:
                todo.append(definition)
                if definition.name in graded:
                    hosts.add(module.name)
    graded_defs = list(todo)
    in_classes = _used_by_classes(index)

    def used_by_class(used: _Definition) -> bool:
        return (used.module, used.name) in in_classes

    for host in hosts:  # a graded function's module keeps only its classes and constants
        for definition in index.modules[host].defs.values():
            if definition.kind == "value" and not definition.name.startswith("_"):
                if _is_table(host, definition.name):
                    found.add((host, definition.name))
            elif definition.kind == "function" and not used_by_class(definition):
                todo.append(definition)
            elif definition.kind == "class" and definition.name.startswith("_"):
                if not used_by_class(definition):  # a private class computes, it holds nothing
                    found.add((host, definition.name))
    for definition in graded_defs:  # a graded function that returns another's result
        todo.extend(_returned(index, definition))
    while todo:
        definition = todo.pop()
        key = (definition.module, definition.name)
        if key in found:
            continue
        found.add(key)
        for ref in sorted(definition.refs):
            used = index.resolve(ref)
            if used is None or not _is_private(used) or used.kind == "class":
                continue
            if used.module != definition.module:
                continue  # a helper shared across modules (wrapping an angle) answers no task
            if used_by_class(used):
                continue  # a check of a parameter class's fields (free cells build those)
            if used.kind == "value" and not _is_table(used.module, used.name):
                continue  # a private constant (2 pi, a tolerance) is no answer
            todo.append(used)
    return found


# ================================================================= the rewriting
def _stub_function(node: ast.FunctionDef | ast.AsyncFunctionDef, shown: str) -> str:
    """A ``def`` of the same name and docstring that takes anything and raises Withheld
    (the parameters are in the docstring; defaults could name withheld tables)."""
    doc = ast.get_docstring(node, clean=False)
    lines = [f"def {node.name}(*args, **kwargs):"]
    if doc is not None:
        lines.append(f"    {doc!r}")
    lines.append(
        f'    raise __import__("robotsense._withheld", fromlist=["Withheld"]).Withheld({shown!r})'
    )
    lines.append("")
    lines.append(f"{node.name}.__withheld__ = True  # a test that passes it is called back")
    return "\n".join(lines)


def _stub_value(name: str, shown: str) -> str:
    return (
        f'{name} = __import__("robotsense._withheld", fromlist=["WithheldValue"])'
        f".WithheldValue({shown!r})"
    )


def rewrite(source: str, module: str, names: set[str]) -> str:
    """``source`` of ``module`` with its top-level definitions ``names`` withheld."""
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    spans = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name in names:
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            spans.append((first, node.end_lineno, _stub_function(node, f"{module}.{node.name}")))
        elif isinstance(node, ast.ClassDef) and node.name in names:
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            stub = _stub_value(node.name, f"{module}.{node.name}")
            spans.append((first, node.end_lineno, stub))
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if len(targets) == 1 and isinstance(targets[0], ast.Name):
                name = targets[0].id
                if name in names:
                    spans.append(
                        (node.lineno, node.end_lineno, _stub_value(name, f"{module}.{name}"))
                    )
    for first, last, text in sorted(spans, reverse=True):
        lines[first - 1 : last] = [text + "\n"]
    return "".join(lines)


def package_dir() -> Path:
    """The folder of the library's package in this process (the real one)."""
    import robotsense

    return Path(robotsense.__file__).resolve().parent


@functools.lru_cache(maxsize=16)
def _fingerprint(package_dir: Path, graded: frozenset[str]) -> str:
    """What the copy is made from: the package's files and the graded names (read once
    per process: the library does not change under a running grader)."""
    digest = hashlib.sha256(repr(sorted(graded)).encode())
    for path in sorted(package_dir.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            digest.update(str(path.relative_to(package_dir)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def build(graded: Iterable[str], dest: Path, source: Path | None = None) -> Path:
    """Write the kernel's library for ``graded`` into ``dest/robotsense`` (made new; the
    folder ``dest`` must not exist) and return ``dest/robotsense``."""
    source = source or package_dir()
    names = withheld(graded, source)
    target = dest / source.name
    shutil.copytree(source, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    by_module: dict[str, set[str]] = {}
    for module, name in names:
        by_module.setdefault(module, set()).add(name)
    index_paths = {_module_name(source, p): p for p in source.rglob("*.py")}
    for module, members in by_module.items():
        original = index_paths[module]
        text = rewrite(original.read_text(encoding="utf-8"), module, members)
        compile(text, str(original), "exec")  # a rewrite that does not parse is a bug here
        (target / original.relative_to(source)).write_text(text, encoding="utf-8")
    (target / "_withheld.py").write_text(_WITHHELD_MODULE, encoding="utf-8")
    for folder, _dirs, files in os.walk(dest):
        os.chmod(folder, 0o755)
        for name in files:
            os.chmod(os.path.join(folder, name), 0o644)
    return target


def _cached(graded: frozenset[str], base: str, fingerprint: str) -> str:
    """The copy under ``base``, built unless it is there (checked on every call: a worker
    that grades several classes outlives each class's scratch folder)."""
    final = Path(base) / f"library-{fingerprint}"
    if not (final / "robotsense" / "_withheld.py").is_file():
        work = Path(tempfile.mkdtemp(prefix="library-build-", dir=base))
        build(graded, work / "copy")
        try:
            os.rename(work / "copy", final)
        except OSError:  # another job made it first: theirs is the same
            pass
        shutil.rmtree(work, ignore_errors=True)
    return str(final / "robotsense")


def student_library(graded: Iterable[str], base: Path) -> Path:
    """The kernel's library for ``graded`` under ``base`` (built once per library version
    and set of graded names, then reused by every notebook and job slot)."""
    base.mkdir(parents=True, exist_ok=True)
    folder = package_dir()
    key = frozenset(graded)
    return Path(_cached(key, str(base.resolve()), _fingerprint(folder, key)))


def describe(graded: Iterable[str]) -> list[str]:
    """The dotted names withheld for ``graded``, sorted (for the command below and the tests)."""
    return sorted(f"{m}.{n}" for m, n in withheld(graded, package_dir()))


def main(argv: list[str] | None = None) -> int:
    """``python -m robotsense.course.redact NOTEBOOK.ipynb``: what the kernel's library
    withholds while that notebook (a release or an instructor's source) is graded."""
    import argparse
    import json

    from .lint import graded_names

    parser = argparse.ArgumentParser(
        prog="python -m robotsense.course.redact",
        description="List what the grading kernel's library withholds for a notebook.",
    )
    parser.add_argument("notebook", type=Path, help="a release or source notebook (.ipynb)")
    args = parser.parse_args(argv)
    try:
        cells = json.loads(args.notebook.read_text(encoding="utf-8"))["cells"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        parser.error(f"notebook: cannot read cells of {args.notebook} ({exc})")
    graded = graded_names(cells)
    print(f"graded functions: {', '.join(sorted(graded)) or '(none)'}")
    for name in describe(graded):
        print(f"withheld: {name}")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
