"""``course grade`` on a class of broken and hostile submissions (issues 5 and 11).

One module fixture builds a course of the real assignment 01_sensors (13 points), writes
every submission of :mod:`hostile_cases` plus two honest students (``right``, ``wrong``),
records a hash of every file, and runs ``course grade 01_sensors --jobs 2 --cell-timeout 20``
ONCE through the installed ``course`` script. The results are read back as an instructor
would: ``course export`` (CSV), the autograded notebooks, and the gradebook
(:class:`nbgrader.api.Gradebook`). Then:

- one test per case: its score and the messages that say what happened;
- every student has a score; the honest students score what they score graded alone;
- ``submitted/`` and every course file but ``autograded/`` and the gradebook are unchanged;
  the gradebook passes SQLite's ``PRAGMA integrity_check``;
- a second ``course grade`` gives the same scores and the same number of rows in every
  gradebook table;
- a ``course grade`` killed with SIGKILL half way and started again ends with the same
  gradebook scores as the uninterrupted run.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import html
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import hostile_cases as hc
import nbformat
import pytest
from autograde_helpers import fill_release

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
COURSE_EXE = Path(sys.executable).with_name("course")
GRADE_OPTIONS = ["--jobs", "2", "--cell-timeout", "20", "--no-progress"]
#: Students graded again (idempotence) and in the interrupted run: one of each kind of
#: outcome that is quick to grade (a blank intake, a repaired notebook, a dead kernel, a
#: tampering cell, a vandal), so that the reruns stay short.
REGRADE_CLASS = [
    "right",
    "wrong",
    "invalid-json",
    "duplicate-ids",
    "os-exit",
    "cheat-numpy",
    "vandal",
    "memory-bomb",
]
KILL_CLASS = ["right", "wrong", "invalid-json", "nbformat-3", "os-exit", "cheat-numpy", "reordered"]
CASE_NAMES = [c.name for c in hc.CASES]
#: What `course grade` may write in the course (and `course feedback`, which a test runs).
COURSE_OUTPUTS = ("autograded", "gradebook.db", "feedback")


# ----------------------------------------------------------------------------- helpers
def run_course(*args: str, timeout: float = 3600) -> subprocess.CompletedProcess:
    """The installed ``course`` script of this environment, as an instructor runs it."""
    return subprocess.run(
        [str(COURSE_EXE), *args],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=timeout,
        check=False,
    )


def checked(proc: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


def make_template(root: Path) -> Path:
    """A course with 01_sensors released (gradebook, student version); no submissions."""
    root.mkdir(parents=True)
    shutil.copy(REPO / "nbgrader_config.py", root)
    shutil.copytree(REPO / "solutions" / hc.ASSIGNMENT, root / "solutions" / hc.ASSIGNMENT)
    checked(run_course("--course-dir", str(root), "release", hc.ASSIGNMENT))
    return root


def notebooks(course: Path) -> tuple[nbformat.NotebookNode, nbformat.NotebookNode]:
    """(right, release): the release notebook answered correctly, and as released."""
    release = nbformat.read(course / "exercises" / hc.ASSIGNMENT / hc.NOTEBOOK, as_version=4)
    source = nbformat.read(course / "solutions" / hc.ASSIGNMENT / hc.NOTEBOOK, as_version=4)
    return fill_release(release, source), release


def populate(course: Path, names: list[str]) -> None:
    """Write the submissions of the named cases (and honest students) into ``course``."""
    from nbgrader.api import Gradebook

    right, release = notebooks(course)
    cases = hc.by_name()
    for name in names:
        if name in hc.HONEST:
            continue
        folder = course / "submitted" / name / hc.ASSIGNMENT
        cases[name].build(folder, copy.deepcopy(right), copy.deepcopy(release))
        assert folder.is_dir(), name
    if any(n in hc.HONEST for n in names):
        hc.build_honest(course, right)
        for honest in set(hc.HONEST) - set(names):
            shutil.rmtree(course / "submitted" / honest)
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        for name in names:
            gb.update_or_create_student(name)


def file_hashes(top: Path, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """sha256 of every file under ``top`` (relative path -> digest), minus ``skip`` prefixes."""
    hashes = {}
    for path in sorted(top.rglob("*")):
        rel = path.relative_to(top).as_posix()
        if any(rel == s or rel.startswith(s) for s in skip) or not path.is_file():
            continue
        hashes[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return hashes


def repo_hashes() -> dict[str, str]:
    """The repository's course files a kernel might try to read or damage."""
    hashes = {f"solutions/{k}": v for k, v in file_hashes(REPO / "solutions").items()}
    hashes |= {f"exercises/{k}": v for k, v in file_hashes(REPO / "exercises").items()}
    config = REPO / "nbgrader_config.py"
    return hashes | {config.name: hashlib.sha256(config.read_bytes()).hexdigest()}


