"""Autograde a class: job slots, each a worker process on a scratch course, one writer.

The parent (:func:`autograde_each`, run by ``course grade``) keeps ``jobs`` slots. Each slot
has a scratch course of its own (a temporary folder that only its user can read) with a
scratch SQLite gradebook holding just the assignment (:func:`.sync.clone_assignment`) and
one worker process, ``python -m robotsense.course.autograde SETTINGS``, which imports
nbgrader once and runs nbgrader's own autograde (``force``) for each student the parent
sends it, with :class:`.execute.GuardedExecute` in place of nbgrader's Execute (the kernel
in the sandbox, per-cell limits, the test cells in a trusted process of :mod:`.trusted`,
the tampering probe as a tripwire whose notes come back with the result).

For each student the parent

1. writes a clean copy of the hand-in into the slot's scratch ``submitted/`` with
   :func:`.intake.intake` (the course's ``submitted/`` is only read);
2. sends the student's id to the slot's worker and waits for its result line, at most
   ``timeout`` seconds (then the worker, its kernel and everything they started are
   killed, the student is reported as not graded and a new worker takes the next student);
3. under one lock, copies the graded submission into the course's gradebook
   (:func:`.sync.copy_submission`, one transaction) and moves the autograded notebooks
   into ``autograded/<student>/<assignment>/`` (a new folder renamed into place);
4. empties the scratch folders of that student.

A run killed at any moment leaves each student either graded completely or as before; a
second run grades everybody again from scratch and gives the same gradebook.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import types
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from .intake import intake
from .layout import Course, NbgraderResult, start_captured

MARK = "@@course-autograde-result "
#: Environment variable naming a file to which each slot appends, per student, one JSON line
#: of the seconds spent in each phase (``scripts/bench_grading.py`` reads it).
TIMINGS_ENV = "COURSE_GRADE_TIMINGS"
READY = "@@course-autograde-ready"
#: The worker's command line after ``python -c``: ``rfc3987_syntax``, which jsonschema (under
#: nbformat) imports if it is installed, compiles 38 grammars when imported, seconds of CPU
#: for the "iri" string formats that no notebook schema uses; the worker runs without it.
WORKER_BOOT = (
    "import sys; sys.modules.setdefault('rfc3987_syntax', None); "
    "from robotsense.course.autograde import _worker; sys.exit(_worker(sys.argv[1]))"
)
#: Seconds a worker may take to import nbgrader and read the configuration.
STARTUP_LIMIT = 600.0

#: nbgrader's autograde steps after execution, as in nbgrader 0.9.6, behind GuardedExecute.
AUTOGRADE_PREPROCESSORS = [
    "robotsense.course.execute.GuardedExecute",
    "nbgrader.preprocessors.IgnorePattern",
    "nbconvert.preprocessors.ClearMetadataPreprocessor",
    "nbgrader.preprocessors.LimitOutput",
    "nbgrader.preprocessors.SaveAutoGrades",
    "nbgrader.preprocessors.AssignLatePenalties",
    "nbgrader.preprocessors.CheckCellMetadata",
]


class WorkerError(Exception):
    """The worker could not start (it ended before it was ready); carries its log."""


@dataclass
class GradeOptions:
    """How ``course grade`` runs: see ``course grade --help``."""

    timeout: float | None = 900.0
    cell_timeout: int | None = None  # None: nbgrader's Execute.timeout of the config
    jobs: int = 1
    sandbox: str = "auto"
    limits: dict = field(default_factory=dict)
    trusted: bool = True  # test cells in the trusted process (False: in the kernel, as before)
    cluster: str | None = None  # a Dask scheduler's address: grade there (.cluster)

    def __post_init__(self) -> None:
        if not isinstance(self.jobs, int) or self.jobs < 1:
            raise ValueError(f"jobs must be a whole number >= 1, got {self.jobs!r}")
        if self.cell_timeout is not None and self.cell_timeout < 1:
            raise ValueError(f"cell_timeout must be >= 1 second, got {self.cell_timeout!r}")
        if self.timeout is not None and self.timeout <= 0:
            raise ValueError(f"timeout must be > 0 seconds, got {self.timeout!r}")


# ----------------------------------------------------------------------- the worker
def _die_with_parent() -> None:
    """Linux: get SIGKILL when the parent ``course grade`` dies (e.g. is killed itself)."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the parent died before prctl
            os._exit(1)


