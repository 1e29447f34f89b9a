"""The ``course`` command: release, collect, grade, feedback and export, over nbgrader.

Exit status: 0 done, 1 nbgrader reported an error (or nothing could be collected),
2 a usage or user error (the message says what is missing), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from . import collect as collect_mod
from . import steps
from .autograde import GradeOptions
from .escape import printable
from .layout import Course, CourseError
from .sandbox import choose_mode

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

DESCRIPTION = """\
Instructor's tool for the course's nbgrader assignments. The course directory holds
nbgrader_config.py; its source folder (here "solutions/") has the instructor notebooks,
its release folder ("exercises/") the student versions.

Workflow:
  course release                    student versions + release/<assignment>.zip for the LMS
  course collect subs.zip --assignment 01_sensors
                                    file the LMS download into submitted/
  course grade 01_sensors           autograde every submission, print a summary
  course feedback 01_sensors        HTML feedback per student in feedback/
  course export grades.csv          student_id,assignment,score,max_score
"""

EPILOG = """\
exit status: 0 done, 1 nbgrader reported an error (or nothing was collected),
2 usage or user error, 130 interrupted. Run "course COMMAND --help" for details."""

COLLECT_HELP = """\
PATH is a folder or a .zip as a learning-management system exports them. Accepted names:
  <student>.ipynb
  <student>_<anything>.ipynb      e.g. s1234_late_01_sensors.ipynb -> student s1234
  <student>/<anything>.ipynb
