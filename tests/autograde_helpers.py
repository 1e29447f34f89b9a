"""Helpers of the autograding tests: build a temporary course, fill notebooks, grade.

A grading run here is what an instructor does, in a temporary folder:

1. :func:`generated_course` copies ``nbgrader_config.py`` and ``solutions/`` into a
   temporary folder and runs ``nbgrader generate_assignment`` there with
   :mod:`robotsense.course.classbuild`, the code ``scripts/generate_exercises.py`` runs
   (the gradebook learns the test cells and their points); :func:`make_course` gives each
   test module its own copy;
2. :func:`autograde` writes each fake student's notebook to
   ``submitted/<student>/<assignment>/``, adds the students to the gradebook, runs
   ``nbgrader autograde`` once for all of them, and reads every test cell's score back
   from the gradebook (:class:`nbgrader.api.Gradebook`) together with the autograded
   notebook.

Submissions are made from the release notebook: :func:`fill_release` puts the correct
solution (the source cell without its ``### BEGIN/END SOLUTION`` lines) or a given wrong
source into each solution cell, as a student would. It and the other cell helpers
(:func:`nbgrader_meta`, :func:`solution_cells`, ...) live in
:mod:`robotsense.course.classbuild` and are imported from there (re-exported here), and the
environment of every nbgrader run is :func:`robotsense.course.layout.nbgrader_env`.
"""

from __future__ import annotations

import ast
import inspect
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
from shared_cache import once

from robotsense.course import classbuild
from robotsense.course.classbuild import (  # noqa: F401  (re-exported for the tests)
    SOLUTION_MARKERS,
    defined_function,
    fill_release,
    is_solution_cell,
    nbgrader_meta,
    notebook_path,
    solution_cells,
    strip_solution_markers,
)
from robotsense.course.layout import Course, NbgraderResult, assignments
from wrong_banks import BANK, Wrong

ROOT = Path(__file__).resolve().parent.parent


def run_nbgrader(args: list[str], course: Path) -> NbgraderResult:
    """Run ``nbgrader <args>`` in ``course``; raise with its log if it fails."""
    result = Course(course).run_nbgrader([*args, "--log-level=WARN"])
    if not result.ok:
        raise RuntimeError(f"nbgrader {' '.join(args)} failed ({result.returncode}):\n{result.log}")
    return result


def _generate(tmp: Path) -> tuple[Path, dict[str, dict[str, bytes]]]:
    course = classbuild.scratch_course(tmp / "course", ROOT)
    released = classbuild.generate(course, assignments(ROOT))
    return course, released


def generated_course() -> tuple[Path, dict[str, dict[str, bytes]]]:
    """One temporary course with every assignment generated, made once per pytest run.

    ``nbgrader generate_assignment`` takes seconds per assignment (and creating the
    gradebook more), so the exercises test and the autograding tests share this course,
    in both xdist workers (:func:`shared_cache.once`): it returns the course folder (never
    modify it: copy it with :func:`make_course`) and the release files nbgrader wrote,
    ``{assignment: {name: bytes}}``.
    """
    return once("generated-course", _generate)


def make_course(course: Path) -> Path:
    """A private copy of :func:`generated_course` (config, sources, release, gradebook)."""
    shutil.copytree(generated_course()[0], course)
    return course


# ----------------------------------------------------------------------------- cells
def is_test_cell(cell) -> bool:
    meta = nbgrader_meta(cell)
    return cell.cell_type == "code" and bool(meta.get("grade")) and not meta.get("solution")


def graded_test_cells(nb) -> dict[str, nbformat.NotebookNode]:
    """Graded test cells by grade_id."""
    return {nbgrader_meta(c)["grade_id"]: c for c in nb.cells if is_test_cell(c)}


# ----------------------------------------------------------------------------- grading
@dataclass
class CellResult:
    """The grade of one test cell and its autograded outputs."""

    grade_id: str
    score: float
    max_score: float
    outputs: list = field(default_factory=list)

    @property
    def errors(self) -> list:
        return [o for o in self.outputs if o.get("output_type") == "error"]

    @property
    def stderr(self) -> str:
        return "".join(
            o.get("text", "")
            for o in self.outputs
            if o.get("output_type") == "stream" and o.get("name") == "stderr"
        )

    @property
    def text(self) -> str:
        """Everything the cell printed, with the error messages (ANSI codes removed)."""
        parts = []
        for o in self.outputs:
            if o.get("output_type") == "stream":
                parts.append(o.get("text", ""))
            elif o.get("output_type") == "error":
                parts.append(f"{o.get('ename')}: {o.get('evalue')}")
                parts.extend(o.get("traceback", []))
        return re.sub(r"\x1b\[[0-9;]*m", "", "\n".join(parts))


