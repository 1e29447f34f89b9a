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
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .intake import intake
from .layout import Course, NbgraderResult, nbgrader_env

MARK = "@@course-autograde-result "
READY = "@@course-autograde-ready"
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


def _worker(settings_file: str) -> int:
    _die_with_parent()
    from nbgrader.apps import NbGraderAPI
    from nbgrader.coursedir import CourseDirectory

    settings = json.loads(Path(settings_file).read_text())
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
    if settings.get("cell_timeout"):
        config.Execute.timeout = int(settings["cell_timeout"])
    os.chdir(scratch)
    coursedir = CourseDirectory(config=config, root=scratch)
    api = NbGraderAPI(coursedir=coursedir, config=config)
    assignment = settings["assignment"]
    sys.stdout.write(READY + "\n")
    sys.stdout.flush()
    from .execute import NOTES

    for line in sys.stdin:
        student = line.strip()
        if not student:
            continue
        NOTES.clear()
        result = api.autograde(assignment, student, force=True, create=True)
        out = {
            "student": student,
            "success": bool(result.get("success")),
            "log": result.get("log", "") + result.get("error", ""),
            "notes": list(NOTES),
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
        self.proc: subprocess.Popen | None = None
        self.lines: queue.Queue = queue.Queue()
        self.notes: list[str] = []  # the worker's notes on the last student graded
        self.scratch.mkdir(parents=True)
        self.kernels.mkdir()
        # the kernel's user may pass through to its own folder, list nothing, read nothing
        for folder in (self.dir, self.kernels):
            folder.chmod(0o711)
        self.scratch.chmod(0o700)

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
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "robotsense.course.autograde", str(self.settings_file())],
            cwd=self.scratch,
            env=nbgrader_env(),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            errors="replace",
            start_new_session=True,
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
                self.proc.stdin.close()
            _stop(self.proc)
            self.proc = None

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.proc.stdin.close()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=30)
        self.stop()

    def grade(self, student: str) -> NbgraderResult:
        """Send ``student`` to the worker; its result, or a timeout / death result."""
        self.notes = []
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        self.proc.stdin.write(student + "\n")
        self.proc.stdin.flush()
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
                code = self.proc.poll()
                self.stop()
                note = (
                    f"[course | ERROR] the grading process ended (status {code}) "
                    f"before {student} was graded"
                )
                return NbgraderResult(1, "".join(noise) + note + "\n")
            if line.startswith(MARK):
                data = json.loads(line[len(MARK) :])
                self.notes = [str(n) for n in data.get("notes", [])]
                return NbgraderResult(0 if data["success"] else 1, "".join(noise) + data["log"])
            noise.append(line)


SCRATCH_PREFIX = "course-grade-"


def _remove_stale_scratch() -> None:
    """Delete scratch folders of earlier runs whose process is gone (killed, not ended)."""
    for folder in Path(tempfile.gettempdir()).glob(SCRATCH_PREFIX + "*"):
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

    from .sync import clone_assignment, copy_submission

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
    slots = [_Slot(course, assignment, k, base, opts) for k in range(min(opts.jobs, len(students)))]
    stop = threading.Event()
    try:
        with course.gradebook() as real:
            for slot in slots:
                with Gradebook("sqlite:///" + str(slot.scratch / "gradebook.db")) as gb:
                    clone_assignment(real, gb, assignment)

        def run(slot: _Slot) -> None:
            try:
                while not stop.is_set():
                    try:
                        student = todo.get_nowait()
                    except queue.Empty:
                        return
                    sub = slot.scratch / course.coursedir.submitted_directory / student
                    out = slot.scratch / course.coursedir.autograded_directory / student
                    for folder in (sub, out):
                        shutil.rmtree(folder, ignore_errors=True)
                    notes: list[str] = []
                    # One student's intake, grading or copying back that fails marks that
                    # student with the reason; the others are graded (a worker that cannot
                    # start is a machine fault and stops the run).
                    try:
                        handed = course.step_path("submitted", student, assignment)
                        notes = list(intake(handed, release, sub / assignment).notes)
                        run_ = slot.grade(student)
                        notes += slot.notes
                        if run_.ok:
                            graded = out / assignment
                            _chmod_tree(graded)
                            with lock:
                                url = "sqlite:///" + str(slot.scratch / "gradebook.db")
                                with Gradebook(url) as src, course.gradebook() as dst:
                                    copy_submission(src, dst, assignment, student)
                                _replace_tree(
                                    graded, course.step_path("autograded", student, assignment)
                                )
                    except WorkerError:
                        raise
                    except Exception as exc:  # noqa: BLE001 - reported for this student only
                        run_ = NbgraderResult(1, f"[course | ERROR] {type(exc).__name__}: {exc}\n")
                    finally:
                        for folder in (sub, out):
                            shutil.rmtree(folder, ignore_errors=True)
                    done.put(Graded(student, run_, notes))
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
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m robotsense.course.autograde SETTINGS.json")
    sys.exit(_worker(sys.argv[1]))
