"""Tests of the instructor's ``course`` command (robotsense.course).

Fast tests: the collect naming rule, collecting from zips and folders (traversal, odd ids,
links, duplicates, backups on re-collect) and the user errors, on a tiny fixture course
(one function ``double``, one solution cell, test cells of 1 and 2 points, the second with a
hidden test) built with nbformat in a temp dir. Slow tests: release, then collect, grade,
feedback and export end to end for three fake students (right = the solution filled in,
wrong = a wrong implementation, blank = the release notebook untouched), on the fixture
and on the real 01_sensors assignment. Everything runs in temp copies, never in the
repository's own submitted/ or gradebook.db.
"""

from __future__ import annotations

import csv
import html
import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import nbformat
import pytest

from robotsense.course import cli, steps
from robotsense.course.classbuild import scratch_course
from robotsense.course.collect import MAX_NOTEBOOK_BYTES, SkipFile, match_name, student_of
from robotsense.course.layout import Course

REPO = Path(__file__).resolve().parents[1]

CONFIG = """\
c = get_config()
c.CourseDirectory.source_directory = "solutions"
c.CourseDirectory.release_directory = "exercises"
c.OverwriteCells.add_missing_cells = True
"""

SOLUTION = """\
def double(x):
    \"\"\"Return twice x.\"\"\"
    ### BEGIN SOLUTION
    return 2 * x
    ### END SOLUTION"""

# Right for x = 2 only: passes the 1-point test, fails the 2-point one.
WRONG = """\
def double(x):
    \"\"\"Return twice x.\"\"\"
    return x + 2"""

HIDDEN_LINE = "assert double(0) == 0"


def _meta(grade_id: str, *, solution: bool, points: float | None = None) -> dict:
    meta = {
        "grade": points is not None,
        "grade_id": grade_id,
        "locked": not solution,
        "schema_version": 3,
        "solution": solution,
        "task": False,
    }
    if points is not None:
        meta["points"] = points
    return {"nbgrader": meta}


def fixture_notebook() -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3"}
    nb.cells = [
        nbformat.v4.new_markdown_cell("# Demo\nWrite `double(x)`, which returns `2 x`."),
        nbformat.v4.new_code_cell(SOLUTION, metadata=_meta("double", solution=True)),
        nbformat.v4.new_code_cell(
            "assert double(2) == 4", metadata=_meta("test_double_two", solution=False, points=1)
        ),
        nbformat.v4.new_code_cell(
            "assert double(-1.5) == -3.0\n### BEGIN HIDDEN TESTS\n"
            f"{HIDDEN_LINE}\n### END HIDDEN TESTS",
            metadata=_meta("test_double_negative", solution=False, points=2),
        ),
    ]
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"cell-{i}"
    return nb


def make_fixture_course(root: Path) -> Path:
    """A course with nbgrader_config.py and solutions/01_demo/demo.ipynb (3 points)."""
    root.mkdir(parents=True)
    (root / "nbgrader_config.py").write_text(CONFIG)
    folder = root / "solutions" / "01_demo"
    folder.mkdir(parents=True)
    nbformat.write(fixture_notebook(), folder / "demo.ipynb")
    return root


def run_course(*args: str) -> subprocess.CompletedProcess:
    """Run the installed ``course`` script of this environment (a separate process)."""
    exe = Path(sys.executable).with_name("course")
    return subprocess.run(
        [str(exe), *args], capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=900
    )


