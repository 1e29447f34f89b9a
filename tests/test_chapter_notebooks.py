"""Each chapter as a notebook (``_ext/chapter_notebooks.py``): valid, readable, runnable.

The book build writes ``_sources/chapters/NN_topic.ipynb`` for every chapter and the
page's download button links it. Checked on the session's book build (book_helpers), or
on the HTML folder ``BOOK_HTML`` if set: every chapter notebook is a valid nbformat 4
notebook with the chapter's code cells, no MyST role, directive or target is left in its
Markdown, and citations read "Author (year)" with a list of references at the end.

Every chapter's notebook, alone in an empty folder as a reader downloads it, runs top to
bottom with nbclient (one kernel per chapter, the running environment's ``python3``
kernel, :data:`CELL_TIMEOUT` per cell): no error, nothing on stderr (the book build
refuses stderr too), and no file written next to the notebook. The time of each chapter
is printed (``pytest -s``); on a loaded 2-core machine the nine took 16 minutes in all,
37 s to 175 s each (chapter 8 spends most of its time in one scan-matching cell).

One chapter that loads the Killian Court data (:data:`STUDENT_CHAPTER`) also runs, with
nbclient started by that venv's own Python (tests/run_notebook.py), in a fresh venv made
from the robotsense wheel with its ``student`` extra (tests/student_helpers.py, the venv
test_student_install.py uses), so it cannot lean on the repository.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import nbformat
import pytest
from book_helpers import get_book, toc_files
from run_notebook import sliced_client
from student_helpers import make_student_venv

from robotsense.course import wheel as wheel_mod

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "_ext"))
from chapter_notebooks import RAW_MYST  # noqa: E402

pytestmark = pytest.mark.slow

CHAPTERS = [f for f in toc_files() if f.startswith("chapters/")]
#: Seconds one cell may take: the book build's own limit (_config.yml). Chapter 8's scan
#: matching took 125 s to 213 s on a loaded 2-core machine. (A client that sometimes
#: missed a reply until its timeout: see :func:`sliced_client`.)
CELL_TIMEOUT = 300
#: The chapter run in the student's venv: it loads the Killian Court data from the wheel.
STUDENT_CHAPTER = "chapters/09_localization"
STUDENT_MINOR = 13  # the newest Python the README promises
ANSI = re.compile(r"\x1b\[[0-9;]*m")


@pytest.fixture(scope="module")
def html() -> Path:
    if os.environ.get("BOOK_HTML"):
        return Path(os.environ["BOOK_HTML"]).resolve()
    book = get_book()
    assert book.first.returncode == 0, book.first.tail()
    return book.html


def notebook_of(html: Path, chapter: str) -> nbformat.NotebookNode:
    path = html / "_sources" / f"{chapter}.ipynb"
    assert path.is_file(), f"no notebook for {chapter}"
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    return nb


def test_raw_myst_pattern_finds_roles_directives_and_targets():
    for raw in ["see {cite:p}`x`", "{numref}`fig-a`", ":::{dropdown} A", "```{note}", "(lbl)="]:
        assert RAW_MYST.search(raw), raw
    assert not RAW_MYST.search("plain $x$ text, `code`, {a} and [a link](b.html)")


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_chapter_notebook_is_valid_and_has_no_raw_myst(html, chapter):
    nb = notebook_of(html, chapter)
    source = (ROOT / f"{chapter}.md").read_text()
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert len(code) == source.count("```{code-cell}")
    assert all(not c.outputs and c.execution_count is None for c in code)
    assert nb.metadata.kernelspec.name == "python3"
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            found = RAW_MYST.search(cell.source)
            assert found is None, f"{chapter}: raw MyST {found.group(0)!r} in:\n{cell.source}"
    if "{cite:" in source:
        assert nb.cells[-1].source.startswith("## References")
        text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
        assert re.search(r"[A-Z][a-z]+( et al\.)? \(\d{4}\)|\([A-Z][a-z]+.*, \d{4}\)", text)


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_chapter_page_offers_the_notebook(html, chapter):
    page = (html / f"{chapter}.html").read_text()
    name = Path(chapter).name
    assert re.search(rf'href="[./]*_sources/chapters/{name}\.ipynb"', page), chapter


def test_numbered_references_become_figure_numbers(html):
    nb = notebook_of(html, "chapters/01_sensors")
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    assert re.search(r"Fig\. 1\.\d", text)


def cell_seconds(cell: nbformat.NotebookNode) -> float:
    """Wall time of one executed cell, from the timestamps nbclient records."""
    stamps = cell.metadata.get("execution", {})
    start, end = stamps.get("iopub.execute_input"), stamps.get("shell.execute_reply")
    if not (start and end):
        return 0.0
    return (datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds()


def first_line(cell: nbformat.NotebookNode) -> str:
    lines = [line for line in cell.source.splitlines() if line.strip()]
    return lines[0][:70] if lines else ""


def problems(nb: nbformat.NotebookNode) -> list[str]:
    """Errors and stderr text in an executed notebook, each with its cell."""
    found = []
    code = [c for c in nb.cells if c.cell_type == "code"]
    for index, cell in enumerate(code, start=1):
        for out in cell.get("outputs", []):
            if out.output_type == "error":
                trace = ANSI.sub("", "\n".join(out.traceback[-8:]))
                found.append(f"code cell {index} ({first_line(cell)!r}) raised:\n{trace}")
            elif out.output_type == "stream" and out.name == "stderr":
                found.append(
                    f"code cell {index} ({first_line(cell)!r}) wrote to stderr:\n{out.text}"
                )
    return found


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_chapter_notebook_runs_alone_top_to_bottom(html, chapter, tmp_path):
    from nbclient.exceptions import CellExecutionError

    download = tmp_path / "Downloads"
    download.mkdir()
    name = f"{Path(chapter).name}.ipynb"
    shutil.copy(html / "_sources" / f"{chapter}.ipynb", download / name)
    nb = nbformat.read(download / name, as_version=4)
    client = sliced_client(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(download)}},
    )
    start = time.perf_counter()
    try:
        client.execute()
    except CellExecutionError:
        pass  # the error output is in the notebook: reported below with its cell
    seconds = time.perf_counter() - start
    code = [c for c in nb.cells if c.cell_type == "code"]
    slowest = max(range(len(code)), key=lambda i: cell_seconds(code[i]))
    print(
        f"{chapter}: {seconds:.0f} s, slowest code cell {slowest + 1} "
        f"({cell_seconds(code[slowest]):.0f} s, {first_line(code[slowest])!r})"
    )
    assert not problems(nb), f"{chapter}:\n" + "\n\n".join(problems(nb))
    ran = [c for c in code if c.execution_count is not None]
    assert len(ran) == len(code), f"{chapter}: {len(code) - len(ran)} code cells did not run"
    written = sorted(p.name for p in download.iterdir() if p.name != name)
    assert not written, f"{chapter} wrote files next to the notebook: {written}"


def test_killian_chapter_runs_in_the_student_install(html, tmp_path):
    """The downloaded chapter needs only the wheel's student install, not the repository."""
    download = tmp_path / "Downloads"
    download.mkdir()
    wheel = wheel_mod.build_wheel()
    shutil.copy(wheel, download / wheel.name)
    venv, env, _ = make_student_venv(STUDENT_MINOR, download)
    name = f"{Path(STUDENT_CHAPTER).name}.ipynb"
    nb = notebook_of(html, STUDENT_CHAPTER)
    # one cell more, at the end: where the kernel's Python and robotsense come from
    where = "import sys, robotsense\nprint(sys.prefix)\nprint(robotsense.__file__)"
    nb.cells.append(nbformat.v4.new_code_cell(where))
    nbformat.write(nb, download / name)
    out = tmp_path / "executed" / "executed.ipynb"
    # nbclient run by the venv's own Python with the sliced wait of run_notebook.py (`jupyter
    # nbconvert --execute` was seen to sit idle to the cell timeout with the reply there)
    result = subprocess.run(
        [
            str(venv / "bin" / "python"), str(Path(__file__).with_name("run_notebook.py")),
            name, str(out), f"--timeout={CELL_TIMEOUT}", "--kernel=python3",
        ],
        cwd=download,
        env=env,
        capture_output=True,
        text=True,
        timeout=3600,
        check=False,
    )  # fmt: skip
    assert result.returncode == 0, f"python3.{STUDENT_MINOR}:\n{result.stderr[-4000:]}"
    nb = nbformat.read(out, as_version=4)
    assert not problems(nb), f"python3.{STUDENT_MINOR}:\n" + "\n\n".join(problems(nb))
    prefix, module = nb.cells[-1].outputs[0].text.split()
    assert Path(prefix) == venv, f"the kernel ran in {prefix}, not in the student's venv"
    assert Path(module).is_relative_to(venv), f"robotsense came from {module}"


def test_glued_values_are_in_the_text_and_glue_needs_no_myst_nb(html):
    nb = notebook_of(html, "chapters/05_motion_models")
    markdown = [c for c in nb.cells if c.cell_type == "markdown"]
    figures = [c for c in markdown if "image/png" in str(c.get("attachments", {}))]
    assert figures, "the glued figure is not attached to its Markdown cell"
    assert any("| motion |" in c.source for c in markdown)  # a glued table
    for cell in nb.cells:
        if cell.cell_type == "code" and "from myst_nb import glue" in cell.source:
            assert "except ImportError" in cell.source  # runs where myst_nb is missing
