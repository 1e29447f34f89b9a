"""The book builds with warnings as errors, reads offline and never shows solutions.

The build (two runs of the Makefile's command in a temporary copy of the tree) is made
once per session by :mod:`book_helpers` and shared with ``test_browser.py``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import book_helpers as bh  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def book() -> bh.Book:
    return bh.get_book()


@pytest.fixture(scope="session")
def built(book: bh.Book) -> bh.Book:
    """The book, after checking that its first build succeeded (else nothing to inspect)."""
    if book.first.returncode != 0 or not (book.html / "index.html").exists():
        pytest.fail(f"the book did not build; end of the log:\n{book.first.tail()}")
    return book


def toc_pages() -> list[str]:
    return bh.toc_files(bh.ROOT)


def exercise_pages() -> list[str]:
    return [p for p in toc_pages() if p.startswith("exercises/")]


def chapter_pages() -> list[str]:
    return [p for p in toc_pages() if p.startswith("chapters/")]


def executed_sources(log: str) -> list[str]:
    """Sources the build log says were executed."""
    return re.findall(r"^(\S+): Execut(?:ing|ed) notebook", log, flags=re.M)


# --------------------------------------------------------------------------- the build
def test_book_builds_with_warnings_as_errors(book: bh.Book, record_property) -> None:
    record_property("build_seconds", round(book.first.seconds, 1))
    assert book.first.returncode == 0, (
        "jupyter-book build . --warningiserror --nitpick --keep-going failed "
        f"(exit {book.first.returncode}); end of the log:\n{book.first.tail()}"
    )
    warnings = [line for line in book.first.log.splitlines() if "WARNING" in line]
    # the kernel's own notice about its transport is not a Sphinx warning
    warnings = [w for w in warnings if "[IPKernelApp]" not in w]
    assert not warnings, "Sphinx warnings:\n" + "\n".join(warnings)
    assert "build succeeded" in book.first.log


def test_every_toc_page_exists_in_the_html(built: bh.Book) -> None:
    missing = [p for p in toc_pages() if not (built.html / f"{p}.html").exists()]
    assert not missing, f"toc entries without an HTML page: {missing}"


def test_every_chapter_is_executed_and_no_exercise_is(built: bh.Book) -> None:
    executed = {Path(s).resolve() for s in executed_sources(built.first.log)}
    for page in chapter_pages():
        src = bh.source_of(page, built.src).resolve()
        assert src in executed, f"{page} was not executed by the first build"
    for page in exercise_pages():
        src = bh.source_of(page, built.src).resolve()
        assert src not in executed, f"{page} (a student notebook) was executed"
        assert re.search(rf"{re.escape(str(src))}: Excluded from execution", built.first.log), (
            f"{page} is not excluded from execution by _config.yml"
        )


def test_cached_rebuild_executes_nothing(built: bh.Book, record_property) -> None:
    second = built.second
    record_property("cached_rebuild_seconds", round(second.seconds, 1))
    assert second.returncode == 0, f"the second build failed:\n{second.tail()}"
    assert not executed_sources(second.log), (
        f"the cached rebuild executed {executed_sources(second.log)}"
    )
    assert built.cache_before, "the first build stored no notebook in jupyter-cache"
    assert built.cache_after == built.cache_before, "the cached rebuild changed jupyter-cache"


def test_rereading_every_page_takes_outputs_from_the_cache(built: bh.Book, tmp_path) -> None:
    """With ``--all`` Sphinx reads every page again; the outputs must come from the cache.

    Rebuilt in a copy of the built tree (its jupyter-cache included): other tests read the
    shared build's HTML meanwhile.
    """
    copy = bh.copy_book(built, tmp_path / "book")
    third = bh.run_build(copy, ("--all",))
    assert third.returncode == 0, f"the rebuild with --all failed:\n{third.tail()}"
    assert not executed_sources(third.log), f"--all executed {executed_sources(third.log)}"
    for page in chapter_pages():
        src = bh.source_of(page, copy).resolve()
        assert re.search(rf"{re.escape(str(src))}: Using cached notebook", third.log), (
            f"{page}: not taken from the cache on a full re-read"
        )


def test_report_build_times(built: bh.Book, request: pytest.FixtureRequest) -> None:
    line = (
        f"book build: {built.first.seconds:.1f} s (executes every chapter); "
        f"cached rebuild: {built.second.seconds:.1f} s"
    )
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(f"\n[book] {line}")
    print(line)
    assert built.second.seconds > 0


# --------------------------------------------------------------------------- solutions
def test_exercise_pages_show_no_solution_or_hidden_test(built: bh.Book) -> None:
    pages = exercise_pages()
    assert pages, "_toc.yml lists no assignment page under exercises/"
    for page in pages:
        path = built.html / f"{page}.html"
        assert path.exists(), f"assignment page {page} missing from the HTML"
        text = bh.page_text(path)
        for marker in bh.NBGRADER_MARKERS:
            assert marker not in text.upper(), f"{page}.html shows the nbgrader marker {marker!r}"


def test_no_solution_content_appears_anywhere_in_the_html(built: bh.Book) -> None:
    solutions = sorted(
        p for p in (built.src / "solutions").rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts
    )
    # every assignment in the toc has its instructor source (DESIGN.md, Layout)
    for page in exercise_pages():
        name = Path(page).name
        assert any(s.stem == name for s in solutions), f"no solutions/**/{name}.ipynb for {page}"
    assert not (built.html / "solutions").exists(), "solutions/ was built into the HTML"
    released = " ".join(bh.notebook_text(p) for p in (built.src / "exercises").rglob("*.ipynb"))
    secret = {
        bh.normalise(line)
        for nb in solutions
        for line in bh.solution_lines(nb)
        if len(bh.normalise(line)) >= 12 and bh.normalise(line) not in released
    }
    assert secret, "found no solution code in solutions/ to look for (markers changed?)"
    files = [
        p
        for p in built.html.rglob("*")
        if p.is_file() and p.suffix in {".html", ".ipynb", ".md", ".txt", ".py", ".json"}
    ]
    for path in files:
        text = bh.normalise(path.read_text(encoding="utf-8", errors="replace"))
        visible = bh.page_text(path) if path.suffix == ".html" else text
        for marker in ("BEGIN SOLUTION", "BEGIN HIDDEN TESTS"):
            assert marker not in text, f"{path.relative_to(built.html)} contains {marker!r}"
        leaked = [line for line in secret if line in visible or line in text]
        assert not leaked, (
            f"{path.relative_to(built.html)} shows solution/hidden-test lines: {leaked[:5]}"
        )


def test_chapter_download_links_serve_student_notebooks(built: bh.Book) -> None:
    found = 0
    for page in chapter_pages():
        raw = (built.html / f"{page}.html").read_text()
        for href in re.findall(r'href="([^"]+\.ipynb)"', raw):
            target = (built.html / page).parent / href
            assert target.exists(), f"{page}: download link {href} points nowhere"
            text = target.read_text()
            for marker in bh.NBGRADER_MARKERS:
                assert marker not in text, f"{page}: downloadable {href} contains {marker!r}"
            found += 1
    assert found, "no chapter links to an assignment notebook with {download}"


# --------------------------------------------------------------------------- offline
def test_no_page_loads_anything_from_outside_the_book(built: bh.Book) -> None:
    offenders = []
    for path in bh.html_pages(built.html):
        for where, url in bh.loaded_urls(path):
            if bh.external(url):
                offenders.append(f"{path.relative_to(built.html)}: {where} {url}")
    for css in (built.html / "_static").rglob("*.css"):
        for url in re.findall(
            r"(?:url\(\s*['\"]?|@import\s+['\"])((?:https?:)?//[^'\")]+)", css.read_text()
        ):
            offenders.append(f"{css.relative_to(built.html)}: {url}")
    assert not offenders, "external resources:\n" + "\n".join(offenders)


def test_mathjax_is_served_from_the_build(built: bh.Book) -> None:
    pages_with_math = 0
    for path in bh.html_pages(built.html):
        raw = path.read_text()
        if 'class="math' not in raw:
            continue
        pages_with_math += 1
        scripts = re.findall(r'<script[^>]+src="([^"]*mathjax[^"]*)"', raw, flags=re.I)
        assert scripts, f"{path.relative_to(built.html)} has math but loads no MathJax"
        for src in scripts:
            assert not bh.external(src), f"{path.relative_to(built.html)} loads MathJax from {src}"
            assert (path.parent / src.split("?")[0]).exists(), f"{src} missing from the build"
    assert pages_with_math, "no page with math found (the chapters have formulas)"


def test_no_widget_placeholder_or_widget_manager_in_any_page(built: bh.Book) -> None:
    for path in bh.html_pages(built.html):
        raw = path.read_text()
        where = path.relative_to(built.html)
        assert "application/vnd.jupyter.widget-view+json" not in raw, (
            f"{where} renders a widget output that needs a kernel (tag the cell remove-output)"
        )
        for cdn in ("require.min.js", "html-manager", "embed-amd"):
            assert cdn not in raw, f"{where} loads the widget manager ({cdn})"


def test_bibliography_lists_every_reference(built: bh.Book) -> None:
    bib = (built.src / "references.bib").read_text()
    titles = re.findall(r"^\s*title\s*=\s*\{(.*)\},?\s*$", bib, flags=re.M)
    assert titles, "references.bib has no entries"
    pages = {p: bh.page_text(p).lower() for p in bh.html_pages(built.html)}
    for title in titles:
        plain = bh.normalise(re.sub(r"[{}]", "", title)).lower()
        plain = re.sub(r"\\['\"`^~]", "", plain)
        where = [p for p, text in pages.items() if plain in text]
        assert where, f"reference {title!r} is not in any bibliography (never cited?)"


# --------------------------------------------------------------------------- the landing page
def test_landing_page_links_every_chapter_and_assignment(built: bh.Book) -> None:
    raw = (built.html / "intro.html").read_text()
    article = raw[raw.find("<article") : raw.find("</article>")]  # not the sidebar's links
    linked = {href.split("#")[0] for href in re.findall(r'href="([^"#][^"]*)"', article)}
    pages = [p for p in toc_pages() if p.startswith(("chapters/", "exercises/"))]
    missing = [p for p in pages if f"{p}.html" not in linked]
    assert not missing, f"intro.md does not link these pages of the toc: {missing}"


def test_landing_page_cites_only_what_readers_can_follow(built: bh.Book) -> None:
    text = bh.page_text(built.html / "intro.html").lower()
    for word in ("seed 0", "seeds", "slides", "lecture notes", "algorithms.md", "contract"):
        assert word not in text, f"the landing page cites {word!r}, which readers cannot follow"
