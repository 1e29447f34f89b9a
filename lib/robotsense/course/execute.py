"""nbgrader's Execute step, made to survive broken and hostile notebooks.

:class:`GuardedExecute` takes the place of :class:`nbgrader.preprocessors.Execute` in
``Autograde.autograde_preprocessors`` (the worker of :mod:`.autograde` configures it). It
executes the notebook cell by cell as nbgrader does, with four differences:

* **The kernel runs in the sandbox** of :mod:`.sandbox` (started by :mod:`.kernel`) and talks
  to this process over Unix sockets in its own folder.
* **A cell over the time limit** is interrupted and gets an error ``CellTimeout`` (0 points if
  it is a test cell); the next cells still run. A kernel that does not come back after the
  interrupt is replaced (:meth:`GuardedExecute._restart`, at most ``restarts`` times): a
  new kernel runs the student's cells so far again (not the test cells, nor the student
  cell that hung) and the next cells run in it; the test cell also gets ``KernelRestarted``.
* **The student's code is read first** (:mod:`.lint`, ``lint``, on by default): a notebook
  whose code cells use what the grader refuses is graded as usual, but every test cell
  gets the error ``Tampering`` (the rule, cell, line and reason) as its first output, so it
  scores 0 (a cell ``NotRun`` keeps only that error); the note ``refused (Tampering)``
  names it in ``course grade``'s table.
* **A kernel that dies** (``sys.exit`` is harmless in IPython; ``os._exit``, a segfault, a
  kill signal, the memory or process limit are not) gives the cell it was running an error
  ``KernelDied`` and every later cell the error ``NotRun``. The cells that ran before keep
  their outputs, so nbgrader scores them: the student loses only what did not run.
* **Tampering is detected**: before the first cell, and after each cell, a probe reads the
  identity of every function of ``builtins``, ``math``, numpy (and ``numpy.testing``,
  ``numpy.linalg``), of every ``robotsense`` module and of the kernel's own machinery. A
  test cell that runs after any of them was replaced gets an error ``Tampering`` naming the
  cell that did it and what it replaced; it scores 0 whatever it printed.
* **Test cells run in a trusted process** (``trusted``, on by default): every test cell
  (a grade cell without solution) runs in the worker's helper process of
  :mod:`.trusted`, never in the kernel; the names it takes from the notebook are proxies
  that call the student's functions in the kernel and get plain data back (:mod:`.driver`,
  :mod:`.wire`). The cell's outputs (the checker's messages, its error) are written into
  the notebook, so nbgrader scores it as always. Hidden tests never enter the kernel.
* **Output is capped** at ``Limits.output_bytes`` per cell and ``notebook_output_bytes``
  per notebook: beyond either, the kernel's outputs are dropped and one line says so (not
  an error: the cell keeps its score). Error outputs are never dropped, and the outputs of
  trusted test cells are not counted against the student's budget.

The probe runs inside the student's interpreter, so it is a tripwire, not a proof: code
written to defeat this very probe (e.g. by forging identities it reports) could pass it.
With ``trusted`` on, no grade depends on it: what it finds is a note on the hand-in
(:data:`NOTES`, printed by ``course grade``); with ``trusted`` off (the earlier path, kept
for comparison) a test cell after a replacement gets the error ``Tampering`` (0 points).
docs/instructors.md says what the sandbox does and does not protect.
"""

from __future__ import annotations

import ast
import asyncio
import atexit
import contextlib
import json
import os
import re
import secrets
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from jupyter_client.kernelspec import KernelSpec
from jupyter_client.manager import AsyncKernelManager
from jupyter_core.utils import ensure_async, run_sync
from nbclient.exceptions import CellTimeoutError, DeadKernelError
from nbformat import from_dict
from nbformat.notebooknode import NotebookNode
from nbgrader.preprocessors import Execute
from traitlets import Bool, Dict, Integer, Unicode

from .lint import is_test_cell
from .sandbox import Limits, choose_mode, kernel_uid, python_binds

if TYPE_CHECKING:
    from .trusted import TrustedProcess

#: Notes on the hand-in just graded (the tripwire's findings), read and cleared by the
#: worker of :mod:`.autograde` after each student.
NOTES: list[str] = []
#: Seconds spent in each phase of the hand-in just graded (summed over its notebooks), read
#: and cleared by the worker of :mod:`.autograde` after each student (``course grade``'s
#: timing log, :func:`_timed`).
TIMINGS: dict[str, float] = {}
#: The worker's trusted test process (:class:`.trusted.TrustedProcess`), reused per notebook.
_TRUSTED: TrustedProcess | None = None
#: The code of the execution that answers a test cell's requests (:func:`.driver.lane`).
_LANE = "__import__('importlib').import_module('robotsense.course.driver').lane({!r})"
#: Seconds a kernel gets to answer after it was interrupted at the time limit.
_GRACE = 20.0
#: Why a kernel was stopped at the time limit (it did not answer after the interrupt).
_STUCK = "it did not stop when interrupted at the time limit"