def _once_per_job() -> None:
    """What nbgrader would do again for every notebook, done once for the worker's life.

    * ``jsonschema.validate``, which nbgrader's metadata check calls for every cell, checks
      the schema against its meta-schema and builds a validator each time; here each
      schema is checked once and its validator kept (the same errors are raised: the best
      match of the validator's errors, as ``jsonschema.validate`` does).
    * The scratch gradebook is a throw-away copy (the parent copies each result into the
      course's gradebook in one transaction): its SQLite connections do not wait for the
      disk at each commit (``synchronous=OFF``).
    """
    import jsonschema
    from nbgrader.nbgraderformat import common
    from sqlalchemy import event
    from sqlalchemy.engine import Engine

    validators: dict[int, tuple] = {}

    def validate(instance, schema, *args, **kwargs):
        if args or kwargs:
            return jsonschema.validate(instance, schema, *args, **kwargs)
        entry = validators.get(id(schema))
        if entry is None or entry[0] is not schema:
            cls = jsonschema.validators.validator_for(schema)
            cls.check_schema(schema)
            entry = validators[id(schema)] = (schema, cls(schema))
        error = jsonschema.exceptions.best_match(entry[1].iter_errors(instance))
        if error is not None:
            raise error
        return None

    common.jsonschema = types.SimpleNamespace(validate=validate)

    @event.listens_for(Engine, "connect")
    def _no_sync(connection, _record) -> None:
        if type(connection).__module__.startswith("sqlite3"):
            cursor = connection.cursor()
            cursor.execute("PRAGMA synchronous=OFF")
            cursor.close()


def _worker(settings_file: str) -> int:
    _die_with_parent()
    settings = json.loads(Path(settings_file).read_text())
    helper = None
    if settings.get("trusted", True):  # it imports the library while nbgrader is imported here
        from .trusted import TrustedProcess

        helper = TrustedProcess(Path(settings["kernels"]) / f"trusted-{os.getpid()}.log")
        with contextlib.suppress(Exception):
            helper.launch()
    from nbgrader.apps import NbGraderAPI
    from nbgrader.coursedir import CourseDirectory

    _once_per_job()
    config = Course(settings["root"]).config
    scratch = settings["scratch_course"]
    config.CourseDirectory.root = scratch
    config.CourseDirectory.db_url = "sqlite:///" + os.path.join(scratch, "gradebook.db")
    config.Autograde.autograde_preprocessors = AUTOGRADE_PREPROCESSORS
    config.GuardedExecute.scratch = settings["kernels"]
    config.GuardedExecute.slot = settings["slot"]
    config.GuardedExecute.sandbox = settings["sandbox"]
    config.GuardedExecute.limits = settings["limits"]
    config.GuardedExecute.trusted = bool(settings.get("trusted", True))
    config.GuardedExecute.spare = True  # one notebook after another: the next kernel boots early
    if settings.get("cell_timeout"):
        config.Execute.timeout = int(settings["cell_timeout"])
    os.chdir(scratch)
    coursedir = CourseDirectory(config=config, root=scratch)
    api = NbGraderAPI(coursedir=coursedir, config=config)
    assignment = settings["assignment"]
    sys.stdout.write(READY + "\n")
    sys.stdout.flush()
    from . import execute
    from .execute import NOTES, TIMINGS

    if helper is not None and execute._TRUSTED is None:
        # the same log path as GuardedExecute._helper's
        execute._TRUSTED = helper

    for line in sys.stdin:
        student = line.strip()
        if not student:
            continue
        NOTES.clear()
        TIMINGS.clear()
        start = time.perf_counter()
        result = api.autograde(assignment, student, force=True, create=True)
        TIMINGS["nbgrader autograde (all)"] = time.perf_counter() - start
        out = {
            "student": student,
            "success": bool(result.get("success")),
            "log": result.get("log", "") + result.get("error", ""),
            "notes": list(NOTES),
            "timings": dict(TIMINGS),
        }
        sys.stdout.write(MARK + json.dumps(out) + "\n")
        sys.stdout.flush()
    return 0