@dataclass
class StudentResult:
    student: str
    score: float
    max_score: float
    cells: dict[str, CellResult]
    notebook: nbformat.NotebookNode


def autograde(course: Path, assignment: str, submissions: dict) -> dict[str, StudentResult]:
    """Grade every submission (student id -> notebook) in ONE ``nbgrader autograde`` run."""
    from nbgrader.api import Gradebook

    release = notebook_path(course, "exercises", assignment)
    notebook_id = release.stem
    db_url = f"sqlite:///{course / 'gradebook.db'}"
    classbuild.write_class(course, assignment, submissions)
    run_nbgrader(["autograde", assignment, "--force"], course)

    results = {}
    with Gradebook(db_url) as gb:
        for student in submissions:
            graded = course / "autograded" / student / assignment / release.name
            nb = nbformat.read(graded, as_version=4)
            outputs = {
                nbgrader_meta(c)["grade_id"]: list(c.get("outputs", []))
                for c in nb.cells
                if is_test_cell(c)
            }
            sub_nb = gb.find_submission_notebook(notebook_id, assignment, student)
            cells = {
                g.name: CellResult(
                    g.name, float(g.score), float(g.max_score), outputs.get(g.name, [])
                )
                for g in sub_nb.grades
            }
            submission = gb.find_submission(assignment, student)
            results[student] = StudentResult(
                student, float(submission.score), float(submission.max_score), cells, nb
            )
    return results


# ----------------------------------------------------------------------------- structure
HIDDEN_MARKER = "### BEGIN HIDDEN TESTS"


@dataclass
class Task:
    """A graded function of a source notebook and the test cells that follow it."""

    function: str
    solution: nbformat.NotebookNode
    visible: list = field(default_factory=list)
    hidden: list = field(default_factory=list)


def tasks_of(source_nb) -> dict[str, Task]:
    """Graded functions in notebook order, each with the test cells up to the next one."""
    tasks: dict[str, Task] = {}
    current: Task | None = None
    for cell in source_nb.cells:
        if is_solution_cell(cell):
            name = defined_function(cell.source)
            current = tasks[name] = Task(name, cell)
        elif is_test_cell(cell):
            assert current is not None, "a test cell before the first solution cell"
            (current.hidden if HIDDEN_MARKER in cell.source else current.visible).append(cell)
    return tasks


def points(cells) -> float:
    return float(sum(nbgrader_meta(c).get("points", 0) for c in cells))


def total_points(nb) -> float:
    return points(graded_test_cells(nb).values())


# ----------------------------------------------------------------------------- assignment checks
# The checks every assignment must pass, run for each one by tests/test_assignments.py.
# Structure (fast): tasks, points, one graded function per solution cell with the
# library's name and signature, solutions with numpy and math only, visible and hidden
# tests per function. Autograding (slow): one nbgrader autograde run per assignment
# grades the solution, the blank release and every wrong implementation of the bank.
ALLOWED_IMPORTS = {"math", "numpy"}
#: Names that would reach the library from a solution cell: the package and its modules.
LIBRARY_NAMES = {"robotsense", "grading"} | {
    p.stem for p in (ROOT / "lib" / "robotsense").glob("*.py") if not p.stem.startswith("_")
}


def source_notebook(assignment: str):
    return nbformat.read(notebook_path(ROOT, "solutions", assignment), as_version=4)


def release_notebook(assignment: str):
    return nbformat.read(notebook_path(ROOT, "exercises", assignment), as_version=4)


def check_tasks_and_points(assignment: str, min_tasks: int = 4, min_points: float = 10):
    nb = source_notebook(assignment)
    headings = [
        c for c in nb.cells if c.cell_type == "markdown" and re.match(r"## Task \d+:", c.source)
    ]
    assert len(headings) >= min_tasks, f"{len(headings)} tasks, want >= {min_tasks}"
    total = points(graded_test_cells(nb).values())
    assert total >= min_points, f"{total} points, want >= {min_points}"
    for cell in graded_test_cells(nb).values():
        assert nbgrader_meta(cell).get("points", 0) > 0, nbgrader_meta(cell)["grade_id"]
    # the intro states the total, each task heading its points
    claimed = sum(float(m) for c in headings for m in re.findall(r"\((\d+) points?\)", c.source))
    assert claimed == total, f"task headings claim {claimed} points, the cells give {total}"


