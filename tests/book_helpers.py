"""Build the book once per pytest session, for tests/test_book.py and tests/test_browser.py.

The source tree is copied into a temporary folder (without .venv, .git, _build and the
caches), so the test never touches the working tree's ``_build`` and parallel work in
the tree cannot change the book half-way through a build. The copy is built twice with
the command of the Makefile's ``book`` target (``jupyter-book build . --warningiserror
--nitpick --keep-going``): the first build executes every chapter, the second one must
take everything from the cache.

The build is made once per pytest run, also when pytest-xdist runs the tests in two
workers: the first worker that needs it builds it in the run's shared folder and the other
one reads it back (:func:`shared_cache.once`). Tests must not change the built tree (other
tests read it at the same time): one that builds again works on a copy (:func:`copy_book`).

Set ``BOOK_SOURCE`` to build another source tree (e.g. a copy with extra pages) and
``KEEP_BOOK_BUILD=1`` to keep the temporary folder after the session.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import sqlite3
import subprocess
import time
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path

import yaml
from shared_cache import once

from robotsense.course.layout import bin_dir, nbgrader_env

ROOT = Path(os.environ.get("BOOK_SOURCE", Path(__file__).resolve().parents[1])).resolve()

#: what the copy leaves out: environments, version control, build output, caches and the
#: working folders of nbgrader (never part of the book)
IGNORE = shutil.ignore_patterns(
    ".venv",
    ".git",
    "_build",
    ".jupyter_cache",
    ".mypy_cache",
    "__pycache__",
    ".pytest_cache",
    ".ruff_cache",
    ".hypothesis",
    ".ipynb_checkpoints",
    "*.egg-info",
    "node_modules",
    "submitted",
    "autograded",
    "feedback",
    "gradebook.db",
)

BUILD_ARGS = ["build", ".", "--warningiserror", "--nitpick", "--keep-going"]

#: markers nbgrader uses in instructor notebooks; none may reach the book
NBGRADER_MARKERS = (
    "BEGIN SOLUTION",
    "END SOLUTION",
    "BEGIN HIDDEN TESTS",
    "END HIDDEN TESTS",
)


@dataclass
class BuildResult:
    """One run of ``jupyter-book build``."""

    args: list[str]
    returncode: int
    seconds: float
    log: str

    def tail(self, n: int = 60) -> str:
        """The last ``n`` lines of the log, for assertion messages."""
        return "\n".join(self.log.splitlines()[-n:])


@dataclass
class Book:
    """The book built in a temporary copy of the source tree."""

    src: Path
    first: BuildResult
    second: BuildResult
    cache_before: list[tuple] = field(default_factory=list)
    cache_after: list[tuple] = field(default_factory=list)

    @property
    def html(self) -> Path:
        return self.src / "_build" / "html"

    @property
    def cache(self) -> Path:
        return self.src / "_build" / ".jupyter_cache"


def jupyter_book() -> str:
    """The jupyter-book program of the running environment."""
    here = Path(bin_dir()) / "jupyter-book"
    if here.exists():
        return str(here)
    found = shutil.which("jupyter-book")
    if found is None:
        raise RuntimeError("jupyter-book not found: run the tests from the project's .venv")
    return found


def build_env() -> dict[str, str]:
    """Environment of a build: the one of every nbgrader or jupyter-book subprocess.

    The running interpreter's bin first on PATH (kernels, tools); ``MPLBACKEND=Agg`` and
    ``PYDEVD_DISABLE_FILE_VALIDATION=1`` only where the shell sets neither (not forced: a
    developer may build the book with another matplotlib backend on purpose).
    """
    return nbgrader_env()


def run_build(src: Path, extra: tuple[str, ...] = ()) -> BuildResult:
    """Run ``jupyter-book build . <flags>`` in ``src`` and capture its log."""
    args = [jupyter_book(), *BUILD_ARGS, *extra]
    start = time.perf_counter()
    proc = subprocess.run(
        args,
        cwd=src,
        env=build_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=3600,
    )
    seconds = time.perf_counter() - start
    log = re.sub(r"\x1b\[[0-9;]*m", "", proc.stdout)  # drop colour codes
    (src / f"build-{len(list(src.glob('build-*.log'))) + 1}.log").write_text(log)
    return BuildResult(args[1:], proc.returncode, seconds, log)


def cache_records(cache: Path) -> list[tuple]:
    """(pk, hashkey, created) of every notebook stored in a jupyter-cache folder."""
    db = cache / "global.db"
    if not db.exists():
        return []
    with sqlite3.connect(db) as con:
        rows = con.execute("SELECT pk, hashkey, created FROM nbcache ORDER BY pk").fetchall()
    return [tuple(row) for row in rows]


def _build_book(tmp: Path) -> Book:
    """Copy the source tree into ``tmp/book`` and build it twice."""
    src = tmp / "book"
    shutil.copytree(ROOT, src, ignore=IGNORE)
    first = run_build(src)
    before = cache_records(src / "_build" / ".jupyter_cache")
    second = run_build(src)
    after = cache_records(src / "_build" / ".jupyter_cache")
    (tmp / "build_times.json").write_text(
        json.dumps({"first_s": first.seconds, "cached_rebuild_s": second.seconds})
    )
    return Book(src, first, second, before, after)


def get_book() -> Book:
    """The source tree copied and built twice; done once per pytest run.

    Made by :func:`shared_cache.once` rather than by a fixture so that every test file that
    needs it, in either xdist worker, shares one build.
    """
    return once("book", _build_book)


def copy_book(book: Book, target: Path) -> Path:
    """A private copy of the built tree (sources, ``_build`` and its jupyter-cache)."""
    shutil.copytree(book.src, target, symlinks=True)
    return target


# --------------------------------------------------------------------------- the toc
def toc_files(root: Path = ROOT) -> list[str]:
    """Every ``file:`` of ``_toc.yml`` (and the root), without suffix, in toc order."""
    toc = yaml.safe_load((root / "_toc.yml").read_text())
    files = [toc["root"]]

    def walk(node: object) -> None:
        if isinstance(node, dict):
            if "file" in node:
                files.append(node["file"])
            for key in ("parts", "chapters", "sections"):
                for child in node.get(key, []) or []:
                    walk(child)
        elif isinstance(node, list):
            for child in node:
                walk(child)

    walk(toc)
    return [re.sub(r"\.(md|ipynb|rst)$", "", f) for f in files]


def source_of(page: str, root: Path = ROOT) -> Path:
    """The source file of a toc entry."""
    for suffix in (".md", ".ipynb", ".rst"):
        path = root / f"{page}{suffix}"
        if path.exists():
            return path
    raise FileNotFoundError(f"no source file for toc entry {page!r} in {root}")


# --------------------------------------------------------------------------- HTML helpers
def page_text(path: Path) -> str:
    """Visible text of an HTML page: tags removed, entities decoded, blanks collapsed."""
    raw = path.read_text(encoding="utf-8", errors="replace")
    raw = re.sub(r"<(script|style)\b.*?</\1>", " ", raw, flags=re.S | re.I)
    text = html.unescape(re.sub(r"<[^>]+>", "", raw))
    return " ".join(text.split())


def normalise(text: str) -> str:
    return " ".join(text.split())


#: rel values of <link> that name a related page and do not make the browser load it
NAVIGATION_RELS = {"canonical", "next", "prev", "index", "search", "author", "license", "help"}


class ResourceParser(HTMLParser):
    """Collects every URL a page makes the browser load (scripts, styles, images, ...)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.loads: list[tuple[str, str]] = []  # (tag.attribute, url)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: (v or "") for k, v in attrs}
        if tag == "link":
            rels = set(a.get("rel", "").lower().split())
            if "href" in a and not rels <= NAVIGATION_RELS:
                self.loads.append(("link.href", a["href"]))
        for attr in ("src", "data", "poster"):
            if attr in a and tag in {
                "script", "img", "iframe", "source", "video", "audio", "embed", "object",
                "input", "track",
            }:  # fmt: skip
                self.loads.append((f"{tag}.{attr}", a[attr]))
        if "srcset" in a:
            for part in a["srcset"].split(","):
                if part.strip():
                    self.loads.append((f"{tag}.srcset", part.split()[0]))
        if "style" in a:
            for url in re.findall(r"url\(\s*['\"]?([^'\")]+)", a["style"]):
                self.loads.append((f"{tag}.style", url))