# ---------------------------------------------------------------- process handling
def _pump(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def _descendants(pid: int) -> list[int]:
    """Process ids below ``pid`` (Linux /proc; empty elsewhere)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").glob("[0-9]*"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            stat = (entry / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def _close_stdin(proc: subprocess.Popen[str]) -> None:
    """Close the worker's stdin (its end of input), if it has one."""
    if proc.stdin is not None:
        proc.stdin.close()


def _stop(proc: subprocess.Popen) -> None:
    """End the worker's process group and those of its descendants (its kernel has its own)."""
    if proc.poll() is None:
        groups = {proc.pid}
        for pid in _descendants(proc.pid):
            with contextlib.suppress(OSError):
                groups.add(os.getpgid(pid))
        groups.discard(os.getpgrp())
        for group in groups:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(group, signal.SIGKILL)
    proc.wait()


class _Slot:
    """One job slot: a scratch course and its worker process (started on demand)."""

    def __init__(self, course: Course, assignment: str, index: int, base: Path, opts):
        self.course, self.assignment, self.index, self.opts = course, assignment, index, opts
        self.dir = base / f"slot-{index}"
        self.scratch = self.dir / "course"
        self.kernels = self.dir / "kernels"
        self.proc: subprocess.Popen[str] | None = None
        self.lines: queue.Queue = queue.Queue()
        self.notes: list[str] = []  # the worker's notes on the last student graded
        self.timings: dict[str, float] = {}  # phase -> seconds, for the timing log
        self._last_end: float | None = None  # when the last result came back
        self._began = 0.0  # when the last student was sent
        self.scratch.mkdir(parents=True)
        self.kernels.mkdir()
        self._new_gradebook(self.scratch / "gradebook.db")
        # the kernel's user may pass through to its own folder, list nothing, read nothing
        for folder in (self.dir, self.kernels):
            folder.chmod(0o711)
        self.scratch.chmod(0o700)

    @staticmethod
    def _new_gradebook(path: Path) -> None:
        """An empty gradebook at ``path``, as :class:`nbgrader.api.Gradebook` makes one, but
        with the schema's alembic version read in this process: nbgrader runs ``alembic
        heads`` as a program for each new database (seconds). If that fails, nothing is
        made and nbgrader makes the database itself."""
        with contextlib.suppress(Exception):
            import nbgrader
            from alembic.script import ScriptDirectory
            from nbgrader.api import Base
            from sqlalchemy import create_engine, text

            folder = os.path.join(os.path.dirname(nbgrader.__file__), "alembic")
            head = ScriptDirectory(folder).get_current_head()
            if not head:
                return
            engine = create_engine("sqlite:///" + str(path), future=True)
            try:
                Base.metadata.create_all(bind=engine)
                with engine.begin() as db:
                    db.execute(
                        text("CREATE TABLE alembic_version (version_num VARCHAR(32) NOT NULL)")
                    )
                    db.execute(
                        text("INSERT INTO alembic_version (version_num) VALUES (:v)"), {"v": head}
                    )
            finally:
                engine.dispose()

    def settings_file(self) -> Path:
        path = self.dir / "worker.json"
        path.write_text(
            json.dumps(
                {
                    "root": str(self.course.root),
                    "scratch_course": str(self.scratch),
                    "kernels": str(self.kernels),
                    "assignment": self.assignment,
                    "slot": self.index,
                    "sandbox": self.opts.sandbox,
                    "limits": self.opts.limits,
                    "cell_timeout": self.opts.cell_timeout,
                    "trusted": self.opts.trusted,
                }
            )
        )
        return path

    def start(self) -> None:
        began = time.perf_counter()
        try:
            self._start()
        finally:
            self.timings["worker start"] = time.perf_counter() - began

    def _start(self) -> None:
        self.proc = start_captured(
            [sys.executable, "-c", WORKER_BOOT, str(self.settings_file())],
            self.scratch,
            subprocess.PIPE,
        )
        self.lines = queue.Queue()
        threading.Thread(target=_pump, args=(self.proc.stdout, self.lines), daemon=True).start()
        out: list[str] = []
        deadline = time.monotonic() + STARTUP_LIMIT
        while True:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                line = None
                out.append(f"(not ready after {STARTUP_LIMIT:g} s)\n")
            if line is None:
                self.stop()
                raise WorkerError("".join(out).strip() or "the worker ended at once")
            if line.rstrip("\n") == READY:
                return
            out.append(line)

    def stop(self) -> None:
        if self.proc is not None:
            with contextlib.suppress(OSError):
                _close_stdin(self.proc)
            _stop(self.proc)
            self.proc = None

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(OSError):
                _close_stdin(self.proc)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=30)
        self.stop()

    def grade(self, student: str) -> NbgraderResult:
        """Send ``student`` to the worker; its result, or a timeout / death result."""
        self.send(student)
        return self.receive(student)

    def send(self, student: str) -> None:
        """Hand ``student`` (the hand-in is in the scratch folder) to the worker, starting
        it if needed; :meth:`receive` waits for the result."""
        self._began = time.perf_counter()
        self.timings = {}
        if self._last_end is not None:  # copying the last student back, this one's intake
            self.timings["parent: between students"] = self._began - self._last_end
        self.notes = []
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        proc = self.proc
        assert proc is not None and proc.stdin is not None  # started, with stdin=PIPE
        proc.stdin.write(student + "\n")
        proc.stdin.flush()

    def receive(self, student: str) -> NbgraderResult:
        """The result of the student last sent, or a timeout / death result."""
        try:
            return self._receive(student)
        finally:
            self._last_end = time.perf_counter()
            self.timings["worker round trip"] = self._last_end - self._began
            self._log_timings(student)

    def _log_timings(self, student: str) -> None:
        path = os.environ.get(TIMINGS_ENV)
        if path:
            with contextlib.suppress(OSError), open(path, "a") as log:
                row = {"student": student, "slot": self.index, "at": time.time()}
                log.write(json.dumps({**row, **self.timings}) + "\n")

    def _receive(self, student: str) -> NbgraderResult:
        proc = self.proc
        assert proc is not None  # started by send
        noise: list[str] = []
        timeout = self.opts.timeout
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                line = self.lines.get(timeout=wait)
            except queue.Empty:
                self.stop()
                note = f"[course | ERROR] stopped after the time limit of {timeout:g} s"
                return NbgraderResult(None, "".join(noise) + note + "\n")
            if line is None:  # the worker ended without a result for this student
                code = proc.poll()
                self.stop()
                note = (
                    f"[course | ERROR] the grading process ended (status {code}) "
                    f"before {student} was graded"
                )
                return NbgraderResult(1, "".join(noise) + note + "\n")
            if line.startswith(MARK):
                data = json.loads(line[len(MARK) :])
                self.notes = [str(n) for n in data.get("notes", [])]
                timings = data.get("timings")
                if isinstance(timings, dict):
                    self.timings.update(
                        {str(k): float(v) for k, v in timings.items() if isinstance(v, float)}
                    )
                return NbgraderResult(0 if data["success"] else 1, "".join(noise) + data["log"])
            noise.append(line)


