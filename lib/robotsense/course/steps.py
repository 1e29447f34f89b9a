"""``course release``, ``grade``, ``feedback`` and ``export``: thin steps over nbgrader.

Release and feedback run nbgrader's own commands (``generate_assignment --force``,
``generate_feedback --force``) through :meth:`Course.run_nbgrader`; grading runs nbgrader's
autograde per student in a worker process (:mod:`.autograde`). Results are read from the
gradebook (:class:`nbgrader.api.Gradebook`).
"""

from __future__ import annotations

import csv
import io
import shutil
import sys
import zipfile
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .autograde import Graded, GradeOptions, WorkerError, autograde_each
from .escape import printable
from .layout import Course, CourseError, NbgraderResult
from .wheel import WheelError, build_wheel

if TYPE_CHECKING:
    from tqdm import tqdm

#: nbgrader's feedback preprocessors with :class:`.hidden.HideHiddenTests` in front (kept as
#: names: the class is imported by nbgrader's process, not by this one).
FEEDBACK_PREPROCESSORS = (
    "robotsense.course.hidden.HideHiddenTests",
    "nbgrader.preprocessors.GetGrades",
    "nbconvert.preprocessors.CSSHTMLHeaderPreprocessor",
)

#: Folders and files never put into a release zip.
_ZIP_SKIP = {".ipynb_checkpoints", "__pycache__", ".DS_Store"}
#: A fixed time stamp makes the zip of an unchanged release byte-identical.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class StepFailed(Exception):
    """nbgrader ran but reported an error; the command line exits with status 1."""


def _nbgrader_reason(result: NbgraderResult) -> str:
    errors = result.error_lines()
    if result.timed_out:
        return "time limit reached (nbgrader and its kernel stopped)"
    if errors:
        generic = ("Please see the", "error processing", "error log")
        specific = [e for e in errors if not any(g in e for g in generic)]
        return (specific or errors)[0]
    tail = [line for line in result.log.strip().splitlines() if line.strip()]
    return tail[-1] if tail else f"exit status {result.returncode}"


# ------------------------------------------------------------------------- release
@dataclass(frozen=True)
class Released:
    assignment: str
    folder: Path
    archive: Path
    files: tuple[str, ...]
    max_score: float


def make_zip(
    folder: Path, archive: Path, prefix: str, extra: Sequence[Path] = ()
) -> tuple[str, ...]:
    """Zip every file of ``folder`` into ``archive`` under ``prefix/``, reproducibly.

    Entries are sorted, dated 1980-01-01 and mode 0644, so the same release gives the same
    bytes. Checkpoints, caches and hidden files are left out. The ``extra`` files (the
    students' wheel of robotsense) are stored next to them, under ``prefix/<name>``.
    Returns the stored names.
    """

    def wanted(path: Path) -> bool:
        parts = path.relative_to(folder).parts
        return not any(part in _ZIP_SKIP or part.startswith(".") for part in parts)

    files = sorted(p for p in folder.rglob("*") if p.is_file() and not p.is_symlink() and wanted(p))
    archive.parent.mkdir(parents=True, exist_ok=True)
    tmp = archive.with_name(archive.name + ".tmp")
    names = []
    stored = [(f"{prefix}/{p.relative_to(folder).as_posix()}", p) for p in files]
    stored += [(f"{prefix}/{p.name}", p) for p in extra]
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, path in sorted(stored):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, path.read_bytes())
            names.append(name)
    tmp.replace(archive)
    return tuple(names)


def release(course: Course, assignments: Sequence[str], *, echo: bool = False) -> list[Released]:
    """Generate the student version of each assignment and its zip ``release/<a>.zip``.

    Runs ``nbgrader generate_assignment <a> --force`` (which also records the assignment,
    its notebooks and points in the gradebook). An empty ``assignments`` means all of the
    source folder. Raises :class:`StepFailed` naming the assignments nbgrader failed on,
    after trying every one.
    """
    names = list(assignments) or course.assignments()
    if not names:
        raise CourseError(
            f"no assignments in {course.relative(course.source_dir)}/ "
            "(expected <assignment>/<notebook>.ipynb)"
        )
    for name in names:
        course.check_assignment(name)
    done: list[Released] = []
    failed: list[str] = []
    try:  # the students install the library from this wheel (README, "For students")
        wheel = build_wheel()
    except WheelError as exc:
        raise CourseError(str(exc)) from None
    for name in names:
        result = course.run_nbgrader(["generate_assignment", name, "--force"], echo=echo)
        if not result.ok:
            failed.append(f"{name}: {_nbgrader_reason(result)}")
            continue
        folder = course.release_dir / name
        archive = course.zip_dir / f"{name}.zip"
        files = make_zip(folder, archive, name, extra=[wheel])
        with course.gradebook() as gb:
            max_score = float(gb.find_assignment(name).max_score)
        done.append(Released(name, folder, archive, files, max_score))
    if failed:
        raise StepFailed(
            "nbgrader generate_assignment failed for " + "; ".join(failed),
        )
    return done