The student id is the part before the first underscore and may hold only letters,
digits, '.' and '-'. With several notebooks in the assignment the name must end with
the notebook's name. Other files, hidden files, links, '..' paths and odd ids are
skipped and listed. Each submission goes to submitted/<student>/<assignment>/ with a
timestamp.txt (the collection time, UTC) and the student is added to the gradebook.
An earlier submission is moved to submitted-backup/<student>/<assignment>/<time>/ first,
never overwritten."""

EXPORT_HELP = """\
Writes one row per student of the gradebook and assignment, sorted by student and
assignment, header student_id,assignment,score,max_score. The score column is EMPTY when
the student has no graded submission of that assignment (none collected, or its
autograding failed), so a missing hand-in is never mistaken for a graded 0."""


def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--course-dir",
        metavar="DIR",
        default=argparse.SUPPRESS,
        help="the course directory with nbgrader_config.py (default: the current directory)",
    )
    common.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show nbgrader's own log",
    )
    return common


GRADE_HELP = (
    "Autograde every submission with nbgrader's autograde (force: re-grading gives\n"
    "the same result) and print a table per student: score, maximum, the failing\n"
    "test cells and what the grader had to repair, then how many students failed\n"
    "each test cell. submitted/ is only read: each hand-in is copied into a scratch\n"
    "course and repaired there (not a notebook, renamed, reordered, duplicated cells:\n"
    "see the notes). Its code runs in a sandboxed kernel (bubblewrap: no network, a\n"
    "private folder, limits on memory, processes, CPU time and output), with a copy of\n"
    "the library in which the answers to the graded tasks are withheld; the test cells\n"
    "run outside it, in a trusted process. A notebook the static check refuses scores\n"
    "0 (TAMPERING). A cell over --cell-timeout is stopped and the next cells run; a\n"
    "kernel that dies costs only the cells not yet run. A student over --timeout is\n"
    "reported as NOT GRADED and the others go on; the exit status is 0 whenever\n"
    "grading ran.\n"
    "With --jobs N, N students are graded at a time; this process alone writes the\n"
    "gradebook, one student at a time.\n"
)

FEEDBACK_HELP = (
    "Generate HTML feedback from the autograded submissions (nbgrader\n"
    "generate_feedback --force) into feedback/<student>/<assignment>/ and list the files.\n"
    "Each student is done by a process of its own with a memory limit; a student whose\n"
    "feedback fails is listed with the reason and the others get theirs (exit status 1\n"
    "only when no page could be written). Scripts, event handlers and javascript: URLs\n"
    "from the notebooks are removed from every page.\n"
    "The code of hidden tests (### BEGIN HIDDEN TESTS ... ### END HIDDEN TESTS) is left\n"
    "out: those cells show their remaining code and, for a failure, the last line of\n"
    "the error (the checker's message), not the traceback."
)


def build_parser() -> argparse.ArgumentParser:
    # separate instances: set_defaults below must not reach the subcommands' copies
    common = _common()
    parser = argparse.ArgumentParser(
        prog="course",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[_common()],
    )
    parser.set_defaults(course_dir=".", verbose=False)
    parser.add_argument("--version", action="version", version=f"course {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for add in (_add_release, _add_collect, _add_grade, _add_feedback, _add_export):
        add(sub, common)
    return parser


def _subparser(
    sub: Any, common: argparse.ArgumentParser, name: str, summary: str, text: str
) -> argparse.ArgumentParser:
    """The parser of the sub-command ``name``: the common options, ``summary`` in the list
    of commands, ``text`` (kept as written) in its own ``--help``."""
    return sub.add_parser(
        name,
        parents=[common],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        help=summary,
        description=text,
    )


def _add_release(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subparser(
        sub,
        common,
        "release",
        "generate the student versions and their zips",
        "Generate the student version of each assignment (nbgrader generate_assignment\n"
        "--force) into the release folder, register it in the gradebook and write\n"
        "release/<assignment>.zip to upload to a learning-management system.",
    )
    p.add_argument(
        "assignments", nargs="*", metavar="ASSIGNMENT", help="default: every source assignment"
    )


def _add_collect(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subparser(
        sub, common, "collect", "file downloaded submissions into submitted/", COLLECT_HELP
    )
    p.add_argument("path", metavar="PATH", help="a folder or a .zip of submitted notebooks")
    p.add_argument(
        "--assignment", "-a", required=True, metavar="A", help="the assignment (its source folder)"
    )
    p.add_argument(
        "--dry-run", action="store_true", help="only show what would be collected and skipped"
    )


def _add_selection(p: argparse.ArgumentParser, assignments: str, student: str) -> None:
    """The optional ASSIGNMENT (``assignments``: what the default is) and ``--student``."""
    p.add_argument("assignment", nargs="?", metavar="ASSIGNMENT", help=f"default: {assignments}")
    p.add_argument("--student", action="append", default=[], metavar="ID", help=student)


#: The numeric options of ``course grade``, by the field of :class:`GradeOptions` that holds
#: the default: (flags, type, metavar), and their help.
_GRADE_NUMBERS: dict[str, tuple[tuple[str, ...], type, str]] = {
    "timeout": (("--timeout",), float, "SECONDS"),
    "cell_timeout": (("--cell-timeout",), int, "SECONDS"),
    "jobs": (("--jobs", "-j"), int, "N"),
}
_GRADE_NUMBERS_HELP = {
    "timeout": "time limit of one student's grading run (default: %(default)g)",
    "cell_timeout": "time limit of one cell (default: c.Execute.timeout of nbgrader_config.py)",
    "jobs": "grade N students at a time (default: %(default)s)",
}


def _add_grade(sub: Any, common: argparse.ArgumentParser) -> None:
    grade_defaults = GradeOptions()  # one place for the defaults: the dataclass's fields
    p = _subparser(
        sub, common, "grade", "autograde every submission and print a summary", GRADE_HELP
    )
    _add_selection(p, "every assignment with submissions", "grade only this student (repeatable)")
    for field, (flags, kind, metavar) in _GRADE_NUMBERS.items():
        default, text = getattr(grade_defaults, field), _GRADE_NUMBERS_HELP[field]
        p.add_argument(*flags, type=kind, default=default, metavar=metavar, help=text)
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        default=grade_defaults.cluster,
        help="grade on the Dask scheduler at ADDRESS (tcp://HOST:PORT), on workers started "
        "with `dask worker ADDRESS` in checkouts of the same commit; each worker grades as "
        "many students at a time as it has threads (--jobs is not used); this process "
        "alone writes the gradebook (docs/instructors.md: grading on a cluster)",
    )
    p.add_argument(
        "--sandbox",
        choices=("auto", "bwrap", "limits"),
        default=grade_defaults.sandbox,
        help="bwrap: require bubblewrap; limits: resource limits only; auto: bwrap when it "
        "works here (default: %(default)s)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _add_feedback(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subparser(
        sub, common, "feedback", "write HTML feedback per student into feedback/", FEEDBACK_HELP
    )
    _add_selection(
        p, "every assignment with autograded submissions", "only this student (repeatable)"
    )
    p.add_argument(
        "--show-hidden-tests",
        action="store_true",
        help="keep the hidden tests' code in the feedback (by default only their messages)",
    )


def _add_export(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subparser(sub, common, "export", "write the grades as CSV", EXPORT_HELP)
    p.add_argument("csv", metavar="CSV", help="output file, or - for standard output")
    p.add_argument("--assignment", "-a", metavar="A", help="only this assignment")


def _shown(exc: Exception) -> str:
    """An error message with the control characters of any file name in it escaped."""
    return "\n".join(printable(line, 2000) for line in str(exc).split("\n"))


def _print(*lines: str) -> None:
    """Print ``lines``; what the terminal's encoding cannot show is written as an escape."""
    text = "\n".join(lines)
    encoding = getattr(sys.stdout, "encoding", None) or "utf-8"
    try:
        text.encode(encoding)
    except (UnicodeEncodeError, LookupError):
        text = text.encode(encoding, "backslashreplace").decode(encoding, "replace")
    print(text, flush=True)


