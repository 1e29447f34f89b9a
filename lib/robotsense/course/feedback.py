"""``course feedback`` with bounded memory: one student's notebook never stops the others.

nbgrader's ``generate_feedback`` loads every autograded notebook whole, and nbconvert makes
several copies of it while it renders the page: one notebook of hundreds of MiB ran the
process out of memory and nobody got feedback. Here (:func:`feedback_all`):

1. an autograded notebook over :data:`MAX_NOTEBOOK_BYTES` is not rendered at all: that
   student is reported with the reason, the others go on;
2. the other students are done by one child process that limits its own address space
   to :data:`MEMORY_BYTES`, runs nbgrader's ``generate_feedback`` (the students left out
   with ``CourseDirectory.student_id_exclude``) and then rewrites each page with
   :func:`.sanitize.sanitize_page` (no script, event handler or ``javascript:`` URL of
   the student); a page that cannot be sanitised is deleted, never left as it was, and
   the child marks in a file that it sanitised everything;
3. every student without a page after that (nbgrader failed on them, or the child ran out
   of memory or time, in which case every page it wrote is deleted) gets a child process
   of their own (:func:`feedback_one`), so that the reason is theirs alone and the others
   still get their pages.
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from .layout import Course, NbgraderResult, run_captured

#: Autograded notebooks larger than this get no feedback page (reported instead).
MAX_NOTEBOOK_BYTES = 100 * 2**20
#: Address space of one student's feedback process.
MEMORY_BYTES = 4 * 2**30
#: Seconds one student's feedback may take.
TIMEOUT = 900.0


@dataclass(frozen=True)
class FeedbackRun:
    """One student's feedback: the pages written, or the reason there are none."""

    student: str
    files: tuple[Path, ...]
    reason: str = ""

    @property
    def ok(self) -> bool:
        return not self.reason


def _remove_pages(folder: Path) -> None:
    for page in folder.glob("*.html"):
        with contextlib.suppress(OSError):
            page.unlink()


def _child(argv: list[str]) -> int:
    """``python -m robotsense.course.feedback LIMIT MARKER FOLDERS NBGRADER-ARGS...``.

    The child: limit the address space to LIMIT bytes, run nbgrader with NBGRADER-ARGS,
    sanitise the pages in the feedback folders listed in the file FOLDERS (one a line),
    then write MARKER. Exit status: nbgrader's, or 3 if a page could not be sanitised.
    """
    import resource

    limit, marker, folders_file, args = int(argv[0]), Path(argv[1]), Path(argv[2]), argv[3:]
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    folders = [Path(line) for line in folders_file.read_text().splitlines() if line]
    from nbgrader.apps.nbgraderapp import main

    sys.argv = ["nbgrader", *args]
    try:
        main()
        code = 0
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    from .sanitize import sanitize_page

    for folder in folders:
        for page in sorted(folder.glob("*.html")):
            try:
                text = page.read_text(encoding="utf-8", errors="replace")
                page.write_text(sanitize_page(text), encoding="utf-8")
            except BaseException as exc:  # noqa: BLE001 - never leave an unsanitised page
                _remove_pages(folder)
                sys.stderr.write(f"[course | ERROR] could not sanitise {page.name}: {exc!r}\n")
                code = code or 3
    marker.write_text("sanitised\n")
    return code


def _reason(result: NbgraderResult, default: str) -> str:
    if result.timed_out:
        return f"time limit of {TIMEOUT:g} s reached"
    errors = result.error_lines()
    generic = ("Please see the", "error processing", "error log")
    specific = [e for e in errors if not any(g in e for g in generic)]
    if specific or errors:
        return (specific or errors)[0]
    code = result.returncode
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name} (out of memory?)"
    return default


def _too_large(course: Course, assignment: str, student: str) -> str:
    """The reason ``student`` gets no page because of a notebook's size, or ""."""
    from .escape import printable

    graded = course.step_path("autograded", student, assignment)
    for notebook in sorted(graded.glob("*.ipynb")):
        size = notebook.stat().st_size
        if size > MAX_NOTEBOOK_BYTES:
            return (
                f"the autograded notebook {printable(notebook.name, 80)} is "
                f"{size / 2**20:.0f} MiB, over the limit of {MAX_NOTEBOOK_BYTES // 2**20} MiB "
                "for a feedback page; no feedback written"
            )
    return ""