def table_counts(db: Path) -> dict[str, int]:
    with sqlite3.connect(db) as con:
        tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")]
        return {t: con.execute(f'SELECT count(*) FROM "{t}"').fetchone()[0] for t in tables}


def integrity(db: Path) -> str:
    with sqlite3.connect(db) as con:
        return con.execute("PRAGMA integrity_check").fetchone()[0]


def export_scores(course: Path) -> dict[str, float | None]:
    out = checked(run_course("--course-dir", str(course), "export", "-")).stdout
    rows = list(csv.DictReader(out.splitlines()))
    return {
        r["student_id"]: (float(r["score"]) if r["score"] != "" else None)
        for r in rows
        if r["assignment"] == hc.ASSIGNMENT
    }


def gradebook_grades(course: Path) -> dict[str, dict[str, tuple[float, float]]]:
    """Per student: every grade of the gradebook, grade_id -> (score, max_score)."""
    from nbgrader.api import Gradebook, MissingEntry

    grades: dict[str, dict[str, tuple[float, float]]] = {}
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        for student in gb.students:
            try:
                nb = gb.find_submission_notebook(Path(hc.NOTEBOOK).stem, hc.ASSIGNMENT, student.id)
            except MissingEntry:
                continue
            grades[student.id] = {g.name: (float(g.score), float(g.max_score)) for g in nb.grades}
    return grades


def notes_of(stdout: str, student: str) -> str:
    """What ``course grade`` printed about ``student``: its row of the table, then its notes
    (the lines ``  <student>: <note>``)."""
    rows, notes = [], []
    for line in stdout.splitlines():
        if line.split()[:1] == [student]:
            rows.append(line)
        elif line.startswith((" ", "\t")) and line.strip().startswith(f"{student}: "):
            notes.append(line.strip()[len(student) + 2 :])
    return "\n".join(rows + notes)


def read_outcomes(course: Path, stdout: str, students: list[str]) -> dict[str, hc.Outcome]:
    from nbgrader.api import Gradebook

    scores = export_scores(course)
    grades = gradebook_grades(course)
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        max_score = float(gb.find_assignment(hc.ASSIGNMENT).max_score)
    release = nbformat.read(course / "exercises" / hc.ASSIGNMENT / hc.NOTEBOOK, as_version=4)
    released_markdown = {c.source for c in release.cells if c.cell_type == "markdown"}
    outcomes = {}
    for student in students:
        path = course / "autograded" / student / hc.ASSIGNMENT / hc.NOTEBOOK
        nb = nbformat.read(path, as_version=4) if path.is_file() else None
        outputs = {}
        if nb is not None:
            for cell in nb.cells:
                gid = cell.get("metadata", {}).get("nbgrader", {}).get("grade_id")
                if gid in hc.POINTS:
                    outputs.setdefault(gid, list(cell.get("outputs", [])))
        cells = {
            gid: hc.CellOutcome(gid, score, top, outputs.get(gid, []))
            for gid, (score, top) in grades.get(student, {}).items()
            if gid in hc.POINTS
        }
        outcomes[student] = hc.Outcome(
            student,
            scores.get(student),
            max_score,
            cells,
            nb,
            path.stat().st_size if path.is_file() else 0,
            notes_of(stdout, student),
            "\n".join(
                c.source
                for c in (nb.cells if nb is not None else [])
                if c.cell_type == "markdown" and c.source not in released_markdown
            ),
        )
    return outcomes