def student_versions(
    course_dir: Path, assignment: str, notebook: str, wrong: tuple[str, str]
) -> tuple[str, str, str]:
    """(right, wrong, blank) notebook texts made from the release and source notebooks.

    right: each solution cell of the release notebook gets the source's cell (the solution
    filled in); wrong: right, but solution cell ``wrong[0]`` (a grade_id) holds ``wrong[1]``;
    blank: the release notebook as it is.
    """
    release = nbformat.read(course_dir / "exercises" / assignment / f"{notebook}.ipynb", 4)
    source = nbformat.read(course_dir / "solutions" / assignment / f"{notebook}.ipynb", 4)
    solutions = {
        c.metadata["nbgrader"]["grade_id"]: c.source
        for c in source.cells
        if c.metadata.get("nbgrader", {}).get("solution")
    }
    assert wrong[0] in solutions, f"no solution cell {wrong[0]!r} in {assignment}"

    def filled(replace: dict[str, str]) -> str:
        nb = nbformat.from_dict(json.loads(nbformat.writes(release)))
        for cell in nb.cells:
            meta = cell.metadata.get("nbgrader", {})
            if meta.get("solution") and meta.get("grade_id") in solutions:
                cell.source = replace.get(meta["grade_id"], solutions[meta["grade_id"]])
        return nbformat.writes(nb)

    return filled({}), filled({wrong[0]: wrong[1]}), nbformat.writes(release)


def zip_students(path: Path, notebooks: dict[str, str], assignment: str) -> Path:
    """An LMS-like zip: ``<student>_<assignment>.ipynb`` per student."""
    with zipfile.ZipFile(path, "w") as zf:
        for student, text in notebooks.items():
            zf.writestr(f"{student}_{assignment}.ipynb", text)
    return path


def read_csv(text: str) -> list[dict]:
    return list(csv.DictReader(text.splitlines()))


def table_rows(out: str) -> dict[str, list[str]]:
    """The per-student rows of ``course grade``'s table, split into words, by student."""
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("student "))
    rows = {}
    for line in lines[start + 1 :]:
        if line.startswith("Failures per test cell"):
            break
        rows[line.split()[0]] = line.split()
    return rows


def html_text(path: Path) -> str:
    """The text of an HTML file as a reader sees it (tags removed, entities decoded)."""
    return html.unescape(re.sub(r"<[^>]+>", "", path.read_text()))


def _nb_text(source: str = SOLUTION) -> str:
    nb = fixture_notebook()
    nb.cells[1].source = source
    return nbformat.writes(nb)


@pytest.fixture(scope="session")
def released_template(tmp_path_factory) -> Path:
    """The fixture course after ``course release`` (made once; tests work on copies)."""
    root = make_fixture_course(tmp_path_factory.mktemp("template") / "course")
    assert cli.main(["--course-dir", str(root), "release"]) == 0
    return root


@pytest.fixture
def course_dir(tmp_path: Path) -> Path:
    """A fresh fixture course: not released, no gradebook."""
    return make_fixture_course(tmp_path / "course")


@pytest.fixture
def released(released_template: Path, tmp_path: Path) -> Path:
    """A copy of the released fixture course (student version, zip, gradebook)."""
    return Path(shutil.copytree(released_template, tmp_path / "released"))


# --------------------------------------------------------------------- naming rule
@pytest.mark.parametrize(
    ("name", "student"),
    [
        ("s1234.ipynb", "s1234"),
        ("s1234_late_01_sensors.ipynb", "s1234"),
        ("s1234_01_sensors.IPYNB", "s1234"),
        ("jane.doe-2/anything.ipynb", "jane.doe-2"),
        ("s1234_attempt2/demo.ipynb", "s1234"),
        ("s9\\work.ipynb", "s9"),
    ],
)
def test_naming_rule_student_is_part_before_first_underscore(name, student):
    assert match_name(name, ["demo"]) == (student, "demo")


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("../s1.ipynb", "traversal"),
        ("s1/../../etc.ipynb", "traversal"),
        ("/abs/s1.ipynb", "traversal"),
        ("C:\\x\\s1.ipynb", "traversal"),
        ("s1/sub/deep.ipynb", "too deep"),
        ("s 1.ipynb", "odd student id"),
        ("s1;rm.ipynb", "odd student id"),
        ("_s1.ipynb", "odd student id"),
        ("-rf.ipynb", "odd student id"),
        ("s1/notes.txt", "not a notebook"),
        (".hidden.ipynb", "hidden"),
        ("__MACOSX/._s1.ipynb", "hidden"),
        ("s1/.ipynb_checkpoints/demo-checkpoint.ipynb", "hidden"),
    ],
)
def test_naming_rule_rejects_traversal_odd_ids_and_other_files(name, reason):
    with pytest.raises(SkipFile, match=reason):
        match_name(name, ["demo"])


