"""Tests of robotsense.course.intake: reading a hand-in without trusting it.

Small hand-made releases (nbformat.v4, two or three nbgrader cells); no grading runs here.
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import os
import zipfile
from pathlib import Path

import nbformat
import pytest
from intake_helpers import (  # noqa: F401 - case_folders is the fixture case
    KERNELSPEC,
    answered,
    case_folders,
    grade_ids,
    make_release,
    nbgrader_meta,
    release_notebook,
    write_nb,
    write_raw,
)
from nbformat import v3, v4

from robotsense.course import intake as intake_mod
from robotsense.course.intake import Intake, intake, read_untrusted, restructure


def tree_state(top: Path) -> dict:
    """Every entry below ``top``: its type, mode and content hash (symlinks: their target)."""
    state = {}
    for folder, dirs, files in os.walk(top):
        for name in dirs + files:
            p = Path(folder) / name
            st = p.lstat()
            if p.is_symlink():
                what = ("link", os.readlink(p))
            elif p.is_dir():
                what = ("dir", None)
            else:
                what = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
            state[str(p.relative_to(top))] = (what, st.st_mode, st.st_mtime_ns)
    return state


def strip_notes(nb):
    """The cells after the notes cell intake puts first (if it did)."""
    cells = list(nb.cells)
    if cells and cells[0].cell_type == "markdown" and "Notes of the grader" in cells[0].source:
        return cells[1:]
    return cells


# --------------------------------------------------------------------- read_untrusted
def test_read_untrusted_reads_a_plain_format4_notebook_without_a_note(tmp_path):
    path = write_nb(tmp_path / "f.ipynb", answered())
    nb, why = read_untrusted(path)
    assert why == ""
    assert [c.source for c in nb.cells] == [c.source for c in answered().cells]
    assert grade_ids(nb) == [None, "f_solution", "f_tests"]


def test_read_untrusted_refuses_an_empty_file(tmp_path):
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", b""))
    assert nb is None
    assert "empty" in why


def test_read_untrusted_refuses_a_missing_file_with_a_reason(tmp_path):
    nb, why = read_untrusted(tmp_path / "nothing.ipynb")
    assert nb is None
    assert "cannot be read" in why


def test_read_untrusted_invalid_json_note_names_line_and_column(tmp_path):
    text = '{\n "nbformat": 4,\n "cells": [,]\n}'
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", text))
    assert nb is None
    assert "not valid JSON" in why
    assert "line 3" in why and "column 12" in why


def test_read_untrusted_refuses_a_zip_renamed_ipynb(tmp_path):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("f.ipynb", nbformat.writes(answered()))
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", buf.getvalue()))
    assert nb is None
    assert "zip" in why


def test_read_untrusted_refuses_a_json_list(tmp_path):
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", [{"cells": []}]))
    assert nb is None
    assert "not a notebook" in why


def test_read_untrusted_refuses_json_without_an_nbformat_number(tmp_path):
    raw = json.loads(nbformat.writes(answered()))
    del raw["nbformat"]
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", raw))
    assert nb is None
    assert "nbformat" in why


def answered_v3(*intro: str) -> str:
    """The answered notebook of f in nbformat 3 (its JSON), after markdown cells ``intro``."""
    cells = [v3.new_text_cell("markdown", source=text) for text in intro] + [
        v3.new_code_cell(
            input="def f():\n    return 1",
            metadata=nbgrader_meta("f_solution", solution=True, grade=False),
        ),
        v3.new_code_cell(
            input="assert f() == 1",
            metadata=nbgrader_meta("f_tests", solution=False, grade=True, points=2),
        ),
    ]
    return nbformat.v3.writes_json(v3.new_notebook(worksheets=[v3.new_worksheet(cells=cells)]))


def test_read_untrusted_converts_nbformat3_and_says_so(tmp_path):
    path = write_raw(tmp_path / "f.ipynb", answered_v3("# Exercise f"))
    assert json.loads(path.read_text())["nbformat"] == 3
    nb, why = read_untrusted(path)
    assert nb is not None
    assert nb.nbformat == 4
    assert "format 3" in why and "converted" in why
    assert [c.source for c in nb.cells] == [
        "# Exercise f",
        "def f():\n    return 1",
        "assert f() == 1",
    ]
    assert grade_ids(nb) == [None, "f_solution", "f_tests"]
    nbformat.validate(nb)


def test_read_untrusted_refuses_nbformat5(tmp_path):
    raw = json.loads(nbformat.writes(answered()))
    raw["nbformat"] = 5
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", raw))
    assert nb is None
    assert "format 5" in why


def test_read_untrusted_refuses_bytes_that_are_not_utf8(tmp_path):
    data = nbformat.writes(answered()).encode("utf-8").replace(b"return 1", b"return \xff\xfe")
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", data))
    assert nb is None
    assert "UTF-8" in why


def test_read_untrusted_accepts_a_utf8_byte_order_mark(tmp_path):
    data = b"\xef\xbb\xbf" + nbformat.writes(answered()).encode("utf-8")
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", data))
    assert nb is not None and why == ""


def test_read_untrusted_refuses_a_file_over_the_size_limit_and_reads_one_at_it(
    tmp_path, monkeypatch
):
    path = write_nb(tmp_path / "f.ipynb", answered())
    size = path.stat().st_size
    monkeypatch.setattr(intake_mod, "MAX_NOTEBOOK_BYTES", size)
    assert read_untrusted(path)[0] is not None
    monkeypatch.setattr(intake_mod, "MAX_NOTEBOOK_BYTES", size - 1)
    nb, why = read_untrusted(path)
    assert nb is None
    assert "larger than" in why


def test_rebuilt_cells_drop_outputs_attachments_and_odd_fields_but_keep_nbgrader(tmp_path):
    nb = answered()
    raw = json.loads(nbformat.writes(nb))
    raw["x-evil"] = {"run": "me"}
    raw["metadata"]["widgets"] = {"state": "x" * 10}
    sol = raw["cells"][1]
    sol["outputs"] = [{"output_type": "stream", "name": "stdout", "text": "forged: 2/2 points"}]
    sol["execution_count"] = 7
    sol["metadata"]["tags"] = ["raises-exception"]
    sol["metadata"]["evil"] = 1
    sol["metadata"]["nbgrader"]["checksum"] = "forged"
    sol["x-field"] = True
    sol["source"] = ["def f():\n", "    return 1"]  # list form: joined
    raw["cells"][0]["source"] = (
        "![a](attachment:a.png) ![s](attachment:s.svg) ![b](attachment:b.png)"
    )
    raw["cells"][0]["attachments"] = {
        "a.png": {"image/png": "AAAA"},  # a pasted image: kept
        "s.svg": {"image/svg+xml": "PHN2Zz4="},  # not one of the image types: dropped
        "b.png": {"image/png": "not base64!"},
    }
    raw["cells"].append({"cell_type": "heading", "source": "gone", "metadata": {}, "level": 1})
    raw["cells"].append("not a cell")
    raw["cells"].append({"cell_type": "raw", "source": "raw text", "metadata": {"format": "x"}})
    rebuilt, why = read_untrusted(write_raw(tmp_path / "f.ipynb", raw))
    assert why == ""
    nbformat.validate(rebuilt)
    assert [c.cell_type for c in rebuilt.cells] == ["markdown", "code", "code", "raw"]
    assert "x-evil" not in rebuilt and "widgets" not in rebuilt.metadata
    code = rebuilt.cells[1]
    assert code.outputs == [] and code.execution_count is None
    assert set(code) == {"id", "cell_type", "metadata", "execution_count", "source", "outputs"}
    assert code.source == "def f():\n    return 1"
    assert set(code.metadata) == {"nbgrader"}
    assert code.metadata["nbgrader"] == sol["metadata"]["nbgrader"]  # kept as handed in
    assert rebuilt.cells[0].attachments == {"a.png": {"image/png": "AAAA"}}
    assert rebuilt.cells[0].source == (
        "![a](attachment:a.png) ![s](attachment-not-kept:s.svg) ![b](attachment-not-kept:b.png)"
    )
    assert rebuilt.cells[3].source == "raw text" and rebuilt.cells[3].metadata == {}


def test_a_reference_to_a_missing_attachment_no_longer_breaks_the_feedback_page(tmp_path):
    # nbconvert refuses a markdown cell that refers to an attachment it does not hold
    # ("missing attachment"): one pasted image then cost a student the feedback page.
    from nbconvert import HTMLExporter

    nb = answered()
    raw = json.loads(nbformat.writes(nb))
    raw["cells"][0]["source"] = 'see ![plot](attachment:plot.png) <img src="attachment:x.png">'
    rebuilt, _ = read_untrusted(write_raw(tmp_path / "f.ipynb", raw))
    body, _ = HTMLExporter().from_notebook_node(rebuilt)
    assert "attachment-not-kept:plot.png" in body


def test_read_untrusted_repairs_metadata_nested_thousands_deep(tmp_path):
    # Deeper than Python's recursion limit: read by the child with a larger stack, the
    # nbgrader metadata replaced by the release's later; the code is graded.
    raw = json.loads(nbformat.writes(answered()))
    text = json.dumps(raw).replace('"grade": false', '"grade": ' + "[" * 3000 + "]" * 3000, 1)
    assert text.count("[" * 3000) == 1
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", text))
    assert nb is not None, why
    assert [c.source for c in nb.cells] == [c.source for c in answered().cells]


@pytest.mark.parametrize("child", [False, True], ids=["here", "in-the-child"])
def test_read_untrusted_reads_an_integer_too_long_for_python(tmp_path, monkeypatch, child):
    # Valid JSON that json.loads refuses (int over 4300 digits) in a cell's metadata: read,
    # the code graded (red team 6: an honest notebook was graded as blank)
    if child:
        monkeypatch.setattr(intake_mod, "SLIM_ABOVE_BYTES", 0)
    raw = json.loads(nbformat.writes(answered()))
    raw["cells"][0]["metadata"]["note"] = 0
    text = json.dumps(raw).replace('"note": 0', '"note": ' + "7" * 5001, 1)
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", text))
    assert nb is not None, why
    assert [c.source for c in nb.cells] == [c.source for c in answered().cells]
    assert "7" * 5001 not in nbformat.writes(nb)


def test_read_untrusted_refuses_deeply_nested_json_instead_of_raising(tmp_path):
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", "[" * 200_000))
    assert nb is None and why


@pytest.mark.parametrize(
    "raw",
    [
        {"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "cells": "abc"},
        {"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "worksheets": []},
    ],
    ids=["cells-a-string", "v4-with-worksheets"],
)
def test_read_untrusted_gives_a_reason_for_cells_that_are_not_a_list(tmp_path, raw):
    nb, why = read_untrusted(write_raw(tmp_path / "f.ipynb", raw))
    assert nb is None
    assert why != ""


def test_read_untrusted_refuses_a_folder_named_ipynb_instead_of_raising(tmp_path):
    (tmp_path / "f.ipynb").mkdir()
    nb, why = read_untrusted(tmp_path / "f.ipynb")
    assert nb is None and why


# ------------------------------------------------------------------------ restructure
def _cell(source, gid=None, kind="code"):
    """A cell; a graded one carries the release's nbgrader metadata of ``gid`` (if any)."""
    make = v4.new_code_cell if kind == "code" else v4.new_markdown_cell
    cell = make(source)
    if gid is not None:
        released = {
            c.metadata["nbgrader"]["grade_id"]: c.metadata["nbgrader"]
            for prefix in ("f", "g")
            for c in release_notebook(prefix).cells
            if "nbgrader" in c.metadata
        }
        cell.metadata["nbgrader"] = copy.deepcopy(
            released.get(gid, {"grade_id": gid, "grade": False, "solution": True})
        )
    return cell


