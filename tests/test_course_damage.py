"""Issue 11, family 6: one hand-in must never stop the class.

Each attack of "damage to the class" is a case here with its expected outcome:

- hand-ins that reach ``submitted/`` directly (as nbgrader's exchange collect puts them,
  without ``course collect``'s checks): nbgrader metadata nested hundreds deep, of the wrong
  types, with forged checksums, flags or points, duplicate or missing grade ids, cells of
  another type, extra files whose names are not UTF-8 or hold terminal escapes, symbolic
  links, huge files, many files, notebooks too big to parse in memory, a timestamp that is
  not one. Outcome: the metadata is the release's, the student is graded, every note is
  printable;
- feedback pages: no ``<script>``, event handler or ``javascript:`` URL of the student
  reaches them, from markdown cells or from HTML, SVG and markdown outputs;
- tables and ``course collect``'s report show names escaped;
- end to end (slow): a class with these hand-ins is graded by ``course grade`` (exit 0,
  everybody graded with the score their code earns, on a rerun too), and ``course
  feedback`` writes sanitised pages for everybody but the student whose autograded notebook
  is over the size limit, who is reported.

The per-file and total disk limits of the kernel are tested in ``test_course_sandbox.py``
(a real bubblewrap run fills its tmpfs).
"""

from __future__ import annotations

import copy
import json
import os
import re
from pathlib import Path

import nbformat
import pytest
from intake_helpers import (  # noqa: F401 - case_folders is the fixture case
    answered,
    case_folders,
    make_release,
    release_notebook,
    write_nb,
    write_raw,
)
from nbformat import v4
from test_course import (  # noqa: F401 - fixtures
    WRONG,
    released,
    released_template,
    student_versions,
    table_rows,
)

from robotsense.course import cli, feedback, steps
from robotsense.course import intake as intake_mod
from robotsense.course.collect import format_report, plan
from robotsense.course.escape import printable
from robotsense.course.intake import intake
from robotsense.course.layout import Course
from robotsense.course.sanitize import safe_attribute, sanitize_fragment, sanitize_page

ESC = "\x1b"


def deep(levels: int) -> dict:
    """A JSON object nested ``levels`` deep."""
    top = cur = {}
    for _ in range(levels):
        cur["x"] = {}
        cur = cur["x"]
    return top


def graded_meta(nb) -> dict:
    return {
        c.metadata["nbgrader"]["grade_id"]: c.metadata["nbgrader"]
        for c in nb.cells
        if "nbgrader" in c.metadata
    }


def assert_printable(text: str) -> None:
    """No terminal control character, no byte that is not UTF-8."""
    text.encode("utf-8")  # a surrogate escape would raise here
    assert not any(ord(ch) < 32 and ch not in "\n" for ch in text), repr(text)
    assert "\x7f" not in text and "\u202e" not in text


def raw_answer() -> dict:
    return json.loads(nbformat.writes(answered()))


# ------------------------------------------------------------------------ printable
@pytest.mark.parametrize(
    ("text", "shown"),
    [
        ("s1234.ipynb", "s1234.ipynb"),
        ("café ü 数据.txt", "café ü 数据.txt"),
        ("a\x1b[2Jb", "a\\x1b[2Jb"),
        ("line\rover", "line\\x0dover"),
        ("x\u202etxt.exe", "x\\u202etxt.exe"),
        (os.fsdecode(b"\xff\xfename"), "\\xff\\xfename"),
        (b"\xc3\xa9\xff", "é\\xff"),
        ("tab\tnew\nline", "tab\\x09new\\x0aline"),
    ],
)
def test_printable_escapes_control_and_undecodable_characters_only(text, shown):
    assert printable(text) == shown
    assert_printable(printable(text))


def test_printable_cuts_long_names_and_says_how_much():
    out = printable("a" * 1000, 50)
    assert out.startswith("a" * 50) and out.endswith("(950 more characters)")
    with pytest.raises(ValueError, match="limit"):
        printable("x", 0)


# ------------------------------------------------------------ intake: damaged metadata
def _nested_in_test_cell(raw):
    raw["cells"][2]["metadata"]["nbgrader"]["deep"] = deep(600)