def check_solution_cells(assignment: str, library) -> None:
    """One ``def`` per solution cell, library name and signature, marker inside the body."""
    tasks = tasks_of(source_notebook(assignment))
    assert tasks, "no graded functions"
    for name, task in tasks.items():
        source = task.solution.source
        assert source.startswith(f"def {name}("), name
        tree = ast.parse(source)
        assert len(tree.body) == 1 and isinstance(tree.body[0], ast.FunctionDef), (
            f"the solution cell of {name} must hold one function and nothing else"
        )
        lines = source.split("\n")
        begin = [i for i, ln in enumerate(lines) if ln.strip() == SOLUTION_MARKERS[0]]
        end = [i for i, ln in enumerate(lines) if ln.strip() == SOLUTION_MARKERS[1]]
        assert len(begin) == len(end) == 1 and 0 < begin[0] < end[0], name
        assert lines[begin[0]].startswith("    "), f"{name}: BEGIN SOLUTION not in the body"
        namespace: dict = {}
        exec(compile(source, f"<{name}>", "exec"), {"np": None, "math": None}, namespace)
        reference = getattr(library, name)
        want = [
            (p.name, p.kind, p.default) for p in inspect.signature(reference).parameters.values()
        ]
        have = [
            (p.name, p.kind, p.default)
            for p in inspect.signature(namespace[name]).parameters.values()
        ]
        assert have == want, f"{name}{inspect.signature(namespace[name])} differs from the library"


def check_solutions_use_numpy_only(assignment: str, allowed: set[str] = ALLOWED_IMPORTS) -> None:
    """Solution cells import nothing; the locked imports cell imports exactly ``allowed``.

    ``allowed`` names modules as imported: ``import numpy as np`` is ``"numpy"``, ``from
    scipy import optimize`` is ``"scipy.optimize"``.
    """
    nb = source_notebook(assignment)
    for name, task in tasks_of(nb).items():
        tree = ast.parse(task.solution.source)
        imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
        assert not imports, f"{name}: the solution imports; use the notebook's imports"
        # free names (read, never bound in the cell): a local variable `grid` is no module
        bound = {
            n.id
            for n in ast.walk(tree)
            if isinstance(n, ast.Name) and not isinstance(n.ctx, ast.Load)
        } | {
            a.arg
            for n in ast.walk(tree)
            if isinstance(n, ast.arguments)
            for a in n.posonlyargs + n.args + n.kwonlyargs
        }
        used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - bound
        assert not used & LIBRARY_NAMES, f"{name} uses {sorted(used & LIBRARY_NAMES)}"
    (imports_cell,) = [c for c in nb.cells if nbgrader_meta(c).get("grade_id") == "imports"]
    tree = ast.parse(imports_cell.source)
    modules = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    modules |= {
        f"{n.module}.{a.name}"
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom)
        for a in n.names
    }
    assert modules == set(allowed), f"the imports cell imports {sorted(modules)}"
    assert nbgrader_meta(imports_cell)["locked"]


def check_tests_per_function(assignment: str) -> None:
    """Visible tests that teach, hidden tests with edge cases and the delegation check."""
    for name, task in tasks_of(source_notebook(assignment)).items():
        assert task.visible, f"{name} has no visible test cell"
        assert task.hidden, f"{name} has no hidden test cell"
        for cell in task.visible:
            # a deterministic function is compared with check_function, a sampler with
            # check_sampler (statistically)
            assert any(
                f"grading.{checker}(\n    {name}," in cell.source
                for checker in ("check_function", "check_sampler")
            ), cell.source[:200]
            assert "Hint(" in cell.source, f"{name}: the visible test names no mistake"
        hidden = "\n".join(c.source for c in task.hidden)
        assert f"grading.check_not_delegating({name}," in hidden, name
        assert f"grading.check_raises({name}," in hidden, name
        assert f"grading.check_signature({name}," in hidden, name
        for cell in task.hidden:
            lines = cell.source.split("\n")
            first = lines.index(HIDDEN_MARKER)
            assert all(ln.startswith("#") for ln in lines[:first]), (
                "only comments may stand before the hidden tests: students see them"
            )
            assert lines[-1] == "### END HIDDEN TESTS"


def check_bank(assignment: str, min_entries: int = 8) -> None:
    bank = BANK[assignment]
    assert len(bank) >= min_entries, f"{len(bank)} wrong implementations, want >= {min_entries}"
    assert len({w.label for w in bank}) == len(bank), "labels must be unique"
    nb = source_notebook(assignment)
    tasks, cells = tasks_of(nb), graded_test_cells(nb)
    for wrong in bank:
        assert wrong.function in tasks, wrong.label
        assert wrong.catches in cells, wrong.label
        assert wrong.catches in {
            nbgrader_meta(c)["grade_id"]
            for c in tasks[wrong.function].visible + tasks[wrong.function].hidden
        }
        assert wrong.source.strip().startswith(f"def {wrong.function}("), wrong.label
        compile(wrong.source, wrong.label, "exec")


