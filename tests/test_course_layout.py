"""The one environment of nbgrader runs, the one list of assignments, the scratch courses.

:func:`robotsense.course.layout.nbgrader_env` and :func:`~robotsense.course.layout.
assignments` are the only definitions the steps, scripts and tests use;
:mod:`robotsense.course.classbuild` builds the scratch courses of the exercise generator,
the tests and the grading benchmark. No script imports a test helper and no test loads a
script (the banks of wrong implementations are the tests' data: the grading benchmark
reads them, and nothing else of tests/).
"""

from __future__ import annotations

import ast
import os
import shutil
from pathlib import Path

import nbformat
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

from robotsense.course import classbuild
from robotsense.course.layout import (
    CONFIG_NAME,
    HEADLESS,
    CourseError,
    assignments,
    bin_dir,
    nbgrader_env,
)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = 'c = get_config()  # noqa\nc.CourseDirectory.source_directory = "sources"\n'


# ------------------------------------------------------------------------- environment
def test_nbgrader_env_puts_the_bin_folder_first_once_and_leaves_base_alone():
    base = {"PATH": "/usr/bin:/bin", "HOME": "/home/x"}
    env = nbgrader_env(base)
    assert env["PATH"].split(os.pathsep) == [bin_dir(), "/usr/bin", "/bin"]
    assert env["HOME"] == "/home/x" and base == {"PATH": "/usr/bin:/bin", "HOME": "/home/x"}
    assert nbgrader_env(env)["PATH"] == env["PATH"], "the bin folder was added twice"
    assert nbgrader_env({})["PATH"] == bin_dir()


def test_nbgrader_env_takes_another_bin_folder():
    env = nbgrader_env({"PATH": "/usr/bin"}, bin_folder=Path("/opt/venv/bin"))
    assert env["PATH"] == f"/opt/venv/bin{os.pathsep}/usr/bin"


def test_nbgrader_env_sets_headless_variables_only_when_missing_unless_forced():
    assert HEADLESS == {"MPLBACKEND": "Agg", "PYDEVD_DISABLE_FILE_VALIDATION": "1"}
    assert {k: nbgrader_env({})[k] for k in HEADLESS} == HEADLESS
    own = {"PATH": "", "MPLBACKEND": "TkAgg", "PYDEVD_DISABLE_FILE_VALIDATION": "0"}
    assert nbgrader_env(own)["MPLBACKEND"] == "TkAgg"
    assert nbgrader_env(own)["PYDEVD_DISABLE_FILE_VALIDATION"] == "0"
    forced = nbgrader_env(own, force_headless=True)
    assert {k: forced[k] for k in HEADLESS} == HEADLESS


def test_nbgrader_env_defaults_to_this_process_environment(monkeypatch):
    monkeypatch.setenv("ROBOTSENSE_LAYOUT_PROBE", "42")
    assert nbgrader_env()["ROBOTSENSE_LAYOUT_PROBE"] == "42"


# ------------------------------------------------------------------------- assignments
def _course(tmp_path: Path) -> Path:
    """A course whose source folder is ``sources/`` (not the default) with two assignments."""
    root = tmp_path / "course"
    root.mkdir()
    (root / CONFIG_NAME).write_text(CONFIG)
    for name in ("b_two", "a_one"):
        folder = root / "sources" / name
        folder.mkdir(parents=True)
        nb = new_notebook(cells=[new_markdown_cell(f"# {name}")])
        nbformat.write(nb, folder / f"{name}.ipynb")
    (root / "sources" / "no_notebook").mkdir()
    (root / "sources" / ".hidden").mkdir()
    nbformat.write(new_notebook(), root / "sources" / ".hidden" / "x.ipynb")
    (root / "sources" / "a_one" / ".ipynb_checkpoints").mkdir()
    (root / "sources" / "a_one" / ".ipynb_checkpoints" / "old.ipynb").write_text("{}")
    (root / "solutions" / "not_the_source").mkdir(parents=True)
    nbformat.write(new_notebook(), root / "solutions" / "not_the_source" / "n.ipynb")
    return root