def _run_child(
    course: Course, folders: list[Path], args: list[str], echo: bool
) -> tuple[NbgraderResult, bool]:
    """Run the child on ``folders``; (its result, whether it sanitised every page)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="course-feedback-") as tmp:
        marker = Path(tmp) / "sanitised"
        listing = Path(tmp) / "folders"
        listing.write_text("".join(f"{f}\n" for f in folders))
        cmd = [sys.executable, "-m", "robotsense.course.feedback", str(MEMORY_BYTES)]
        try:
            result = run_captured([*cmd, str(marker), str(listing), *args], course.root, TIMEOUT)
        except BaseException:
            for folder in folders:
                _remove_pages(folder)
            raise
        sanitised = marker.is_file()
    if not sanitised:  # killed half way: nothing it wrote may stay
        for folder in folders:
            _remove_pages(folder)
    if echo and result.log:
        sys.stderr.write(result.log if result.log.endswith("\n") else result.log + "\n")
    return result, sanitised


def feedback_one(
    course: Course, assignment: str, student: str, extra: list[str], *, echo: bool = False
) -> FeedbackRun:
    """Write (and sanitise) the feedback of one student; never raises for a hand-in."""
    from .escape import printable

    folder = course.step_path("feedback", student, assignment)
    too_large = _too_large(course, assignment, student)
    if too_large:
        shutil.rmtree(folder, ignore_errors=True)
        return FeedbackRun(student, (), too_large)
    args = ["generate_feedback", assignment, "--force", "--student", student, *extra]
    result, sanitised = _run_child(course, [folder], args, echo)
    files = tuple(sorted(folder.glob("*.html"))) if sanitised else ()
    if not result.ok:
        _remove_pages(folder)
        why = _reason(result, f"exit status {result.returncode}")
        return FeedbackRun(student, (), printable(why, 300))
    if not files:
        return FeedbackRun(student, (), "nbgrader wrote no feedback page")
    return FeedbackRun(student, files)


def feedback_all(
    course: Course,
    assignment: str,
    students: list[str],
    graded: list[str],
    extra: list[str],
    *,
    echo: bool = False,
    done=None,
) -> list[FeedbackRun]:
    """The feedback of ``students`` (of the autograded ``graded``), as the module docstring
    says: one child for all, then one per student for those it gave no page. ``done`` is
    called with each student's run as it is known."""
    runs: dict[str, FeedbackRun] = {}

    def record(run: FeedbackRun) -> None:
        runs[run.student] = run
        if done is not None:
            done(run)

    batch = []
    for student in students:
        why = _too_large(course, assignment, student)
        if why:
            shutil.rmtree(course.step_path("feedback", student, assignment), ignore_errors=True)
            record(FeedbackRun(student, (), why))
        else:
            batch.append(student)
    if len(batch) > 1:
        folders = [course.step_path("feedback", s, assignment) for s in batch]
        for folder in folders:
            _remove_pages(folder)
        left_out = sorted(set(graded) - set(batch))
        args = ["generate_feedback", assignment, "--force", *extra]
        if left_out:
            args.append("--CourseDirectory.student_id_exclude=" + ",".join(left_out))
        _, sanitised = _run_child(course, folders, args, echo)
        if sanitised:
            for student, folder in zip(batch, folders, strict=True):
                files = tuple(sorted(folder.glob("*.html")))
                graded_dir = course.step_path("autograded", student, assignment)
                wanted = {p.stem for p in graded_dir.glob("*.ipynb")}
                if files and {p.stem for p in files} >= wanted:
                    record(FeedbackRun(student, files))
    for student in batch:
        if student not in runs:
            record(feedback_one(course, assignment, student, extra, echo=echo))
    return [runs[s] for s in students]


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
