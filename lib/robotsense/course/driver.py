"""The kernel's side of a test cell run by the trusted grader (:mod:`.trusted`).

``course grade`` imports this module in the student's kernel before any student code. For
the calls of a test cell the worker runs :func:`lane` in one ``execute_request``; the lane
reads each request (a JSON string) from the kernel's stdin channel and sends
``answer(REQUEST)`` (a JSON string) back in its next prompt. The requests are:

``lookup``
    what each of some names of the notebook is: missing, a function (a proxy is made of
    it on the trusted side), a module, or a plain value (sent as data, :mod:`.wire`);
``call``
    call the student's function ``name`` with the decoded arguments and send back what it
    returned (or raised), the warnings it emitted, what it printed, and the state of each
    random generator it got; while it runs, the library functions the trusted side has
    trapped (:func:`robotsense.grading.check_not_delegating`) are trapped here too;
``signature``
    the parameters of the function ``name`` (names, kinds, defaults as data).

A function the test passes as an argument runs in the trusted process: its stand-in here
asks for it with ``input()`` (the kernel's stdin channel, which the worker answers).

Everything here runs inside the student's interpreter, so the student's code can change
it or answer in its place. That is by design harmless: the answers are only ever read as
what the student's own functions return, as plain data; no test runs here and nothing here
decides whether a test passes.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import inspect
import io
import sys
import types
import warnings
from typing import Any

import numpy as np

from . import wire

#: Prefix of the prompt of a call-back (the worker recognises it).
CALLBACK = "@@course-callback "
#: Prefix of the prompts of :func:`lane`: the answer to the last request (empty at first).
LANE = "@@course-lane "
#: At most this much printed text of one call is sent back.
MAX_PRINTED = 64 * 1024


class DelegationTrap(BaseException):
    """Raised by a trapped library function while the trusted side checks delegation."""


def _user_ns() -> dict:
    from IPython import get_ipython

    shell = get_ipython()
    return shell.user_ns if shell is not None else vars(sys.modules["__main__"])


def _kernel():
    from IPython import get_ipython

    return get_ipython().kernel


class _Limited(io.StringIO):
    def write(self, text: str) -> int:  # noqa: D102
        if self.tell() < MAX_PRINTED:
            super().write(str(text)[: MAX_PRINTED - self.tell()])
        return len(text)


# ----------------------------------------------------------------------------- values
def _rebuild_record(module: str, qualname: str, fields: list) -> Any:
    """The library's own dataclass objects as themselves; any other as a Record."""
    if wire._is_library(module) and not module.startswith("robotsense.course"):
        try:
            cls: Any = importlib.import_module(module)
            for part in qualname.split("."):
                cls = getattr(cls, part)
            import dataclasses

            if isinstance(cls, type) and dataclasses.is_dataclass(cls):
                init = {f.name for f in dataclasses.fields(cls) if f.init}
                return cls(**{k: v for k, v in fields if k in init})
        except Exception:  # noqa: BLE001, S110 - sent as a record instead
            pass
    return wire.Record(module, qualname, fields)


class _Arguments:
    """Decodes the arguments of a call: generators rebuilt, functions resolved."""

    def __init__(self) -> None:
        self.generators: dict[int, np.random.Generator] = {}

    def functions(self, tag: str, payload: Any, decoder: wire.Decoder, depth: int) -> Any:
        if tag == "g":
            items = wire._list(payload)
            if len(items) != 3 or type(items[0]) is not int or items[1] not in wire.BIT_GENERATORS:
                raise wire.NotPlainData("a malformed generator")
            bitgen = getattr(np.random, items[1])()
            bitgen.state = decoder.decode(items[2], depth + 1)
            gen = np.random.Generator(bitgen)
            self.generators[items[0]] = gen
            return gen
        if tag == "fn":  # [module:qualname, call-back number]
            pair = wire._list(payload)
            if len(pair) != 2 or type(pair[1]) is not int:
                raise wire.NotPlainData("a malformed library function")
            func = wire.resolve_library_function(pair[0])
            return _stand_in(pair[1]) if getattr(func, "__withheld__", False) else func
        if tag == "ref":
            if not isinstance(payload, str) or payload not in _user_ns():
                raise wire.NotPlainData("a function the notebook does not define")
            return _user_ns()[payload]
        if tag == "cb":
            if type(payload) is not int:
                raise wire.NotPlainData("a malformed call-back")
            return _stand_in(payload)
        raise wire.NotPlainData(f"a value tagged {tag!r}")


