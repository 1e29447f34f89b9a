"""The student's route (README, "For students"): one install, then ``nbgrader validate``.

For each of Python 3.11, 3.12 and 3.13: a fresh venv, the README's one command
``pip install "robotsense-<ver>-py3-none-any.whl[student]"`` run next to the wheel that
``course release`` puts into each zip, then ``nbgrader validate`` in a folder outside the
course (so with nbgrader's default configuration, plus what the wheel installs) on every
solution notebook (it must pass) and every blank student notebook (it must fail clearly).
One venv per Python is shared by the tests of that Python (pip's cache makes a rerun fast).

Validation must not depend on a quiet machine: 05_motion_models is validated while a
CPU-bound process runs beside it, and a notebook whose kernel sends its output 6 s after
its reply (longer than nbclient's 4 s ``iopub_timeout``, which nbgrader makes an error)
passes with the student's configuration and fails without it.

A Python that is missing skips its tests, except in CI (``CI`` set), where they fail.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import nbformat
import pytest
from student_helpers import make_student_venv

from robotsense.course import wheel as wheel_mod

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
MINORS = (11, 12, 13)
SUCCESS = "Success! Your notebook passes all the tests."
FAILED = "VALIDATION FAILED ON"
VALIDATE_TIMEOUT = 600


@pytest.fixture(scope="module")
def student_zip(tmp_path_factory) -> Path:
    """An unpacked assignment folder as a student gets it: the wheel next to a notebook."""
    wheel = wheel_mod.build_wheel()
    folder = tmp_path_factory.mktemp("download") / "01_sensors"
    folder.mkdir()
    shutil.copy(wheel, folder / wheel.name)
    shutil.copy(ROOT / "exercises" / "01_sensors" / "01_sensors.ipynb", folder)
    return folder


@pytest.fixture(scope="module", params=MINORS, ids=[f"py3{m}" for m in MINORS])
def student_env(request, student_zip) -> tuple[int, Path, dict[str, str]]:
    """(minor, venv, env): a fresh venv made with the README's one student command."""
    minor = request.param
    venv, env, seconds = make_student_venv(minor, student_zip)
    print(f"install on python3.{minor}: {seconds:.1f} s")
    return minor, venv, env


def validate(env: dict[str, str], notebook: Path, *extra: str) -> str:
    """``nbgrader validate`` run in the notebook's own folder, as a student does."""
    result = subprocess.run(
        ["nbgrader", "validate", notebook.name, *extra],
        cwd=notebook.parent,
        env=env,
        capture_output=True,
        text=True,
        timeout=VALIDATE_TIMEOUT,
        check=False,
    )
    return result.stdout + result.stderr


def report(out: str) -> str:
    """The part of validate's output that explains a failure (not the cells' code)."""
    for start in ("A test failed", "The error was", "Traceback", "[ValidateApp | ERROR]"):
        if start in out:
            return out[out.index(start) :][:4000]
    return out[-3000:]


def assignments(folder: str) -> list[Path]:
    return sorted((ROOT / folder).glob("*/*.ipynb"))


def copy_out(notebook: Path, tmp_path: Path) -> Path:
    """The notebook alone in a folder of its own, far from the course's nbgrader_config.py."""
    target = tmp_path / notebook.parent.name / notebook.name
    target.parent.mkdir(parents=True)
    shutil.copy(notebook, target)
    assert not (target.parent / "nbgrader_config.py").exists()
    return target


def test_wheel_carries_the_package_data_and_the_student_config(student_zip):
    wheel = next(student_zip.glob("robotsense-*.whl"))
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        assert "robotsense/data/killian.g2o.gz" in names
        assert "robotsense/data/PROVENANCE.md" in names
        assert "robotsense/grading/__init__.py" in names
        for rel in wheel_mod.STUDENT_CONFIG:
            assert f"robotsense-0.1.0.data/data/{rel}" in names
        metadata = zf.read("robotsense-0.1.0.dist-info/METADATA").decode()
    assert "Requires-Python: <3.14,>=3.11" in metadata
    assert 'Requires-Dist: nbgrader==0.9.6; extra == "student"' in metadata
    runtime = [
        line
        for line in metadata.splitlines()
        if line.startswith("Requires-Dist:") and "extra ==" not in line
    ]
    assert [r.split()[1].split("==")[0] for r in runtime] == [
        "numpy",
        "scipy",
        "matplotlib",
        "ipywidgets",
    ]


def test_wheel_is_reproducible(tmp_path):
    """Two builds of the same source give the same bytes (a snapshot of the tree: other
    work may change the tree while the test runs)."""
    root = wheel_mod.source_root()
    snapshot = tmp_path / "src"
    for path in wheel_mod._source_files(root):
        target = snapshot / path.relative_to(root)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
    first = wheel_mod.build_wheel(snapshot, cache=tmp_path / "a")
    again = wheel_mod.build_wheel(snapshot, cache=tmp_path / "b")
    assert first.read_bytes() == again.read_bytes()