SCRATCH_PREFIX = "course-grade-"
#: Slot numbers of local ``course grade --jobs N`` slots: 0 to 63 (the cluster's follow).
LOCAL_SLOTS = 64


def claim_slot(first: int, count: int, what: str) -> tuple[int, int]:
    """A slot number in ``[first, first + count)`` that no other grading process of this
    machine holds, and the file descriptor of its lock (held until it is closed or the
    process ends).

    The slot number gives the kernels their user ids (:func:`.sandbox.kernel_uid`), so two
    ``course grade`` runs at once (two classes, or the tests on two cores) never put two
    students' kernels under one user, whose limit on processes they would share.
    """
    import fcntl

    folder = Path(tempfile.gettempdir())
    for number in range(first, first + count):
        fd = os.open(folder / f"course-slot-{number}.lock", os.O_CREAT | os.O_RDWR, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return number, fd
    raise WorkerError(f"all {count} {what} slot numbers of this machine are in use")


def _remove_stale_scratch(prefix: str = SCRATCH_PREFIX) -> None:
    """Delete scratch folders ``<tmp>/<prefix>*`` of earlier runs whose process (the pid in
    their file ``pid``) is gone: killed, not ended."""
    for folder in Path(tempfile.gettempdir()).glob(prefix + "*"):
        try:
            pid = int((folder / "pid").read_text())
        except (OSError, ValueError):
            continue
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
        except PermissionError:
            pass


def _replace_tree(new: Path, target: Path) -> None:
    """Put folder ``new`` at ``target``: copied beside it, then renamed into place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.new")
    old = target.with_name(f".{target.name}.old")
    for leftover in (tmp, old):
        shutil.rmtree(leftover, ignore_errors=True)
    shutil.copytree(new, tmp)
    if target.exists():
        target.rename(old)
    tmp.rename(target)
    shutil.rmtree(old, ignore_errors=True)


def _chmod_tree(top: Path, mode_dir: int = 0o755, mode_file: int = 0o644) -> None:
    for folder, _dirs, files in os.walk(top):
        os.chmod(folder, mode_dir)
        for name in files:
            os.chmod(os.path.join(folder, name), mode_file)


@dataclass
class Graded:
    """One student's grading run: nbgrader's result and the notes of the intake."""

    student: str
    run: NbgraderResult
    notes: list[str]


def grade_in_slot(
    slot: _Slot,
    student: str,
    prepare: Callable[[Path], list[str]],
    apply: Callable[[Path, Path], None],
) -> Graded:
    """One student's work in a job slot, shared by the local slots and the cluster workers.

    ``prepare(folder)`` writes the clean hand-in into the slot's scratch ``submitted/``
    folder and returns the notes of the intake; the slot's worker grades it; if nbgrader
    graded it, ``apply(scratch_gradebook, autograded_folder)`` takes the result (locally:
    :func:`apply_graded` into the course; on a cluster worker: packed as data for the
    parent). The scratch folders of the student are emptied afterwards. An exception in
    any step but a worker that cannot start (:class:`WorkerError`, raised) marks only this
    student, with the reason.
    """
    taken = _take_in(slot, student, prepare)
    if taken.failed is not None:
        return taken.failed
    try:
        run = slot.grade(student)
    except WorkerError:
        _clear(slot, student)
        raise
    except Exception as exc:  # noqa: BLE001 - reported for this student only
        run = _failure(exc)
    return _take_back(slot, taken, run, slot.notes, apply)


@dataclass
class _Taken:
    """A student whose hand-in is in the slot's scratch folder (or whose intake failed)."""

    student: str
    notes: list[str]
    failed: Graded | None = None


def _folders(slot: _Slot, student: str) -> tuple[Path, Path]:
    """The student's scratch ``submitted/`` and ``autograded/`` folders in the slot."""
    dirs = slot.course.coursedir
    return (
        slot.scratch / dirs.submitted_directory / student,
        slot.scratch / dirs.autograded_directory / student,
    )


def _clear(slot: _Slot, student: str) -> None:
    for folder in _folders(slot, student):
        shutil.rmtree(folder, ignore_errors=True)


def _failure(exc: Exception) -> NbgraderResult:
    return NbgraderResult(1, f"[course | ERROR] {type(exc).__name__}: {exc}\n")


def _take_in(slot: _Slot, student: str, prepare: Callable[[Path], list[str]]) -> _Taken:
    """Empty the student's scratch folders and write the clean hand-in (``prepare``)."""
    _clear(slot, student)
    try:
        return _Taken(student, list(prepare(_folders(slot, student)[0] / slot.assignment)))
    except Exception as exc:  # noqa: BLE001 - reported for this student only
        _clear(slot, student)
        return _Taken(student, [], Graded(student, _failure(exc), []))


def _take_back(
    slot: _Slot,
    taken: _Taken,
    run: NbgraderResult,
    worker_notes: list[str],
    apply: Callable[[Path, Path], None],
) -> Graded:
    """Apply a graded student's result (``apply``, when nbgrader graded it) and empty its
    scratch folders."""
    try:
        if run.ok:
            graded = _folders(slot, taken.student)[1] / slot.assignment
            _chmod_tree(graded)
            apply(slot.scratch / "gradebook.db", graded)
    except Exception as exc:  # noqa: BLE001 - reported for this student only
        run = _failure(exc)
    finally:
        _clear(slot, taken.student)
    return Graded(taken.student, run, taken.notes + list(worker_notes))


def grade_pipelined(
    slot: _Slot,
    next_student: Callable[[], str | None],
    prepare: Callable[[str, Path], list[str]],
    apply: Callable[[str, Path, Path], None],
) -> Iterator[Graded]:
    """Grade in ``slot`` each student ``next_student()`` gives (until it gives None, which
    it then keeps giving), as :func:`grade_in_slot` does one by one, but without the worker
    waiting for the parent: while the worker grades a student, the next one's hand-in is
    taken in, and the last one's result is applied after the worker has the next. Yields
    each student as done.
    """

    def take_next() -> _Taken | None:
        student = next_student()
        return None if student is None else _take_in(slot, student, partial(prepare, student))

    in_flight: _Taken | None = None  # the student the worker grades now
    following = take_next()  # taken in, not yet sent
    while in_flight is not None or following is not None:
        finished = None
        if in_flight is not None:
            try:
                run = slot.receive(in_flight.student)
            except Exception as exc:  # noqa: BLE001 - reported for this student only
                run = _failure(exc)
            finished, in_flight = (in_flight, run, list(slot.notes)), None
        if following is not None:  # to the worker before the last result is copied back
            sent = following if following.failed is not None else _send(slot, following)
            if sent.failed is not None:
                yield sent.failed
            else:
                in_flight = sent
        if finished is not None:
            done, run, notes = finished
            yield _take_back(slot, done, run, notes, partial(apply, done.student))
        following = take_next()  # while the worker grades in_flight


def _send(slot: _Slot, taken: _Taken) -> _Taken:
    """Hand a taken-in student to the slot's worker; marked failed if that raised (but a
    worker that cannot start, :class:`WorkerError`, which is raised)."""
    try:
        slot.send(taken.student)
        return taken
    except WorkerError:
        _clear(slot, taken.student)
        raise
    except Exception as exc:  # noqa: BLE001 - reported for this student only
        _clear(slot, taken.student)
        return _Taken(taken.student, [], Graded(taken.student, _failure(exc), taken.notes))


def apply_graded(course: Course, assignment: str, student: str, db: Path, graded: Path) -> None:
    """Write one graded submission into the course: its grades from the scratch gradebook
    ``db`` (:func:`.sync.copy_submission`, one transaction), then the autograded folder
    ``graded`` into ``autograded/<student>/<assignment>/`` (:func:`_replace_tree`)."""
    from nbgrader.api import Gradebook

    from .sync import copy_submission

    with Gradebook("sqlite:///" + str(db)) as src, course.gradebook() as dst:
        copy_submission(src, dst, assignment, student)
    _replace_tree(graded, course.step_path("autograded", student, assignment))


def autograde_each(
    course: Course,
    assignment: str,
    students: Sequence[str],
    opts: GradeOptions | None = None,
) -> Iterator[Graded]:
    """Grade each student (see the module docstring); yield each as it is done.

    ``run.returncode`` is 0 when nbgrader graded the submission, 1 when it reported an
    error, None when ``opts.timeout`` seconds ran out. Raises :class:`WorkerError` if a
    worker cannot start.
    """
    from nbgrader.api import Gradebook

    from .sync import clone_assignment

    opts = opts or GradeOptions()
    release = course.release_dir / assignment
    _remove_stale_scratch()
    base = Path(tempfile.mkdtemp(prefix=SCRATCH_PREFIX))
    base.chmod(0o711)
    (base / "pid").write_text(str(os.getpid()))
    lock = threading.Lock()
    todo: queue.Queue = queue.Queue()
    for s in students:
        todo.put(s)
    done: queue.Queue = queue.Queue()
    slots: list[_Slot] = []
    locks: list[int] = []
    stop = threading.Event()
    try:
        for _ in range(min(opts.jobs, len(students))):
            number, fd = claim_slot(0, LOCAL_SLOTS, "local")
            locks.append(fd)
            slots.append(_Slot(course, assignment, number, base, opts))
        with course.gradebook() as real:
            for slot in slots:
                with Gradebook("sqlite:///" + str(slot.scratch / "gradebook.db")) as gb:
                    clone_assignment(real, gb, assignment)

        def next_student() -> str | None:
            try:
                return None if stop.is_set() else todo.get_nowait()
            except queue.Empty:
                return None

        def prepare(student: str, dest: Path) -> list[str]:
            handed = course.step_path("submitted", student, assignment)
            return list(intake(handed, release, dest).notes)

        def apply(student: str, db: Path, graded: Path) -> None:
            with lock:
                apply_graded(course, assignment, student, db, graded)

        def run(slot: _Slot) -> None:
            try:
                for graded in grade_pipelined(slot, next_student, prepare, apply):
                    done.put(graded)
            except BaseException as exc:  # noqa: BLE001 - passed on to the parent thread
                done.put(exc)
            finally:
                slot.close()

        threads = [threading.Thread(target=run, args=(slot,), daemon=True) for slot in slots]
        for t in threads:
            t.start()
        finished = 0
        while finished < len(students):
            item = done.get()
            if isinstance(item, BaseException):
                stop.set()
                raise item
            finished += 1
            yield item
        for t in threads:
            t.join()
    finally:
        stop.set()
        for slot in slots:
            slot.stop()
        for fd in locks:
            os.close(fd)
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m robotsense.course.autograde SETTINGS.json")
    sys.exit(_worker(sys.argv[1]))
