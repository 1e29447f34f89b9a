"""Test cells run in a trusted process: the grade never comes from the student's interpreter.

During ``course grade`` the worker (:class:`.execute.GuardedExecute`) runs the student's
cells in the sandboxed kernel and every test cell here instead, in a helper process started
from the worker's own environment (``python -m robotsense.course.trusted``), with the real
``robotsense``, numpy and checkers. The hidden tests' source never enters the kernel.

How a test cell runs (:class:`_Helper`):

1. The names it loads but does not define (found with :mod:`ast`; builtins excluded) are
   looked up in the student's kernel (:mod:`.driver`): a function becomes a
   :class:`Proxy`, a module is imported here by its name (numpy, math, scipy, the library),
   a plain value is fetched as data (:mod:`.wire`).
2. The cell runs here. Calling a proxy sends its arguments to the kernel as plain data and
   returns what the student's function returned, as plain data only: numbers, bools,
   strings, None, tuples, lists, dicts, numpy arrays of numbers; dataclass objects as a
   :class:`.wire.Record` of their fields. Anything else is :class:`.wire.NotPlainData`.
   An exception comes back as a stand-in of the same name, derived from the same built-in
   exception (so ``check_raises`` tells ValueError from others); the student's warnings
   and printed text are replayed here, so the checkers report them as they do in-process.
3. Arguments that are not plain data: a ``numpy.random.Generator`` goes as its bit
   generator's name and state, is rebuilt in the kernel, and its state comes back after
   the call (this generator advances as the student's did, so ``check_sampler`` still
   tells an implementation that ignores ``rng``); the library's functions go by name and
   run in the kernel; any other function (a test's own, a lambda) stays here and is called
   back over the kernel's stdin channel whenever the student's code calls it.
4. ``check_signature`` gets the student's signature as data (:attr:`Proxy.__signature__`);
   the static half of the delegation check (``_refuse_library`` in
   :mod:`robotsense.grading`) reads the function's definition from the notebook's own
   source, compiled here and never run (:meth:`Proxy.__grading_source__`); the run-time half
   runs in the kernel as a tripwire (the library functions trapped here are trapped there).
5. What the cell printed and the exception it raised become the cell's outputs, written
   into the autograded notebook by the worker, so nbgrader scores the cell as always (an
   error: 0 points; none: full points).

Whatever the student's code does in its kernel (hooks, replaced functions, forged
messages), it can only change what its own functions return: no test runs there.
"""

from __future__ import annotations

import ast
import builtins
import contextlib
import importlib
import inspect
import io
import json
import linecache
import os
import select
import struct
import subprocess
import sys
import time
import traceback
import types
import warnings
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from . import wire

#: Modules a test cell may take from the notebook by name (``np`` from ``import numpy as np``).
TRUSTED_MODULES = ("numpy", "math", "scipy", "robotsense", "cmath", "statistics")
#: Printed text of one test cell kept at most.
MAX_CELL_TEXT = 1 * 2**20


class CellTimeout(BaseException):
    """The test cell ran out of time (the student's function did not return)."""


class KernelDied(BaseException):
    """The student's kernel died while the test cell was calling it."""


class KernelNoAnswer(Exception):
    """The student's kernel gave no readable answer (its code broke the request)."""


