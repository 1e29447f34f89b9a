"""Every relative link of the repository's Markdown pages leads to a file and heading.

The pages are README.md, CONTRIBUTING.md and docs/*.md, read as GitHub renders them: a
link ``[text](path#anchor)`` outside code must name an existing file, relative to the page,
and the anchor must be one that GitHub derives from a heading of that file (lower case,
punctuation dropped, spaces as hyphens, ``-1``, ``-2`` for repeats). Links to other sites
are not followed (no network).
"""

import re
from collections import Counter
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]

_FENCE = re.compile(r"^\s*(```|~~~)")
_CODE_SPAN = re.compile(r"(`+).*?\1")
_LINK = re.compile(r"\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(([^()\s]+)(?:\s+\"[^\"]*\")?\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def _prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks, with inline code removed."""
    out, fenced = [], False
    for number, line in enumerate(text.splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((number, _CODE_SPAN.sub("", line)))
    return out


def github_anchor(heading: str) -> str:
    """The id GitHub gives a heading's text (before the suffix of a repeated heading)."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link: its text only
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every anchor GitHub makes for the headings of a Markdown file."""
    seen: Counter[str] = Counter()
    out = set()
    text = path.read_text(encoding="utf-8")
    fenced = False
    for line in text.splitlines():
        if _FENCE.match(line):
            fenced = not fenced
            continue
        match = None if fenced else _HEADING.match(line)
        if match:
            base = github_anchor(match.group(2))
            out.add(base if seen[base] == 0 else f"{base}-{seen[base]}")
            seen[base] += 1
    return out


def broken_links(page: Path) -> list[str]:
    """The relative links of ``page`` whose file or anchor does not exist, as messages."""
    problems = []
    for number, line in _prose_lines(page.read_text(encoding="utf-8")):
        for target in _LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto: ...
                continue
            path_part, _, anchor = target.partition("#")
            linked = (page.parent / path_part).resolve() if path_part else page
            where = f"{page.name}:{number}: {target}"
            if not linked.exists():
                problems.append(f"{where}: no file {linked}")
            elif anchor and linked.suffix == ".md" and anchor not in anchors(linked):
                problems.append(f"{where}: no heading with anchor #{anchor} in {linked.name}")
    return problems


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_anchor_resolves(page: Path) -> None:
    assert page.is_file()
    assert not broken_links(page)


def test_the_link_check_catches_a_missing_file_and_a_missing_anchor(tmp_path: Path) -> None:
    (tmp_path / "other.md").write_text("# A title: with, punctuation\n\n## Twice\n\n## Twice\n")
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](other.md#a-title-with-punctuation) [ok](other.md#twice-1) [ok](#here)\n"
        "# Here\n"
        "[gone](missing.md) [gone](other.md#twice-2) [gone](#nowhere)\n"
        "`[in code](missing.md)` [web](https://example.org/missing)\n"
        "```\n[in a fence](missing.md)\n```\n"
    )
    problems = broken_links(page)
    assert len(problems) == 3, problems
    assert all(p.startswith("page.md:3:") for p in problems), problems


def test_readme_links_the_instructor_guide_and_the_measurements() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "](docs/instructors.md" in readme
    assert "](docs/measurements.md)" in readme


def test_docs_are_kept_out_of_the_book() -> None:
    """A Markdown file outside the toc fails the book build (warnings are errors)."""
    config = yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))
    assert {"docs", "docs/**"} <= set(config["exclude_patterns"])