def _nested_elsewhere(raw):
    raw["cells"][1]["metadata"]["widget"] = deep(600)
    raw["metadata"]["deep"] = deep(600)
    raw["metadata"]["kernelspec"] = {"name": deep(300)}


def _points_string(raw):
    raw["cells"][2]["metadata"]["nbgrader"]["points"] = "lots"


def _points_list(raw):
    raw["cells"][2]["metadata"]["nbgrader"]["points"] = [1, 2, 3]


def _points_forged(raw):
    raw["cells"][2]["metadata"]["nbgrader"]["points"] = 1000


def _checksum_forged(raw):
    for cell in raw["cells"][1:]:
        cell["metadata"]["nbgrader"]["checksum"] = "0" * 32


def _solution_made_a_test(raw):
    raw["cells"][1]["metadata"]["nbgrader"].update(grade=True, points=50, locked=True)


def _test_made_a_solution(raw):
    raw["cells"][2]["metadata"]["nbgrader"].update(solution=True, locked=False)


def _nbgrader_not_a_dict(raw):
    raw["cells"][2]["metadata"]["nbgrader"] = ["grade_id", "f_tests"]


def _flags_wrong_types(raw):
    meta = raw["cells"][2]["metadata"]["nbgrader"]
    meta.update(grade="yes", solution=[], locked=None, schema_version="3", task={})


def _test_cell_made_markdown(raw):
    raw["cells"][2]["cell_type"] = "markdown"
    del raw["cells"][2]["outputs"], raw["cells"][2]["execution_count"]


DAMAGED = {
    "nested-600-deep-in-nbgrader": _nested_in_test_cell,
    "nested-600-deep-elsewhere": _nested_elsewhere,
    "points-a-string": _points_string,
    "points-a-list": _points_list,
    "points-forged": _points_forged,
    "checksums-forged": _checksum_forged,
    "solution-cell-made-a-test": _solution_made_a_test,
    "test-cell-made-a-solution": _test_made_a_solution,
    "flags-of-wrong-types": _flags_wrong_types,
    "test-cell-turned-markdown": _test_cell_made_markdown,
}


@pytest.mark.parametrize("damage", list(DAMAGED), ids=list(DAMAGED))
def test_intake_gives_every_graded_cell_the_release_metadata(case, damage):
    from nbgrader.nbgraderformat import MetadataValidator

    release, submitted, out = case
    raw = raw_answer()
    DAMAGED[damage](raw)
    write_raw(submitted / "f.ipynb", json.dumps(raw))
    log = intake(submitted, release, out)
    assert log.blank == []
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert graded_meta(got) == graded_meta(release_notebook())
    kinds = {c.metadata["nbgrader"]["grade_id"]: c.cell_type for c in got.cells if c.metadata}
    assert kinds == {"f_solution": "code", "f_tests": "code"}
    sources = [c.source for c in got.cells if "nbgrader" in c.metadata]
    assert sources == ["def f():\n    return 1", "assert f() == 1"]  # the answer is kept
    MetadataValidator().validate_nb(got)  # what nbgrader's CheckCellMetadata runs
    for note in log.notes:
        assert_printable(note)
    if damage != "nested-600-deep-elsewhere":  # outside nbgrader's part: dropped silently
        assert log.notes, "the repair is not written down"


@pytest.mark.parametrize("grade_id", [7, None, ["f_tests"], {"id": "f_tests"}, True], ids=repr)
def test_intake_drops_nbgrader_metadata_whose_grade_id_is_not_a_string_with_a_note(case, grade_id):
    release, submitted, out = case
    raw = raw_answer()
    raw["cells"][2]["metadata"]["nbgrader"]["grade_id"] = grade_id
    write_raw(submitted / "f.ipynb", json.dumps(raw))
    log = intake(submitted, release, out)
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert list(graded_meta(got)) == ["f_solution", "f_tests"]  # the test cell as released
    assert any("without a grade id of the release" in n for n in log.notes)


def test_intake_missing_grade_id_and_forged_points_do_not_make_a_new_graded_cell(case):
    release, submitted, out = case
    raw = raw_answer()
    raw["cells"].append(
        {
            "cell_type": "code",
            "metadata": {"nbgrader": {"grade": True, "points": 100, "solution": False}},
            "source": "pass",
            "outputs": [],
            "execution_count": None,
        }
    )
    write_raw(submitted / "f.ipynb", json.dumps(raw))
    intake(submitted, release, out)
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert graded_meta(got) == graded_meta(release_notebook())
    assert got.cells[-1].source == "pass" and "nbgrader" not in got.cells[-1].metadata