def _cmd_release(course: Course, args: argparse.Namespace) -> int:
    done = steps.release(course, args.assignments, echo=args.verbose)
    for r in done:
        notebooks = sum(n.endswith(".ipynb") for n in r.files)
        others = len(r.files) - notebooks
        what = f"{notebooks} notebook" + ("s" if notebooks != 1 else "")
        if others:
            what += f" + {others} other file" + ("s" if others != 1 else "")
        _print(
            f"Released {r.assignment} ({what}, max score {steps._num(r.max_score)}): "
            f"{course.relative(r.folder)}/ -> {course.relative(r.archive)}"
        )
    return EXIT_OK


def _cmd_collect(course: Course, args: argparse.Namespace) -> int:
    report = collect_mod.collect(course, args.path, args.assignment, dry_run=args.dry_run)
    _print(collect_mod.format_report(course, report, dry_run=args.dry_run))
    if not report.collected:
        print("error: no submission collected", file=sys.stderr)
        return EXIT_FAILED
    if args.assignment not in course.gradebook_assignments():
        _print(f"Note: run `course release {args.assignment}` before grading.")
    return EXIT_OK


def _assignments_with(course: Course, has_work, what: str, given: str | None) -> list[str]:
    if given is not None:
        return [course.check_assignment(given)]
    names = [a for a in course.assignments() if has_work(a)]
    if not names:
        raise CourseError(f"no assignment has {what}")
    return names


def _cmd_grade(course: Course, args: argparse.Namespace) -> int:
    names = _assignments_with(
        course,
        course.submitted_students,
        f"submissions in {course.coursedir.submitted_directory}/; run `course collect` first",
        args.assignment,
    )
    try:
        options = GradeOptions(
            timeout=args.timeout,
            cell_timeout=args.cell_timeout,
            jobs=args.jobs,
            sandbox=args.sandbox,
            cluster=args.cluster,
        )
        mode = choose_mode(args.sandbox)
    except ValueError as exc:
        raise CourseError(str(exc)) from None
    if mode != "bwrap":
        _print(
            "warning: bubblewrap is not available here; the students' code runs with resource "
            "limits only (it can read what this user can read and use the network)"
        )
    for i, name in enumerate(names):
        results = steps.grade(
            course,
            name,
            students=args.student,
            options=options,
            progress=not args.no_progress,
            echo=args.verbose,
        )
        _print(("\n" if i else "") + steps.format_grades(name, results))
        if any(r.status != "graded" for r in results) and not args.verbose:
            _print("(run with --verbose to see nbgrader's log of the failed runs)")
    return EXIT_OK


def _cmd_feedback(course: Course, args: argparse.Namespace) -> int:
    names = _assignments_with(
        course,
        lambda a: steps.autograded_students(course, a),
        "autograded submissions; run `course grade` first",
        args.assignment,
    )
    written = failed = 0
    for name in names:
        report = steps.feedback_report(
            course,
            name,
            students=args.student,
            show_hidden_tests=args.show_hidden_tests,
            echo=args.verbose,
            progress=sys.stderr.isatty(),
        )
        _print(steps.format_feedback(course, report))
        written += len(report.files)
        failed += len(report.failed)
    _print("Open a file in a browser, or send each student the files of their folder.")
    if failed and not written:
        print("course feedback: error: no feedback could be written", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _cmd_export(course: Course, args: argparse.Namespace) -> int:
    if args.assignment is not None:
        course.check_assignment(args.assignment)
    rows = steps.grade_rows(course, args.assignment)
    text = steps.rows_to_csv(rows)
    if args.csv == "-":
        sys.stdout.write(text)
        return EXIT_OK
    out = Path(args.csv)
    if out.is_dir():
        raise CourseError(f"{args.csv!r} is a folder; give a file name such as grades.csv")
    out.write_text(text, encoding="utf-8")
    missing = sum(r.score is None for r in rows)
    students = len({r.student_id for r in rows})
    _print(
        f"Wrote {len(rows)} row(s) for {students} student(s) to {out}"
        + (f" ({missing} without a graded submission: empty score)" if missing else "")
    )
    return EXIT_OK


COMMANDS = {
    "release": _cmd_release,
    "collect": _cmd_collect,
    "grade": _cmd_grade,
    "feedback": _cmd_feedback,
    "export": _cmd_export,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``course`` command line; return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, --version and usage errors
        return int(stop.code or 0) if isinstance(stop.code, int | None) else EXIT_USAGE
    try:
        course = Course(args.course_dir)
        return COMMANDS[args.command](course, args)
    except CourseError as exc:
        print(f"course {args.command}: error: {_shown(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except steps.StepFailed as exc:
        print(f"course {args.command}: error: {_shown(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except OSError as exc:
        print(f"course {args.command}: error: {_shown(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"course {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