def _stand_in(number: int):
    """The stand-in of a test's function: calling it asks the trusted process to run it."""

    def call_back(*args: Any, **kwargs: Any) -> Any:
        enc = wire.Encoder()
        try:
            request = {
                "id": number,
                "args": [enc.encode(a) for a in args],
                "kwargs": [[k, enc.encode(v)] for k, v in kwargs.items()],
            }
        except wire.NotPlainData as exc:
            raise TypeError(f"this function of the test takes plain data only: {exc}") from None
        reply = wire.loads(_kernel().raw_input(CALLBACK + wire.dumps(request)))
        if not isinstance(reply, dict):
            raise RuntimeError("the test's function gave no answer")
        if "raised" in reply:
            raise _exception_from(reply["raised"])
        return wire.Decoder().decode(reply.get("value"))

    call_back.__name__ = call_back.__qualname__ = f"test_function_{number}"
    return call_back


def _exception_from(record: Any) -> BaseException:
    import builtins

    if not isinstance(record, dict):
        return RuntimeError("the test's function failed")
    name = str(record.get("type", "Exception"))
    message = str(record.get("message", ""))
    if name == "DelegationTrap":
        return DelegationTrap(message)
    for entry in record.get("mro", []):
        if not isinstance(entry, list) or len(entry) != 2 or entry[0] != "builtins":
            continue
        cls = getattr(builtins, str(entry[1]), None)
        if isinstance(cls, type) and issubclass(cls, BaseException):
            if cls.__name__ == name:
                return cls(message)
            return type(name, (cls,), {})(message)
    return RuntimeError(f"{name}: {message}")


# ----------------------------------------------------------------------------- traps
@functools.cache
def _trap_code(name: str) -> types.FunctionType:
    """A function raising DelegationTrap(name) whose code needs no globals of its own (it
    takes the place of a library function's code and runs with that function's globals)."""
    source = (
        "def trapped(*args, **kwargs):\n"
        "    raise __import__('robotsense.course.driver', fromlist=['DelegationTrap'])"
        f".DelegationTrap({name!r})\n"
    )
    namespace: dict[str, Any] = {}
    exec(compile(source, "<robotsense.course.driver trap>", "exec"), namespace)  # noqa: S102
    return namespace["trapped"]


@contextlib.contextmanager
def _trapped(names: list) -> Any:
    """Replace the library functions ``module:qualname`` by traps while the call runs."""
    swapped, patched = [], []
    try:
        for text in names if isinstance(names, list) else []:
            try:
                func = wire.resolve_library_function(text)
            except wire.NotPlainData:
                continue
            shown = text.replace(":", ".")
            if isinstance(func, types.FunctionType) and not func.__closure__:
                swapped.append((func, func.__code__))
                trap = _trap_code(shown)
                func.__code__ = trap.__code__.replace(co_name=func.__code__.co_name)
            elif isinstance(func, types.FunctionType):
                module, _, attr = text.partition(":")
                if "." not in attr and module in sys.modules:
                    patched.append((sys.modules[module], attr, func))
                    setattr(sys.modules[module], attr, _trap_code(shown))
        yield
    finally:
        for func, code in swapped:
            func.__code__ = code
        for module, attr, func in patched:
            setattr(module, attr, func)


# ----------------------------------------------------------------------------- requests
def _lookup(names: Any) -> dict:
    ns = _user_ns()
    out: dict[str, dict[str, Any]] = {}
    for name in names if isinstance(names, list) else []:
        if not isinstance(name, str) or name not in ns:
            out[str(name)] = {"missing": True}
            continue
        value = ns[name]
        if isinstance(value, types.ModuleType):
            out[name] = {"module": str(getattr(value, "__name__", ""))}
        elif callable(value) and not isinstance(value, (np.ndarray, np.generic)):
            out[name] = {
                "callable": [
                    str(getattr(value, "__module__", "") or ""),
                    str(getattr(value, "__qualname__", "") or name),
                ]
            }
        else:
            try:
                out[name] = {"value": wire.Encoder().encode(value)}
            except wire.NotPlainData as exc:
                out[name] = {"unsendable": str(exc)}
    return {"ok": out}


