"""The banks of wrong implementations (:mod:`wrong_banks`) never reach a student.

Each entry of a bank is a solution cell with one mistake, so nearly a solution. The
package sits beside ``robotsense`` in ``lib/``: the editable install of the repository
(``pip install -e .``, whose path file names ``lib/``) makes it importable by the tests and
the scripts, while ``[tool.setuptools.packages.find]`` of ``pyproject.toml`` includes only
``robotsense`` for a wheel or a non-editable ``pip install .``, and the students' wheel
(:mod:`robotsense.course.wheel`) is built from ``lib/robotsense`` alone.

Fast: the package finder of pyproject's settings, the wheel's list of source files.
Slow: a real ``pip wheel`` of the project (what ``pip install .`` installs) and the
students' wheel, read entry by entry.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
import setuptools

import wrong_banks
from robotsense.course import wheel as wheel_mod

ROOT = Path(__file__).resolve().parent.parent
BANKS = "wrong_banks"


def _find_settings(pyproject: str) -> dict:
    return tomllib.loads(pyproject)["tool"]["setuptools"]["packages"]["find"]


def _found_packages(pyproject: str, root: Path = ROOT) -> list[str]:
    """The packages setuptools installs from ``root`` under these settings (pyproject's
    ``find`` table: namespace packages on, as setuptools reads it from pyproject.toml)."""
    find = _find_settings(pyproject)
    (where,) = find["where"]
    return setuptools.find_namespace_packages(
        where=str(root / where),
        include=find.get("include", ["*"]),
        exclude=find.get("exclude", []),
    )


def _leaks(names: list[str]) -> list[str]:
    """The wheel entries (or package names) that belong to the banks."""
    return [n for n in names if n.split("/")[0].split(".")[0] == BANKS]


def test_the_banks_come_from_lib_through_the_editable_install():
    assert Path(wrong_banks.__file__).resolve().parent == ROOT / "lib" / BANKS
    assert "robotsense" not in wrong_banks.__name__
    assert sorted(wrong_banks.BANK) == sorted(p.name for p in (ROOT / "solutions").iterdir())


def test_pyproject_finds_robotsense_and_not_the_banks():
    pyproject = (ROOT / "pyproject.toml").read_text()
    found = _found_packages(pyproject)
    assert "robotsense" in found and "robotsense.course" in found
    assert _leaks(found) == [], "pyproject.toml would install the banks with robotsense"
    assert all(p == "robotsense" or p.startswith("robotsense.") for p in found), found


def test_the_package_check_sees_banks_that_pyproject_would_install():
    """Without the ``include`` setuptools takes every package of ``lib/``, the banks too,
    and the check above would fail."""
    pyproject = (ROOT / "pyproject.toml").read_text()
    include = 'include = ["robotsense", "robotsense.*"]\n'
    assert include in pyproject
    assert BANKS in _leaks(_found_packages(pyproject.replace(include, "")))


def test_the_students_wheel_is_built_without_the_banks_sources():
    files = [p.relative_to(ROOT).as_posix() for p in wheel_mod._source_files(ROOT)]
    assert "lib/robotsense/__init__.py" in files
    assert not [f for f in files if f.startswith(f"lib/{BANKS}/") or "wrong_" in f]


def _wheel_names(wheel: Path) -> list[str]:
    with zipfile.ZipFile(wheel) as zf:
        return zf.namelist()


@pytest.mark.slow
def test_pip_install_dot_and_the_students_wheel_carry_no_bank(tmp_path):
    """``pip wheel`` of a copy of the project (pyproject, README, LICENSE and the whole of
    ``lib/``, banks included) builds what ``pip install .`` installs."""
    stage = tmp_path / "project"
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        stage.mkdir(exist_ok=True)
        shutil.copyfile(ROOT / name, stage / name)
    shutil.copytree(
        ROOT / "lib",
        stage / "lib",
        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc"),
    )
    assert (stage / "lib" / BANKS / "__init__.py").is_file()
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", "dist", "."],
        cwd=stage,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (built,) = (stage / "dist").glob("robotsense-*.whl")
    names = _wheel_names(built)
    assert "robotsense/grading/__init__.py" in names
    assert _leaks(names) == [], "pip install . would install the banks"
    assert not [n for n in names if "wrong_" in n]
    student = _wheel_names(wheel_mod.build_wheel())
    assert "robotsense/grading/__init__.py" in student
    assert _leaks(student) == [] and not [n for n in student if "wrong_" in n]


def test_the_leak_check_names_bank_entries_only():
    names = ["robotsense/__init__.py", "wrong_banks/__init__.py", "wrong_banks.bank", "x/y"]
    assert _leaks(names) == ["wrong_banks/__init__.py", "wrong_banks.bank"]