def restructured(cells) -> tuple[nbformat.NotebookNode, Intake]:
    """``restructure`` of a hand-in of ``cells`` against the release of f, and its log."""
    nb = v4.new_notebook()
    nb.cells = cells
    log = Intake()
    return restructure(nb, release_notebook(), "f.ipynb", log), log


def test_restructure_restores_release_order_and_keeps_student_cells_after_their_graded_cell():
    release = release_notebook()
    nb = v4.new_notebook()
    nb.cells = [
        _cell("intro", kind="markdown"),
        _cell("T", "f_tests"),
        _cell("after tests"),
        _cell("S", "f_solution"),
        _cell("after solution 1"),
        _cell("after solution 2", kind="markdown"),
    ]
    log = Intake()
    out = restructure(nb, release, "f.ipynb", log)
    assert [c.source for c in out.cells] == [
        "intro",
        "S",
        "after solution 1",
        "after solution 2",
        "T",
        "after tests",
    ]
    assert grade_ids(out)[1] == "f_solution" and grade_ids(out)[4] == "f_tests"
    assert len(log.notes) == 1 and "out of order" in log.notes[0]
    assert log.notes[0].startswith("[course] f.ipynb")


def test_restructure_in_release_order_changes_nothing_and_notes_nothing():
    nb = answered()
    log = Intake()
    out = restructure(copy.deepcopy(nb), release_notebook(), "f.ipynb", log)
    assert [c.source for c in out.cells] == [c.source for c in nb.cells]
    assert log.notes == []