def test_naming_rule_with_several_notebooks_needs_the_notebook_name():
    notebooks = ["lab", "quiz"]
    assert match_name("s1_late_quiz.ipynb", notebooks) == ("s1", "quiz")
    assert match_name("s1/lab.ipynb", notebooks) == ("s1", "lab")
    with pytest.raises(SkipFile, match="which notebook"):
        match_name("s1.ipynb", notebooks)
    with pytest.raises(SkipFile, match="which notebook"):
        match_name("s1_other.ipynb", notebooks)


def test_student_of_strips_extension_and_rest():
    assert student_of("s1234_late_01_sensors.ipynb") == "s1234"
    assert student_of("s1234.ipynb") == "s1234"


# ------------------------------------------------------------------------- collect
def test_collect_zip_files_submissions_and_reports_skipped(course_dir, tmp_path, capsys):
    archive = tmp_path / "subs.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("s1_late_01_demo.ipynb", _nb_text())
        zf.writestr("s2.ipynb", _nb_text())
        zf.writestr("s3/whatever.ipynb", _nb_text())
        zf.writestr("../evil.ipynb", _nb_text())
        zf.writestr("bad id.ipynb", _nb_text())
        zf.writestr("readme.txt", "hello")
        zf.writestr("s4.ipynb", "{not json")
    code = cli.main(["--course-dir", str(course_dir), "collect", str(archive), "-a", "01_demo"])
    out = capsys.readouterr().out
    assert code == 0
    for student in ("s1", "s2", "s3"):
        folder = course_dir / "submitted" / student / "01_demo"
        assert (folder / "demo.ipynb").read_text() == _nb_text()
        assert (folder / "timestamp.txt").read_text().strip().endswith("UTC")
    assert sorted(p.name for p in (course_dir / "submitted").iterdir()) == ["s1", "s2", "s3"]
    assert not (tmp_path / "evil.ipynb").exists()
    assert "Skipped 4 file(s)" in out
    assert "../evil.ipynb: '..' in the path refused" in out
    assert "bad id.ipynb: odd student id" in out
    assert "readme.txt: not a notebook" in out
    assert "s4.ipynb: not a readable notebook" in out
    assert "run `course release 01_demo` before grading" in out
    with Course(course_dir).gradebook() as gb:
        assert sorted(s.id for s in gb.students) == ["s1", "s2", "s3"]


def test_collect_folder_refuses_symlinks_and_duplicates(released, tmp_path, capsys):
    src = tmp_path / "download"
    (src / "s2").mkdir(parents=True)
    (src / "s1_01_demo.ipynb").write_text(_nb_text())
    (src / "s2" / "demo.ipynb").write_text(_nb_text())
    (src / "s2_late.ipynb").write_text(_nb_text())  # a second file for s2: ambiguous
    secret = tmp_path / "secret.ipynb"
    secret.write_text(_nb_text())
    (src / "s5.ipynb").symlink_to(secret)
    (src / "s6").symlink_to(tmp_path)
    code = cli.main(["--course-dir", str(released), "collect", str(src), "-a", "01_demo"])
    out = capsys.readouterr().out
    assert code == 0
    assert sorted(p.name for p in (released / "submitted").iterdir()) == ["s1"]
    assert "s5.ipynb: symbolic link refused" in out
    assert "s6: symbolic link refused" in out
    assert "several files for student 's2'" in out


