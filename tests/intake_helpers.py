"""Small hand-made releases and hand-ins for the intake tests (nbformat v4, one solution
cell and one test cell per notebook), and the ``case`` fixture of a course's folders.

``test_course_intake.py`` and ``test_course_damage.py`` import them.
"""

from __future__ import annotations

import json
from pathlib import Path

import nbformat
import pytest
from nbformat import v4

KERNELSPEC = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}


def nbgrader_meta(grade_id: str, *, solution: bool, grade: bool, points: float = 0) -> dict:
    meta = {
        "grade_id": grade_id,
        "solution": solution,
        "grade": grade,
        "locked": not solution,
        "schema_version": 3,
    }
    if grade:
        meta["points"] = points
    return {"nbgrader": meta}


def release_notebook(prefix: str = "f") -> nbformat.NotebookNode:
    """Markdown intro, a solution cell ``<prefix>_solution``, a test cell ``<prefix>_tests``."""
    nb = v4.new_notebook()
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    nb.cells = [
        v4.new_markdown_cell(f"# Exercise {prefix}\n\nWrite `{prefix}`."),
        v4.new_code_cell(
            f"def {prefix}():\n    # YOUR CODE HERE\n    raise NotImplementedError()",
            metadata=nbgrader_meta(f"{prefix}_solution", solution=True, grade=False),
        ),
        v4.new_code_cell(
            f"assert {prefix}() == 1",
            metadata=nbgrader_meta(f"{prefix}_tests", solution=False, grade=True, points=2),
        ),
    ]
    return nb


def answered(prefix: str = "f") -> nbformat.NotebookNode:
    """The release notebook with the solution filled in, as a student hands it in."""
    nb = release_notebook(prefix)
    nb.cells[1].source = f"def {prefix}():\n    return 1"
    return nb


def make_release(folder: Path, prefixes=("f",)) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for p in prefixes:
        nbformat.write(release_notebook(p), folder / f"{p}.ipynb")
    return folder


def write_raw(path: Path, data) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, bytes):
        path.write_bytes(data)
    elif isinstance(data, str):
        path.write_text(data, encoding="utf-8")
    else:
        path.write_text(json.dumps(data), encoding="utf-8")
    return path


def write_nb(path: Path, nb) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, path)
    return path


def grade_ids(nb) -> list:
    return [c.metadata.get("nbgrader", {}).get("grade_id") for c in nb.cells]


@pytest.fixture(name="case")
def case_folders(tmp_path):
    """(release folder with f.ipynb, submitted folder of alice, scratch folder)."""
    release = make_release(tmp_path / "release" / "ps1")
    submitted = tmp_path / "submitted" / "alice" / "ps1"
    submitted.mkdir(parents=True)
    return release, submitted, tmp_path / "scratch" / "ps1"