def test_restructure_duplicate_grade_id_second_copy_loses_its_metadata_with_a_note():
    out, log = restructured(
        [_cell("S1", "f_solution"), _cell("S2", "f_solution"), _cell("T", "f_tests")]
    )
    assert [c.source for c in out.cells] == ["S1", "S2", "T"]
    assert grade_ids(out) == ["f_solution", None, "f_tests"]
    assert "nbgrader" not in out.cells[1].metadata
    assert any("'f_solution' appears twice" in n for n in log.notes)


def test_restructure_drops_an_unknown_grade_id_with_a_note():
    out, log = restructured(
        [_cell("S", "f_solution"), _cell("mine", "bonus_points"), _cell("T", "f_tests")]
    )
    assert [c.source for c in out.cells] == ["S", "mine", "T"]
    assert "nbgrader" not in out.cells[1].metadata
    assert any("unknown grade id 'bonus_points'" in n for n in log.notes)


def test_restructure_drops_a_grade_id_of_another_notebook_of_the_assignment():
    out, log = restructured(
        [_cell("S", "f_solution"), _cell("T of g", "g_tests"), _cell("T", "f_tests")]
    )
    assert grade_ids(out) == ["f_solution", None, "f_tests"]
    assert any("'g_tests'" in n for n in log.notes)


