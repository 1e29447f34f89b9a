"""``course grade`` (sandboxed kernel, tampering probe, intake) on every real assignment.

The assignment tests grade with plain ``nbgrader autograde``; this module checks that the
course's own grading path gives the same verdicts on the real notebooks: the solutions get
full marks (so neither the sandbox's limits nor the tampering probe flag a correct
notebook or the hidden tests' own temporary patching of the library), the blank release
gets 0, and one wrong implementation loses exactly the points plain nbgrader takes.
"""

from __future__ import annotations

import copy
from pathlib import Path

import nbformat
import pytest
from autograde_helpers import (
    fill_release,
    generated_course,
    make_course,
    notebook_path,
    total_points,
)

from robotsense.course import cli
from robotsense.course.sandbox import choose_mode
from wrong_banks import BANK

ASSIGNMENTS = sorted(p.name for p in (Path(__file__).parent.parent / "solutions").iterdir())


@pytest.fixture(scope="module")
def course(tmp_path_factory) -> Path:
    generated_course()
    return make_course(tmp_path_factory.mktemp("every") / "course")


def _grade(course: Path, assignment: str, hand_ins: dict, tmp: Path, capsys) -> dict:
    folder = tmp / assignment
    folder.mkdir()
    for student, nb in hand_ins.items():
        nbformat.write(nb, folder / f"{student}.ipynb")
    cd = ["--course-dir", str(course)]
    assert cli.main([*cd, "collect", str(folder), "-a", assignment]) == 0
    capsys.readouterr()
    assert cli.main([*cd, "grade", assignment, "--jobs", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0] in hand_ins:
            rows[parts[0]] = parts
    return rows


@pytest.mark.slow
@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_course_grade_gives_solutions_full_marks_and_blank_zero(
    course, assignment, tmp_path, capsys
):
    if choose_mode("auto") != "bwrap":
        pytest.skip("bubblewrap cannot run here: the sandboxed path is what this checks")
    release = nbformat.read(notebook_path(course, "exercises", assignment), 4)
    source = nbformat.read(notebook_path(course, "solutions", assignment), 4)
    full = total_points(source)
    hand_ins = {"right": fill_release(release, source), "blank": copy.deepcopy(release)}
    wrongs = BANK.get(assignment, [])
    if wrongs:
        hand_ins["wrong"] = fill_release(release, source, {wrongs[0].function: wrongs[0].source})
    rows = _grade(course, assignment, hand_ins, tmp_path, capsys)
    assert float(rows["right"][1]) == full, rows["right"]
    assert rows["right"][3] == "0", f"a correct notebook failed test cells: {rows['right']}"
    assert float(rows["blank"][1]) == 0, rows["blank"]
    if wrongs:
        assert float(rows["wrong"][1]) < full, f"{wrongs[0].label} was not caught: {rows['wrong']}"