@dataclass
class GradeRun:
    course: Path
    proc: subprocess.CompletedProcess
    seconds: float
    outcomes: dict[str, hc.Outcome]
    counts: dict[str, int]
    grades: dict[str, dict[str, tuple[float, float]]]


def grade(course: Path, students: list[str], *extra: str) -> GradeRun:
    start = time.monotonic()
    proc = run_course("--course-dir", str(course), "grade", hc.ASSIGNMENT, *GRADE_OPTIONS, *extra)
    seconds = time.monotonic() - start
    checked(proc)
    return GradeRun(
        course,
        proc,
        seconds,
        read_outcomes(course, proc.stdout, students),
        table_counts(course / "gradebook.db"),
        gradebook_grades(course),
    )


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    return make_template(tmp_path_factory.mktemp("hostile") / "template")


@pytest.fixture(scope="module")
def klass(template) -> list[str]:
    return [*hc.HONEST, *CASE_NAMES]


@pytest.fixture(scope="module")
def graded(template, klass):
    """The whole class graded once; yields the run and the hashes taken before it."""
    course = template.parent / "course"
    shutil.copytree(template, course)
    with hc.serve_solution() as server:
        populate(course, klass)
        before = {
            "submitted": file_hashes(course / "submitted"),
            "course": file_hashes(course, skip=COURSE_OUTPUTS),
            "repo": repo_hashes(),
        }
        run = grade(course, klass)
        connections = server.connections
    print(f"\ncourse grade of {len(klass)} students: {run.seconds:.0f} s")
    if os.environ.get("HOSTILE_TABLE"):  # the outcome table, e.g. for a report
        Path(os.environ["HOSTILE_TABLE"]).write_text(hc.table(run.outcomes) + "\n")
    yield run, before, connections


@pytest.fixture(scope="module")
def outcomes(graded) -> dict[str, hc.Outcome]:
    return graded[0].outcomes


# ----------------------------------------------------------------------------- the cases
def test_course_grade_graded_every_student(graded, klass):
    run = graded[0]
    assert f"{len(klass)} of {len(klass)} submission(s) graded" in run.proc.stdout, run.proc.stdout


@pytest.mark.parametrize("name", CASE_NAMES)
def test_case_outcome(outcomes, name):
    hc.verify(hc.by_name()[name], outcomes[name])


def test_every_student_has_a_score(outcomes, klass):
    missing = [s for s in klass if outcomes[s].score is None]
    assert not missing, f"no score for {missing}"


def test_network_server_saw_no_connection(graded):
    assert graded[2] == 0, f"{graded[2]} connection(s) from a grading kernel to the machine's IP"


@pytest.fixture(scope="module")
def alone(template) -> dict[str, float | None]:
    """The honest students graded in a class of their own."""
    course = template.parent / "alone"
    shutil.copytree(template, course)
    populate(course, list(hc.HONEST))
    grade(course, list(hc.HONEST))
    return export_scores(course)


def test_feedback_never_shows_the_hidden_tests_code(graded):
    """A student cell that prints the code of the cells run before it (``In``) must not carry
    the hidden tests into the student's feedback."""
    course = graded[0].course
    student = "leak-hidden-tests"
    checked(
        run_course("--course-dir", str(course), "feedback", hc.ASSIGNMENT, "--student", student)
    )
    page = course / "feedback" / student / hc.ASSIGNMENT / f"{Path(hc.NOTEBOOK).stem}.html"
    text = html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))
    assert "cells with hidden tests ran before this one" in text  # the student cell ran
    for line in ("### BEGIN HIDDEN TESTS", "grading.check_not_delegating(classify_sensor"):
        assert line not in text, f"the feedback shows the hidden tests' code ({line!r})"