def test_restructure_drops_nbgrader_metadata_without_a_string_grade_id():
    nb = v4.new_notebook()
    nb.cells = [_cell("S", "f_solution"), _cell("x"), _cell("T", "f_tests")]
    nb.cells[1].metadata["nbgrader"] = {"grade": True, "points": 100, "grade_id": 7}
    out = restructure(nb, release_notebook(), "f.ipynb", Intake())
    assert "nbgrader" not in out.cells[1].metadata


def test_restructure_gives_the_release_metadata_and_kernelspec():
    nb = answered()
    nb.metadata = {"kernelspec": {"name": "evil", "display_name": "x"}, "language_info": {}}
    out = restructure(nb, release_notebook(), "f.ipynb", Intake())
    assert out.metadata == release_notebook().metadata


# ----------------------------------------------------------------------------- intake
def test_intake_of_a_clean_hand_in_writes_it_without_notes(case):
    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())
    log = intake(submitted, release, out)
    assert log.notes == [] and log.blank == []
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert [c.source for c in got.cells] == [c.source for c in answered().cells]
    assert sorted(p.name for p in out.iterdir()) == ["f.ipynb"]


def test_intake_resets_a_foreign_kernelspec_with_a_note(case):
    release, submitted, out = case
    nb = answered()
    nb.metadata["kernelspec"] = {"name": "bash", "display_name": "Bash", "language": "bash"}
    write_nb(submitted / "f.ipynb", nb)
    log = intake(submitted, release, out)
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert got.metadata["kernelspec"] == KERNELSPEC
    assert log.notes == ["[course] f.ipynb: kernel set back to the release's"]


def test_intake_missing_notebook_is_graded_as_the_blank_release_with_a_note(case):
    release, submitted, out = case
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert log.notes == ["[course] f.ipynb is missing: graded as the blank notebook (0 points)"]
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert [c.source for c in strip_notes(got)] == [c.source for c in release_notebook().cells]
    assert grade_ids(got)[1:] == grade_ids(release_notebook())


def test_intake_missing_submission_folder_is_graded_blank(tmp_path):
    release = make_release(tmp_path / "release" / "ps1")
    log = intake(tmp_path / "submitted" / "nobody" / "ps1", release, tmp_path / "out")
    assert log.blank == ["f"]
    assert (tmp_path / "out" / "f.ipynb").is_file()


@pytest.mark.parametrize(
    ("data", "why"),
    [
        (b"", "is an empty file"),
        (b"{not json", "is not valid JSON"),
        (b"[1, 2]", "is JSON but not a notebook"),
    ],
    ids=["empty", "not-json", "json-list"],
)
def test_intake_unreadable_notebook_is_graded_blank_and_the_note_says_why(case, data, why):
    release, submitted, out = case
    write_raw(submitted / "f.ipynb", data)
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert len(log.notes) == 1
    assert log.notes[0].startswith(f"[course] f.ipynb {why}")
    assert log.notes[0].endswith("graded as the blank notebook (0 points)")


