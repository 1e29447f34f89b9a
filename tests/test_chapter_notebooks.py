"""Each chapter as a notebook (``_ext/chapter_notebooks.py``): valid, readable, runnable.

The book build writes ``_sources/chapters/NN_topic.ipynb`` for every chapter and the
page's download button links it. Checked on the session's book build (book_helpers), or
on the HTML folder ``BOOK_HTML`` if set: every chapter notebook is a valid nbformat 4
notebook with the chapter's code cells, no MyST role, directive or target is left in its
Markdown, citations read "Author (year)" with a list of references at the end, and the
notebook of chapter 1, alone in a folder as a student downloads it, runs top to bottom
with nbclient.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import nbformat
import pytest
from book_helpers import get_book, toc_files

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "_ext"))
from chapter_notebooks import RAW_MYST  # noqa: E402

pytestmark = pytest.mark.slow

CHAPTERS = [f for f in toc_files() if f.startswith("chapters/")]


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


def test_chapter_one_runs_top_to_bottom(html, tmp_path):
    from nbclient import NotebookClient

    nb = notebook_of(html, "chapters/01_sensors")
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors


def test_glued_values_are_in_the_text_and_glue_needs_no_myst_nb(html):
    nb = notebook_of(html, "chapters/05_motion_models")
    markdown = [c for c in nb.cells if c.cell_type == "markdown"]
    figures = [c for c in markdown if "image/png" in str(c.get("attachments", {}))]
    assert figures, "the glued figure is not attached to its Markdown cell"
    assert any("| motion |" in c.source for c in markdown)  # a glued table
    for cell in nb.cells:
        if cell.cell_type == "code" and "from myst_nb import glue" in cell.source:
            assert "except ImportError" in cell.source  # runs where myst_nb is missing