# ============================================================================ framing
def _send(fd: int, obj: Any) -> None:
    data = json.dumps(obj, allow_nan=True).encode()
    # the length and the message in one write: the reader wakes once per message
    view = memoryview(struct.pack(">Q", len(data)) + data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    parts, got = [], 0
    while got < n:
        if deadline is not None:
            wait = deadline - time.monotonic()
            if wait <= 0:
                raise TimeoutError
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                raise TimeoutError
        chunk = os.read(fd, min(n - got, 2**20))
        if not chunk:
            raise EOFError
        parts.append(chunk)
        got += len(chunk)
    return b"".join(parts)


def _recv(fd: int, deadline: float | None = None) -> Any:
    (size,) = struct.unpack(">Q", _read_exact(fd, 8, deadline))
    return json.loads(_read_exact(fd, size, deadline))


# ============================================================================ the proxy
_BUILTIN_EXCEPTIONS = {
    n: c for n, c in vars(builtins).items() if isinstance(c, type) and issubclass(c, BaseException)
}
_BUILTIN_WARNINGS = {n: c for n, c in _BUILTIN_EXCEPTIONS.items() if issubclass(c, Warning)}
_STAND_INS: dict[tuple[str, type], type] = {}
#: Names of the grader's own errors in a graded notebook: a student's exception of one of
#: these names comes back as ``Student<name>``.
GRADER_LABELS = frozenset(
    {
        "CellTimeout",
        "KernelDied",
        "KernelNoAnswer",
        "KernelRestarted",
        "NotRun",
        "Tampering",
        "DelegationTrap",
        "GradingError",
        "NotPlainData",
    }
)


def _class_from(mro: Any, name: str, base_table: dict) -> type | None:
    """The class to raise (or warn with) for a student's exception of type ``name``."""
    for entry in mro if isinstance(mro, list) else []:
        if not (isinstance(entry, list) and len(entry) == 2):
            continue
        module, qualname = str(entry[0]), str(entry[1])
        if module == "builtins" and qualname in base_table:
            base = base_table[qualname]
        elif module.split(".")[0] in ("numpy", "scipy", "robotsense"):
            try:
                found: Any = importlib.import_module(module)
                for part in qualname.split("."):
                    found = getattr(found, part)
            except (ImportError, AttributeError):
                continue
            if not (isinstance(found, type) and issubclass(found, BaseException)):
                continue
            base = found
        else:
            continue
        if base.__name__ == name:
            return base
        key = (name, base)
        if key not in _STAND_INS:
            _STAND_INS[key] = type(name, (base,), {"__module__": "student"})
        return _STAND_INS[key]
    return None


def _raise_from(record: Any, helper: _Helper) -> None:
    from robotsense import grading

    if not isinstance(record, dict):
        raise KernelNoAnswer("the notebook's kernel answered with a malformed exception")
    name = str(record.get("type", "Exception"))[:100]
    message = str(record.get("message", ""))
    if name == "DelegationTrap" and record.get("trap"):
        raise grading.DelegationTrap(message)
    if not name.isidentifier():
        name = "Exception"
    if name in GRADER_LABELS:  # a student's class may not pose as the grader's own error
        name = "Student" + name
    cls = _class_from(record.get("mro"), name, _BUILTIN_EXCEPTIONS)
    if cls is None or not issubclass(cls, Exception):
        # SystemExit, KeyboardInterrupt, GeneratorExit or a BaseException of the student's:
        # an ordinary exception here, which the checkers catch and report as raised
        cls = _STAND_INS.setdefault((name, Exception), type(name, (Exception,), {}))
    raise cls(message)


def _replay_warnings(items: Any) -> None:
    for entry in items if isinstance(items, list) else []:
        if not (isinstance(entry, list) and len(entry) == 2):
            continue
        mro, message = entry
        names = (
            [e[1] for e in mro if isinstance(e, list) and len(e) == 2]
            if isinstance(mro, list)
            else []
        )
        name = str(names[0]) if names and str(names[0]).isidentifier() else "UserWarning"
        category = _class_from(mro, name, _BUILTIN_WARNINGS) or UserWarning
        warnings.warn(str(message), category, stacklevel=3)


class _Unsendable:
    """A value of the notebook that is not plain data (shown, never used)."""

    def __init__(self, name: str, what: str) -> None:
        self.name, self.what = name, what

    def __repr__(self) -> str:
        return f"<{self.name}: {self.what}>"


class Proxy:
    """The trusted side's stand-in of a function of the student's notebook.

    Calling it calls the function of that name in the student's kernel (see the module
    docstring). Nothing of the student's object lives here.
    """

    __module__ = "__main__"  # what the checkers see: not the library's

    if TYPE_CHECKING:  # set by __init__ (declared here for mypy only: no class attributes)
        _helper: _Helper
        __name__: str
        _reported_module: str
        _signature: inspect.Signature | None
        _source_view: Any

    def __init__(self, helper: _Helper, name: str, module: str, qualname: str) -> None:
        object.__setattr__(self, "_helper", helper)
        object.__setattr__(self, "__name__", name)
        object.__setattr__(self, "__qualname__", qualname or name)
        object.__setattr__(self, "_reported_module", module)
        object.__setattr__(self, "_signature", None)
        object.__setattr__(self, "_source_view", None)

    def __repr__(self) -> str:
        return f"<function {self.__name__} of the notebook>"

    def __copy__(self) -> Proxy:
        return self

    def __deepcopy__(self, memo: Any) -> Proxy:
        return self

    def __reduce__(self):
        raise TypeError("a function of the notebook cannot be pickled")

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        __tracebackhide__ = True
        return self._helper.call(self.__name__, args, kwargs)

    @property
    def __signature__(self) -> inspect.Signature:
        signature = self._signature
        if signature is None:
            signature = self._helper.signature(self.__name__)
            object.__setattr__(self, "_signature", signature)
        return signature

    def __grading_source__(self) -> Any:
        """What :mod:`robotsense.grading` inspects statically in place of this function: its
        definition compiled from the notebook's source (never run)."""
        if self._source_view is None:
            view = self._helper.sources.view(self.__name__)
            if view is None:
                raise AssertionError(
                    f"{self.__name__}: no definition of {self.__name__} was found in the "
                    f"notebook's code cells; write it as `def {self.__name__}(...)` in its "
                    "solution cell (the grader reads your code from there)."
                )
            object.__setattr__(self, "_source_view", view)
        return self._source_view


# ============================================================================ the source
class _Data:
    """Stands for a value the notebook computes (never resolved statically)."""

    def __repr__(self) -> str:
        return "<a value computed by the notebook>"


def _python_of(source: str) -> list[str]:
    """The cell as Python (IPython's magics transformed); the body of a ``%%`` magic too."""
    from IPython.core.inputtransformer2 import TransformerManager

    out = []
    with contextlib.suppress(Exception):
        out.append(TransformerManager().transform_cell(source))
    if source.lstrip().startswith("%%"):
        out.append(source.lstrip().split("\n", 1)[1] if "\n" in source.lstrip() else "")
    return out


class SourceIndex:
    """The student's code cells as executed, read statically (compiled, never run)."""

    def __init__(self) -> None:
        self.cells: list[str] = []
        self._globs: dict | None = None
        self._count = -1

    def add(self, sources: list[str]) -> None:
        self.cells.extend(s for s in sources if isinstance(s, str))

    def view(self, name: str) -> Any:
        globs = self.globals()
        return globs.get(name)

    def globals(self) -> dict:
        if self._globs is not None and self._count == len(self.cells):
            return self._globs
        globs: dict[str, Any] = {"__name__": "__main__", "__builtins__": builtins}
        defined: set[str] = set()
        for number, source in enumerate(self.cells):
            for text in _python_of(source):
                try:
                    tree = ast.parse(text)
                except (SyntaxError, ValueError, RecursionError):
                    continue
                filename = f"<notebook code cell {number + 1}>"
                for stmt in _top_statements(tree.body):
                    self._bind(stmt, globs, defined, filename)
        self._globs, self._count = globs, len(self.cells)
        return globs

    def _bind(self, stmt: ast.stmt, globs: dict, defined: set, filename: str) -> None:
        if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            globs[stmt.name] = _compiled(stmt, globs, filename, stmt.name)
            defined.add(stmt.name)
        elif isinstance(stmt, ast.Import):
            for alias in stmt.names:
                if alias.asname:
                    globs[alias.asname] = _module(alias.name)
                else:
                    top = alias.name.split(".")[0]
                    globs[top] = _module(top)
                    if "." in alias.name:
                        _module(alias.name)
        elif isinstance(stmt, ast.ImportFrom):
            base = _module(stmt.module or "") if not stmt.level else types.ModuleType("relative")
            for alias in stmt.names:
                if alias.name == "*":
                    if wire._is_library(getattr(base, "__name__", "")):
                        public = getattr(base, "__all__", None) or [
                            n for n in vars(base) if not n.startswith("_")
                        ]
                        for n in public:
                            globs[str(n)] = getattr(base, str(n), _Data())
                    continue
                globs[alias.asname or alias.name] = _member(base, alias.name)
        elif isinstance(stmt, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
            value = stmt.value
            names = [t.id for t in targets if isinstance(t, ast.Name)]
            for target in targets:
                for node in ast.walk(target):
                    if (
                        isinstance(node, ast.Name)
                        and isinstance(node.ctx, ast.Store)
                        and node.id not in names
                    ):
                        globs[node.id] = _Data()
            if not names:
                return
            if isinstance(stmt, ast.AugAssign) or value is None:
                obj: Any = _Data()
            elif isinstance(value, (ast.Name, ast.Attribute)):
                obj = _chain(value, globs)
            elif isinstance(value, ast.Lambda) or (
                isinstance(value, ast.Call) and _root(value.func) in defined
            ):
                obj = _compiled(stmt, globs, filename, names[0])
            else:
                obj = _Data()
            for n in names:
                globs[n] = obj
        else:
            for name in _header_targets(stmt):
                globs[name] = _Data()


def _top_statements(body: list) -> list:
    """Module-level statements, those inside if/for/while/try/with blocks included."""
    out = []
    for stmt in body:
        out.append(stmt)
        if isinstance(stmt, (ast.If, ast.For, ast.AsyncFor, ast.While, ast.With, ast.AsyncWith)):
            out += _top_statements(stmt.body) + _top_statements(getattr(stmt, "orelse", []))
        elif isinstance(stmt, ast.Try) or type(stmt).__name__ == "TryStar":
            out += _top_statements(stmt.body)
            for handler in stmt.handlers:
                out += _top_statements(handler.body)
            out += _top_statements(stmt.orelse) + _top_statements(stmt.finalbody)
    return out


def _header_targets(stmt: ast.stmt) -> list[str]:
    """Names a compound statement's header binds (for targets, with ... as, except as)."""
    nodes: list[ast.AST] = []
    if isinstance(stmt, (ast.For, ast.AsyncFor)):
        nodes.append(stmt.target)
    elif isinstance(stmt, (ast.With, ast.AsyncWith)):
        nodes += [i.optional_vars for i in stmt.items if i.optional_vars is not None]
    names = [n.id for node in nodes for n in ast.walk(node) if isinstance(n, ast.Name)]
    if isinstance(stmt, (ast.Try, ast.TryStar)):
        names += [h.name for h in stmt.handlers if h.name]
    return names


def _compiled(stmt: ast.stmt, globs: dict, filename: str, name: str) -> types.FunctionType:
    """The statement's code as a function over ``globs`` (for inspection; never called)."""
    module = ast.Module(body=[stmt], type_ignores=[])
    try:
        code = compile(module, filename, "exec", dont_inherit=True)
    except (SyntaxError, ValueError, RecursionError):
        code = compile("pass", filename, "exec")
    func = types.FunctionType(code, globs, name)
    func.__qualname__ = name
    return func


def _module(name: str) -> Any:
    """The trusted module of that name: the library's imported, others only if already
    loaded here (nothing else is imported), else an empty stand-in."""
    if not name:
        return types.ModuleType("?")
    if wire._is_library(name):
        with contextlib.suppress(Exception):
            return importlib.import_module(name)
    found = sys.modules.get(name)
    return found if isinstance(found, types.ModuleType) else types.ModuleType(name)


def _member(base: Any, name: str) -> Any:
    if isinstance(base, types.ModuleType):
        try:
            return inspect.getattr_static(base, name)
        except AttributeError:
            pass
        full = f"{base.__name__}.{name}"
        if wire._is_library(full) or full in sys.modules:
            return _module(full)
    return _Data()


def _root(node: ast.AST) -> str | None:
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def _chain(node: ast.AST, globs: dict) -> Any:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name) or node.id not in globs:
        return _Data()
    value = globs[node.id]
    for attr in reversed(parts):
        if isinstance(value, (types.ModuleType, type)):
            value = (
                _member(value, attr)
                if isinstance(value, types.ModuleType)
                else (getattr(value, attr, _Data()))
            )
        else:
            return _Data()
    return value


def free_names(source: str) -> list[str]:
    """Names the code loads and binds nowhere (builtins excluded), in order of appearance."""
    tree = ast.parse(source)
    bound: set[str] = set()
    loaded: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            if isinstance(node.ctx, ast.Load):
                loaded.append(node.id)
            else:
                bound.add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                bound.add((alias.asname or alias.name).split(".")[0])
        elif isinstance(node, ast.ExceptHandler) and node.name:
            bound.add(node.name)
        elif isinstance(node, (ast.MatchAs, ast.MatchStar)) and node.name:
            bound.add(node.name)
    keep = [n for n in dict.fromkeys(loaded) if n not in bound and not hasattr(builtins, n)]
    return keep


# ============================================================================ the helper
class _Capture(io.TextIOBase):
    """sys.stdout / sys.stderr of a test cell: (stream name, text) in order, bounded."""

    def __init__(self, name: str, outputs: list, budget: list) -> None:
        self.name, self.outputs, self.budget = name, outputs, budget

    def writable(self) -> bool:
        return True

    def write(self, text: Any) -> int:
        text = str(text)
        if self.budget[0] <= 0:
            return len(text)
        piece = text[: self.budget[0]]
        self.budget[0] -= len(piece)
        if self.budget[0] <= 0:
            piece += "\n[course] output cut: this test cell printed too much\n"
        if self.outputs and self.outputs[-1][0] == self.name:
            self.outputs[-1][1] += piece
        else:
            self.outputs.append([self.name, piece])
        return len(text)


class _Helper:
    """The helper process's state: the protocol, the notebook's namespace, its source."""

    def __init__(self, fd_in: int, fd_out: int) -> None:
        self.fd_in, self.fd_out = fd_in, fd_out
        self.reset()

    def reset(self) -> None:
        self.ns: dict[str, Any] = {"__name__": "__main__", "__builtins__": builtins}
        self.from_kernel: set[str] = set()
        self.sources = SourceIndex()
        self.callbacks: dict[int, Any] = {}
        self.in_callback = False

    # ------------------------------------------------------------------ the kernel
    def ask(self, request: dict) -> dict:
        """One request to the student's kernel (through the worker); its decoded answer."""
        if self.in_callback:
            raise RuntimeError("a test's function called back from the notebook cannot call it")
        _send(self.fd_out, {"op": "kernel", "request": wire.dumps(request)})
        while True:
            msg = _recv(self.fd_in)
            op = msg.get("op")
            if op == "callback":
                _send(self.fd_out, {"op": "callback_result", "value": self.call_back(msg)})
                continue
            if op != "reply":
                raise RuntimeError(f"unexpected message {op!r} from the worker")
            if msg.get("timeout"):
                raise CellTimeout(msg.get("timeout_text") or "the test cell ran out of time")
            if msg.get("dead"):
                raise KernelDied(msg["dead"])
            if msg.get("error") is not None:
                raise KernelNoAnswer(f"the notebook's kernel gave no answer ({msg['error']})")
            try:
                answer = wire.loads(msg.get("answer"))
            except wire.NotPlainData as exc:
                raise KernelNoAnswer(f"the notebook's kernel answered {exc}") from None
            if not isinstance(answer, dict):
                raise KernelNoAnswer("the notebook's kernel answered something else")
            return answer

    def call_back(self, msg: dict) -> str:
        """Run a test's function the student's code called (its reply to the kernel)."""
        try:
            request = wire.loads(msg.get("request"))
            func = self.callbacks[request["id"]]
            dec = wire.Decoder()
            args = [dec.decode(a) for a in wire._list(request["args"])]
            kwargs = {str(k): dec.decode(v) for k, v in wire._list(request["kwargs"])}
        except Exception as exc:  # noqa: BLE001
            return wire.dumps({"raised": wire.exception_record(TypeError(f"bad call-back: {exc}"))})
        self.in_callback = True
        try:
            value = func(*args, **kwargs)
            return wire.dumps({"value": wire.Encoder().encode(value)})
        except BaseException as exc:  # noqa: BLE001 - goes back to the kernel
            return wire.dumps({"raised": wire.exception_record(exc)})
        finally:
            self.in_callback = False

    def _send_function(self, func: Any) -> Any:
        if isinstance(func, Proxy):
            return {"ref": func.__name__}
        name = wire.library_function_name(func)
        number = len(self.callbacks) + 1
        self.callbacks[number] = func
        if name is not None:
            # the kernel calls its own copy, or this one back where its copy is withheld
            # (robotsense.course.redact): a test may hand a graded task's reference over
            return {"fn": [name, number]}
        return {"cb": number}

    def call(self, name: str, args: tuple, kwargs: dict) -> Any:
        from robotsense import grading

        enc = wire.Encoder(functions=self._send_function, generators=True)
        try:
            request = {
                "op": "call",
                "name": name,
                "args": [enc.encode(a) for a in args],
                "kwargs": [[str(k), enc.encode(v)] for k, v in kwargs.items()],
                "trap": _trapped_library(),
            }
        except wire.NotPlainData as exc:
            raise grading.GradingError(
                f"grader error: an argument for {name} cannot be sent to the notebook ({exc}); "
                "this is a fault of the test, not of your code"
            ) from None
        answer = self.ask(request)
        if "error" in answer:
            raise KernelNoAnswer(f"{name} could not be called: {answer['error']}")
        printed = answer.get("printed")
        if isinstance(printed, str) and printed:
            sys.stdout.write(printed)
        _replay_warnings(answer.get("warnings"))
        states = {}
        for entry in (
            answer.get("generators", []) if isinstance(answer.get("generators"), list) else []
        ):
            if isinstance(entry, list) and len(entry) == 2 and type(entry[0]) is int:
                states[entry[0]] = entry[1]
        for key, gen in enc.sent_generators.items():
            if key in states:
                try:
                    gen.bit_generator.state = wire.Decoder().decode(states[key])
                except Exception:  # noqa: BLE001
                    raise wire.NotPlainData(
                        f"{name} left its random generator in a state that cannot be read"
                    ) from None
        if "raised" in answer:
            _raise_from(answer["raised"], self)
        if "unsendable" in answer:
            raise wire.NotPlainData(
                f"{name} returned {answer['unsendable']}: only plain values can be graded "
                "(numbers, bools, strings, None, tuples, lists, dicts, numpy arrays of "
                "numbers, dataclass objects)"
            )
        return wire.Decoder().decode(answer.get("value"))

    def signature(self, name: str) -> inspect.Signature:
        answer = self.ask({"op": "signature", "name": name})
        if "error" in answer or not isinstance(answer.get("ok"), list):
            raise ValueError(str(answer.get("error", "no signature")))
        params = []
        try:
            for entry in answer["ok"]:
                kind = inspect._ParameterKind(int(entry["kind"]))
                if "default" in entry:
                    default = wire.Decoder().decode(entry["default"])
                elif "unsendable" in entry:
                    default = _Unsendable("default", str(entry["unsendable"]))
                else:
                    default = inspect.Parameter.empty
                params.append(inspect.Parameter(str(entry["name"]), kind, default=default))
            return inspect.Signature(params)
        except Exception as exc:  # noqa: BLE001 - a forged or odd signature
            raise ValueError(f"the signature could not be read ({exc})") from None

    # ------------------------------------------------------------------ a test cell
    def lookup(self, names: list[str]) -> None:
        wanted = [n for n in names if n not in self.ns or n in self.from_kernel]
        if not wanted:
            return
        answer = self.ask({"op": "lookup", "names": wanted})
        ok = answer.get("ok")
        found = ok if isinstance(ok, dict) else {}
        for name in wanted:
            info = found.get(name)
            self.ns.pop(name, None)
            self.from_kernel.discard(name)
            if not isinstance(info, dict) or info.get("missing"):
                continue
            if "callable" in info:
                module, qualname = (list(info["callable"]) + ["", ""])[:2]
                value: Any = Proxy(self, name, str(module), str(qualname))
            elif "module" in info:
                value = self._trusted_module(str(info["module"]), name)
            elif "value" in info:
                try:
                    value = wire.Decoder().decode(info["value"])
                except wire.NotPlainData as exc:
                    value = _Unsendable(name, str(exc))
            else:
                value = _Unsendable(name, str(info.get("unsendable", "not plain data")))
            self.ns[name] = value
            self.from_kernel.add(name)

    @staticmethod
    def _trusted_module(name: str, alias: str) -> Any:
        if name.split(".")[0] in TRUSTED_MODULES:
            with contextlib.suppress(Exception):
                return importlib.import_module(name)
        return _Unsendable(alias, f"the module {name[:80]!r}, which the tests do not take")

    def run(self, source: str, index: int, label: str) -> list:
        outputs: list = []
        budget = [MAX_CELL_TEXT]
        filename = f"<test cell {index + 1}>"
        error = None
        stdout, stderr = sys.stdout, sys.stderr
        sys.stdout = _Capture("stdout", outputs, budget)
        sys.stderr = _Capture("stderr", outputs, budget)
        try:
            code = compile(source, filename, "exec", dont_inherit=True)
            linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
            self.lookup(free_names(source))
            self.callbacks = {}
            exec(code, self.ns)  # noqa: S102 - the instructor's test code, in this process
        except BaseException as exc:  # noqa: BLE001 - the cell's error output
            error = exc
        finally:
            sys.stdout, sys.stderr = stdout, stderr
            self.callbacks = {}
        result = [{"output_type": "stream", "name": name, "text": text} for name, text in outputs]
        if error is not None:
            result.append(_error_output(error, filename, label))
        return result

    def serve(self) -> None:
        _send(self.fd_out, {"op": "ready"})
        while True:
            try:
                msg = _recv(self.fd_in)
            except EOFError:
                return
            op = msg.get("op")
            if op == "begin":
                self.reset()
                _send(self.fd_out, {"op": "ok"})
            elif op == "run":
                self.sources.add(msg.get("student_cells", []))
                outputs = self.run(str(msg["source"]), int(msg["index"]), str(msg["label"]))
                _send(self.fd_out, {"op": "done", "outputs": outputs})
            elif op == "quit":
                return


#: The library's module names: the package and its submodules (as :func:`.wire._is_library`).
_LIBRARY_PREFIX = wire.LIBRARY + "."


def _trapped_library() -> list[str]:
    """``module:qualname`` of every library function the trusted side has trapped now."""
    out = []
    for modname, module in list(sys.modules.items()):
        # wire._is_library's test, written out: this runs for every call of every test
        if (
            module is None
            or not (modname == wire.LIBRARY or modname.startswith(_LIBRARY_PREFIX))
            or modname.startswith(("robotsense.course", "robotsense.grading"))
        ):
            continue
        for attr, value in list(vars(module).items()):
            if type(value) is not types.FunctionType:  # noqa: E721 - no subclasses exist
                continue
            trapped = value.__code__.co_filename == "<robotsense.grading trap>" or (
                value.__module__ == "robotsense.grading" and value.__name__ == "stand_in"
            )
            if trapped:
                out.append(
                    f"{modname}:{attr}"
                    if value.__name__ == "stand_in"
                    else (f"{value.__module__}:{value.__qualname__}")
                )
    return sorted(set(out))


def _error_output(exc: BaseException, filename: str, label: str) -> dict:
    ename = type(exc).__name__
    try:
        evalue = str(exc)
    except Exception:  # noqa: BLE001
        evalue = "<the message could not be read>"
    render = getattr(exc, "_render_traceback_", None)
    if callable(render):  # a failed check: its message first, as IPython shows it
        with contextlib.suppress(Exception):
            lines = [str(line) for line in render()]
            if lines:
                return {
                    "output_type": "error",
                    "ename": ename,
                    "evalue": evalue,
                    "traceback": lines,
                }
    lines = ["-" * 75, f"{ename:<42}Traceback (most recent call last)"]
    for frame, lineno in traceback.walk_tb(exc.__traceback__):
        if frame.f_code.co_filename != filename or frame.f_locals.get("__tracebackhide__"):
            continue
        source = linecache.getlines(filename)
        shown = []
        for n in range(max(1, lineno - 2), min(len(source), lineno + 2) + 1):
            mark = "--> " if n == lineno else "    "
            shown.append(f"{mark}{n:<4}{source[n - 1].rstrip()}")
        lines.append(f"{label}, line {lineno}\n" + "\n".join(shown))
    lines.append(f"{ename}: {evalue}")
    return {"output_type": "error", "ename": ename, "evalue": evalue, "traceback": lines}


def _die_with_parent() -> None:
    with contextlib.suppress(Exception):
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:
            os._exit(1)


def main() -> int:
    _die_with_parent()
    fd_in = os.dup(0)
    fd_out = os.dup(1)
    # whatever else writes to the standard streams (C code, a stray print) goes to the log
    os.dup2(2, 1)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    import numpy  # noqa: F401 - import the library before the first test cell
    import scipy.stats  # noqa: F401

    import robotsense.grading  # noqa: F401

    _Helper(fd_in, fd_out).serve()
    return 0


# ============================================================================ worker side
def _fileno(pipe: IO[bytes] | None) -> int:
    """The descriptor of a pipe to the helper process (RuntimeError when none is running)."""
    if pipe is None:
        raise RuntimeError("the trusted test process is not running")
    return pipe.fileno()


class TrustedProcess:
    """The worker's handle on its helper process (started on demand, reused per notebook)."""

    def __init__(self, log: Path | None = None) -> None:
        self.proc: subprocess.Popen[bytes] | None = None
        self.log = log
        self.ready = False

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self, timeout: float = 120.0) -> None:
        self.launch()
        self.wait_ready(timeout)

    def wait_ready(self, timeout: float = 120.0) -> None:
        """Wait for the process :meth:`launch` started to have imported the library."""
        msg = _recv(
            _fileno(None if self.proc is None else self.proc.stdout), time.monotonic() + timeout
        )
        if msg.get("op") != "ready":
            raise RuntimeError("the trusted test process did not start")
        self.ready = True

    def launch(self) -> None:
        """Start the process without waiting for it (the worker does so as it starts)."""
        self.stop()
        self.ready = False
        err = open(self.log, "ab") if self.log else subprocess.DEVNULL  # noqa: SIM115
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "robotsense.course.trusted"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=err,
                close_fds=True,
            )
        finally:
            if not isinstance(err, int):
                err.close()

    def stop(self) -> None:
        if self.proc is not None:
            with contextlib.suppress(Exception):
                self.proc.kill()
            with contextlib.suppress(Exception):
                self.proc.wait(timeout=10)
            for stream in (self.proc.stdin, self.proc.stdout):
                with contextlib.suppress(Exception):
                    if stream is not None:
                        stream.close()
            self.proc = None

    def send(self, obj: Any) -> None:
        _send(_fileno(None if self.proc is None else self.proc.stdin), obj)

    def recv(self, deadline: float | None) -> Any:
        return _recv(_fileno(None if self.proc is None else self.proc.stdout), deadline)

    def begin(self) -> None:
        """A new notebook: an empty namespace (the process is started if needed)."""
        if self.alive() and not self.ready:  # launched early: wait for it
            try:
                self.wait_ready()
            except (RuntimeError, TimeoutError, EOFError, OSError, ValueError):
                self.stop()
        if not self.alive():
            self.start()
        self.send({"op": "begin"})
        self.recv(time.monotonic() + 60)

    def _call_back(self, request: str, deadline: float, broken: list[str]) -> str:
        """Relay the student's call of a test's function to the trusted process; its answer
        (or "" once the link broke, which ``broken`` then records)."""
        if broken:
            return ""
        try:
            self.send({"op": "callback", "request": request})
            while True:
                msg = self.recv(deadline)
                if msg.get("op") == "callback_result":
                    return str(msg.get("value", ""))
        except (TimeoutError, EOFError, OSError, ValueError) as exc:
            broken.append(type(exc).__name__)
            return ""

    def run_test(
        self,
        source: str,
        index: int,
        label: str,
        student_cells: list[str],
        ask_kernel,
        deadline: float,
        timeout_text: str,
    ) -> tuple[list, str | None]:
        """Run one test cell; (its outputs, why the kernel is gone or None).

        ``ask_kernel(request, deadline, on_callback)`` performs one request in the student's
        kernel and returns a dict: ``answer`` (the driver's JSON text), or ``timeout``,
        ``dead`` (a reason), ``stuck`` (no answer after an interrupt) or ``error``.
        """
        gone = None
        if not self.alive() or not self.ready:
            self.start()
            self.send({"op": "begin"})
            self.recv(time.monotonic() + 60)
        self.send(
            {
                "op": "run",
                "source": source,
                "index": index,
                "label": label,
                "student_cells": student_cells,
            }
        )

        broken: list[str] = []

        def on_callback(request: str) -> str:
            return self._call_back(request, deadline + 5, broken)

        try:
            while True:
                msg = self.recv(deadline)
                op = msg.get("op")
                if op == "done":
                    return msg.get("outputs", []), gone
                if op != "kernel":
                    raise RuntimeError(f"unexpected message {op!r} from the trusted process")
                result = ask_kernel(msg.get("request", ""), deadline, on_callback)
                if broken:
                    raise TimeoutError
                reply = _reply(result, timeout_text)
                if "dead" in reply:
                    gone = reply["dead"]
                elif "timeout" in reply:
                    gone = result.get("stuck")
                    deadline = time.monotonic() + 30  # to report the timeout
                self.send(reply)
        except TimeoutError:
            self.stop()
            return [_timeout_output(timeout_text)], gone
        except (EOFError, OSError, ValueError, RuntimeError) as exc:
            self.stop()
            text = f"the trusted test process failed ({type(exc).__name__}: {exc})"
            return [
                {
                    "output_type": "error",
                    "ename": "GradingError",
                    "evalue": text,
                    "traceback": [f"GradingError: {text}"],
                }
            ], gone


def _reply(result: dict, timeout_text: str) -> dict:
    """The message to the trusted process for the kernel's ``result`` of one request."""
    if result.get("dead"):
        return {"op": "reply", "dead": result["dead"]}
    if result.get("stuck") or result.get("timeout"):
        return {"op": "reply", "timeout": True, "timeout_text": timeout_text}
    if "answer" in result:
        return {"op": "reply", "answer": result["answer"]}
    return {"op": "reply", "error": str(result.get("error", "?"))}


def _timeout_output(text: str) -> dict:
    return {
        "output_type": "error",
        "ename": "CellTimeout",
        "evalue": text,
        "traceback": [f"CellTimeout: {text}"],
    }


if __name__ == "__main__":
    sys.exit(main())