def test_assignments_are_the_source_folders_with_a_notebook_sorted(tmp_path):
    assert assignments(_course(tmp_path)) == ["a_one", "b_two"]


def test_assignments_of_no_course_directory_raise(tmp_path):
    with pytest.raises(CourseError, match=CONFIG_NAME):
        assignments(tmp_path)


def test_the_repository_lists_each_assignment_once_with_its_exercises():
    names = assignments(ROOT)
    assert {"01_sensors", "02_calibration"} <= set(names) and names == sorted(names)
    assert names == sorted(p.name for p in (ROOT / "exercises").iterdir() if p.is_dir())


# ------------------------------------------------------------------------- scratch courses
def test_scratch_course_copies_the_config_and_only_the_chosen_sources(tmp_path):
    root = _course(tmp_path)
    every = classbuild.scratch_course(tmp_path / "every", root)
    assert (every / CONFIG_NAME).read_text() == CONFIG
    assert assignments(every) == ["a_one", "b_two"]
    assert not (every / "sources" / "a_one" / ".ipynb_checkpoints").exists()
    assert not (every / "solutions").exists()
    one = classbuild.scratch_course(tmp_path / "one", root, only=["b_two"])
    assert assignments(one) == ["b_two"]


def _graded_pair() -> tuple[nbformat.NotebookNode, nbformat.NotebookNode]:
    def meta(grade_id, solution):
        flags = {"grade": False, "solution": solution, "locked": False, "grade_id": grade_id}
        return {"nbgrader": {**flags, "schema_version": 3}}

    source = new_notebook(
        cells=[
            new_code_cell(
                "def f(x):\n    ### BEGIN SOLUTION\n    return x + 1\n    ### END SOLUTION",
                metadata=meta("f", True),
            ),
            new_code_cell("def g():\n    ### BEGIN SOLUTION\n    return 2\n    ### END SOLUTION"),
            new_code_cell("print(f(1))", metadata=meta("other", False)),
        ]
    )
    source.cells[1].metadata = meta("g", True)
    release = nbformat.from_dict(source)
    release.cells[0].source = "def f(x):\n    raise NotImplementedError()"
    release.cells[1].source = "def g():\n    raise NotImplementedError()"
    return source, release


def test_fill_release_answers_every_cell_and_puts_an_override_in_its_cell():
    source, release = _graded_pair()
    filled = classbuild.fill_release(release, source)
    assert filled.cells[0].source == "def f(x):\n    return x + 1"
    assert filled.cells[1].source == "def g():\n    return 2"
    assert release.cells[0].source == "def f(x):\n    raise NotImplementedError()"
    wrong = classbuild.fill_release(release, source, {"g": "def g():\n    return 3"})
    assert wrong.cells[1].source == "def g():\n    return 3"
    assert wrong.cells[0].source == filled.cells[0].source
    with pytest.raises(KeyError, match="'h'"):
        classbuild.fill_release(release, source, {"h": "def h(): pass"})


def test_solution_cells_refuse_a_cell_without_a_def():
    source, _ = _graded_pair()
    source.cells[1].source = "x = 1"
    with pytest.raises(ValueError, match="solution cell g has no def"):
        classbuild.solution_cells(source)


# ------------------------------------------------------------------------- generation
def _repository(tmp_path: Path, notebooks: dict[str, nbformat.NotebookNode]) -> Path:
    """A repository with the course's nbgrader configuration and ``{folder: notebook}``
    written as ``<folder>/a1/a1.ipynb`` (folder: solutions, exercises)."""
    root = tmp_path / "repo"
    root.mkdir()
    shutil.copy(ROOT / CONFIG_NAME, root / CONFIG_NAME)
    for folder, nb in notebooks.items():
        (root / folder / "a1").mkdir(parents=True)
        nbformat.write(nb, root / folder / "a1" / "a1.ipynb")
    return root