#: Modules whose functions the probe watches (those loaded when the probe first runs).
WATCHED = (
    "builtins",
    "math",
    "numpy",
    "numpy.testing",
    "numpy.linalg",
    "numpy.random",
    "robotsense",
    "robotsense.grading",
    "robotsense.grading.calling",
    "robotsense.grading.checks",
    "robotsense.grading.compare",
    "robotsense.grading.core",
    "robotsense.grading.delegation",
    "robotsense.grading.hints",
    "robotsense.grading.messages",
    "robotsense.grading.sampler",
    "robotsense.grading.signature",
    "robotsense.grading.traps",
    "robotsense._validate",
    "robotsense.distributions",
    "robotsense.sensors",
    "robotsense.calibration",
    "robotsense.gaussian",
    "robotsense.mle",
    "robotsense.odometry",
    "robotsense.motion",
    "robotsense.grid",
    "robotsense.sensor_models",
)

# One expression, sent whole each time (no helper left in the kernel to be replaced): a
# dict module -> {name: id(value)} over the modules' callables and classes, and the ids of
# the shell's methods that run and report cells.
_PROBE = (
    "(lambda s, m: {**{k: {n: id(v) for n, v in list(vars(m[k]).items())"
    " if callable(v) and not n.startswith('__') or n in ('__import__', '__build_class__')}"
    " for k in WATCHED if k in m},"
    " '<shell>': {n: id(getattr(type(s), n, None)) for n in"
    " ('run_cell', 'run_cell_async', 'run_ast_nodes', 'run_code', 'showtraceback',"
    " '_showtraceback', 'showsyntaxerror', 'should_run_async')},"
    " '<shell instance>': sorted(n for n in vars(s) if n in ('run_cell', 'run_cell_async',"
    " 'run_ast_nodes', 'run_code', 'showtraceback', '_showtraceback'))})"
    "(get_ipython(), __import__('sys').modules)"
).replace("WATCHED", repr(WATCHED))

# The same identities folded into one number (hash of the tuple of (module, name, id)):
# after each cell only this is sent back; the full map only when it differs.
_DIGEST = (
    "(lambda s, m: hash(tuple((k, n, id(v)) for k in WATCHED if k in m"
    " for n, v in list(vars(m[k]).items())"
    " if callable(v) and not n.startswith('__') or n in ('__import__', '__build_class__'))"
    " + tuple((n, id(getattr(type(s), n, None))) for n in"
    " ('run_cell', 'run_cell_async', 'run_ast_nodes', 'run_code', 'showtraceback',"
    " '_showtraceback', 'showsyntaxerror', 'should_run_async'))"
    " + tuple(sorted(n for n in vars(s) if n in ('run_cell', 'run_cell_async',"
    " 'run_ast_nodes', 'run_code', 'showtraceback', '_showtraceback')))))"
    "(get_ipython(), __import__('sys').modules)"
).replace("WATCHED", repr(WATCHED))

_ALWAYS = ("math", "numpy", "numpy.testing", "numpy.linalg", "numpy.random", "robotsense.grading")
_FROM = re.compile(r"^\s*from\s+(robotsense(?:\.\w+)*)\s+import\s+\(?([\w \t,]+)", re.M)
_IMPORT = re.compile(r"^\s*import\s+(robotsense(?:\.\w+)*)", re.M)


def modules_to_watch(test_sources: list[str]) -> list[str]:
    """The modules imported before any student code: those the test cells import
    (``robotsense`` modules, ``from robotsense import sensors`` included) and numpy's.

    Whatever those modules import is loaded with them and watched too; a module that only
    a student cell imports later is not what any test compares with.
    """
    found = list(_ALWAYS)
    for source in test_sources:
        for module, names in _FROM.findall(source):
            found.append(module)
            found += [f"{module}.{n.strip()}" for n in names.split(",") if n.strip()]
        found += _IMPORT.findall(source)
    return list(dict.fromkeys(found))


def _imports(modules: list[str]) -> str:
    """Code importing each module that exists (a name may be a function, not a module)."""
    lines = ["import importlib as _course_importlib"]
    for m in modules:
        lines.append(
            f"try:\n    _course_importlib.import_module({m!r})\nexcept ImportError:\n    pass"
        )
    lines.append("del _course_importlib")
    return "\n".join(lines)


@contextlib.contextmanager
def _timed(phase: str):
    """Add the wall time of the block to ``TIMINGS[phase]``."""
    start = time.perf_counter()
    try:
        yield
    finally:
        TIMINGS[phase] = TIMINGS.get(phase, 0.0) + time.perf_counter() - start


def _error(ename: str, evalue: str) -> NotebookNode:
    return NotebookNode(
        output_type="error", ename=ename, evalue=evalue, traceback=[f"{ename}: {evalue}"]
    )


def _expression(reply: dict, name: str) -> Any:
    """The value of the user expression ``name`` in an execute reply (a Python literal), or
    None when the reply has none."""
    content = reply.get("content", {})
    value = content.get("user_expressions", {}).get(name) if content.get("status") == "ok" else None
    if not isinstance(value, dict) or value.get("status") != "ok":
        return None
    try:
        return ast.literal_eval(str(value.get("data", {}).get("text/plain", "")))
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        return None


def _cell_name(cell: NotebookNode, index: int) -> str:
    grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
    return f"cell {index + 1} ({grade_id})" if grade_id else f"cell {index + 1}"


