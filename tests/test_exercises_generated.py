"""The committed student notebooks are exactly what nbgrader generates from solutions/.

The release is regenerated in a temporary course with :mod:`robotsense.course.classbuild`,
the code ``scripts/generate_exercises.py`` runs (shared with the autograding tests, see
``autograde_helpers.generated_course``), and compared byte for byte: nbgrader's output has
no volatile field (no timestamp; cell ids and checksums are computed from the sources),
so nothing is ignored. Then the release must hold no solution and no hidden test, and
every graded cell must keep its id and points.
"""

from __future__ import annotations

import json
import re

import nbformat
import pytest
from autograde_helpers import (
    HIDDEN_MARKER,
    ROOT,
    SOLUTION_MARKERS,
    generated_course,
    is_solution_cell,
    nbgrader_meta,
    notebook_path,
    run_nbgrader,
)
from traitlets.config.loader import PyFileConfigLoader

from robotsense.course.classbuild import scratch_course
from robotsense.course.layout import assignments

ASSIGNMENTS = assignments(ROOT)
STUB = ["# YOUR CODE HERE", "raise NotImplementedError()"]
MARKERS = ["BEGIN SOLUTION", "END SOLUTION", "BEGIN HIDDEN TESTS", "END HIDDEN TESTS"]


def _pair(assignment):
    source = nbformat.read(notebook_path(ROOT, "solutions", assignment), as_version=4)
    release = nbformat.read(notebook_path(ROOT, "exercises", assignment), as_version=4)
    return source, release


def _regions(source: str, begin: str, end: str) -> list[str]:
    """Lines strictly between the begin and end marker lines."""
    inside, lines = False, []
    for line in source.split("\n"):
        if begin in line:
            inside = True
        elif end in line:
            inside = False
        elif inside:
            lines.append(line)
    return lines


def test_there_are_assignments_and_each_has_its_exercise_folder():
    assert {"01_sensors", "02_calibration"} <= set(ASSIGNMENTS)
    folders = sorted(p.name for p in (ROOT / "exercises").iterdir() if p.is_dir())
    assert folders == ASSIGNMENTS


@pytest.mark.slow
@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_committed_exercises_are_byte_identical_to_a_fresh_release(assignment):
    _, released = generated_course()
    folder = ROOT / "exercises" / assignment
    committed = {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }
    assert set(committed) == set(released[assignment]), "run scripts/generate_exercises.py"
    for name, data in released[assignment].items():
        if committed[name] != data:
            fresh, old = json.loads(data), json.loads(committed[name])
            assert old == fresh, f"{name} is stale: run scripts/generate_exercises.py"
            pytest.fail(f"{name}: same JSON, different bytes: run scripts/generate_exercises.py")


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_exercises_hold_no_solution_and_no_hidden_test(assignment):
    source, release = _pair(assignment)
    text = (ROOT / "exercises" / assignment / f"{assignment}.ipynb").read_text()
    for marker in MARKERS:
        assert marker not in text
    release_lines = {ln.strip() for c in release.cells for ln in c.source.split("\n")}
    # every line only the solutions or hidden tests of the source have must be gone
    secret, public = set(), set()
    for cell in source.cells:
        hidden = _regions(cell.source, *SOLUTION_MARKERS) + _regions(
            cell.source, HIDDEN_MARKER, "### END HIDDEN TESTS"
        )
        secret.update(ln.strip() for ln in hidden)
        public.update(ln.strip() for ln in cell.source.split("\n") if ln not in hidden)
    leaked = {ln for ln in secret - public if len(ln) > 3} & release_lines
    assert not leaked, f"solution or hidden-test lines in the release: {sorted(leaked)[:5]}"


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_release_solution_cells_hold_the_def_line_and_the_stub(assignment):
    source, release = _pair(assignment)
    src = [c for c in source.cells if is_solution_cell(c)]
    rel = [c for c in release.cells if is_solution_cell(c)]
    assert len(src) == len(rel) > 0
    for s, r in zip(src, rel, strict=True):
        lines = s.source.split("\n")
        begin = next(i for i, ln in enumerate(lines) if SOLUTION_MARKERS[0] in ln)
        end = next(i for i, ln in enumerate(lines) if SOLUTION_MARKERS[1] in ln)
        indent = re.match(r"\s*", lines[begin]).group(0)
        expected = lines[:begin] + [indent + stub for stub in STUB] + lines[end + 1 :]
        assert r.source == "\n".join(expected)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_graded_cells_keep_their_ids_and_points(assignment):
    source, release = _pair(assignment)

    def graded(nb):
        return [
            (
                c.id,
                nbgrader_meta(c)["grade_id"],
                nbgrader_meta(c).get("points"),
                nbgrader_meta(c)["grade"],
                nbgrader_meta(c)["solution"],
                nbgrader_meta(c)["locked"],
                c.cell_type,
            )
            for c in nb.cells
            if nbgrader_meta(c)
        ]

    assert graded(source) == graded(release)
    assert [c.id for c in source.cells] == [c.id for c in release.cells]


def test_solution_folders_hold_only_notebooks():
    """nbgrader copies every other file into the release (see nbgrader_config.py)."""
    others = [
        p.relative_to(ROOT)
        for p in (ROOT / "solutions").rglob("*")
        if p.is_file() and p.suffix != ".ipynb" and ".ipynb_checkpoints" not in p.parts
    ]
    assert not others, f"only notebooks belong in solutions/: {others}"


@pytest.mark.slow
def test_release_copies_no_other_file_of_the_sources(tmp_path):
    course = scratch_course(tmp_path / "course", ROOT)
    folder = course / "solutions" / "01_sensors"
    extras = [
        "answers.py",
        "notes.md",
        "data.csv",
        "01_sensors.ipynb.bak",
        ".secret",
        "sub/more.txt",
        ".hidden/key.txt",
        "figure.png",
    ]
    for name in extras:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("solution text\n")
    run_nbgrader(["generate_assignment", "01_sensors", "--force"], course)
    released = sorted(
        str(p.relative_to(course / "exercises" / "01_sensors"))
        for p in (course / "exercises" / "01_sensors").rglob("*")
        if p.is_file()
    )
    assert released == ["01_sensors.ipynb"]


def test_nbgrader_config_sets_existing_traits_to_the_course_values():
    """traitlets ignores an unknown option silently: every key must be a real trait."""
    from nbgrader.coursedir import CourseDirectory
    from nbgrader.preprocessors import ClearSolutions, Execute, OverwriteCells

    config = PyFileConfigLoader("nbgrader_config.py", path=str(ROOT)).load_config()
    classes = {
        "CourseDirectory": CourseDirectory,
        "ClearSolutions": ClearSolutions,
        "Execute": Execute,
        "OverwriteCells": OverwriteCells,
    }
    assert set(config) == set(classes)
    for section, values in config.items():
        traits = classes[section].class_traits(config=True)
        for key in values:
            assert key in traits, f"{section}.{key} is not an option of nbgrader 0.9.6"
    assert config.CourseDirectory.source_directory == "solutions"
    assert config.CourseDirectory.release_directory == "exercises"
    assert config.CourseDirectory.course_id == "robotsense-perception"
    assert config.OverwriteCells.add_missing_cells is True
    assert config.ClearSolutions.code_stub == {"python": "\n".join(STUB)}
    assert 0 < config.Execute.timeout <= 120