def test_readme_gives_the_one_student_command():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## For students", 1)[1].split("\n## ", 1)[0]
    assert 'pip install "robotsense-0.1.0-py3-none-any.whl[student]"' in section
    assert "make env" not in section


def test_every_solution_validates_outside_the_course(student_env, tmp_path):
    minor, venv, env = student_env
    assert (venv / "etc" / "jupyter" / "nbgrader_config.py").is_file()
    failures = {}
    for notebook in assignments("solutions"):
        out = validate(env, copy_out(notebook, tmp_path))
        if SUCCESS not in out:
            failures[notebook.name] = report(out)
    assert not failures, f"python3.{minor}: solutions that do not validate: {failures}"


def test_every_blank_notebook_fails_validation_clearly(student_env, tmp_path):
    minor, _, env = student_env
    for notebook in assignments("exercises"):
        out = validate(env, copy_out(notebook, tmp_path))
        assert FAILED in out and SUCCESS not in out, f"3.{minor} {notebook.name}:\n{out[-2000:]}"
        assert "is not written yet" in out, f"3.{minor} {notebook.name}:\n{out[-2000:]}"
        assert "A test failed: # " in out, f"3.{minor} {notebook.name}: not message first"
        assert "robotsense/grading" not in out, f"3.{minor} {notebook.name}: grader frames"


def test_motion_models_validates_beside_a_cpu_bound_process(student_env, tmp_path):
    minor, _, env = student_env
    if minor != 11:
        pytest.skip("once is enough: the load test runs on python3.11")
    notebook = copy_out(
        ROOT / "solutions" / "05_motion_models" / "05_motion_models.ipynb", tmp_path
    )
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        out = validate(env, notebook)
    finally:
        hog.kill()
        hog.wait()
    assert SUCCESS in out, out[-3000:]


LATE_OUTPUT = '''\
import time
kernel = get_ipython().kernel
publish = kernel._publish_status


def late_idle(status, *args, **kwargs):
    """The kernel's output ends 6 s after its reply, as on a swapping, busy laptop."""
    if status == "idle":
        time.sleep(6)
    return publish(status, *args, **kwargs)


kernel._publish_status = late_idle
print("ok")
'''


def late_notebook(tmp_path: Path) -> Path:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    cell = nbformat.v4.new_code_cell(LATE_OUTPUT)
    cell.metadata["nbgrader"] = {
        "grade": True,
        "grade_id": "late",
        "locked": True,
        "points": 1,
        "schema_version": 3,
        "solution": False,
        "task": False,
    }
    nb.cells = [cell, nbformat.v4.new_code_cell("print('done')")]
    path = tmp_path / "late" / "late.ipynb"
    path.parent.mkdir(parents=True)
    nbformat.write(nb, path)
    return path


def test_output_that_arrives_late_after_the_reply_still_validates(student_env, tmp_path):
    minor, _, env = student_env
    if minor != 11:
        pytest.skip("the setting is the same on every Python: checked on python3.11")
    notebook = late_notebook(tmp_path)
    out = validate(env, notebook)
    assert SUCCESS in out, out[-3000:]
    # nbgrader's own default makes the same notebook fail: the setting is what matters
    out = validate(env, notebook, "--Execute.iopub_timeout=4")
    assert SUCCESS not in out and "Timeout waiting for IOPub output" in out, out[-3000:]


def test_validate_shows_a_wrong_answer_message_first_and_uncut(student_env, tmp_path):
    from autograde_helpers import fill_release, release_notebook, source_notebook

    minor, _, env = student_env
    if minor != 11:
        pytest.skip("the report is the same on every Python: checked on python3.11")
    wrong = {"tof_distance": "def tof_distance(t, speed):\n    return t * speed\n"}
    nb = fill_release(release_notebook("01_sensors"), source_notebook("01_sensors"), wrong)
    path = tmp_path / "01_sensors" / "01_sensors.ipynb"
    path.parent.mkdir()
    nbformat.write(nb, path)
    out = validate(env, path)
    assert "VALIDATION FAILED ON 1 CELL(S)" in out, out[-3000:]
    block = out.split("A test failed: # Test of tof_distance", 1)[1].split("\n\n", 2)[1]
    lines = block.splitlines()
    assert lines[0].strip() == "tof_distance: case 1 of 4 does not match the reference.", block
    assert len(lines) <= 15 and "hint:" in block, block
    assert all(len(line) < 87 for line in lines), block  # nbgrader cuts at 87 with "..."