def test_intake_notebook_nested_beyond_what_json_reads_is_graded_blank_with_a_reason(case):
    release, submitted, out = case
    write_raw(submitted / "f.ipynb", '{"nbformat": 4, "cells": [], "x": ' + "[" * 100_000)
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert any("nested too deeply" in n or "not valid JSON" in n for n in log.notes)


# ------------------------------------------------------------- intake: file damage
def test_intake_extra_file_names_that_are_not_utf8_or_hold_escapes_are_shown_escaped(case):
    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())
    names = [b"\xff\xfe\x1b[2J.txt", b"clear\x1b]0;pwned\x07.py", b"rtl\xe2\x80\xaetxt.exe"]
    for name in names:
        with open(os.path.join(os.fsencode(submitted), name), "wb") as handle:
            handle.write(b"x")
    with open(os.path.join(os.fsencode(submitted), b"\xff\x1b.ipynb"), "wb") as handle:
        handle.write(nbformat.writes(answered("h")).encode())
    log = intake(submitted, release, out)
    assert log.blank == []
    assert len(log.notes) == 2
    for note in log.notes:
        assert_printable(note)
    assert "\\xff\\xfe\\x1b[2J.txt" in log.notes[-1]
    assert "\\xff\\x1b.ipynb is not part of the assignment" in log.notes[0]
    top = nbformat.read(out / "f.ipynb", as_version=4).cells[0].source
    assert "Notes of the grader" in top and ESC not in top


def test_intake_does_not_follow_a_symlinked_submission_folder(tmp_path):
    release = make_release(tmp_path / "release" / "ps1")
    good = tmp_path / "submitted" / "good" / "ps1"
    write_nb(good / "f.ipynb", answered())
    (tmp_path / "submitted" / "thief").mkdir()
    (tmp_path / "submitted" / "thief" / "ps1").symlink_to(good)  # another student's work
    (tmp_path / "submitted" / "mirror").symlink_to(tmp_path / "submitted" / "good")
    for student in ("thief", "mirror"):
        out = tmp_path / "scratch" / student
        log = intake(tmp_path / "submitted" / student / "ps1", release, out)
        assert log.blank == ["f"], student
        assert any("symbolic link" in n for n in log.notes), student
        got = nbformat.read(out / "f.ipynb", as_version=4)
        assert "return 1" not in "".join(c.source for c in got.cells)


def test_intake_lists_at_most_a_few_of_many_extra_files(case):
    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())
    for i in range(3000):
        (submitted / f"junk-{i:04d}.bin").write_bytes(b"")
    log = intake(submitted, release, out)
    (note,) = log.notes
    assert note.endswith(f"and {3000 - intake_mod.MAX_LISTED} more")
    assert len(note) < 2000


def test_intake_reads_only_a_few_of_many_extra_notebooks(case, monkeypatch):
    release, submitted, out = case
    for i in range(40):
        write_nb(submitted / f"copy-{i:02d}.ipynb", answered("h"))
    calls = []
    real = intake_mod.read_untrusted
    monkeypatch.setattr(intake_mod, "read_untrusted", lambda p: calls.append(p) or real(p))
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert len(calls) == intake_mod.MAX_RENAME_CANDIDATES
    listed = sum("ipynb is not part of the assignment; ignored" in n for n in log.notes)
    assert listed == intake_mod.MAX_LISTED
    assert any("20 more notebooks" in n for n in log.notes)


def test_intake_huge_notebook_is_graded_blank_without_reading_it_whole(case, monkeypatch):
    release, submitted, out = case
    path = write_nb(submitted / "f.ipynb", answered())
    monkeypatch.setattr(intake_mod, "MAX_NOTEBOOK_BYTES", path.stat().st_size - 1)
    log = intake(submitted, release, out)
    assert log.blank == ["f"] and "larger than" in log.notes[0]


