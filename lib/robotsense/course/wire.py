"""Plain data across the boundary between the trusted grader and the student's kernel.

While ``course grade`` runs a test cell in the trusted process (:mod:`.trusted`), every
value that crosses to or from the student's kernel (:mod:`.driver`) is encoded here as JSON
of a few tagged forms, and decoded without running any code of the sender:

==============================  ============================================================
value                           encoding
==============================  ============================================================
None, bool, int, float, str     themselves (JSON; NaN and ±inf as JSON's extensions)
tuple / list                    ``{"t": [...]}`` / ``{"l": [...]}``; a subclass (a namedtuple,
                                ``class Counts(tuple)``) as ``{"ts"|"ls": [name, [...]]}``,
                                rebuilt as an empty subclass of that name, so that
                                ``type(v) is tuple`` is false here as it is in the kernel
dict                            ``{"d": [[key, value], ...]}``
set / frozenset                 ``{"set": [...]}`` / ``{"fset": [...]}``
complex, bytes                  ``{"c": [re, im]}``, ``{"b": base64}``
numpy scalar                    ``{"s": [dtype, value]}`` (numpy's own bool/int/float/complex)
numpy.ndarray                   ``{"a": base64 of np.save(..., allow_pickle=False)}``
                                (the exact class, dtype bool, int, float, complex or str)
dataclass object                ``{"r": [module, qualname, [[field, value], ...]]}``: a
                                :class:`Record` on the trusted side; the library's own
                                dataclasses are rebuilt as themselves in the kernel
numpy.random.Generator          ``{"g": [id, bit generator name, state]}`` (arguments only)
a function (arguments only)     ``{"fn": ["module:qualname", id]}`` for the library's
                                functions (called back as ``id`` where the kernel's copy
                                withholds it), ``{"ref": name}`` for the student's,
                                ``{"cb": id}`` for a test's own (called back in the
                                trusted process)
==============================  ============================================================

Anything else raises :class:`NotPlainData`. A message is at most :data:`MAX_BYTES` long.
Strings that come in with lone surrogates (which no file can store) have them replaced by
U+FFFD, so that the autograded notebook can always be written.
"""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import re
import sys
from collections.abc import Callable
from typing import Any, TypeGuard

import numpy as np

from .escape import writable

#: Largest encoded message (either direction).
MAX_BYTES = 32 * 2**20
#: Deepest nesting of containers.
MAX_DEPTH = 40
#: dtype kinds an array may have (bool, ints, floats, complex, unicode).
ARRAY_KINDS = "biufcU"
#: Bit generators a Generator may be built on.
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
LIBRARY = "robotsense"


class NotPlainData(Exception):
    """A value that cannot cross the boundary (not plain data, too large, malformed)."""


class Record:
    """A dataclass object that came across the boundary: its type's name and its fields,
    stored as plain attributes (no property, no method of the sender)."""

    _record_type: tuple[str, str]  # (module, qualname) of the sender's dataclass
    _record_fields: tuple[str, ...]  # the field names, in order

    def __init__(self, module: str, qualname: str, fields: list[tuple[str, Any]]) -> None:
        object.__setattr__(self, "_record_type", (module, qualname))
        object.__setattr__(self, "_record_fields", tuple(name for name, _ in fields))
        for name, value in fields:
            object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        parts = ", ".join(f"{n}={getattr(self, n)!r}" for n in self._record_fields)
        return f"{self._record_type[1].rsplit('.', 1)[-1]}({parts})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Record):
            return NotImplemented
        return self._record_type == other._record_type and all(
            _same(getattr(self, n), getattr(other, n, None)) for n in self._record_fields
        )

    __hash__ = None  # type: ignore[assignment]  # unhashable, as __eq__ compares mutable fields


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(np.all(np.asarray(a) == np.asarray(b)))
    except Exception:  # noqa: BLE001
        return False


def _is_library(module: Any) -> TypeGuard[str]:
    return isinstance(module, str) and (module == LIBRARY or module.startswith(LIBRARY + "."))


def _type_name(kind: type) -> str:
    name = type.__dict__["__name__"].__get__(kind)
    return name if isinstance(name, str) and name.isidentifier() else "subclass"


def describe(value: Any) -> str:
    """``an object of type X`` (with its base for subclasses of the plain types)."""
    kind = type(value)
    for base in (bool, int, float, complex, str, tuple, list, dict, np.ndarray):
        if isinstance(value, base) and kind is not base:
            return f"an object of type {kind.__name__} (a subclass of {base.__name__})"
    return f"an object of type {kind.__name__}"