def test_recollect_moves_earlier_submission_to_backup(released, tmp_path, capsys):
    src = tmp_path / "dl"
    src.mkdir()
    first, second = _nb_text(SOLUTION), _nb_text(WRONG)
    (src / "s1.ipynb").write_text(first)
    args = ["--course-dir", str(released), "collect", str(src), "-a", "01_demo"]
    assert cli.main(args) == 0
    (src / "s1.ipynb").write_text(second)
    assert cli.main(args) == 0
    assert cli.main(args) == 0
    out = capsys.readouterr().out
    target = released / "submitted" / "s1" / "01_demo"
    assert (target / "demo.ipynb").read_text() == second
    backups = sorted((released / "submitted-backup" / "s1" / "01_demo").iterdir())
    assert len(backups) == 2
    assert (backups[0] / "demo.ipynb").read_text() == first
    assert (backups[0] / "timestamp.txt").is_file()
    assert (backups[1] / "demo.ipynb").read_text() == second
    assert "earlier submission moved to submitted-backup/s1/01_demo/" in out


def test_collect_dry_run_writes_nothing(course_dir, tmp_path, capsys):
    src = tmp_path / "dl"
    src.mkdir()
    (src / "s1.ipynb").write_text(_nb_text())
    args = ["--course-dir", str(course_dir), "collect", str(src), "-a", "01_demo", "--dry-run"]
    assert cli.main(args) == 0
    assert "Would collect 1 submission(s)" in capsys.readouterr().out
    assert not (course_dir / "submitted").exists()
    assert not (course_dir / "gradebook.db").exists()


def test_collect_with_nothing_usable_exits_1(course_dir, tmp_path, capsys):
    src = tmp_path / "dl"
    src.mkdir()
    (src / "notes.txt").write_text("x")
    assert cli.main(["--course-dir", str(course_dir), "collect", str(src), "-a", "01_demo"]) == 1
    assert "no submission collected" in capsys.readouterr().err


def test_collect_skips_oversized_zip_member(released, tmp_path, capsys):
    archive = tmp_path / "big.zip"
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("s1.ipynb", b" " * (MAX_NOTEBOOK_BYTES + 1))
        zf.writestr("s2.ipynb", _nb_text())
    assert cli.main(["--course-dir", str(released), "collect", str(archive), "-a", "01_demo"]) == 0
    assert "s1.ipynb: larger than" in capsys.readouterr().out
    assert not (released / "submitted" / "s1").exists()