# --------------------------------------------------------------------------- grade
@dataclass
class StudentResult:
    """One student's autograding: ``status`` is "graded", "failed", "timeout" or "skipped"
    (a folder in ``submitted/`` whose name is not a student id)."""

    student: str
    status: str
    score: float | None = None
    max_score: float | None = None
    tests: int = 0
    failed_tests: list[str] = field(default_factory=list)
    manual: int = 0
    reason: str = ""
    log: str = ""
    notes: list[str] = field(default_factory=list)


def _require_in_gradebook(course: Course, assignment: str) -> None:
    if assignment not in course.gradebook_assignments():
        raise CourseError(
            f"assignment {assignment!r} is not in the gradebook yet; run "
            f"`course release {assignment}` first"
        )


def _progress_bar(total: int, desc: str, shown: bool) -> tqdm:
    """The progress bar of a step over students, on stderr (none when not ``shown``)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="student", file=sys.stderr, disable=not shown)


def submission_scores(course: Course, assignment: str, student: str) -> StudentResult:
    """Score, maximum and failing test cells of one graded submission, from the gradebook."""
    from nbgrader.api import MissingEntry

    with course.gradebook() as gb:
        try:
            sub = gb.find_submission(assignment, student)
        except MissingEntry:
            return StudentResult(student, "failed", reason="no submission in the gradebook")
        res = StudentResult(student, "graded", float(sub.score), float(sub.max_score))
        for nb in sorted(sub.notebooks, key=lambda n: n.name):
            for grade in sorted(nb.grades, key=lambda g: g.name):
                if grade.cell_type == "code" and grade.auto_score is not None:
                    res.tests += 1
                    if grade.failed_tests:
                        res.failed_tests.append(grade.name)
                if grade.needs_manual_grade:
                    res.manual += 1
    return res


def grade(
    course: Course,
    assignment: str,
    *,
    students: Sequence[str] = (),
    options: GradeOptions | None = None,
    progress: bool = True,
    echo: bool = False,
) -> list[StudentResult]:
    """Autograde every submission of ``assignment``; results sorted by student.

    Each student is graded from a clean copy of the hand-in in a scratch course, the code
    in a sandboxed kernel, and written into the gradebook by this process alone
    (:mod:`.autograde`). nbgrader's autograde with ``force`` grades from scratch each time,
    so a second run gives the same gradebook. A student whose grading fails (more than
    ``options.timeout`` seconds, an error of nbgrader) is reported and the others go on.
    """
    options = options or GradeOptions()
    submitted, misnamed = _to_grade(course, assignment, students)
    results = [
        StudentResult(
            name,
            "skipped",
            reason="the folder's name is not a student id (letters, digits, '.' and '-', "
            "starting with a letter or digit); rename it and grade again",
        )
        for name in misnamed
    ]
    bar = _progress_bar(len(submitted), f"grading {assignment}", progress)
    if options.cluster:  # on a Dask cluster: the same Graded items, one by one
        from .cluster import cluster_each

        def say(message: str) -> None:
            bar.write(message, file=sys.stderr)

        runs = cluster_each(course, assignment, submitted, options, say=say)
    else:
        runs = autograde_each(course, assignment, submitted, options)
    while True:
        try:
            item = next(runs)
        except StopIteration:
            break
        except WorkerError as exc:
            bar.close()
            lines = str(exc).splitlines()
            raise StepFailed(
                "the autograde process could not start:\n  " + "\n  ".join(lines[-15:])
            ) from None
        if echo:
            bar.write(item.run.log.rstrip("\n"), file=sys.stderr)
        results.append(_result_of(course, assignment, item))
        bar.update(1)
    bar.close()
    return sorted(results, key=lambda r: r.student)


def _to_grade(
    course: Course, assignment: str, students: Sequence[str]
) -> tuple[list[str], list[str]]:
    """``(students to grade, folders of submitted/ whose names are not student ids)``, or
    CourseError naming what is missing (the gradebook entry, the release, submissions)."""
    course.check_assignment(assignment)
    _require_in_gradebook(course, assignment)
    if not (course.release_dir / assignment).is_dir():
        raise CourseError(
            f"no release of {assignment} in {course.relative(course.release_dir)}/; "
            f"run `course release {assignment}` first"
        )
    submitted = course.submitted_students(assignment)
    if students:
        missing = sorted(set(students) - set(submitted))
        if missing:
            raise CourseError(
                f"no submission of {assignment} for {', '.join(missing)} in "
                f"{course.coursedir.submitted_directory}/"
            )
        submitted = sorted(set(students))
    misnamed = [] if students else course.misnamed_submissions(assignment)
    if not submitted and not misnamed:
        raise CourseError(
            f"no submissions of {assignment} in {course.coursedir.submitted_directory}/; "
            f"run `course collect PATH --assignment {assignment}` first"
        )
    return submitted, misnamed


def _result_of(course: Course, assignment: str, item: Graded) -> StudentResult:
    """The table's row of one graded student."""
    student, run = item.student, item.run
    if run.ok:
        res = submission_scores(course, assignment, student)
    else:
        status = "timeout" if run.timed_out else "failed"
        res = StudentResult(student, status, reason=_nbgrader_reason(run))
        # as nbgrader does after a failure: no partial autograded notebook is left
        shutil.rmtree(course.step_path("autograded", student, assignment), ignore_errors=True)
    res.log = run.log
    res.notes = list(item.notes)
    return res


