"""The gradebook in PostgreSQL: ``course`` grades a small class against a real server.

A private PostgreSQL server (:mod:`pg_server`: Debian's ``postgresql``, a throw-away
cluster on 127.0.0.1, an ordinary role ``grader`` owning the database ``gradebook``) holds
the gradebook of a temp copy of the course whose ``nbgrader_config.py`` names it in
``CourseDirectory.db_url``. The installed ``course`` script releases 01_sensors, collects
three students (right = the solutions filled in, wrong = ``tof_distance`` without the
halving of the round trip, blank = the release notebook), grades, exports and grades again
(with ``--jobs 3``).
The scores are read twice: from ``course export`` and with SQL from the server's tables.
Skipped without the PostgreSQL programs, except in CI (the variable ``CI`` set): then it fails.
Select it with ``pytest -k postgresql``.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from pathlib import Path

import nbformat
import pg_server
import pytest

from robotsense.course.classbuild import scratch_course

REPO = Path(__file__).resolve().parents[1]
ASSIGNMENT = "01_sensors"
STUDENTS = ("s1", "s2", "s3")  # right, wrong, blank

# The round trip taken for the distance: the time of flight is not halved.
WRONG_TOF = """\
def tof_distance(t, speed):
    import numpy as np

    d = np.asarray(speed, dtype=float) * np.asarray(t, dtype=float)
    return float(d) if d.ndim == 0 else d
"""

# One row per (student, test cell) of the assignment, straight from nbgrader's tables.
CELL_SCORES = """
SELECT st.id, bc.name, gc.max_score, COALESCE(g.manual_score, g.auto_score)
FROM grade g
JOIN base_cell bc ON bc.id = g.cell_id
JOIN grade_cells gc ON gc.id = g.cell_id
JOIN submitted_notebook sn ON sn.id = g.notebook_id
JOIN submitted_assignment sa ON sa.id = sn.assignment_id
JOIN assignment a ON a.id = sa.assignment_id
JOIN student st ON st.id = sa.student_id
WHERE a.name = :assignment
"""
TABLES = ("student", "submitted_assignment", "submitted_notebook", "grade", "comment")


@pytest.fixture(scope="session")
def postgres() -> Iterator[pg_server.PostgresServer]:
    """A private PostgreSQL server for this test session (stopped and removed afterwards)."""
    pg_server.require_postgres()
    with pg_server.private_server(database="gradebook", user="grader") as server:
        yield server


def run_course(course_dir: Path, *args: str) -> subprocess.CompletedProcess:
    """The installed ``course`` script of this environment, as an instructor runs it."""
    exe = Path(sys.executable).with_name("course")
    proc = subprocess.run(
        [str(exe), "--course-dir", str(course_dir), *args],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=900,
    )
    assert proc.returncode == 0, f"course {' '.join(args)}:\n{proc.stdout}\n{proc.stderr}"
    return proc


def three_students(course_dir: Path) -> dict[str, str]:
    """Notebook texts of s1 (right), s2 (wrong tof_distance) and s3 (blank)."""
    (release_path,) = (course_dir / "exercises" / ASSIGNMENT).glob("*.ipynb")
    release = nbformat.read(release_path, 4)
    source = nbformat.read(course_dir / "solutions" / ASSIGNMENT / release_path.name, 4)
    solutions = {
        c.metadata["nbgrader"]["grade_id"]: c.source
        for c in source.cells
        if c.metadata.get("nbgrader", {}).get("solution")
    }
    (tof,) = (k for k, v in solutions.items() if v.startswith("def tof_distance("))

    def filled(replace: dict[str, str]) -> str:
        nb = nbformat.from_dict(json.loads(nbformat.writes(release)))
        for cell in nb.cells:
            grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
            if cell.metadata.get("nbgrader", {}).get("solution") and grade_id in solutions:
                cell.source = replace.get(grade_id, solutions[grade_id])
        return nbformat.writes(nb)

    return {"s1": filled({}), "s2": filled({tof: WRONG_TOF}), "s3": nbformat.writes(release)}


def database_state(url: str) -> tuple[dict[str, int], dict[str, dict[str, tuple[float, float]]]]:
    """(rows per table, {student: {test cell: (score, max)}}) as the server holds them."""
    import sqlalchemy as sa

    engine = sa.create_engine(url)
    try:
        with engine.connect() as conn:
            counts = {
                t: conn.execute(sa.text(f"SELECT count(*) FROM {t}")).scalar() for t in TABLES
            }
            cells: dict[str, dict[str, tuple[float, float]]] = {}
            for student, cell, top, score in conn.execute(
                sa.text(CELL_SCORES), {"assignment": ASSIGNMENT}
            ):
                cells.setdefault(student, {})[cell] = (float(score), float(top))
    finally:
        engine.dispose()
    return counts, cells


@pytest.mark.slow
def test_grading_a_small_class_with_the_gradebook_in_postgresql(postgres, tmp_path):
    course_dir = scratch_course(tmp_path / "course", REPO, only=[ASSIGNMENT])
    url = postgres.url("psycopg")
    with open(course_dir / "nbgrader_config.py", "a") as fh:
        fh.write(f"\nc.CourseDirectory.db_url = {url!r}\n")

    run_course(course_dir, "release", ASSIGNMENT)
    archive = tmp_path / "lms.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for student, text in three_students(course_dir).items():
            zf.writestr(f"{student}_{ASSIGNMENT}.ipynb", text)
    run_course(course_dir, "collect", str(archive), "--assignment", ASSIGNMENT)
    run_course(course_dir, "grade", ASSIGNMENT, "--no-progress")

    # the export, from the PostgreSQL gradebook through course and nbgrader
    proc = run_course(course_dir, "export", "-", "--assignment", ASSIGNMENT)
    rows = {r["student_id"]: r for r in csv.DictReader(proc.stdout.splitlines())}
    assert sorted(rows) == list(STUDENTS), proc.stdout
    score = {s: float(rows[s]["score"]) for s in STUDENTS}
    full = float(rows["s1"]["max_score"])
    assert full == 13
    assert score["s1"] == full
    assert 0 < score["s2"] < full
    assert score["s3"] == 0

    # the same scores, read with SQL from the server's tables
    counts, cells = database_state(url)
    assert sorted(cells) == list(STUDENTS)
    for student in STUDENTS:
        assert sum(s for s, _ in cells[student].values()) == score[student], student
        assert sum(m for _, m in cells[student].values()) == full, student
    lost = sorted(name for name, (s, m) in cells["s2"].items() if s < m)
    assert lost and all(name.startswith("tof_distance") for name in lost), lost
    assert counts["student"] == 3 and counts["submitted_assignment"] == 3
    assert counts["grade"] == 3 * len(cells["s1"])

    # no SQLite gradebook anywhere in the course folder
    assert not (course_dir / "gradebook.db").exists()
    assert not sorted(course_dir.rglob("*.db")), sorted(course_dir.rglob("*.db"))

    # grading again, three students at a time, replaces the grades: it adds no rows
    run_course(course_dir, "grade", ASSIGNMENT, "--no-progress", "--jobs", "3")
    assert database_state(url) == (counts, cells)
    assert not (course_dir / "gradebook.db").exists()