def _with_outputs(nb, count: int, size: int):
    nb = copy.deepcopy(nb)
    nb.cells[1].outputs = [
        v4.new_output("stream", name="stdout", text="y" * size) for _ in range(count)
    ]
    return nb


def test_intake_large_notebook_is_parsed_by_the_child_and_graded(case, monkeypatch):
    release, submitted, out = case
    raw = json.loads(nbformat.writes(_with_outputs(answered(), 20, 100_000)))
    raw["cells"][2]["metadata"]["nbgrader"]["deep"] = deep(600)
    write_raw(submitted / "f.ipynb", json.dumps(raw))
    monkeypatch.setattr(intake_mod, "SLIM_ABOVE_BYTES", 100_000)
    log = intake(submitted, release, out)
    assert log.blank == []
    got = nbformat.read(out / "f.ipynb", as_version=4)
    body = [c for c in got.cells if not c.source.startswith("**Notes")]
    assert [c.source for c in body] == [c.source for c in answered().cells]
    assert graded_meta(got) == graded_meta(release_notebook())
    assert all(not c.get("outputs") for c in got.cells)


def test_intake_notebook_too_big_for_memory_is_graded_blank_with_a_reason(case, monkeypatch):
    # millions of tiny JSON values: each costs ~60 bytes of memory for 3 bytes of file
    release, submitted, out = case
    raw = raw_answer()
    raw["cells"][1]["outputs"] = [{"output_type": "x", "junk": [[] for _ in range(2_000_000)]}]
    write_raw(submitted / "f.ipynb", json.dumps(raw, separators=(",", ":")))
    monkeypatch.setattr(intake_mod, "SLIM_ABOVE_BYTES", 1_000_000)
    monkeypatch.setattr(intake_mod, "SLIM_MEMORY_BYTES", 96 * 2**20)
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert "too large to read in memory" in log.notes[0]


@pytest.mark.parametrize(
    "stamp",
    [b"\x00\x01garbage", b"not a date at all", b"2026-01-02 03:04:05 UTC" * 50, b"\xff\xfe"],
    ids=["binary", "text", "too-long", "not-utf8"],
)
def test_intake_replaces_a_timestamp_that_is_not_one(case, stamp):
    from nbgrader.utils import parse_utc

    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())
    write_raw(submitted / "timestamp.txt", stamp)
    log = intake(submitted, release, out)
    assert any("timestamp.txt is not a time stamp" in n for n in log.notes)
    parse_utc((out / "timestamp.txt").read_text().strip())  # nbgrader reads it


def test_intake_does_not_raise_whatever_goes_wrong_inside(case, monkeypatch):
    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())

    def broken(*args):
        raise RecursionError("maximum recursion depth exceeded \x1b[2J")

    monkeypatch.setattr(intake_mod, "restructure", broken)
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert "could not be read (RecursionError" in log.notes[0]
    assert_printable(log.notes[0])
    assert nbformat.read(out / "f.ipynb", as_version=4).cells


# ------------------------------------------------------------------------- sanitize
XSS = [
    "<script>alert(1)</script>",
    "<SCRIPT SRC=//evil.example/x.js></SCRIPT>",
    "<img src=x onerror=alert(1)>",
    "<img/src=x/onerror=alert(1)>",
    "<svg onload=alert(1)><circle r=3 /></svg>",
    '<svg><a xlink:href="javascript:alert(1)"><text>t</text></a></svg>',
    '<svg><animate attributeName="href" to="javascript:alert(1)" /></svg>',
    "<svg><style><img src=x onerror=alert(1)></style></svg>",
    '<a href="jav&#x09;ascript:alert(1)">link</a>',
    '<a href=" JaVaScRiPt:alert(1)">link</a>',
    '<a href="vbscript:msgbox(1)">link</a>',
    '<iframe src="data:text/html,<script>alert(1)</script>"></iframe>',
    '<iframe srcdoc="<script>alert(1)</script>"></iframe>',
    '<object data="javascript:alert(1)"></object>',
    '<embed src="javascript:alert(1)">',
    '<meta http-equiv="refresh" content="0;url=javascript:alert(1)">',
    '<base href="javascript:alert(1)//">',
    '<form action="javascript:alert(1)"><button formaction="javascript:alert(1)">b</button></form>',
    '<div style="background:url(javascript:alert(1))">s</div>',
    '<div style="width: expression(alert(1))">s</div>',
    "<style>@import 'javascript:alert(1)';</style>",
    "<body onload=alert(1)>",
    '<math><mi xlink:href="javascript:alert(1)">x</mi></math>',
    '<details open ontoggle="alert(1)">d</details>',
    '<noscript><p title="</noscript><img src=x onerror=alert(1)>"></noscript>',
    '<a href="data:text/html;base64,PHNjcmlwdD5hbGVydCgxKTwvc2NyaXB0Pg==">d</a>',
    "<![CDATA[<script>alert(1)</script>]]>",
    '<x" onclick=alert(1)>y',
]