def _num(x: float | None) -> str:
    """A score for tables and CSV: "3" for whole points, "2.5" or "0.3333" otherwise."""
    if x is None:
        return ""
    if float(x).is_integer():
        return str(int(x))
    return f"{x:.4f}".rstrip("0")


def _names(failed: Sequence[str], tests: int, show: int = 3) -> str:
    """Failing test cells for the table: all of them, the first few, or "all"."""
    if len(failed) > show and len(failed) == tests:
        return "all"
    if len(failed) > show + 1:
        return ", ".join(failed[:show]) + f", +{len(failed) - show} more"
    return ", ".join(failed)


def format_grades(assignment: str, results: Sequence[StudentResult]) -> str:
    """The summary: one row per student, then how many students failed each test cell."""
    graded = [r for r in results if r.status == "graded"]
    rows = [("student", "score", "max", "failed tests", "")]
    for r in results:
        if r.status == "graded":
            failed = f"{len(r.failed_tests)} of {r.tests}"
            note = _names(r.failed_tests, r.tests)
            if r.manual:
                note = (note + "; " if note else "") + f"{r.manual} cell(s) need manual grading"
            if any(n.startswith("[course] refused (Tampering)") for n in r.notes):
                note = "TAMPERING: refused by the static check, every test 0 (see below)"
        else:
            failed = "-"
            note = f"NOT GRADED ({r.status}): {printable(r.reason, 500)}"
        rows.append((printable(r.student, 80), _num(r.score), _num(r.max_score), failed, note))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = [
        f"Autograded {assignment}: {len(graded)} of {len(results)} submission(s) graded",
    ]
    for row in rows:
        cells = [row[0].ljust(widths[0])] + [row[i].rjust(widths[i]) for i in (1, 2, 3)]
        lines.append(("  ".join(cells) + "  " + row[4]).rstrip())
    noted = [r for r in results if r.notes]
    if noted:
        lines.append("What the grader repaired or noticed in the hand-ins:")
        for r in noted:
            for n in r.notes:
                note = printable(n.removeprefix("[course] "), 1000)
                lines.append(f"  {printable(r.student, 80)}: {note}")
    counts: Counter[str] = Counter()
    names: set[str] = set()
    for r in graded:
        counts.update(r.failed_tests)
    with_tests = [r for r in graded if r.tests]
    if with_tests:
        names = set(counts)
        lines.append(f"Failures per test cell (of {len(graded)} graded submission(s)):")
        if not names:
            lines.append("  none")
        width = max((len(n) for n in names), default=0)
        for name in sorted(names, key=lambda n: (-counts[n], n)):
            lines.append(f"  {printable(name, 80).ljust(width)}  {counts[name]}")
    return "\n".join(lines)


# ------------------------------------------------------------------------ feedback
def autograded_students(course: Course, assignment: str) -> list[str]:
    base = course.root / course.coursedir.autograded_directory
    if not base.is_dir():
        return []
    return sorted(e.name for e in base.iterdir() if (e / assignment).is_dir())