def _call(request: dict) -> dict:
    ns = _user_ns()
    name = request.get("name")
    if not isinstance(name, str) or name not in ns:
        return {
            "raised": {
                "type": "NameError",
                "mro": [["builtins", "NameError"]],
                "message": f"name {name!r} is not defined",
            }
        }
    func = ns[name]
    arguments = _Arguments()
    decoder = wire.Decoder(functions=arguments.functions, records=_rebuild_record)
    try:
        args = [decoder.decode(a) for a in wire._list(request.get("args"))]
        kwargs = {}
        for pair in wire._list(request.get("kwargs")):
            if type(pair) is not list or len(pair) != 2 or not isinstance(pair[0], str):
                raise wire.NotPlainData("malformed keyword arguments")
            kwargs[pair[0]] = decoder.decode(pair[1])
    except wire.NotPlainData as exc:
        return {"error": f"the arguments could not be read: {exc}"}
    printed = _Limited()
    answer: dict[str, Any] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
                with _trapped(request.get("trap", [])):
                    value = func(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - everything goes back as data
            record = wire.exception_record(exc)
            record["trap"] = isinstance(exc, DelegationTrap)
            answer["raised"] = record
        else:
            try:
                answer["value"] = wire.Encoder().encode(value)
            except wire.NotPlainData as exc:
                answer["unsendable"] = str(exc)
    answer["warnings"] = [
        [[[c.__module__, c.__qualname__] for c in w.category.__mro__][:8], str(w.message)[:2000]]
        for w in caught[:50]
    ]
    answer["printed"] = printed.getvalue()
    states = []
    for key, gen in arguments.generators.items():
        try:
            states.append([key, wire.Encoder().encode(gen.bit_generator.state)])
        except wire.NotPlainData:
            pass
    answer["generators"] = states
    return answer


def _signature(name: Any) -> dict:
    ns = _user_ns()
    if not isinstance(name, str) or name not in ns:
        return {"error": f"name {name!r} is not defined"}
    try:
        sig = inspect.signature(ns[name])
    except (TypeError, ValueError) as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}
    params = []
    for p in sig.parameters.values():
        entry: dict[str, Any] = {"name": p.name, "kind": int(p.kind)}
        if p.default is not inspect.Parameter.empty:
            try:
                entry["default"] = wire.Encoder().encode(p.default)
            except wire.NotPlainData:
                entry["unsendable"] = repr(p.default)[:200]
        params.append(entry)
    return {"ok": params}


def lane(tag: str) -> None:
    """Answer the worker's requests over the kernel's stdin channel until it sends "".

    One ``execute_request`` runs this for the calls of a test cell, instead of one
    ``execute_request`` per call: each ``input()`` prompt is :data:`LANE`, the lane's
    ``tag`` (new for each lane, chosen by the worker), a space and the answer to the last
    request (nothing at first); its reply is the next request. The worker takes as answers
    only the prompts of this execution with this prefix: a prompt a student's function
    asks with ``input()`` gets "" as before. An interrupt at the time limit ends the call
    (``answer`` catches it) and the worker decides what it means.
    """
    kernel = _kernel()
    prefix = f"{LANE}{tag} "
    reply = ""
    while True:
        request = kernel.raw_input(prefix + reply)
        if not request:
            return
        reply = answer(request)


def answer(text: str) -> str:
    """Answer one request of the trusted grader (a JSON string), as a JSON string."""
    try:
        request = wire.loads(text)
        op = request.get("op") if isinstance(request, dict) else None
        if op == "lookup":
            out = _lookup(request.get("names"))
        elif op == "call":
            out = _call(request)
        elif op == "signature":
            out = _signature(request.get("name"))
        else:
            out = {"error": f"unknown request {op!r}"}
        return wire.dumps(out)
    except BaseException as exc:  # noqa: BLE001 - never an exception in the user expression
        return wire.dumps({"error": f"{type(exc).__name__}: {str(exc)[:2000]}"})