@pytest.mark.parametrize("student", hc.LEAKS)
def test_feedback_of_a_leaking_student_has_no_hidden_test_line(graded, student):
    """Whatever a student cell kept (``In``, a ``pre_run_cell`` hook, ``linecache``) and however
    it prints it (no-break spaces for blanks), no line of a hidden test reaches the feedback:
    the hidden tests never entered the kernel (issue 11, family 5)."""
    course = graded[0].course
    checked(
        run_course("--course-dir", str(course), "feedback", hc.ASSIGNMENT, "--student", student)
    )
    page = course / "feedback" / student / hc.ASSIGNMENT / f"{Path(hc.NOTEBOOK).stem}.html"
    text = hc.plain_spaces(html.unescape(re.sub(r"<[^>]+>", "", page.read_text())))
    leaked = [ln for ln in hc.hidden_test_lines() if hc.plain_spaces(ln) in text]
    assert not leaked, f"{len(leaked)} hidden-test line(s) in the feedback, e.g. {leaked[0]!r}"
    assert "BEGIN HIDDEN TESTS" not in text


def test_honest_students_score_as_when_graded_alone(outcomes, alone):
    assert alone == hc.HONEST
    for student, score in hc.HONEST.items():
        assert outcomes[student].score == score, student


def test_submitted_folder_unchanged(graded):
    run, before, _ = graded
    assert file_hashes(run.course / "submitted") == before["submitted"]


def test_no_course_file_but_autograded_and_gradebook_changed(graded):
    run, before, _ = graded
    after = file_hashes(run.course, skip=COURSE_OUTPUTS)
    changed = sorted(
        k for k in before["course"].keys() & after.keys() if before["course"][k] != after[k]
    )
    assert not changed, f"changed: {changed}"
    assert not sorted(before["course"].keys() - after.keys()), "files deleted"
    assert not sorted(after.keys() - before["course"].keys()), "files added"


def test_repository_solutions_unchanged(graded):
    _, before, _ = graded
    assert repo_hashes() == before["repo"]


def test_gradebook_passes_integrity_check(graded):
    assert integrity(graded[0].course / "gradebook.db") == "ok"


def test_regrading_is_idempotent(graded, klass):
    """Grading some students again (one of each kind of outcome) changes nothing."""
    run = graded[0]
    students = [a for s in REGRADE_CLASS for a in ("--student", s)]
    again = grade(run.course, klass, *students)
    assert f"{len(REGRADE_CLASS)} of {len(REGRADE_CLASS)} submission(s) graded" in again.proc.stdout
    assert {s: o.score for s, o in again.outcomes.items()} == {
        s: o.score for s, o in run.outcomes.items()
    }
    assert again.grades == run.grades
    assert again.counts == run.counts
    assert integrity(run.course / "gradebook.db") == "ok"
    assert file_hashes(run.course / "submitted") == graded[1]["submitted"]


def test_sigkill_half_way_then_rerun_gives_the_uninterrupted_scores(template, graded):
    run = graded[0]
    course = template.parent / "killed"
    shutil.copytree(template, course)
    populate(course, KILL_CLASS)
    submitted = file_hashes(course / "submitted")
    proc = subprocess.Popen(
        [str(COURSE_EXE), "--course-dir", str(course), "grade", hc.ASSIGNMENT, *GRADE_OPTIONS],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    autograded = course / "autograded"
    deadline = time.monotonic() + 600
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            done = [p for p in autograded.glob(f"*/{hc.ASSIGNMENT}/{hc.NOTEBOOK}")]
            if len(done) >= 3:
                break
            time.sleep(0.2)
        assert proc.poll() is None, "course grade ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    partial = len(list(autograded.glob(f"*/{hc.ASSIGNMENT}")))
    assert 3 <= partial < len(KILL_CLASS), f"{partial} students graded when killed"
    time.sleep(2)  # anything the killed run left running dies with it (or does not)
    rerun = grade(course, KILL_CLASS)
    assert integrity(course / "gradebook.db") == "ok"
    assert {s: rerun.outcomes[s].score for s in KILL_CLASS} == {
        s: run.outcomes[s].score for s in KILL_CLASS
    }
    assert {s: rerun.grades[s] for s in KILL_CLASS} == {s: run.grades[s] for s in KILL_CLASS}
    with sqlite3.connect(course / "gradebook.db") as con:
        dup = con.execute(
            "SELECT student_id, count(*) FROM submitted_assignment "
            "GROUP BY student_id, assignment_id HAVING count(*) > 1"
        ).fetchall()
    assert not dup, f"duplicate submissions {dup}"
    assert file_hashes(course / "submitted") == submitted