# ----------------------------------------------------------------------------- encoding
class Encoder:
    """Encode a value; ``functions`` says how to send a callable (None: refuse)."""

    def __init__(self, functions=None, generators: bool = False) -> None:
        self.functions = functions
        self.generators = generators
        self.sent_generators: dict[int, np.random.Generator] = {}

    def encode(self, value: Any, depth: int = 0) -> Any:
        if depth > MAX_DEPTH:
            raise NotPlainData("the value is nested too deeply")
        kind = type(value)
        if value is None or kind in (bool, str):
            return value
        if kind is int:
            return value
        if kind is float:
            return value
        if kind is complex:
            return {"c": [value.real, value.imag]}
        if kind is bytes:
            return {"b": base64.b64encode(value).decode("ascii")}
        if isinstance(value, np.ndarray):
            if kind is not np.ndarray:
                raise NotPlainData(f"{describe(value)}, not a plain numpy array")
            return {"a": encode_array(value)}
        if isinstance(value, np.generic):
            if kind.__module__ != "numpy" or value.dtype.kind not in "biufc":
                raise NotPlainData(f"{describe(value)}, not a plain number")
            item = value.item()
            if isinstance(item, complex):
                item = [item.real, item.imag]
            return {"s": [value.dtype.str, item]}
        if kind is tuple:
            return {"t": [self.encode(v, depth + 1) for v in tuple.__iter__(value)]}
        if kind is list:
            return {"l": [self.encode(v, depth + 1) for v in list.__iter__(value)]}
        if isinstance(value, (tuple, list)):  # a namedtuple, a student's subclass
            if isinstance(value, tuple):
                tag, items = "ts", [self.encode(v, depth + 1) for v in tuple.__iter__(value)]
            else:
                tag, items = "ls", [self.encode(v, depth + 1) for v in list.__iter__(value)]
            return {tag: [_type_name(kind), items]}
        if kind is dict:
            return {
                "d": [
                    [self.encode(k, depth + 1), self.encode(v, depth + 1)]
                    for k, v in dict.items(value)
                ]
            }
        if kind in (set, frozenset):
            tag = "set" if kind is set else "fset"
            return {tag: [self.encode(v, depth + 1) for v in value]}
        if self.generators and kind is np.random.Generator:
            bitgen = value.bit_generator
            name = type(bitgen).__name__
            if name not in BIT_GENERATORS:
                raise NotPlainData(f"a Generator on the bit generator {name}")
            self.sent_generators[id(value)] = value
            return {"g": [id(value), name, self.encode(bitgen.state, depth + 1)]}
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            fields = [
                [f.name, self.encode(object.__getattribute__(value, f.name), depth + 1)]
                for f in dataclasses.fields(value)
            ]
            return {"r": [kind.__module__, kind.__qualname__, fields]}
        if isinstance(value, Record):
            fields = [[n, self.encode(getattr(value, n), depth + 1)] for n in value._record_fields]
            return {"r": [*value._record_type, fields]}
        if callable(value) and self.functions is not None:
            return self.functions(value)
        raise NotPlainData(f"{describe(value)}, not plain data")