def test_intake_converts_nbformat3_and_notes_it(case):
    release, submitted, out = case
    write_raw(submitted / "f.ipynb", answered_v3())
    log = intake(submitted, release, out)
    assert log.blank == []
    assert any("format 3; converted to format 4" in n for n in log.notes)
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert "Notes of the grader" in got.cells[0].source
    assert grade_ids(got) == [None, "f_solution", "f_tests"]


def test_intake_writes_reordered_graded_cells_back_in_the_release_order(case):
    release, submitted, out = case
    nb = answered()
    nb.cells = [nb.cells[2], v4.new_code_cell("print('mine')"), nb.cells[0], nb.cells[1]]
    write_nb(submitted / "f.ipynb", nb)
    log = intake(submitted, release, out)
    assert any("out of order" in n for n in log.notes)
    got = strip_notes(nbformat.read(out / "f.ipynb", as_version=4))
    ref = answered().cells
    # the student's own cell and the intro followed f_tests in the hand-in: they stay after it
    assert [c.source for c in got] == [ref[1].source, ref[2].source, "print('mine')", ref[0].source]


def test_intake_grades_a_renamed_notebook_as_the_expected_one(case):
    release, submitted, out = case
    write_nb(submitted / "f (copy).ipynb", answered())
    log = intake(submitted, release, out)
    assert log.blank == []
    assert "[course] f (copy).ipynb graded as f.ipynb (it was renamed)" in log.notes
    assert not any("not part of the assignment" in n for n in log.notes)
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert [c.source for c in strip_notes(got)] == [c.source for c in answered().cells]
    assert not (out / "f (copy).ipynb").exists()


def test_intake_does_not_guess_a_rename_between_two_candidates(case):
    release, submitted, out = case
    write_nb(submitted / "f_v1.ipynb", answered())
    write_nb(submitted / "f_v2.ipynb", answered())
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert not any("(it was renamed)" in n for n in log.notes)
    assert sum("not part of the assignment" in n for n in log.notes) == 2


def test_intake_does_not_guess_a_rename_to_a_notebook_without_those_grade_ids(case):
    release, submitted, out = case
    write_nb(submitted / "scratchpad.ipynb", answered("h"))  # grade ids h_*, not f_*
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert not any("(it was renamed)" in n for n in log.notes)
    assert "[course] scratchpad.ipynb is not part of the assignment; ignored" in log.notes


def test_intake_does_not_guess_a_rename_when_two_notebooks_are_missing(tmp_path):
    release = make_release(tmp_path / "release", ("f", "g"))
    submitted = tmp_path / "sub"
    write_nb(submitted / "f_renamed.ipynb", answered("f"))
    log = intake(submitted, release, tmp_path / "out")
    assert sorted(log.blank) == ["f", "g"]
    assert not any("(it was renamed)" in n for n in log.notes)


def test_intake_notes_extra_notebooks_and_files_and_does_not_copy_them(case):
    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())
    write_nb(submitted / "notes.ipynb", answered("h"))
    write_raw(submitted / "data.csv", "1,2\n")
    (submitted / ".ipynb_checkpoints").mkdir()
    write_nb(submitted / ".ipynb_checkpoints" / "f-checkpoint.ipynb", answered())
    log = intake(submitted, release, out)
    assert "[course] notes.ipynb is not part of the assignment; ignored" in log.notes
    assert any(
        n.startswith("[course] ignored (not notebooks of the assignment): ")
        and ".ipynb_checkpoints" in n
        and "data.csv" in n
        for n in log.notes
    )
    assert sorted(p.name for p in out.iterdir()) == ["f.ipynb"]


def test_intake_copies_timestamp_txt(case):
    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())
    write_raw(submitted / "timestamp.txt", "2026-01-02 03:04:05.000000 UTC")
    log = intake(submitted, release, out)
    assert (out / "timestamp.txt").read_text() == "2026-01-02 03:04:05.000000 UTC"
    assert log.notes == []  # timestamp.txt is not an "ignored" file


def test_intake_ignores_a_symlinked_timestamp(case, tmp_path):
    release, submitted, out = case
    write_nb(submitted / "f.ipynb", answered())
    secret = write_raw(tmp_path / "secret.txt", "the solutions")
    (submitted / "timestamp.txt").symlink_to(secret)
    intake(submitted, release, out)
    assert not (out / "timestamp.txt").exists()