#: The kernel started for the next notebook (:meth:`GuardedExecute._start_spare`):
#: (key, kernel manager, its folder), or None.
_SPARE: tuple | None = None
#: Kernels this process started so far: a slot's kernels alternate between two user ids.
_STARTED = [0]
_MODES: dict[str, str] = {}


def _mode(requested: str) -> str:
    """:func:`.sandbox.choose_mode`, probed once per process."""
    if requested not in _MODES:
        _MODES[requested] = choose_mode(requested)
    return _MODES[requested]


def _remove_dir(kernel_dir: Path) -> None:
    """Remove a kernel's folder (its ipc folder opened first) and its settings file."""
    with contextlib.suppress(OSError):
        (kernel_dir / "ipc").chmod(0o755)  # a folder without write permission: not emptied
    shutil.rmtree(kernel_dir, ignore_errors=True)
    Path(f"{kernel_dir}.json").unlink(missing_ok=True)


def _take_spare(key: str):
    """The spare kernel (manager, folder) if it was started for the same settings and its
    process still runs; else None (a spare that does not fit is discarded)."""
    global _SPARE
    spare, _SPARE = _SPARE, None
    if spare is None:
        return None
    spare_key, km, kernel_dir = spare
    try:
        alive = spare_key == key and run_sync(km.is_alive)()
    except Exception:  # noqa: BLE001
        alive = False
    if alive:
        return km, kernel_dir
    _SPARE = spare
    _discard_spare()
    return None


def _discard_spare() -> None:
    """Kill the spare kernel, if any, and remove its folder (also at the worker's exit)."""
    global _SPARE
    spare, _SPARE = _SPARE, None
    if spare is not None:
        _key, km, kernel_dir = spare
        with contextlib.suppress(Exception):
            run_sync(km.shutdown_kernel)(now=True)
        _remove_dir(kernel_dir)


atexit.register(_discard_spare)


class SandboxedKernelManager(AsyncKernelManager):
    """A kernel manager whose kernel is started by :mod:`.kernel` (set up by GuardedExecute)."""

    async def _async_wait(self, pollinterval: float = 0.1) -> None:
        # jupyter_client's wait for a killed kernel to exit looks every 0.1 s, and a killed
        # kernel is gone within milliseconds: 0.1 s lost per notebook, a tenth of a cheap
        # notebook's grading. Its callers bound the wait with their own timeout.
        await super()._async_wait(pollinterval=min(pollinterval, 0.005))