@dataclass
class FeedbackReport:
    """What ``course feedback`` wrote: the pages, and the students without one and why."""

    assignment: str
    files: list[Path] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)


def feedback_report(
    course: Course,
    assignment: str,
    *,
    students: Sequence[str] = (),
    show_hidden_tests: bool = False,
    echo: bool = False,
    progress: bool = False,
) -> FeedbackReport:
    """Write the HTML feedback of each student, one process per student (:mod:`.feedback`).

    The autograded notebooks go through nbgrader's ``generate_feedback --force`` in a child
    process with a memory limit, and a student it gives no page is tried again in a process
    of their own; a notebook over the size limit is not rendered; every page is sanitised
    (no script, event handler or ``javascript:`` URL of the student: :mod:`.sanitize`). Unless
    ``show_hidden_tests``, the feedback leaves out the hidden tests' code (source and
    traceback lines; :mod:`.hidden`) and keeps their messages. A student whose feedback
    fails (a notebook too large, the memory or time limit, an error of nbgrader) is listed
    in ``failed`` with the reason; the others get theirs.
    """
    from .feedback import feedback_all

    course.check_assignment(assignment)
    graded = autograded_students(course, assignment)
    if not graded:
        raise CourseError(
            f"nothing autograded for {assignment} in {course.coursedir.autograded_directory}/; "
            f"run `course grade {assignment}` first"
        )
    targets = sorted(set(students)) if students else graded
    missing = sorted(set(targets) - set(graded))
    if missing:
        raise CourseError(f"no autograded submission of {assignment} for {', '.join(missing)}")
    extra = (
        []
        if show_hidden_tests
        else [f"--GenerateFeedback.preprocessors={name}" for name in FEEDBACK_PREPROCESSORS]
    )
    report = FeedbackReport(assignment)
    bar = _progress_bar(len(targets), f"feedback {assignment}", progress)

    def done(run) -> None:
        report.files.extend(run.files)
        if not run.ok:
            report.failed.append((run.student, run.reason))
        bar.update(1)

    feedback_all(course, assignment, list(targets), graded, extra, echo=echo, done=done)
    bar.close()
    report.failed.sort()
    report.files.sort()
    return report


def format_feedback(course: Course, report: FeedbackReport) -> str:
    """The pages written (relative to the course) and the students without feedback."""
    folder = course.root / course.coursedir.feedback_directory
    lines = [
        f"Feedback for {report.assignment}: {len(report.files)} file(s) in "
        f"{course.relative(folder)}/"
    ]
    lines += [f"  {printable(course.relative(f), 300)}" for f in report.files]
    if report.failed:
        lines.append(f"No feedback for {len(report.failed)} student(s):")
        lines += [f"  {printable(s, 80)}: {printable(why, 500)}" for s, why in report.failed]
    return "\n".join(lines)


# -------------------------------------------------------------------------- export
HEADER = ("student_id", "assignment", "score", "max_score")


@dataclass(frozen=True)
class GradeRow:
    student_id: str
    assignment: str
    score: float | None  # None: no graded submission
    max_score: float


def grade_rows(course: Course, assignment: str | None = None) -> list[GradeRow]:
    """One row per gradebook student and assignment, sorted by student then assignment.

    ``score`` is None when the student has no graded submission of that assignment: none in
    the gradebook, or its autograded folder is missing (its last autograde failed).
    """
    from nbgrader.api import MissingEntry

    if not course.gradebook_exists():
        raise CourseError(
            f"no gradebook in {course.root}; run `course release` and `course grade` first"
        )
    rows = []
    with course.gradebook() as gb:
        assignments = sorted(gb.assignments, key=lambda a: a.name)
        if assignment is not None:
            assignments = [a for a in assignments if a.name == assignment]
            if not assignments:
                raise CourseError(f"assignment {assignment!r} is not in the gradebook")
        for student in sorted(gb.students, key=lambda s: s.id):
            for a in assignments:
                score: float | None
                try:
                    sub = gb.find_submission(a.name, student.id)
                except MissingEntry:
                    score = None
                else:
                    graded = course.step_path("autograded", student.id, a.name).is_dir()
                    score = float(sub.score) if graded else None
                rows.append(GradeRow(student.id, a.name, score, float(a.max_score)))
    return rows


def rows_to_csv(rows: Sequence[GradeRow]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(HEADER)
    for r in rows:
        writer.writerow((r.student_id, r.assignment, _num(r.score), _num(r.max_score)))
    return out.getvalue()