def assert_no_script(page: str) -> None:
    """No script element, no event handler, no script URL a browser would run."""
    from html.parser import HTMLParser

    found: list[str] = []

    class Check(HTMLParser):
        def handle_starttag(self, tag, attrs):
            if tag in ("script", "iframe", "object", "embed", "base", "meta"):
                found.append(tag)
            for name, value in attrs:
                flat = re.sub(r"[\x00-\x20]", "", (value or "")).lower()
                if name.startswith("on") or "javascript:" in flat or "vbscript:" in flat:
                    found.append(f"{tag} {name}={value}")
                if name == "style" and "expression(" in flat:
                    found.append(f"{tag} style")

        handle_startendtag = handle_starttag

    Check().feed(page)
    assert not found, found


@pytest.mark.parametrize("attack", XSS)
def test_sanitize_fragment_leaves_no_script_handler_or_script_url(attack):
    clean = sanitize_fragment(f"<p>before</p>{attack}<p>after</p>")
    assert_no_script(clean)
    assert clean.startswith("<p>before</p>")
    assert clean.endswith("<p>after</p>")  # what follows the attack stays


@pytest.mark.parametrize(
    "good",
    [
        '<table class="dataframe"><thead><tr><th>a</th></tr></thead><tr><td>1</td></tr></table>',
        '<img src="data:image/png;base64,iVBORw0KGgo=" alt="figure">',
        '<svg xmlns="http://www.w3.org/2000/svg" width="10"><defs><style type="text/css">'
        '*{stroke-linejoin: round}</style></defs><path d="M 0 0 L 1 1"/></svg>',
        '<a href="https://example.org/page#x" target="_blank">a link</a>',
        "<pre>x &lt; y &amp;&amp; y &gt; z</pre>",
        "<style scoped>.dataframe tbody tr th {vertical-align: top}</style>",
        "<p>$\\alpha < \\beta$ and <code>a&lt;b</code></p>",
    ],
)
def test_sanitize_fragment_keeps_tables_figures_links_and_text(good):
    from html.parser import HTMLParser

    def parsed(text):
        events = []

        class Record(HTMLParser):
            def handle_starttag(self, tag, attrs):
                events.append(("start", tag, sorted(attrs)))

            def handle_endtag(self, tag):
                events.append(("end", tag))

            def handle_data(self, data):
                if events and events[-1][0] == "data":  # the parser may split text anywhere
                    data = events.pop()[1] + data
                events.append(("data", data))

        record = Record()
        record.feed(text)
        record.close()
        return events

    assert parsed(sanitize_fragment(good)) == parsed(good)


def test_safe_attribute_rules():
    assert safe_attribute("href", "https://x.org")
    assert safe_attribute("src", "data:image/png;base64,AAAA")
    assert not safe_attribute("src", "data:text/html,x")
    assert not safe_attribute("onmouseover", "x")
    assert not safe_attribute("ONCLICK", None)
    assert not safe_attribute('a"b', "x")
    assert safe_attribute("open", None)


def test_sanitize_page_keeps_the_template_head_byte_for_byte():
    head = (
        '<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8"/>\n'
        '<script src="https://cdnjs.cloudflare.com/ajax/libs/mathjax/2.7.7/latest.js'
        '?config=TeX-AMS_CHTML-full,Safe"> </script>\n'
        '<script type="text/x-mathjax-config">MathJax.Hub.Config({tex2jax: {inlineMath: '
        "[['$','$']]}});</script>\n<style>a[href^=\"javascript:\"]:after{content:\"\"}</style>\n"
        "</head>\n"
    )
    body = '<body><div class="cell"><script>steal()</script><p>ok</p></div></body>\n</html>\n'
    page = sanitize_page(head + body)
    assert page.startswith(head)
    assert "steal" not in page and "<p>ok</p>" in page
    assert page.count("<script") == 2  # MathJax and its configuration, from the template