def encode_array(value: np.ndarray) -> str:
    if value.dtype.kind not in ARRAY_KINDS:
        raise NotPlainData(f"an array of dtype {value.dtype} (numbers or strings only)")
    if value.nbytes > MAX_BYTES:
        raise NotPlainData(f"an array of {value.nbytes} bytes (at most {MAX_BYTES})")
    buffer = io.BytesIO()
    np.save(buffer, np.ascontiguousarray(value), allow_pickle=False)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def decode_array(text: Any) -> np.ndarray:
    if not isinstance(text, str) or len(text) > MAX_BYTES * 4 // 3 + 4:
        raise NotPlainData("a malformed array")
    try:
        arr = np.load(io.BytesIO(base64.b64decode(text, validate=True)), allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - anything malformed
        raise NotPlainData(f"a malformed array ({type(exc).__name__})") from None
    if type(arr) is not np.ndarray or arr.dtype.kind not in ARRAY_KINDS:
        raise NotPlainData("an array of a refused dtype")
    return arr


def dumps(obj: Any) -> str:
    text = json.dumps(obj, allow_nan=True, separators=(",", ":"))
    if len(text) > MAX_BYTES:
        raise NotPlainData(f"a value of {len(text)} bytes encoded (at most {MAX_BYTES})")
    return text


def loads(text: Any) -> Any:
    if not isinstance(text, str):
        raise NotPlainData("a message that is not text")
    if len(text) > MAX_BYTES:
        raise NotPlainData(f"a message of {len(text)} bytes (at most {MAX_BYTES})")
    try:
        data = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise NotPlainData(f"a malformed message ({type(exc).__name__})") from None
    if _SURROGATE.search(text):
        data = _without_surrogates(data, 0)
    return data


#: A lone surrogate, as a character or as a JSON escape.
_SURROGATE = re.compile(r"[\ud800-\udfff]|\\u[dD][89a-fA-F]")


def _without_surrogates(data: Any, depth: int) -> Any:
    if depth > MAX_DEPTH + 2:
        raise NotPlainData("the value is nested too deeply")
    if isinstance(data, str):
        return writable(data)
    if isinstance(data, list):
        return [_without_surrogates(v, depth + 1) for v in data]
    if isinstance(data, dict):
        return {
            _without_surrogates(k, depth + 1): _without_surrogates(v, depth + 1)
            for k, v in data.items()
        }
    return data


# ----------------------------------------------------------------------------- decoding
class Decoder:
    """Decode what :class:`Encoder` made; ``functions(tag, payload)`` rebuilds callables
    and generators (None: refuse them); ``records(module, qualname, fields)`` rebuilds
    dataclass objects (default: :class:`Record`)."""

    def __init__(self, functions=None, records=None) -> None:
        self.functions = functions
        self.records = records

    def decode(self, data: Any, depth: int = 0) -> Any:
        if depth > MAX_DEPTH:
            raise NotPlainData("the value is nested too deeply")
        kind = type(data)
        if data is None or kind in (bool, int, float, str):
            return data
        if kind is not dict or len(data) != 1:
            raise NotPlainData("a malformed value")
        ((tag, payload),) = data.items()
        method = _DECODERS.get(tag) if isinstance(tag, str) else None
        if method is not None:
            return method(self, tag, payload, depth)
        if tag in ("g", "fn", "ref", "cb") and self.functions is not None:
            return self.functions(tag, payload, self, depth)
        raise NotPlainData(f"a value tagged {str(tag)[:20]!r}")

    def _sequence(self, tag: str, payload: Any, depth: int) -> Any:
        items = (self.decode(v, depth + 1) for v in _list(payload))
        return tuple(items) if tag == "t" else list(items)

    def _subclass(self, tag: str, payload: Any, depth: int) -> Any:
        pair = _list(payload)
        if len(pair) != 2 or not isinstance(pair[0], str) or not pair[0].isidentifier():
            raise NotPlainData("a malformed subclass of tuple or list")
        base = tuple if tag == "ts" else list
        stand_in = type(pair[0][:60], (base,), {"__module__": "<the student's kernel>"})
        return stand_in(self.decode(v, depth + 1) for v in _list(pair[1]))

    def _dict(self, tag: str, payload: Any, depth: int) -> dict:
        out = {}
        for pair in _list(payload):
            if type(pair) is not list or len(pair) != 2:
                raise NotPlainData("a malformed dict")
            key = self.decode(pair[0], depth + 1)
            try:
                hash(key)
            except TypeError:
                raise NotPlainData("a dict with an unhashable key") from None
            out[key] = self.decode(pair[1], depth + 1)
        return out

    def _set(self, tag: str, payload: Any, depth: int) -> set | frozenset:
        items = [self.decode(v, depth + 1) for v in _list(payload)]
        try:
            return set(items) if tag == "set" else frozenset(items)
        except TypeError:
            raise NotPlainData("a set of unhashable values") from None

    def _complex(self, tag: str, payload: Any, depth: int) -> complex:
        re, im = _numbers(payload, 2)
        return complex(re, im)

    def _bytes(self, tag: str, payload: Any, depth: int) -> bytes:
        try:
            return base64.b64decode(payload, validate=True)
        except Exception:  # noqa: BLE001
            raise NotPlainData("malformed bytes") from None

    def _array(self, tag: str, payload: Any, depth: int) -> np.ndarray:
        return decode_array(payload)

    def _scalar(self, tag: str, payload: Any, depth: int) -> Any:
        pair = _list(payload)
        if len(pair) != 2 or not isinstance(pair[0], str):
            raise NotPlainData("a malformed numpy scalar")
        try:
            dtype = np.dtype(pair[0])
        except TypeError:
            raise NotPlainData("a numpy scalar of an unknown dtype") from None
        if dtype.kind not in "biufc":
            raise NotPlainData("a numpy scalar of a refused dtype")
        value = pair[1]
        if dtype.kind == "c":
            value = complex(*_numbers(value, 2))
        elif type(value) not in (bool, int, float):
            raise NotPlainData("a malformed numpy scalar")
        try:
            return dtype.type(value)
        except (OverflowError, ValueError, TypeError):
            raise NotPlainData("a numpy scalar out of range") from None

    def _record(self, tag: str, payload: Any, depth: int) -> Any:
        triple = _list(payload)
        if len(triple) != 3 or not all(isinstance(x, str) for x in triple[:2]):
            raise NotPlainData("a malformed record")
        fields = []
        for pair in _list(triple[2]):
            if type(pair) is not list or len(pair) != 2 or not isinstance(pair[0], str):
                raise NotPlainData("a malformed record field")
            if not pair[0].isidentifier() or pair[0].startswith("_"):
                raise NotPlainData(f"a record field named {pair[0][:40]!r}")
            fields.append((pair[0], self.decode(pair[1], depth + 1)))
        if self.records is not None:
            return self.records(triple[0], triple[1], fields)
        return Record(triple[0], triple[1], fields)


#: How :meth:`Decoder.decode` reads each tag of plain data (the functions' tags are the
#: caller's: ``Decoder.functions``).
_DECODERS: dict[str, Callable[[Decoder, str, Any, int], Any]] = {
    "t": Decoder._sequence,
    "l": Decoder._sequence,
    "ts": Decoder._subclass,
    "ls": Decoder._subclass,
    "d": Decoder._dict,
    "set": Decoder._set,
    "fset": Decoder._set,
    "c": Decoder._complex,
    "b": Decoder._bytes,
    "a": Decoder._array,
    "s": Decoder._scalar,
    "r": Decoder._record,
}


def _list(payload: Any) -> list:
    if type(payload) is not list:
        raise NotPlainData("a malformed value")
    return payload


def _numbers(payload: Any, n: int) -> list:
    items = _list(payload)
    if len(items) != n or any(type(x) not in (int, float) for x in items):
        raise NotPlainData("malformed numbers")
    return items


def library_function_name(func: Any) -> str | None:
    """``"module:qualname"`` of a function of the library that can be found by that name
    (the same object), else None."""
    module = getattr(func, "__module__", None)
    qualname = getattr(func, "__qualname__", None)
    if not _is_library(module) or not isinstance(qualname, str) or "<" in qualname:
        return None
    if module == f"{LIBRARY}.grading" or module.startswith(
        (f"{LIBRARY}.grading.", f"{LIBRARY}.course")
    ):
        return None
    found: Any = sys.modules.get(module)
    for part in qualname.split("."):
        found = getattr(found, part, None)
    return f"{module}:{qualname}" if found is func else None


def resolve_library_function(text: Any) -> Any:
    """The library function named ``"module:qualname"`` (importing its module)."""
    import importlib

    if not isinstance(text, str) or ":" not in text:
        raise NotPlainData("a malformed function name")
    module, qualname = text.split(":", 1)
    if not _is_library(module) or module.startswith(f"{LIBRARY}.course"):
        raise NotPlainData(f"the function {text[:80]!r} is not the library's")
    try:
        found: Any = importlib.import_module(module)
        for part in qualname.split("."):
            found = getattr(found, part)
    except (ImportError, AttributeError):
        raise NotPlainData(f"no function {text[:80]!r}") from None
    if not callable(found):
        raise NotPlainData(f"{text[:80]!r} is not a function")
    return found


def exception_record(exc: BaseException, limit: int = 4000) -> dict:
    """Type name, the classes it derives from (module, qualname) and the message."""
    try:
        message = str(exc)
    except Exception:  # noqa: BLE001 - a student's exception may break str
        message = "<the message could not be read>"
    mro = []
    for cls in type(exc).__mro__:
        mro.append([str(getattr(cls, "__module__", "?")), str(getattr(cls, "__qualname__", "?"))])
    return {"type": type(exc).__name__, "mro": mro[:20], "message": message[:limit]}
