"""What the tests build once per pytest run, shared by pytest-xdist's workers.

``make test`` runs pytest with two workers (``-n 2``). An expensive thing that several
tests need (the built book, the generated course, a student's venv) is built by the first
worker that asks for it, under a file lock in a folder of the whole run, and read back by
the other worker: :func:`once`. Without xdist the same code builds it once per process.

The folder is made by the controlling process (tests/conftest.py) and named in the
environment variable :data:`ENV`, which the workers inherit; it is removed at the end of the
run unless ``KEEP_BOOK_BUILD`` is set.
"""

from __future__ import annotations

import fcntl
import os
import pickle
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

#: the environment variable that names the run's shared folder
ENV = "ROBOTSENSE_TEST_SHARED"
#: what this process has already built or read: {name: value}
_DONE: dict[str, object] = {}


def shared_root() -> Path:
    """The run's shared folder (made here if no controller made one: a plain import)."""
    if not os.environ.get(ENV):
        os.environ[ENV] = tempfile.mkdtemp(prefix="robotsense-tests-")
    root = Path(os.environ[ENV])
    root.mkdir(parents=True, exist_ok=True)  # e.g. a tmp cleaner removed it mid-run
    return root


def once(name: str, make: Callable[[Path], T]) -> T:
    """``make(folder)`` run once per pytest run for ``name``; its (picklable) result.

    ``folder`` is ``<shared root>/<name>``, empty, for what ``make`` builds. The first
    process to get here holds ``<name>.lock`` while it builds; a second one waits for the
    lock and then unpickles the stored result. If ``make`` raised, nothing is stored and
    the next caller tries again (a failing build is reported by every test that needs it).
    """
    if name in _DONE:
        return _DONE[name]  # type: ignore[return-value]
    root = shared_root()
    result_file = root / f"{name}.pickle"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if result_file.exists():
                value = pickle.loads(result_file.read_bytes())
            else:
                folder = root / name
                if folder.exists():  # left by a make that raised: start again
                    shutil.rmtree(folder)
                folder.mkdir()
                value = make(folder)
                tmp = result_file.with_suffix(".tmp")
                tmp.write_bytes(pickle.dumps(value))
                tmp.replace(result_file)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    _DONE[name] = value
    return value