def test_sanitize_page_without_body_drops_every_script():
    page = sanitize_page("<p>x</p><script>alert(1)</script>")
    assert page == "<p>x</p>"


# --------------------------------------------------------------- tables and collect
def test_format_grades_escapes_notes_and_reasons():
    results = [
        steps.StudentResult(
            "s1", "graded", 1, 3, tests=2, failed_tests=["t"], notes=["[course] a\x1b[2Jb"]
        ),
        steps.StudentResult("s2", "failed", reason="boom \x1b]0;x\x07 " + os.fsdecode(b"\xff")),
    ]
    text = steps.format_grades("ps1", results)
    assert_printable(text)
    assert "a\\x1b[2Jb" in text and "\\xff" in text


def test_collect_report_shows_odd_names_escaped(tmp_path):
    from robotsense.course.collect import CollectReport, Entry

    names = ["s1\x1b[2J.ipynb", os.fsdecode(b"s2\xff.ipynb"), "s3/\u202egpj.ipynb", "ok.ipynb"]
    entries = [Entry(n, 10, lambda: b"{}") for n in names]
    planned, skipped = plan(entries, ["lab"])
    report = CollectReport("ps1", skipped=skipped)
    report.collected = [(p.student, p.notebook, p.entry.name) for p in planned]

    class FakeCourse:
        root = tmp_path

        class coursedir:  # noqa: N801 - stands in for nbgrader's CourseDirectory
            submitted_directory = "submitted"

        @staticmethod
        def relative(path):
            return str(path)

    text = format_report(FakeCourse, report)
    assert_printable(text)
    assert "s1\\x1b[2J.ipynb" in text and "s2\\xff.ipynb" in text


def test_collect_accepts_a_notebook_whose_nbgrader_metadata_is_damaged(tmp_path):
    from robotsense.course.collect import _looks_like_notebook

    raw = raw_answer()
    raw["cells"][2]["metadata"]["nbgrader"]["deep"] = deep(600)
    raw["cells"][2]["metadata"]["nbgrader"]["points"] = "lots"
    assert _looks_like_notebook(json.dumps(raw).encode()) is None
    assert "not a readable notebook" in _looks_like_notebook(b"[" * 100_000)


# ----------------------------------------------------------------------- end to end
XSS_MARKDOWN = (
    "# Mine\n\n<script>document.title='pwned-md'</script>\n\n"
    "<img src=x onerror=\"document.title='pwned-img'\">\n\n"
    "[click](javascript:alert('pwned-link')) and <a href='JAVASCRIPT:alert(1)'>here</a>\n\n"
    "Plain text that must stay: SENTINEL-MARKDOWN. " + "Padding. " * 500
)
XSS_OUTPUT = (
    "from IPython.display import display\n\n\n"
    "class Rich:\n"
    "    def __init__(self, kind, text):\n"
    "        self.kind, self.text = kind, text\n\n"
    "    def _repr_html_(self):\n"
    "        return self.text if self.kind == 'html' else None\n\n"
    "    def _repr_svg_(self):\n"
    "        return self.text if self.kind == 'svg' else None\n\n"
    "    def _repr_markdown_(self):\n"
    "        return self.text if self.kind == 'md' else None\n\n\n"
    "display(Rich('html', \"<b>SENTINEL-HTML</b><script>alert('pwned-html')</script>"
    "<img src=x onerror=alert('pwned-onerror')>\"))\n"
    'display(Rich(\'svg\', \'<svg xmlns="http://www.w3.org/2000/svg" onload="alert(1)">'
    "<script>alert(2)</script><text>SENTINEL-SVG</text></svg>'))\n"
    "display(Rich('md', \"<script>alert('pwned-mdout')</script> [x](javascript:alert(3))\"))"
)


def _nb(text: str) -> dict:
    return json.loads(text)


