"""Scratch courses made from the repository: the release generated, a class of hand-ins.

Three users share this module, so that none of them imports another:

- ``scripts/generate_exercises.py`` regenerates the committed ``exercises/`` with
  :func:`regenerate_exercises` (or compares them with :func:`stale_exercises`);
- the tests build one generated course per session with :func:`scratch_course` and
  :func:`generate`, and fill release notebooks as students would with :func:`fill_release`;
- ``scripts/bench_grading.py`` builds a class of submissions the same way
  (:func:`write_class`).

A scratch course holds a copy of ``nbgrader_config.py`` and of the source folder only, so
nbgrader's gradebook and working folders never appear in the repository. The release is
made by ``nbgrader generate_assignment <a> --force`` run through
:meth:`.layout.Course.run_nbgrader`, the command ``course release`` runs too
(:func:`.steps.release`, which adds what only a live course needs: the students' wheel,
the zip and the maximum score read from the gradebook).
"""

from __future__ import annotations

import copy
import re
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import nbformat

from .layout import CONFIG_NAME, Course

#: The lines nbgrader puts around the instructor's code in a solution cell.
SOLUTION_MARKERS = ("### BEGIN SOLUTION", "### END SOLUTION")
#: Left out of every copy of a source folder.
_COPY_IGNORE = shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__")


# ----------------------------------------------------------------------------- courses
def scratch_course(dest: str | Path, root: str | Path, only: Sequence[str] | None = None) -> Path:
    """Copy the nbgrader configuration and the source folder of ``root`` into ``dest``.

    ``only`` keeps just these assignments of the source folder (default: all of them).
    Returns ``dest`` (created if needed).
    """
    origin, course = Course(root), Path(dest)
    source = origin.source_dir
    course.mkdir(parents=True, exist_ok=True)
    shutil.copy2(origin.root / CONFIG_NAME, course / CONFIG_NAME)
    target = course / origin.coursedir.source_directory
    if only is None:
        shutil.copytree(source, target, ignore=_COPY_IGNORE, dirs_exist_ok=True)
    else:
        for assignment in only:
            shutil.copytree(
                source / assignment, target / assignment, ignore=_COPY_IGNORE, dirs_exist_ok=True
            )
    return course


def generate(course: str | Path, assignment_ids: Sequence[str]) -> dict[str, dict[str, bytes]]:
    """Run ``nbgrader generate_assignment <a> --force`` in ``course`` for each assignment.

    Returns ``{assignment: {path relative to its release folder: bytes}}`` of every file
    nbgrader wrote. Raises ``RuntimeError`` with nbgrader's log when it fails.
    """
    scratch = Course(course)
    released: dict[str, dict[str, bytes]] = {}
    for assignment in assignment_ids:
        result = scratch.run_nbgrader(
            ["generate_assignment", assignment, "--force", "--log-level=WARN"]
        )
        if not result.ok:
            raise RuntimeError(f"nbgrader generate_assignment {assignment} failed:\n{result.log}")
        out = scratch.release_dir / assignment
        released[assignment] = {
            str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()
        }
    return released


def _fresh_release(
    root: str | Path, assignment_ids: Sequence[str] | None
) -> tuple[Course, dict[str, dict[str, bytes]]]:
    """``root`` as a :class:`Course` and the release of the assignments, made in a scratch
    course (default: every assignment; an unknown one raises :class:`CourseError`)."""
    course = Course(root)
    ids = list(assignment_ids or course.assignments())
    for name in ids:
        course.check_assignment(name)
    with tempfile.TemporaryDirectory(prefix="robotsense-release-") as tmp:
        return course, generate(scratch_course(Path(tmp) / "course", course.root, only=ids), ids)


def regenerate_exercises(
    root: str | Path, assignment_ids: Sequence[str] | None = None
) -> list[Path]:
    """Write nbgrader's release of each assignment into ``root``'s release folder.

    Generated in a scratch course (:func:`scratch_course`), then copied over
    ``exercises/<assignment>/``; a notebook no longer among the sources is removed.
    ``assignment_ids`` defaults to every assignment (:func:`.layout.assignments`).
    Returns the files written.
    """
    course, released = _fresh_release(root, assignment_ids)
    written: list[Path] = []
    for assignment, files in released.items():
        dest = course.release_dir / assignment
        dest.mkdir(parents=True, exist_ok=True)
        for old in dest.glob("*.ipynb"):
            if old.name not in files:
                old.unlink()  # a notebook removed from the sources
        for name, data in files.items():
            path = dest / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            written.append(path)
    return written