def test_intake_ignores_a_symlinked_notebook(case, tmp_path):
    release, submitted, out = case
    solution = write_nb(tmp_path / "instructor" / "f.ipynb", answered())
    (submitted / "f.ipynb").symlink_to(solution)
    log = intake(submitted, release, out)
    assert log.blank == ["f"]
    assert "[course] f.ipynb is missing: graded as the blank notebook (0 points)" in log.notes
    got = nbformat.read(out / "f.ipynb", as_version=4)
    assert "return 1" not in "".join(c.source for c in got.cells)
    assert not (out / "f.ipynb").is_symlink()


def test_intake_never_modifies_the_submitted_folder(tmp_path):
    release = make_release(tmp_path / "release", ("f", "g", "h"))
    submitted = tmp_path / "sub"
    nb = answered("f")
    nb.cells = [nb.cells[2], nb.cells[1], copy.deepcopy(nb.cells[1]), nb.cells[0]]
    nb.cells[2].id = "dup"  # reordered, grade id twice
    nb.cells[0].outputs = [v4.new_output("stream", text="hi")]
    nb.metadata["kernelspec"] = {"name": "evil", "display_name": "evil"}
    write_nb(submitted / "f.ipynb", nb)
    old = v3.new_notebook(worksheets=[v3.new_worksheet(cells=[v3.new_code_cell(input="1")])])
    write_raw(submitted / "g.ipynb", nbformat.v3.writes_json(old))
    write_raw(submitted / "h.ipynb", b"\x00\xff")
    write_nb(submitted / "extra.ipynb", answered("z"))
    write_raw(submitted / "timestamp.txt", "2026-01-02 03:04:05 UTC")
    write_raw(submitted / "sub" / "deep.txt", "x")
    (submitted / "link.ipynb").symlink_to(submitted / "f.ipynb")
    before = tree_state(submitted)
    log = intake(submitted, release, tmp_path / "out")
    assert log.notes  # something happened to each of them
    assert tree_state(submitted) == before


def test_intake_puts_the_notes_at_the_top_of_every_graded_notebook(tmp_path):
    release = make_release(tmp_path / "release", ("f", "g"))
    submitted = tmp_path / "sub"
    write_nb(submitted / "f.ipynb", answered("f"))
    write_raw(submitted / "junk.bin", b"\x00")
    out = tmp_path / "out"
    log = intake(submitted, release, out)  # g missing, junk.bin ignored
    assert len(log.notes) == 2
    for stem in ("f", "g"):
        got = nbformat.read(out / f"{stem}.ipynb", as_version=4)
        first = got.cells[0]
        assert first.cell_type == "markdown"
        assert "nbgrader" not in first.metadata
        for note in log.notes:
            assert note.startswith("[course] ")
            assert f"- {note[len('[course] ') :]}" in first.source
        assert grade_ids(got)[1:] == grade_ids(release_notebook(stem))
    f = nbformat.read(out / "f.ipynb", as_version=4)
    assert [c.source for c in f.cells[1:]] == [c.source for c in answered("f").cells]


def test_intake_survives_a_folder_named_like_the_notebook(case):
    release, submitted, out = case
    (submitted / "f.ipynb").mkdir()
    log = intake(submitted, release, out)
    assert log.blank == ["f"]


def test_intake_survives_a_lone_surrogate_escape_in_a_cell(case):
    release, submitted, out = case
    raw = json.loads(nbformat.writes(answered()))
    text = json.dumps(raw).replace("return 1", "return 1  # \\ud800")
    write_raw(submitted / "f.ipynb", text)
    intake(submitted, release, out)
    cells = nbformat.read(out / "f.ipynb", as_version=4).cells
    # the same replacement as for text from the kernel (robotsense.course.wire)
    assert any("return 1  # \ufffd" in c.source for c in cells)


def test_a_hand_in_without_any_graded_cell_gets_the_release_test_cells_back():
    # nbgrader's own repair of missing grade cells fails when none is left (a notebook of
    # one stray markdown cell was NOT GRADED); missing test cells come back as released,
    # a missing solution cell does not (a stub could replace the student's own function).
    log = Intake()
    stray = v4.new_notebook()
    stray.cells = [v4.new_markdown_cell(""), v4.new_code_cell("def f():\n    return 1")]
    out = restructure(stray, release_notebook(), "f.ipynb", log)
    assert grade_ids(out) == [None, None, "f_tests"]
    assert out.cells[2].source == release_notebook().cells[2].source
    assert any("1 test cell(s) were missing (f_tests)" in n for n in log.notes), log.notes
