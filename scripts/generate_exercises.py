"""Regenerate the student notebooks in ``exercises/`` from the sources in ``solutions/``.

Usage (from the repository root, with the environment made by ``make env``)::

    .venv/bin/python scripts/generate_exercises.py [--check] [ASSIGNMENT ...]

For every assignment (default: every one of the course, :func:`robotsense.course.layout.
assignments`) this runs ``nbgrader generate_assignment`` in a temporary copy of the course
(``nbgrader_config.py`` and ``solutions/``), so no gradebook or other working file of
nbgrader appears in the repository, and copies the generated notebooks into
``exercises/<assignment>/``. The committed exercises are byte-identical to nbgrader's
output; ``tests/test_exercises_generated.py`` regenerates them the same way and compares.
``--check`` writes nothing: it lists the files that differ from a fresh release and exits
1 if there are any.

A thin command line over :mod:`robotsense.course.classbuild` (``regenerate_exercises``,
``stale_exercises``), which the tests and the grading benchmark use too.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from robotsense.course.classbuild import regenerate_exercises, stale_exercises
from robotsense.course.layout import CourseError

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("assignments", nargs="*", help="assignment ids (default: all)")
    parser.add_argument(
        "--check",
        action="store_true",
        help="write nothing; list the exercise files that are stale, exit 1 if any",
    )
    args = parser.parse_args(argv)
    try:
        if args.check:
            stale = stale_exercises(ROOT, args.assignments or None)
            for line in stale:
                print(line)
            print("exercises are stale" if stale else "exercises are up to date")
            return 1 if stale else 0
        for path in regenerate_exercises(ROOT, args.assignments or None):
            print(f"wrote {path.relative_to(ROOT)}")
    except CourseError as exc:  # e.g. an unknown assignment id
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