def stale_exercises(root: str | Path, assignment_ids: Sequence[str] | None = None) -> list[str]:
    """The release files of ``root`` that differ from a fresh release, writing nothing.

    One line per file that is missing, extra or has other bytes, e.g.
    ``"exercises/01_sensors/01_sensors.ipynb: differs"``; empty when up to date.
    """
    course, released = _fresh_release(root, assignment_ids)
    lines: list[str] = []
    for assignment, files in released.items():
        folder = course.release_dir / assignment
        committed = {
            str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*"))
            if p.is_file()
        }
        where = course.relative(folder)
        for name in sorted(set(files) | set(committed)):
            if name not in committed:
                lines.append(f"{where}/{name}: missing")
            elif name not in files:
                lines.append(f"{where}/{name}: not made by nbgrader")
            elif committed[name] != files[name]:
                lines.append(f"{where}/{name}: differs")
    return lines


def notebook_path(root: str | Path, folder: str, assignment: str) -> Path:
    """The one notebook of ``<root>/<folder>/<assignment>/``."""
    (path,) = sorted((Path(root) / folder / assignment).glob("*.ipynb"))
    return path


# ----------------------------------------------------------------------------- cells
def nbgrader_meta(cell: Mapping[str, Any]) -> dict[str, Any]:
    """The ``nbgrader`` metadata of a cell (empty for a cell nbgrader does not grade)."""
    meta: dict[str, Any] = cell.get("metadata", {}).get("nbgrader", {})
    return meta


def is_solution_cell(cell: Mapping[str, Any]) -> bool:
    """A code cell the student writes (nbgrader's ``solution`` flag)."""
    return cell.get("cell_type") == "code" and bool(nbgrader_meta(cell).get("solution"))


def defined_function(source: str) -> str | None:
    """The name in the leading ``def name(`` of a solution cell, else None."""
    match = re.match(r"def ([A-Za-z_]\w*)\(", source)
    return match.group(1) if match else None


def solution_cells(nb: Any) -> dict[str, Any]:
    """Solution cells of a notebook by the function they define.

    Raises ``ValueError`` naming the cell when one does not start with ``def name(``.
    """
    cells = {}
    for cell in nb.cells:
        if is_solution_cell(cell):
            name = defined_function(cell.source)
            if not name:
                grade_id = nbgrader_meta(cell).get("grade_id")
                raise ValueError(f"solution cell {grade_id} has no def")
            cells[name] = cell
    return cells


def strip_solution_markers(source: str) -> str:
    """A solution cell as a student would write it: the lines of the markers removed."""
    lines = [ln for ln in source.split("\n") if ln.strip() not in SOLUTION_MARKERS]
    return "\n".join(lines)


def fill_release(
    release_nb: Any, source_nb: Any, overrides: Mapping[str, str] | None = None
) -> Any:
    """A copy of the release notebook with every solution cell answered, as by a student.

    ``overrides`` maps a function name to the source to put into its cell (e.g. a wrong
    implementation); every other solution cell gets the instructor's solution (the source
    cell without its marker lines). Raises ``KeyError`` for a function no cell defines.
    """
    overrides = dict(overrides or {})
    correct = {
        name: strip_solution_markers(cell.source)
        for name, cell in solution_cells(source_nb).items()
    }
    nb = copy.deepcopy(release_nb)
    cells = solution_cells(nb)
    unknown = set(overrides) - set(cells)
    if unknown:
        raise KeyError(f"no solution cell defines {sorted(unknown)}")
    for name, cell in cells.items():
        cell.source = overrides.get(name, correct[name])
    return nb


# ----------------------------------------------------------------------------- a class
def write_class(course: str | Path, assignment: str, hand_ins: Mapping[str, Any]) -> None:
    """Hand in one notebook per student and add the students to the gradebook.

    Each notebook of ``hand_ins`` (student id -> notebook) is written to
    ``submitted/<student>/<assignment>/`` under the name of the release notebook, as
    ``course collect`` leaves it; the gradebook (created if needed) learns every student.
    """
    scratch = Course(course)
    name = notebook_path(scratch.root, scratch.release_dir.name, assignment).name
    for student, nb in hand_ins.items():
        folder = scratch.step_path("submitted", student, assignment)
        folder.mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, folder / name)
    with scratch.gradebook() as gb:
        for student in hand_ins:
            gb.update_or_create_student(student)