def check_test_cells_use_only_their_function(assignment: str) -> None:
    """Each test cell names no graded function but its own (the condition of ``pack``)."""
    tasks = tasks_of(source_notebook(assignment))
    for name, task in tasks.items():
        for cell in task.visible + task.hidden:
            used = {n.id for n in ast.walk(ast.parse(cell.source)) if isinstance(n, ast.Name)}
            others = used & (set(tasks) - {name})
            assert not others, f"{nbgrader_meta(cell)['grade_id']} uses {sorted(others)}"


def student_id(index: int) -> str:
    return f"wrong{index:02d}"


def pack_bank(bank: list[Wrong]) -> list[dict[str, int]]:
    """Rounds of bank indices, at most one wrong variant per function in each round."""
    rounds: list[dict[str, int]] = []
    for index, wrong in enumerate(bank):
        free = next((r for r in rounds if wrong.function not in r), None)
        if free is None:
            rounds.append(free := {})
        free[wrong.function] = index
    return rounds


def grade_assignment(
    assignment: str, course_dir, extra: dict | None = None, pack: bool = False
) -> dict:
    """Autograde the solution, the filled release, the blank release and the whole bank.

    All in one ``nbgrader autograde`` run; returns ``{student: StudentResult}``.
    ``extra`` adds more submissions (student id -> notebook).

    Each wrong implementation is a submission of its own, ``student_id(index)``. With
    ``pack=True`` wrong variants of *different* functions share a submission (one
    nbgrader run per notebook is most of the time of these tests), and every
    ``student_id(index)`` of the pack maps to that shared result. Only for notebooks whose
    test cells call nothing but the function they test (so that one function's mistake
    cannot cost points in another function's cells).
    """
    course = make_course(course_dir)
    source, release = source_notebook(assignment), release_notebook(assignment)
    submissions = {
        "solution": source,  # the instructor's notebook as is
        "filled": fill_release(release, source),  # a student who wrote the solutions
        "blank": release,  # the unmodified student notebook
    }
    bank = BANK[assignment]
    rounds = pack_bank(bank) if pack else [{w.function: i} for i, w in enumerate(bank)]
    owners = {}
    for number, members in enumerate(rounds):
        student = f"packed{number:02d}" if pack else student_id(next(iter(members.values())))
        submissions[student] = fill_release(
            release, source, {function: bank[i].source for function, i in members.items()}
        )
        owners.update({i: student for i in members.values()})
    submissions.update(extra or {})
    results = autograde(course, assignment, submissions)
    for index, student in owners.items():
        results[student_id(index)] = results[student]
    return results


def check_full_marks(result) -> None:
    assert result.max_score > 0
    for cell in result.cells.values():
        assert not cell.errors, f"{cell.grade_id} failed:\n{cell.text}"
        assert not cell.stderr, f"{cell.grade_id} wrote to stderr:\n{cell.stderr}"
        assert cell.score == cell.max_score, cell.grade_id
        assert "ok" in cell.text, f"{cell.grade_id} printed no ok line"
    assert result.score == result.max_score


def check_blank(result) -> None:
    """Score 0, each test cell failing on the stub's NotImplementedError."""
    assert result.score == 0 and result.max_score > 0
    for cell in result.cells.values():
        assert cell.score == 0, cell.grade_id
        names = [e.get("ename") for e in cell.errors]
        assert names == ["NotImplementedError"], f"{cell.grade_id}: {names}\n{cell.text}"
        assert not cell.stderr, cell.grade_id


def check_wrong(result, wrong: Wrong) -> None:
    """The variant loses points in the cell that must catch it, with a feedback message."""
    cell = result.cells[wrong.catches]
    assert result.score < result.max_score, f"{wrong.label}: full marks"
    assert cell.score < cell.max_score, (
        f"{wrong.label}: {wrong.catches} gave full points; lost in "
        f"{[g for g, c in result.cells.items() if c.score < c.max_score]}"
    )
    names = [e.get("ename") for e in cell.errors]
    assert names == ["AssertionError"], (
        f"{wrong.label}: {wrong.catches} failed with {names}, not a checker's assertion:\n"
        f"{cell.text}"
    )
    assert "GradingError" not in cell.text and not cell.stderr
    if wrong.hint is not None:  # in the message itself, not in the cell's source code
        assert wrong.hint in cell.errors[0].get("evalue", ""), (
            f"{wrong.label}: the feedback lacks the hint {wrong.hint!r}:\n{cell.text}"
        )