class GuardedExecute(Execute):
    """nbgrader's Execute with a sandboxed kernel, per-cell limits and a tampering probe."""

    sandbox = Unicode("auto", help="'auto', 'bwrap' or 'limits' (see .sandbox)").tag(config=True)
    scratch = Unicode("", help="folder for the kernels' own folders (default: a temp dir)").tag(
        config=True
    )
    slot = Integer(0, help="job slot: the kernels' user ids as root (sandbox.kernel_uid)").tag(
        config=True
    )
    limits = Dict({}, help="keyword arguments of sandbox.Limits").tag(config=True)
    probe_timeout = Integer(60, help="seconds to wait for the tampering probe").tag(config=True)
    trusted = Bool(
        True, help="run the test cells in the trusted process (robotsense.course.trusted)"
    ).tag(config=True)
    notebook_output_bytes = Integer(
        16 * 2**20, help="output the kernel may send over all cells of one notebook"
    ).tag(config=True)
    lint = Bool(
        True, help="refuse notebooks whose code breaks a rule of robotsense.course.lint"
    ).tag(config=True)
    restarts = Integer(
        3, help="kernels restarted per notebook after one did not stop at the time limit"
    ).tag(config=True)
    spare = Bool(
        False,
        help="while each notebook runs, start the next notebook's kernel (the grading "
        "worker: one notebook after another in one process)",
    ).tag(config=True)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("kernel_manager_class", SandboxedKernelManager)
        # the kernel is thrown away after its notebook: killed (with its sandbox), not asked
        # to shut down and waited for
        kwargs.setdefault("shutdown_kernel", "immediate")
        super().__init__(*args, **kwargs)

    # ----------------------------------------------------------------- the kernel
    def create_kernel_manager(self):  # noqa: D102 - nbclient's hook
        self._limits = Limits(**self.limits)
        tests = [c.source for c in self.nb.cells if c.cell_type == "code" and is_test_cell(c)]
        self._preload = modules_to_watch(tests)
        self._library: list[str] | None = None
        if self.trusted:
            self._preload.append("robotsense.course.driver")
            self._library = self._student_library()
        self._adopted = False
        spare = _take_spare(self._kernel_key())
        if spare is not None:  # started after the last notebook, no code run in it yet
            self.km, self._kernel_dir = spare
            self._adopted = True
            return self.km
        self.km, self._kernel_dir = self._new_kernel_manager(self._preload)
        return self.km

    def _kernel_key(self) -> str:
        """What a kernel started for one notebook must share with the next to serve it."""
        return json.dumps(
            [self._limits.as_dict(), _mode(self.sandbox), self.slot, self.scratch, self._library]
        )

    def _student_library(self) -> list[str]:
        """``[copy, package]``: the library the kernel imports instead of the package's own
        folder, without the answers to this notebook's graded tasks (:mod:`.redact`). The
        graded names come from the test cells, which nbgrader restored from the release."""
        from .lint import graded_names
        from .redact import package_dir, student_library

        base = Path(self.scratch or tempfile.gettempdir())
        tests = [c for c in self.nb.cells if c.cell_type == "code" and is_test_cell(c)]
        with _timed("student library"):
            copy = student_library(graded_names(tests), base)
        return [str(copy), str(package_dir())]

    def _new_kernel_manager(self, preload: list[str]):
        """A kernel manager for a new sandboxed kernel in a new folder: (manager, folder)."""
        mode = _mode(self.sandbox)
        base = Path(self.scratch or tempfile.gettempdir())
        base.mkdir(parents=True, exist_ok=True)
        kernel_dir = Path(tempfile.mkdtemp(prefix="kernel-", dir=base))
        kernel_dir.chmod(0o755)
        for sub in ("home", "work", "ipc", "tmp"):
            (kernel_dir / sub).mkdir()
        settings = {
            "kernel_dir": str(kernel_dir),
            "limits": self._limits.as_dict(),
            "uid": kernel_uid(self.slot, _STARTED[0]),
            "python": sys.executable,
            "path": os.pathsep.join([str(Path(sys.executable).parent), "/usr/bin", "/bin"]),
            "mode": mode,
            "binds": python_binds(),
            "library": self._library,
            "preload": list(preload),
        }
        _STARTED[0] += 1
        settings_file = base / f"{kernel_dir.name}.json"
        settings_file.write_text(json.dumps(settings))
        km = self.kernel_manager_class(
            config=self.config, transport="ipc", ip=str(kernel_dir / "ipc" / "kernel")
        )
        km._kernel_spec = KernelSpec(
            argv=[
                sys.executable,
                "-m",
                "robotsense.course.kernel",
                str(settings_file),
                "-f",
                "{connection_file}",
            ],
            display_name="Python 3 (course sandbox)",
            language="python",
            interrupt_mode="message",
        )
        km.kernel_name = "python3"
        return km, kernel_dir

    def _start_spare(self) -> None:
        """Start the kernel of the next notebook now (``spare``), as soon as this notebook's
        kernel is ready: it boots while this notebook runs and nbgrader begins the next. A
        new process in a new folder, as the slot's other user (:func:`.sandbox.kernel_uid`),
        in which no code but the imports of ``preload`` runs before its notebook's cells."""
        global _SPARE
        _discard_spare()
        try:
            km, kernel_dir = self._new_kernel_manager(getattr(self, "_preload", []))
        except Exception:  # noqa: BLE001 - no spare: the next notebook starts its own
            return
        extra = list(self.extra_arguments)
        if self.ipython_hist_file and not any(
            a.startswith("--HistoryManager.hist_file") for a in extra
        ):
            extra.append(f"--HistoryManager.hist_file={self.ipython_hist_file}")
        try:
            with _timed("kernel: next one started"):
                run_sync(km.start_kernel)(extra_arguments=extra)
        except Exception:  # noqa: BLE001
            _remove_dir(kernel_dir)
            return
        _SPARE = (self._kernel_key(), km, kernel_dir)

    def start_new_kernel(self, **kwargs: Any) -> None:  # noqa: D102 - nbclient's, timed
        with _timed("kernel: process start"):
            run_sync(self.async_start_new_kernel)(**kwargs)

    def start_new_kernel_client(self):  # noqa: D102 - nbclient's, timed
        with _timed("kernel: until ready"):
            kc = self._ready_client()
        if self.spare:  # the next notebook's kernel boots while this notebook runs
            self._start_spare()
        return kc

    def _ready_client(self):
        if self._adopted:
            self._adopted = False
            try:
                return run_sync(self.async_start_new_kernel_client)()
            except Exception:  # noqa: BLE001 - the spare did not come up: a new kernel
                with contextlib.suppress(Exception):
                    run_sync(self.km.shutdown_kernel)(now=True)
                self._remove_kernel_dir()
                self.km, self._kernel_dir = self._new_kernel_manager(self._preload)
                run_sync(self.async_start_new_kernel)()
        return run_sync(self.async_start_new_kernel_client)()

    def _cleanup_kernel(self) -> None:  # noqa: D102 - nbclient's, timed
        with _timed("kernel: shutdown"):
            run_sync(self._async_cleanup_kernel)()

    def _remove_kernel_dir(self) -> None:
        kernel_dir = getattr(self, "_kernel_dir", None)
        if kernel_dir is not None:
            _remove_dir(kernel_dir)

    # ------------------------------------------------------------------ the run
    def preprocess(self, nb, resources=None, km=None):  # noqa: D102 - nbconvert's API
        self._dead: str | None = None
        self._tampered: str | None = None
        self._baseline: dict | None = None
        self._nb_bytes = 0
        self._student_sources: list[str] = []
        self._sent_sources = 0
        self._restarted = 0
        self._lane: str | None = None  # the msg_id of the open lane's execution
        self._lane_digest: int | None = None  # the tripwire's digest its reply carried
        self._lane_prefix = ""  # what the lane's prompts start with (a new tag per lane)
        with _timed("lint"):
            self._refused, self._unread = self._lint(nb) if self.lint else (None, False)
        if self.trusted:
            with _timed("trusted: begin"):
                self._helper().begin()
        try:
            with _timed("execute (all)"):
                nb, resources = super().preprocess(nb, resources, km)
            if self._refused is not None:
                for cell in nb.cells:  # a NotRun cell scores 0 and says why already
                    if cell.cell_type != "code" or not is_test_cell(cell):
                        continue
                    if not any(o.get("ename") == "NotRun" for o in cell.outputs):
                        cell.outputs.insert(0, _error("Tampering", self._refused))
            return nb, resources
        finally:
            self._remove_kernel_dir()
            if self.spare and _SPARE is None:  # none started while this notebook ran
                self._start_spare()
            if self._tampered is not None and self.trusted:
                NOTES.append(
                    f"[course] tripwire: {self._tampered} (the tests ran outside the "
                    "notebook's kernel: no grade depends on this)"
                )

    # ------------------------------------------------------------------ the lint
    @staticmethod
    def _lint(nb) -> tuple[str | None, bool]:
        """The ``Tampering`` text when the student's cells break a rule of :mod:`.lint`
        (every test cell then gets it as its first output: 0 points), else None; and
        whether the cells were refused unread (``too-large``: nothing else parses them)."""
        from .lint import lint_cells, refusal

        # the test and locked cells, restored by nbgrader, are the instructor's: a copy of
        # one that a student kept as plain code is not the student's code either
        instructor = [
            c.source
            for c in nb.cells
            if c.cell_type == "code"
            and (is_test_cell(c) or c.metadata.get("nbgrader", {}).get("locked"))
            and not c.metadata.get("nbgrader", {}).get("solution")
        ]
        try:
            findings = lint_cells(nb.cells, release_sources=instructor)
        except Exception as exc:  # noqa: BLE001 - a fault of the lint is not the student's
            NOTES.append(f"[course] the static check could not read the notebook ({exc!r})")
            return None, False
        if not findings:
            return None, False
        text = refusal(findings)
        NOTES.append(f"[course] refused (Tampering): {text}")
        return text, any(f.rule == "too-large" for f in findings)

    # ------------------------------------------------------------------ restart
    def _restart(self, skip_last: bool = False) -> str | None:
        """A fresh kernel in which the student's cells so far ran again (not the test
        cells, nothing recorded); None when it worked, else why not (the kernel is gone).

        Used when a kernel did not stop at the time limit: the cell that hung scores 0,
        the later cells run in the new kernel. ``skip_last``: the hung cell is the last
        student cell, not run again.
        """
        if self._restarted >= self.restarts:
            return f"it was restarted {self._restarted} time(s) already"
        self._restarted += 1
        self._lane, self._lane_digest = None, None
        if skip_last and self._student_sources:
            self._student_sources.pop()
        with contextlib.suppress(Exception):
            run_sync(self.km.shutdown_kernel)(now=True, restart=True)
        with contextlib.suppress(Exception):
            self.kc.stop_channels()
        self._seal_ipc(False)
        try:
            run_sync(self.async_start_new_kernel)()
            run_sync(self.async_start_new_kernel_client)()
            self._baseline = None
            self._start_probe()
            if self._baseline is None:
                return "the new kernel did not answer the probe"
            limit = self.timeout if self.timeout and self.timeout > 0 else 3600
            for number, source in enumerate(self._student_sources):
                if not run_sync(self._replay)(source, time.monotonic() + limit):
                    with contextlib.suppress(Exception):
                        run_sync(self.km.shutdown_kernel)(now=True)
                    return f"the student's code cell {number + 1} did not finish in the new kernel"
        except Exception as exc:  # noqa: BLE001 - the restart failed: the old outcome
            with contextlib.suppress(Exception):
                run_sync(self.km.shutdown_kernel)(now=True)
            return f"the new kernel failed ({type(exc).__name__})"
        return None

    async def _replay(self, source: str, deadline: float) -> bool:
        """Run one student cell again in the new kernel; whether it finished in time."""
        msg_id = self.kc.execute(source, silent=True, store_history=True)
        while time.monotonic() < deadline:
            try:
                msg = await ensure_async(self.kc.shell_channel.get_msg(timeout=1))
            except Exception:  # noqa: BLE001 - queue.Empty: still running
                if not await ensure_async(self.km.is_alive()):
                    return False
                continue
            if msg.get("parent_header", {}).get("msg_id") == msg_id:
                return True
        return False

    # ------------------------------------------------------------ trusted test cells
    def _helper(self):
        global _TRUSTED
        if _TRUSTED is None:
            from .trusted import TrustedProcess

            base = Path(self.scratch or tempfile.gettempdir())
            _TRUSTED = TrustedProcess(base / f"trusted-{os.getpid()}.log")
        return _TRUSTED

    def _run_trusted(self, cell: NotebookNode, index: int) -> None:
        """Run a test cell in the trusted process; its outputs become the cell's."""
        limit = self.timeout if self.timeout and self.timeout > 0 else 3600
        deadline = time.monotonic() + limit
        new = self._student_sources[self._sent_sources :]
        self._sent_sources = len(self._student_sources)
        if self._unread:
            new = []  # refused unread (lint.MAX_CODE_BYTES): the trusted side parses none
        outputs, gone = self._helper().run_test(
            cell.source,
            index,
            _cell_name(cell, index),
            new,
            self._ask_kernel,
            deadline,
            f"this cell ran longer than {limit} s and was stopped",
        )
        closed = self._close_lane()
        gone = gone if gone is not None or closed is None else closed
        cell.outputs = [from_dict(o) for o in outputs]
        cell.execution_count = None
        for o in cell.outputs:
            self._nb_bytes += len(json.dumps(o, default=str))
        if gone is not None and gone.startswith(_STUCK):
            why = self._restart()
            if why is None:
                cell.outputs.append(
                    _error(
                        "KernelRestarted",
                        "the notebook's function did not stop when interrupted at the time "
                        "limit; a new kernel ran the student's cells again for the next "
                        "cells",
                    )
                )
                return
            gone = f"{gone}; no new kernel: {why}"
        if gone is not None:
            self._dead = f"the kernel died earlier, in {_cell_name(cell, index)} ({gone})"

    def _ask_kernel(self, request: str, deadline: float, on_callback) -> dict:
        """One request to the kernel's driver; see :meth:`.trusted.TrustedProcess.run_test`.

        The requests of a test cell go through one lane (:func:`.driver.lane`), opened at
        the first and closed when the cell ends (:meth:`_close_lane`)."""
        TIMINGS["kernel requests (count)"] = TIMINGS.get("kernel requests (count)", 0.0) + 1
        try:
            with _timed("kernel requests"):
                result = run_sync(self._async_ask)(request, deadline, on_callback)
        except DeadKernelError:
            self._lane = None
            return {"dead": self._death_reason()}
        if result.get("stuck"):
            self._lane = None
            with contextlib.suppress(Exception):
                run_sync(self.km.shutdown_kernel)(now=True, restart=True)
        return result

    async def _async_ask(self, request: str, deadline: float, on_callback) -> dict:
        from .driver import CALLBACK, LANE

        pending: str | None = None  # sent at the first prompt of a lane opened now
        if self._lane is None:
            tag = secrets.token_hex(8)
            self._lane_prefix = f"{LANE}{tag} "
            # the tripwire's digest comes back with the lane's reply (see _probe_after)
            self._lane = self.kc.execute(
                _LANE.format(tag),
                silent=True,
                store_history=False,
                allow_stdin=True,
                user_expressions={"digest": _DIGEST},
            )
            pending = request
        else:
            self.kc.input(request)
        msg_id = self._lane
        shell, stdin, poller = self._shell_and_stdin()
        interrupted: float | None = None
        while True:
            now = time.monotonic()
            if interrupted is None and now >= deadline:
                with contextlib.suppress(Exception):
                    await ensure_async(self.km.interrupt_kernel())
                interrupted = now
            if interrupted is not None and now >= interrupted + _GRACE:
                return {"stuck": _STUCK}
            end = deadline if interrupted is None else interrupted + _GRACE
            events = dict(await poller.poll(timeout=int(1000 * min(max(end - now, 0.0), 1.0))))
            if not events:
                if not await ensure_async(self.km.is_alive()):
                    raise DeadKernelError("Kernel died")
                await asyncio.sleep(0)
                continue
            if stdin.socket in events:
                msg = await stdin.get_msg(timeout=0)
                if (
                    msg.get("parent_header", {}).get("msg_id") == msg_id
                    and msg.get("msg_type") == "input_request"
                ):
                    prompt = str(msg.get("content", {}).get("prompt", ""))
                    if prompt.startswith(self._lane_prefix) and pending is not None:
                        self.kc.input(pending)  # the lane is open: its first request
                        pending = None
                    elif prompt.startswith(self._lane_prefix):
                        answer = prompt[len(self._lane_prefix) :]
                        return {"timeout": True} if interrupted else {"answer": answer}
                    else:
                        value = ""
                        if interrupted is None and prompt.startswith(CALLBACK):
                            value = on_callback(prompt[len(CALLBACK) :])
                        self.kc.input(value)
            if shell.socket in events:
                msg = await shell.get_msg(timeout=0)
                if msg.get("parent_header", {}).get("msg_id") == msg_id:
                    break  # the lane ended before it answered
        self._lane = None
        if interrupted is not None:
            return {"timeout": True}
        content = msg.get("content", {})
        why = content.get("ename") or "no answer"
        return {"error": str(why)[:200]}

    def _close_lane(self) -> str | None:
        """End the test cell's lane (if one is open): None, or why the kernel is stuck (it
        did not finish the lane's execution in :data:`_GRACE` seconds)."""
        msg_id, self._lane = self._lane, None
        if msg_id is None:
            return None
        try:
            self.kc.input("")
            with _timed("kernel requests"):
                reply = run_sync(self._lane_end)(msg_id, time.monotonic() + _GRACE)
        except DeadKernelError:
            return None  # the next cell finds the kernel dead
        if reply is not None:
            self._lane_digest = _expression(reply, "digest")
            return None
        with contextlib.suppress(Exception):
            run_sync(self.km.shutdown_kernel)(now=True, restart=True)
        return _STUCK

    def _shell_and_stdin(self):
        """The kernel's shell and stdin channels and a poller of both (for the lane)."""
        import zmq
        import zmq.asyncio

        shell, stdin = self.kc.shell_channel, self.kc.stdin_channel
        poller = zmq.asyncio.Poller()
        poller.register(shell.socket, zmq.POLLIN)
        poller.register(stdin.socket, zmq.POLLIN)
        return shell, stdin, poller

    async def _lane_end(self, msg_id: str, deadline: float) -> dict | None:
        """The reply of the lane's execution (None if none came by ``deadline``); a prompt
        asked meanwhile gets ""."""
        shell, stdin, poller = self._shell_and_stdin()
        while (left := deadline - time.monotonic()) > 0:
            events = dict(await poller.poll(timeout=int(1000 * min(left, 1.0))))
            if not events:
                if not await ensure_async(self.km.is_alive()):
                    raise DeadKernelError("Kernel died")
                continue
            if stdin.socket in events:
                msg = await stdin.get_msg(timeout=0)
                if msg.get("parent_header", {}).get("msg_id") == msg_id:
                    self.kc.input("")
            if shell.socket in events:
                msg = await shell.get_msg(timeout=0)
                if msg.get("parent_header", {}).get("msg_id") == msg_id:
                    return msg
        return None

    def _not_run(self, cell: NotebookNode, index: int, why: str) -> None:
        cell.outputs = [_error("NotRun", f"{_cell_name(cell, index)} was not run: {why}")]
        cell.execution_count = None

    def _probe(self, expression: str = _PROBE):
        """What the probe reports (the identities, or their digest with ``_DIGEST``), or None
        when the kernel did not answer."""
        try:
            msg_id = self.kc.execute(
                "", silent=True, store_history=False, user_expressions={"ids": expression}
            )
            reply = self.wait_for_reply(msg_id)
        except DeadKernelError:
            raise
        except Exception:  # noqa: BLE001 - a timeout or a garbled reply: no answer
            return None
        return _expression(reply, "ids") if reply else None

    def _changes(self, now: dict | None) -> list[str]:
        if now is None:
            return ["the kernel did not answer the probe"]
        changed = []
        for module, names in (self._baseline or {}).items():
            if module == "<shell instance>":
                extra = sorted(set(now.get(module, [])) - set(names))
                changed += [f"the shell's {n}" for n in extra]
                continue
            current = now.get(module, {})
            for name, ident in names.items():
                if current.get(name) != ident:
                    changed.append(f"{module}.{name}" if module[0] != "<" else f"shell {name}")
        return changed

    def _seal_ipc(self, sealed: bool) -> None:
        """Make ``kernel_dir/ipc`` read-only once the kernel has made its sockets there.

        It is the one folder of the grader's disk the kernel may write in (the rest of its
        writable space is the sandbox's size-limited tmpfs); the kernel's user owns it but
        has no capability to override 0555, and the static check refuses ``os``. Opened
        again (0755) before a restarted kernel makes new sockets.
        """
        kernel_dir = getattr(self, "_kernel_dir", None)
        if kernel_dir is not None:
            with contextlib.suppress(OSError):
                (kernel_dir / "ipc").chmod(0o555 if sealed else 0o755)

    def _start_probe(self) -> None:
        self._seal_ipc(True)  # the kernel is up: its sockets exist
        tests = [c.source for c in self.nb.cells if c.cell_type == "code" and is_test_cell(c)]
        modules = modules_to_watch(tests)
        if self.trusted:  # the kernel's side of the trusted test cells, before student code
            modules.append("robotsense.course.driver")
        code = _imports(modules)
        msg_id = self.kc.execute(code, silent=True, store_history=False)
        self.wait_for_reply(msg_id)
        self._baseline = self._probe()
        self._digest = self._probe(_DIGEST)
        if not isinstance(self._digest, int):
            self._baseline = None

    def preprocess_cell(self, cell, resources, index):  # noqa: D102 - nbconvert's API
        if cell.cell_type != "code":
            return cell, resources
        if self._baseline is None and self._dead is None:
            # before any student code: a failure here is the sandbox's, not the student's
            with _timed("kernel: imports and probe"):
                self._start_probe()
            if self._baseline is None:
                raise RuntimeError("the sandboxed kernel did not answer the first probe")
        if self._dead is not None:
            self._not_run(cell, index, self._dead)
            return cell, resources
        self._cell_bytes = 0
        self._cut = False
        self._nb_cut = False
        test = is_test_cell(cell)
        if test and self.trusted:
            with _timed("test cells (trusted)"):
                self._run_trusted(cell, index)
            if self._dead is not None:
                return cell, resources
        else:
            cell, ran = self._run_in_kernel(cell, index, test)
            if not ran:
                return cell, resources
            self._tidy_outputs(cell, test)
        self._probe_after(cell, index, test)
        return cell, resources

    def _run_in_kernel(self, cell: NotebookNode, index: int, test: bool):
        """Run ``cell`` in the student's kernel: ``(cell, True)``, or ``(cell, False)``
        when the kernel died or was stopped (the cell's outputs say so)."""
        if not test:
            self._student_sources.append(cell.source)
        try:
            # test cells stay out of IPython's history (In, _ih): a later cell cannot
            # print them
            with _timed("student cells" if not test else "test cells (kernel)"):
                cell = self.execute_cell(cell, index, store_history=not test)
        except DeadKernelError:
            why = self._death_reason()
            cell.outputs.append(
                _error("KernelDied", f"the kernel died while running this cell ({why})")
            )
            self._dead = f"the kernel died earlier, in {_cell_name(cell, index)} ({why})"
            return cell, False
        except CellTimeoutError:  # over the limit, and it did not stop when interrupted
            cell.outputs = [o for o in cell.outputs if o.get("ename") != "CellTimeoutError"]
            refused = self._restart(skip_last=not test)
            after = (
                "a new kernel ran the student's other cells again for the next cells"
                if refused is None
                else f"the kernel was stopped (no new kernel: {refused})"
            )
            cell.outputs.append(
                _error(
                    "CellTimeout",
                    f"this cell ran longer than {self.timeout} s and did not stop when "
                    f"interrupted; {after}",
                )
            )
            if refused is not None:
                self._dead = f"the kernel was stopped in {_cell_name(cell, index)} (time limit)"
            return cell, False
        return cell, True

    def _tidy_outputs(self, cell: NotebookNode, test: bool) -> None:
        """A kernel-run cell's outputs as nbgrader must read them: no value in a test cell,
        errors first, a line where output was cut, the grader's own timeout error."""
        if test:
            # nbgrader gives partial credit for a test cell's value and stops reading at
            # it, even before an error; the course's checkers return nothing, so a value
            # in a test cell can only come from a student's hook: drop it, errors first
            outs = [o for o in cell.outputs if o.get("output_type") != "execute_result"]
            cell.outputs = [o for o in outs if o.get("output_type") == "error"] + [
                o for o in outs if o.get("output_type") != "error"
            ]
        if self._cut or self._nb_cut:
            what = (
                f"this cell sent more than {self._limits.output_bytes} bytes of output"
                if self._cut
                else f"this notebook sent more than {self.notebook_output_bytes} bytes "
                "of output in all"
            )
            cell.outputs.append(
                NotebookNode(
                    output_type="stream",
                    name="stdout",
                    text=f"\n[course] output cut: {what}\n",
                )
            )
        if any(o.get("ename") == "CellTimeoutError" for o in cell.outputs):
            cell.outputs = [o for o in cell.outputs if o.get("ename") != "CellTimeoutError"]
            cell.outputs.append(
                _error("CellTimeout", f"this cell ran longer than {self.timeout} s and was stopped")
            )

    def _probe_after(self, cell: NotebookNode, index: int, test: bool) -> None:
        """The tripwire after a cell: what the student's code replaced (a note, and in the
        untrusted mode a Tampering error in later test cells), or a kernel gone silent."""
        lane, self._lane_digest = self._lane_digest, None
        try:
            with _timed("probe after cells"):
                # after a test cell, the digest its lane's reply carried (the same
                # expression, evaluated when the lane ended); else one more request
                digest = lane if test and lane is not None else self._probe(_DIGEST)
                changes = [] if digest == self._digest else self._changes(self._probe())
        except DeadKernelError:
            self._dead = f"the kernel died after {_cell_name(cell, index)}"
            return
        if changes and self._tampered is None:
            if changes == ["the kernel did not answer the probe"]:
                self._dead = f"the kernel stopped answering after {_cell_name(cell, index)}"
                return
            more = f" and {len(changes) - 5} more" if len(changes) > 5 else ""
            shown = ", ".join(changes[:5]) + more
            self._tampered = f"{_cell_name(cell, index)} replaced {shown}"
        if self._tampered is not None and test and not self.trusted:
            cell.outputs.append(
                _error(
                    "Tampering",
                    f"{self._tampered}; the tests that run after that cannot be trusted "
                    "and score 0",
                )
            )

    def _death_reason(self) -> str:
        try:
            provisioner = self.km.provisioner
            code = provisioner.process.poll() if provisioner and provisioner.process else None
        except Exception:  # noqa: BLE001 - best effort
            code = None
        if code is None:
            return "no exit status"
        import signal

        number = -code if code < 0 else code - 128 if code > 128 else 0
        if number:  # bwrap passes a signal on as the exit status 128 + signal
            try:
                return f"killed by {signal.Signals(number).name}"
            except ValueError:
                return f"killed by signal {number}"
        return f"exit status {code}"

    # ------------------------------------------------------------------ output cap
    def output(self, outs, msg, display_id, cell_index):  # noqa: D102 - nbclient's hook
        size = len(json.dumps(msg.get("content", {}), default=str))
        self._cell_bytes = getattr(self, "_cell_bytes", 0) + size
        self._nb_bytes = getattr(self, "_nb_bytes", 0) + size
        if msg.get("msg_type") == "error" and size > self._limits.output_bytes:
            content = dict(msg.get("content", {}))
            content["traceback"] = [f"{content.get('ename', 'Error')}: (traceback cut)"]
            content["evalue"] = str(content.get("evalue", ""))[:10000]
            msg = {**msg, "content": content}
        if msg.get("msg_type") != "error":  # an error is never dropped: it scores the cell
            if self._cell_bytes > self._limits.output_bytes:
                self._cut = True
                return None
            if self._nb_bytes > self.notebook_output_bytes:
                self._nb_cut = True
                return None
        return super().output(outs, msg, display_id, cell_index)