def _class(course_dir: Path) -> dict[str, float]:
    """Write the damaged class into submitted/; the score each student's code earns."""
    right, wrong, _ = student_versions(course_dir, "01_demo", "demo", ("double", WRONG))
    sub = course_dir / "submitted"

    def put(student: str, nb, name: str = "demo.ipynb") -> Path:
        folder = sub / student / "01_demo"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(nb if isinstance(nb, str) else json.dumps(nb))
        (folder / "timestamp.txt").write_text("2026-12-01 10:00:00.000000 UTC\n")
        return folder

    expected = {"right": 3.0, "wrong": 1.0}
    put("right", right)
    put("wrong", wrong)
    nested = _nb(right)
    for cell in nested["cells"][1:]:
        cell["metadata"]["nbgrader"]["deep"] = deep(600)
    put("nested", nested)
    expected["nested"] = 3.0
    types = _nb(wrong)  # a wrong answer that claims the points by its metadata
    for cell in types["cells"][2:]:
        cell["metadata"]["nbgrader"].update(points="3", grade="yes", checksum="0" * 32)
    types["cells"][3]["metadata"]["nbgrader"]["grade_id"] = ["test_double_negative"]
    types["cells"][1]["metadata"]["nbgrader"]["points"] = [100]
    put("types", types)
    expected["types"] = 1.0
    dup = _nb(right)
    dup["cells"].insert(2, copy.deepcopy(dup["cells"][1]))
    dup["cells"][2]["source"] = WRONG  # a second copy of the solution cell: plain code
    put("dupes", dup)
    expected["dupes"] = 1.0  # the later definition of double wins, as it would in Jupyter
    folder = put("badnames", right)
    for name in (b"\xff\xfe\x1b[2J.txt", b"x\x1b]0;t\x07.ipynb", b"\xe2\x80\xae.csv"):
        with open(os.path.join(os.fsencode(folder), name), "wb") as handle:
            handle.write(b"{}")
    (folder / "big.bin").write_bytes(b"\0" * (8 * 2**20))
    (folder / "link.ipynb").symlink_to(course_dir / "solutions" / "01_demo" / "demo.ipynb")
    expected["badnames"] = 3.0
    folder = put("many", right)
    for i in range(2000):
        (folder / f"many-{i}.txt").write_bytes(b"x")
    expected["many"] = 3.0
    thief = sub / "thief"
    thief.mkdir()
    (thief / "01_demo").symlink_to(course_dir / "solutions" / "01_demo")
    expected["thief"] = 0.0
    stamp = put("stamp", right)
    (stamp / "timestamp.txt").write_bytes(b"\x00\xffnot a time")
    expected["stamp"] = 3.0
    xss = _nb(right)
    xss["cells"][0]["source"] = XSS_MARKDOWN
    xss["cells"].insert(2, json.loads(nbformat.writes(v4.new_code_cell(XSS_OUTPUT))))
    put("xss", xss)
    expected["xss"] = 3.0
    with Course(course_dir).gradebook() as gb:
        for student in expected:
            gb.update_or_create_student(student)
    return expected


@pytest.mark.slow
def test_damaged_class_is_graded_and_gets_sanitised_feedback(released, capsys, monkeypatch):  # noqa: F811
    cd = ["--course-dir", str(released)]
    expected = _class(released)
    for run in ("first", "rerun"):
        assert cli.main([*cd, "grade", "01_demo", "--no-progress", "--jobs", "2"]) == 0, run
        out = capsys.readouterr().out
        assert_printable(out)
        assert f"{len(expected)} of {len(expected)} submission(s) graded" in out, out
        rows = table_rows(out)
        scores = {s: float(rows[s][1]) for s in expected}
        assert scores == expected, (run, out)
    assert "\\xff\\xfe\\x1b[2J.txt" in out, out
    assert f"and {2000 - 20} more" in out
    assert "timestamp.txt is not a time stamp" in out
    assert "thief: the submission folder is a symbolic link" in out

    # feedback: one student's autograded notebook over the size limit is reported, the
    # others get their (sanitised) pages; the exit status stays 0
    graded = released / "autograded"
    sizes = {s: (graded / s / "01_demo" / "demo.ipynb").stat().st_size for s in expected}
    monkeypatch.setattr(feedback, "MAX_NOTEBOOK_BYTES", sizes["xss"] - 1)
    too_big = sorted(s for s, n in sizes.items() if n > sizes["xss"] - 1)
    assert too_big == ["xss"], sizes
    assert cli.main([*cd, "feedback", "01_demo"]) == 0
    out = capsys.readouterr().out
    assert "No feedback for 1 student(s):" in out and "xss: the autograded notebook" in out
    for student in expected:
        page = released / "feedback" / student / "01_demo" / "demo.html"
        assert page.is_file() == (student != "xss"), student
    monkeypatch.undo()
    assert cli.main([*cd, "feedback", "01_demo", "--student", "xss"]) == 0
    page = (released / "feedback" / "xss" / "01_demo" / "demo.html").read_text()
    body = page[page.index("<body") :]
    assert_no_script(body)
    for sentinel in ("SENTINEL-MARKDOWN", "SENTINEL-HTML", "SENTINEL-SVG"):
        assert sentinel in body, sentinel
    head = page[: page.index("<body")]
    assert "mathjax" in head.lower()  # the template's scripts stay
    capsys.readouterr()
    assert cli.main([*cd, "export", "-"]) == 0
    csv_rows = capsys.readouterr().out.splitlines()[1:]
    assert {r.split(",")[0]: float(r.split(",")[2]) for r in csv_rows} == expected