def external(url: str) -> bool:
    """A URL that leaves the book: absolute http(s) or protocol-relative."""
    return bool(re.match(r"^\s*(https?:)?//", url, flags=re.I))


def loaded_urls(path: Path) -> list[tuple[str, str]]:
    parser = ResourceParser()
    raw = path.read_text(encoding="utf-8", errors="replace")
    parser.feed(raw)
    for block in re.findall(r"<style\b[^>]*>(.*?)</style>", raw, flags=re.S | re.I):
        for url in re.findall(r"(?:url\(\s*['\"]?|@import\s+['\"])([^'\")]+)", block):
            parser.loads.append(("style", url))
    return parser.loads


def html_pages(html_root: Path) -> list[Path]:
    """Every HTML page of a build (not the copies of sources and downloads)."""
    skip = {"_static", "_sources", "_downloads", "_images"}
    return sorted(
        p for p in html_root.rglob("*.html") if not (set(p.relative_to(html_root).parts) & skip)
    )


def is_redirect(path: Path) -> bool:
    """The ``index.html`` jupyter-book writes as a redirect to the root page."""
    return bool(re.search(r'http-equiv="refresh"', path.read_text(errors="replace"), re.I))


# --------------------------------------------------------------------------- notebooks
def solution_lines(nb_path: Path) -> list[str]:
    """Lines of an instructor notebook that only the instructor may see.

    Code between ``### BEGIN SOLUTION``/``### END SOLUTION`` and between
    ``### BEGIN HIDDEN TESTS``/``### END HIDDEN TESTS``, and the text of Markdown cells
    marked as nbgrader solution cells.
    """
    nb = json.loads(nb_path.read_text())
    out: list[str] = []
    for cell in nb.get("cells", []):
        source = cell.get("source", "")
        text = "".join(source) if isinstance(source, list) else source
        meta = cell.get("metadata", {}).get("nbgrader", {})
        if cell.get("cell_type") == "markdown" and meta.get("solution"):
            out.extend(text.splitlines())
            continue
        inside = False
        for line in text.splitlines():
            marker = line.strip().lstrip("#").strip().upper()
            if marker in ("BEGIN SOLUTION", "BEGIN HIDDEN TESTS"):
                inside = True
            elif marker in ("END SOLUTION", "END HIDDEN TESTS"):
                inside = False
            elif inside:
                out.append(line)
    return out


def notebook_text(nb_path: Path) -> str:
    """All cell sources of a notebook, blanks collapsed."""
    nb = json.loads(nb_path.read_text())
    parts = []
    for cell in nb.get("cells", []):
        source = cell.get("source", "")
        parts.append("".join(source) if isinstance(source, list) else source)
    return normalise("\n".join(parts))