@pytest.mark.slow
def test_stale_exercises_name_every_changed_missing_and_extra_file(tmp_path):
    """Runs nbgrader generate_assignment (a few seconds per run)."""
    root = _repository(tmp_path, {"solutions": _graded_pair()[0]})
    written = classbuild.regenerate_exercises(root)
    assert written == [root / "exercises" / "a1" / "a1.ipynb"]
    assert "raise NotImplementedError()" in written[0].read_text()
    assert classbuild.stale_exercises(root) == []
    assert not (root / "gradebook.db").exists(), "a gradebook appeared in the repository"
    written[0].write_text(written[0].read_text().replace("NotImplementedError", "Err"))
    (root / "exercises" / "a1" / "extra.txt").write_text("x")
    assert classbuild.stale_exercises(root) == [
        "exercises/a1/a1.ipynb: differs",
        "exercises/a1/extra.txt: not made by nbgrader",
    ]
    written[0].unlink()
    assert classbuild.stale_exercises(root)[0] == "exercises/a1/a1.ipynb: missing"
    with pytest.raises(CourseError, match="no assignment 'zz'"):
        classbuild.stale_exercises(root, ["zz"])


@pytest.mark.slow
def test_write_class_hands_in_each_notebook_and_adds_the_students(tmp_path):
    source, release = _graded_pair()
    root = _repository(tmp_path, {"solutions": source, "exercises": release})
    classbuild.write_class(root, "a1", {"s1": source, "s2": release})
    for student, nb in (("s1", source), ("s2", release)):
        handed = root / "submitted" / student / "a1" / "a1.ipynb"
        assert nbformat.read(handed, as_version=4) == nb
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
        assert sorted(s.id for s in gb.students) == ["s1", "s2"]


# ------------------------------------------------------------------------- imports
def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    return names | {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}


def _loads_a_script(path: Path, scripts: set[str]) -> list[str]:
    """What in ``path`` names a script as code would: a loader call or a bare path part."""
    tree = ast.parse(path.read_text())
    loaders = {"spec_from_file_location", "run_path", "SourceFileLoader"}
    found = [
        ast.unparse(n)
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        and (getattr(n.func, "attr", None) or getattr(n.func, "id", None)) in loaders
    ]
    return found + [
        repr(n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value in scripts
    ]


def test_no_script_imports_a_test_helper_and_no_test_loads_a_script():
    helpers = {p.stem for p in (ROOT / "tests").glob("*.py")}
    scripts = sorted((ROOT / "scripts").glob("*.py"))
    for script in scripts:
        wrong = {m.split(".")[0] for m in _imports(script)} & helpers
        assert not wrong, f"{script.name} imports the test helpers {sorted(wrong)}"
        assert '"tests"' not in script.read_text(), f"{script.name} puts tests/ on a path"
    names = {"scripts"} | {p.name for p in scripts} | {p.stem for p in scripts}
    for test in sorted((ROOT / "tests").glob("*.py")):
        if test.name == Path(__file__).name:
            continue  # this file names the scripts to look for them
        assert not _loads_a_script(test, names), f"{test.name} loads a script"
        assert not {m for m in _imports(test) if m.split(".")[0] == "scripts"}, test.name


def test_the_script_check_finds_a_test_that_loads_a_script(tmp_path):
    bad = tmp_path / "test_bad.py"
    bad.write_text(
        "import importlib.util\n"
        "spec = importlib.util.spec_from_file_location('g', ROOT / 'scripts' / 'g.py')\n"
    )
    assert len(_loads_a_script(bad, {"scripts", "g.py"})) == 3
    good = tmp_path / "test_good.py"
    good.write_text("assert ok, 'run scripts/g.py'\n")
    assert _loads_a_script(good, {"scripts", "g.py"}) == []