# ------------------------------------------------------------------- user errors
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--course-dir", "{missing}", "release"], "does not exist"),
        (["--course-dir", "{empty}", "release"], "no nbgrader_config.py"),
        (["--course-dir", "{course}", "release", "99_nope"], "no assignment '99_nope'"),
        (["--course-dir", "{course}", "collect", "{missing}", "-a", "01_demo"], "does not exist"),
        (["--course-dir", "{course}", "collect", "{config}", "-a", "01_demo"], "neither a folder"),
        (["--course-dir", "{course}", "collect", "{empty}", "-a", "../x"], "odd assignment name"),
        (["--course-dir", "{course}", "grade", "01_demo"], "not in the gradebook"),
        (["--course-dir", "{course}", "grade"], "no assignment has submissions"),
        (["--course-dir", "{course}", "feedback", "01_demo"], "nothing autograded"),
        (["--course-dir", "{course}", "export", "g.csv"], "no gradebook"),
        (["--course-dir", "{released}", "grade", "01_demo"], "no submissions of 01_demo"),
        (["--course-dir", "{released}", "export", "{empty}"], "is a folder"),
        (["--course-dir", "{released}", "export", "-", "-a", "9"], "no assignment '9'"),
    ],
)
def test_user_errors_give_a_message_and_exit_2(
    course_dir, released, tmp_path, capsys, argv, message
):
    empty = tmp_path / "empty"
    empty.mkdir()
    paths = {
        "missing": tmp_path / "missing",
        "empty": empty,
        "course": course_dir,
        "released": released,
        "config": course_dir / "nbgrader_config.py",
    }
    assert cli.main([a.format(**paths) for a in argv]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.startswith(f"course {argv[2]}: error: ")


def test_installed_script_reports_user_error_without_traceback(tmp_path):
    proc = run_course("--version")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("course ")
    proc = run_course("--course-dir", str(tmp_path), "export", "grades.csv")
    assert proc.returncode == 2
    assert "no nbgrader_config.py" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_broken_config_is_a_user_error(course_dir, capsys):
    (course_dir / "nbgrader_config.py").write_text("c = get_config()\nc.Foo = 1/0\n")
    assert cli.main(["--course-dir", str(course_dir), "release"]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_usage_errors_exit_2(capsys):
    assert cli.main([]) == 2
    assert cli.main(["collect", "x"]) == 2  # --assignment is required
    assert "--assignment" in capsys.readouterr().err


def test_help_of_every_command_exits_0(capsys):
    assert cli.main(["--help"]) == 0
    for command in cli.COMMANDS:
        assert cli.main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert "part before the first underscore" in out
    assert "score column is EMPTY" in out
    assert "--course-dir DIR" in out


# ------------------------------------------------------------------------- release
@pytest.mark.slow
def test_release_writes_student_version_zip_and_gradebook_entry(released):
    student = released / "exercises" / "01_demo" / "demo.ipynb"
    text = student.read_text()
    assert "return 2 * x" not in text and HIDDEN_LINE not in text
    assert "raise NotImplementedError" in text
    archive = released / "release" / "01_demo.zip"
    with zipfile.ZipFile(archive) as zf:
        # the notebook and, next to it, the students' wheel of robotsense (README)
        assert zf.namelist() == ["01_demo/demo.ipynb", "01_demo/robotsense-0.1.0-py3-none-any.whl"]
        assert zf.read("01_demo/demo.ipynb") == student.read_bytes()
    first = archive.read_bytes()
    assert cli.main(["--course-dir", str(released), "release", "01_demo"]) == 0
    assert archive.read_bytes() == first  # the same release gives the same zip
    with Course(released).gradebook() as gb:
        assert gb.find_assignment("01_demo").max_score == 3


# ------------------------------------------------------------------- end to end
@pytest.mark.slow
def test_fixture_end_to_end_collect_grade_feedback_export(released, tmp_path, capsys):
    right, wrong, blank = student_versions(released, "01_demo", "demo", ("double", WRONG))
    archive = zip_students(
        tmp_path / "lms.zip", {"right": right, "wrong": wrong, "blank": blank}, "01_demo"
    )
    cd = ["--course-dir", str(released)]
    assert cli.main([*cd, "collect", str(archive), "--assignment", "01_demo"]) == 0
    assert "Collected 3 submission(s)" in capsys.readouterr().out

    assert cli.main([*cd, "grade", "01_demo"]) == 0
    captured = capsys.readouterr()
    assert "grading 01_demo" in captured.err  # the progress bar
    assert "3 of 3 submission(s) graded" in captured.out
    rows = table_rows(captured.out)
    assert rows["right"][1:4] == ["3", "3", "0"]
    assert rows["wrong"][1:5] == ["1", "3", "1", "of"] and rows["wrong"][-1] == (
        "test_double_negative"
    )
    assert rows["blank"][1:4] == ["0", "3", "2"]
    assert "test_double_negative  2" in captured.out  # failures per test cell
    assert "test_double_two       1" in captured.out

    assert cli.main([*cd, "feedback", "01_demo"]) == 0
    out = capsys.readouterr().out
    for student in ("right", "wrong", "blank"):
        assert (released / "feedback" / student / "01_demo" / "demo.html").is_file()
        assert f"feedback/{student}/01_demo/demo.html" in out
    text = html_text(released / "feedback" / "wrong" / "01_demo" / "demo.html")
    assert "assert double(-1.5) == -3.0" in text and "AssertionError" in text
    assert HIDDEN_LINE not in text  # hidden test code neither in source nor traceback
    assert "most recent call last" not in text

    grades = tmp_path / "grades.csv"
    assert cli.main([*cd, "export", str(grades)]) == 0
    assert grades.read_text().splitlines()[0] == "student_id,assignment,score,max_score"
    expected = [
        {"student_id": "blank", "assignment": "01_demo", "score": "0", "max_score": "3"},
        {"student_id": "right", "assignment": "01_demo", "score": "3", "max_score": "3"},
        {"student_id": "wrong", "assignment": "01_demo", "score": "1", "max_score": "3"},
    ]
    assert read_csv(grades.read_text()) == expected

    # Re-grading is idempotent; a student in the gradebook without submission: empty score.
    with Course(released).gradebook() as gb:
        gb.update_or_create_student("absent")
    capsys.readouterr()
    assert cli.main([*cd, "grade", "--student", "wrong", "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert table_rows(captured.out)["wrong"] == rows["wrong"]
    assert cli.main([*cd, "export", "-", "--assignment", "01_demo"]) == 0
    absent = {"student_id": "absent", "assignment": "01_demo", "score": "", "max_score": "3"}
    assert read_csv(capsys.readouterr().out) == [absent, *expected]

    assert cli.main([*cd, "feedback", "01_demo", "--student", "wrong", "--show-hidden-tests"]) == 0
    text = html_text(released / "feedback" / "wrong" / "01_demo" / "demo.html")
    assert HIDDEN_LINE in text and "most recent call last" in text


ORPHAN_MARK = "7777.25"  # argument of a `sleep` the endless submission starts


def test_a_submitted_folder_that_is_not_a_student_id_gets_a_not_graded_row(released, capsys):
    # A folder put into submitted/ by hand under a name such as "--help" is not graded (it
    # would act on nbgrader's command line) but must not vanish from the table either.
    right, _, _ = student_versions(released, "01_demo", "demo", ("double", WRONG))
    for student in ("right", "--help"):
        folder = released / "submitted" / student / "01_demo"
        folder.mkdir(parents=True)
        (folder / "demo.ipynb").write_text(right)
    cd = ["--course-dir", str(released)]
    assert cli.main([*cd, "grade", "01_demo", "--no-progress"]) == 0
    out = capsys.readouterr().out
    rows = table_rows(out)
    assert rows["right"][1:4] == ["3", "3", "0"]
    assert rows["--help"][1:3] == ["-", "NOT"] and "(skipped)" in " ".join(rows["--help"])
    assert "not a student id" in out


def _processes_with(argument: str) -> list[int]:
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if argument.encode() in args:
            found.append(int(entry.name))
    return found


@pytest.mark.slow
def test_failing_students_do_not_stop_the_others(released, tmp_path, capsys):
    right, _, _ = student_versions(released, "01_demo", "demo", ("double", WRONG))
    dying, endless = nbformat.reads(right, 4), nbformat.reads(right, 4)
    dying.cells[1].source = SOLUTION + "\nimport os\nos._exit(1)  # the kernel dies"
    endless.cells[1].source = (
        SOLUTION
        + f"\nimport subprocess, time\nsubprocess.Popen(['sleep', '{ORPHAN_MARK}'])\n"
        + "while True:\n    time.sleep(1)"
    )
    src = tmp_path / "dl"
    src.mkdir()
    (src / "a1.ipynb").write_text(nbformat.writes(dying))
    (src / "b2.ipynb").write_text(nbformat.writes(endless))
    (src / "c3.ipynb").write_text(right)
    cd = ["--course-dir", str(released)]
    assert cli.main([*cd, "collect", str(src), "-a", "01_demo"]) == 0
    capsys.readouterr()
    # 40 s per student: far beyond the few seconds the right submission takes (its kernel,
    # the trusted test process, nbgrader), on a loaded machine too, and far below the
    # limit per cell, so that the endless student is stopped as a whole
    grade = ["grade", "01_demo", "--timeout", "40", "--cell-timeout", "300", "--no-progress"]
    assert cli.main([*cd, *grade]) == 0
    out = capsys.readouterr().out
    assert "2 of 3 submission(s) graded" in out
    rows = {line.split()[0]: line for line in out.splitlines() if line[:2] in ("a1", "b2", "c3")}
    # the kernel died in the solution cell: graded, every test cell after it 0 (NotRun)
    assert rows["a1"].split()[1:6] == ["0", "3", "2", "of", "2"]
    graded = nbformat.read(released / "autograded" / "a1" / "01_demo" / "demo.ipynb", 4)
    errors = [o.ename for c in graded.cells for o in c.get("outputs", []) if "ename" in o]
    assert errors[0] == "KernelDied" and set(errors[1:]) == {"NotRun"}
    assert "NOT GRADED (timeout)" in rows["b2"]
    assert rows["c3"].split()[1:4] == ["3", "3", "0"]  # graded by a fresh worker
    assert not _processes_with(ORPHAN_MARK), "the endless student's child process survived"
    assert cli.main([*cd, "export", "-"]) == 0
    assert read_csv(capsys.readouterr().out) == [
        {"student_id": "a1", "assignment": "01_demo", "score": "0", "max_score": "3"},
        {"student_id": "b2", "assignment": "01_demo", "score": "", "max_score": "3"},
        {"student_id": "c3", "assignment": "01_demo", "score": "3", "max_score": "3"},
    ]


# ---------------------------------------------------------- the real assignment
REAL = "01_sensors"

# A typical mistake: the time of flight is the round trip, the distance is half of it.
WRONG_TOF = """\
def tof_distance(t, speed):
    import numpy as np

    d = np.asarray(speed, dtype=float) * np.asarray(t, dtype=float)
    return float(d) if d.ndim == 0 else d
"""


@pytest.mark.slow
def test_real_01_sensors_end_to_end(tmp_path, capsys):
    course_dir = scratch_course(tmp_path / "course", REPO, only=[REAL])
    cd = ["--course-dir", str(course_dir)]
    assert cli.main([*cd, "release", REAL]) == 0
    assert (course_dir / "release" / f"{REAL}.zip").is_file()

    (notebook,) = Course(course_dir).notebooks(REAL)
    source = nbformat.read(course_dir / "solutions" / REAL / f"{notebook}.ipynb", 4)
    meta = [c.metadata.get("nbgrader", {}) for c in source.cells]
    tof_cell = next(
        m["grade_id"]
        for m, c in zip(meta, source.cells, strict=True)
        if m.get("solution") and c.source.startswith("def tof_distance(")
    )
    points = {m["grade_id"]: float(m["points"]) for m in meta if m.get("grade")}
    full = sum(points.values())

    right, wrong, blank = student_versions(course_dir, REAL, notebook, (tof_cell, WRONG_TOF))
    archive = zip_students(tmp_path / "lms.zip", {"s1": right, "s2": wrong, "s3": blank}, REAL)
    assert cli.main([*cd, "collect", str(archive), "--assignment", REAL]) == 0

    proc = run_course(*cd, "grade", REAL)  # the installed script, as an instructor runs it
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 of 3 submission(s) graded" in proc.stdout, proc.stdout
    failed = steps.submission_scores(Course(course_dir), REAL, "s2").failed_tests
    assert failed and all(name.startswith("tof_distance") for name in failed), failed
    wrong_score = full - sum(points[name] for name in failed)

    assert cli.main([*cd, "feedback", REAL]) == 0
    for student in ("s1", "s2", "s3"):
        page = course_dir / "feedback" / student / REAL / f"{notebook}.html"
        assert "BEGIN HIDDEN TESTS" not in html_text(page)

    capsys.readouterr()
    assert cli.main([*cd, "export", "-"]) == 0
    rows = read_csv(capsys.readouterr().out)
    scores = {r["student_id"]: (float(r["score"]), float(r["max_score"])) for r in rows}
    assert scores == {"s1": (full, full), "s2": (wrong_score, full), "s3": (0.0, full)}
    assert 0 < wrong_score < full


# ------------------------------------------------------------------ slots of one machine
def test_two_grading_runs_at_once_never_hold_the_same_slot_number(tmp_path, monkeypatch):
    # the slot number gives the kernels their user ids: two classes graded at once (or the
    # tests on two cores) must not put two students' kernels under one user
    import os

    from robotsense.course import autograde

    monkeypatch.setattr(autograde.tempfile, "gettempdir", lambda: str(tmp_path))
    first, fd1 = autograde.claim_slot(0, 3, "local")
    second, fd2 = autograde.claim_slot(0, 3, "local")
    third, fd3 = autograde.claim_slot(0, 3, "local")
    assert sorted([first, second, third]) == [0, 1, 2]
    with pytest.raises(autograde.WorkerError, match="all 3 local slot numbers"):
        autograde.claim_slot(0, 3, "local")
    os.close(fd2)  # a run that ends (or dies) frees its number for the next
    again, fd4 = autograde.claim_slot(0, 3, "local")
    assert again == second
    for fd in (fd1, fd3, fd4):
        os.close(fd)


def test_a_slot_takes_the_next_hand_in_while_its_worker_grades_and_keeps_every_student(tmp_path):
    # grade_pipelined, with a stand-in for the slot's worker that records the order of events
    from types import SimpleNamespace

    from robotsense.course import autograde
    from robotsense.course.layout import NbgraderResult

    events: list[str] = []

    class Slot:
        assignment = "a1"
        scratch = tmp_path / "scratch"
        course = SimpleNamespace(
            coursedir=SimpleNamespace(submitted_directory="submitted", autograded_directory="ag")
        )
        notes: list[str] = []

        def send(self, student):
            events.append(f"send {student}")
            if student == "s3":
                raise BrokenPipeError("the worker's pipe is closed")

        def receive(self, student):
            events.append(f"receive {student}")
            if student == "s5":
                raise RuntimeError("a result line that does not parse")
            self.notes = [f"note of {student}"]
            (self.scratch / "ag" / student / "a1").mkdir(parents=True)
            return NbgraderResult(0, "")

    todo = ["s1", "s2", "s3", "s4", "s5", "s6"]

    def prepare(student, folder):
        events.append(f"intake {student}")
        if student == "s2":
            raise ValueError("not a notebook")
        folder.mkdir(parents=True)
        return [f"intake note of {student}"]

    def apply(student, db, graded):
        events.append(f"apply {student}")

    def next_student():
        return todo.pop(0) if todo else None

    graded = list(autograde.grade_pipelined(Slot(), next_student, prepare, apply))
    by_name = {g.student: g for g in graded}
    assert sorted(by_name) == ["s1", "s2", "s3", "s4", "s5", "s6"], "every student once"
    assert [by_name[s].run.ok for s in ("s1", "s4", "s6")] == [True] * 3
    assert "RuntimeError: a result line" in by_name["s5"].run.log  # only s5 lost its result
    assert "ValueError: not a notebook" in by_name["s2"].run.log  # its intake failed
    assert "BrokenPipeError" in by_name["s3"].run.log  # the worker could not take it
    assert by_name["s4"].notes == ["intake note of s4", "note of s4"]
    # the pipeline: the next hand-in is taken in while the worker grades the one before,
    # and a result is applied only once the next student is with the worker
    at = events.index
    assert at("send s1") < at("intake s2") < at("receive s1"), events
    assert at("send s4") < at("intake s5") < at("receive s4"), events
    assert at("receive s4") < at("send s5") < at("apply s4"), events
    assert not list((tmp_path / "scratch").rglob("a1")), "every scratch folder emptied"