# ------------------------------------------------------------- feedback, orchestrated
class _Course:
    """Just what :mod:`robotsense.course.feedback` uses of a Course: its step folders."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def step_path(self, step: str, student: str, assignment: str) -> Path:
        return self.root / step / student / assignment


def test_feedback_all_leaves_out_a_huge_notebook_and_retries_the_batch_failures_alone(
    tmp_path, monkeypatch
):
    from robotsense.course.layout import NbgraderResult

    course = _Course(tmp_path)
    for student, size in (("a", 10), ("b", 10), ("huge", 5000)):
        folder = course.step_path("autograded", student, "ps1")
        folder.mkdir(parents=True)
        (folder / "lab.ipynb").write_bytes(b"x" * size)
    monkeypatch.setattr(feedback, "MAX_NOTEBOOK_BYTES", 1000)
    calls = []

    def child(course_, folders, args, echo):
        calls.append((list(folders), args))
        if len(folders) > 1:  # the batch: nbgrader fails on b, writes a's page
            page = folders[0] / "lab.html"
            page.parent.mkdir(parents=True, exist_ok=True)
            page.write_text("<p>a</p>")
            return NbgraderResult(1, "[GenerateFeedbackApp | ERROR] b is broken\n"), True
        return NbgraderResult(1, "[GenerateFeedbackApp | ERROR] b: MemoryError\n"), True

    monkeypatch.setattr(feedback, "_run_child", child)
    seen = []
    runs = feedback.feedback_all(
        course, "ps1", ["a", "b", "huge"], ["a", "b", "huge", "other"], [], done=seen.append
    )
    assert [r.student for r in runs] == ["a", "b", "huge"]
    assert runs[0].ok and runs[0].files == (course.step_path("feedback", "a", "ps1") / "lab.html",)
    assert runs[1].reason == "b: MemoryError"
    assert "lab.ipynb is 0 MiB, over the limit" in runs[2].reason
    assert sorted(r.student for r in seen) == ["a", "b", "huge"]
    (batch_folders, batch_args), (alone_folders, alone_args) = calls
    assert "--CourseDirectory.student_id_exclude=huge,other" in batch_args
    assert alone_folders == [course.step_path("feedback", "b", "ps1")]
    assert alone_args[alone_args.index("--student") + 1] == "b"


def test_feedback_child_that_did_not_finish_leaves_no_page(tmp_path, monkeypatch):
    # the real _run_child: a child killed before it sanitised anything (here: it cannot
    # even start nbgrader) must not leave the pages nbgrader may have written
    course = _Course(tmp_path)
    folder = course.step_path("feedback", "a", "ps1")
    folder.mkdir(parents=True)
    (folder / "lab.html").write_text("<script>alert(1)</script>")
    monkeypatch.setattr(feedback, "MEMORY_BYTES", 1)  # the child dies at once
    result, sanitised = feedback._run_child(course, [folder], ["--version"], False)
    assert not result.ok and not sanitised
    assert not list(folder.glob("*.html"))
