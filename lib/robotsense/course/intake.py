"""Read a student's hand-in without trusting it, and write a clean copy for nbgrader.

:func:`intake` looks at ``submitted/<student>/<assignment>/`` (it only reads there) and writes
into a scratch folder one notebook per notebook of the release, each in notebook format 4,
rebuilt cell by cell, so that nothing a student can hand in makes nbgrader fail:

=======================================  ==================================================
what was handed in                       what is graded
=======================================  ==================================================
a notebook                               the notebook, rebuilt (see below)
nbformat 3 (or older)                    the notebook converted to format 4
missing, empty, not JSON, a zip, JSON    the blank release notebook (every test cell 0)
that is not a notebook, a symbolic link,
over 64 MiB, too big to read in memory
renamed (one expected notebook missing,  that notebook, under its expected name
one unexpected notebook holding its
graded cells)
extra notebooks and other files          nothing (they are listed in the notes)
=======================================  ==================================================

Rebuilding keeps code, markdown and raw cells with their source and drops everything else
(outputs, odd fields). A markdown cell keeps its pasted images (attachments of type PNG,
JPEG or GIF, valid base64, up to :data:`MAX_ATTACHMENT_BYTES` each and
:data:`MAX_ATTACHMENTS_BYTES` per notebook); a reference ``attachment:NAME`` to anything
not kept becomes ``attachment-not-kept:NAME``, so that rendering the feedback page never
fails on a missing attachment. The nbgrader metadata of a graded cell is the
release's, whatever the hand-in holds there (points as a string, a forged checksum, a
``grade`` flag on a solution cell, structures nested hundreds deep): only its
``grade_id`` is read, and a cell whose type was changed gets the release's type back.
Graded cells go back into the release's order (cells a student added stay after the
graded cell they followed); a repeated ``grade_id`` keeps its metadata only the first
time; nbgrader metadata without a ``grade_id`` of the release is dropped; the kernelspec
is the release's. A ``timestamp.txt`` that is not a time stamp is replaced by the time the
file was written. Every change is written down in the notes, which :func:`intake` returns
and puts into a markdown cell at the top of the graded notebook, so the student's feedback
says what happened. File names in the notes are shown with :func:`.escape.printable`.

Notebooks over :data:`SLIM_ABOVE_BYTES` are parsed in a child process with a memory limit,
which keeps only what is graded, so a file of millions of tiny JSON values cannot exhaust
the grader's memory. :func:`intake` never raises because of what a hand-in holds: if
anything goes wrong, the student is graded as the blank release with a note that says why.
"""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import zipfile
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import nbformat

from .escape import printable, writable

#: Files larger than this are not read as notebooks.
MAX_NOTEBOOK_BYTES = 64 * 2**20
#: Larger notebooks are first reduced to their cells' sources by a child process.
SLIM_ABOVE_BYTES = 8 * 2**20
#: Address-space limit and time limit (s) of that child process.
SLIM_MEMORY_BYTES = 2 * 2**30
SLIM_TIMEOUT = 300.0
#: At most this many names are listed in one note ("and N more").
MAX_LISTED = 20
#: At most this many unexpected notebooks are read to find a renamed one.
MAX_RENAME_CANDIDATES = 8
#: nbgrader metadata deeper than this is not copied (only its grade_id is read).
MAX_METADATA_DEPTH = 8
#: Largest pasted image kept in a markdown cell, and all of a notebook's together (base64).
MAX_ATTACHMENT_BYTES = 2 * 2**20
MAX_ATTACHMENTS_BYTES = 8 * 2**20
ATTACHMENT_TYPES = ("image/png", "image/jpeg", "image/gif")
NOTE = "[course] "
TIMESTAMP_FORMAT = "%Y-%m-%d %H:%M:%S.%f UTC"


@dataclass
class Intake:
    """What :func:`intake` wrote and why: one note per change, in order."""

    notes: list[str] = field(default_factory=list)
    blank: list[str] = field(default_factory=list)  # notebooks graded as the blank release

    def note(self, text: str) -> None:
        self.notes.append(NOTE + text)


def _listing(names: list[str]) -> str:
    shown = ", ".join(printable(n, 80) for n in names[:MAX_LISTED])
    return shown + (f" and {len(names) - MAX_LISTED} more" if len(names) > MAX_LISTED else "")


# --------------------------------------------------------------- the child that slims
#: Run by ``python -I -S -c``: reads a notebook's bytes on stdin, limits its own memory
#: first, writes on stdout the cells with only type, source and nbgrader grade_id.
_SLIM_CHILD = r"""
import json, resource, sys, threading
limit = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
def big(text):
    try:
        return int(text)
    except ValueError:
        return "<an integer of %d digits>" % len(text)
def parse(box):
    try:
        box.append(json.loads(sys.stdin.buffer.read().decode("utf-8-sig"), parse_int=big))
    except RecursionError:
        box.append(3)
    except (UnicodeDecodeError, ValueError):
        box.append(4)
    except MemoryError:
        box.append(5)
box = []
if sys.argv[2:] == ["deep"]:  # JSON nested deeper than the default recursion limit
    sys.setrecursionlimit(2_000_000)
    threading.stack_size(256 * 2**20)
worker = threading.Thread(target=parse, args=(box,))
worker.start()
worker.join()
if not box or type(box[0]) is int:
    sys.exit(box[0] if box else 5)
raw = box[0]
def text(s):
    if isinstance(s, list):
        return "".join(x for x in s if isinstance(x, str))
    return s if isinstance(s, str) else ""
def slim(cell):
    if not isinstance(cell, dict):
        return None
    out = {"cell_type": cell.get("cell_type") if isinstance(cell.get("cell_type"), str) else ""}
    for key in ("source", "input"):
        if key in cell:
            out[key] = text(cell[key])
    if isinstance(cell.get("level"), int):
        out["level"] = cell["level"]
    meta = cell.get("metadata")
    nbg = meta.get("nbgrader") if isinstance(meta, dict) else None
    gid = nbg.get("grade_id") if isinstance(nbg, dict) else None
    out["metadata"] = {"nbgrader": {"grade_id": gid}} if isinstance(gid, str) else {}
    return out
def cells(value):
    return [c for c in map(slim, value) if c] if isinstance(value, list) else value
if isinstance(raw, dict):
    keep = {k: raw[k] for k in ("nbformat", "nbformat_minor") if k in raw}
    if "cells" in raw:
        keep["cells"] = cells(raw["cells"])
    if isinstance(raw.get("worksheets"), list):
        keep["worksheets"] = [
            {"cells": cells(w.get("cells"))} for w in raw["worksheets"] if isinstance(w, dict)
        ]
    raw = keep
sys.stdout.write(json.dumps(raw))
"""


def _parse_in_child(data: bytes, deep: bool = False) -> tuple[object | None, str]:
    """The JSON of ``data`` reduced to what is graded, parsed by a memory-limited child
    (``deep``: with a recursion limit and a stack for JSON nested thousands deep)."""
    cmd = [sys.executable, "-I", "-S", "-c", _SLIM_CHILD, str(SLIM_MEMORY_BYTES)]
    cmd += ["deep"] if deep else []
    try:
        done = subprocess.run(
            cmd, input=data, capture_output=True, timeout=SLIM_TIMEOUT, check=False
        )
    except subprocess.TimeoutExpired:
        return None, f"could not be read within {SLIM_TIMEOUT:g} s"
    reasons = {
        3: "is not a notebook (JSON nested too deeply to read)",
        4: "is not valid JSON",
    }
    if done.returncode != 0:
        default = "is too large to read in memory (a limit of the grader)"
        return None, reasons.get(done.returncode, default)
    try:
        return json.loads(done.stdout), ""
    except (ValueError, RecursionError):
        return None, "could not be read"


def _parse_int(text: str) -> int | str:
    """A JSON integer as Python's ``int``; one too long for it (over 4300 digits, Python's
    limit) becomes a short string saying so, so that metadata holding one is read and
    repaired like other damage instead of the whole notebook refused."""
    try:
        return int(text)
    except ValueError:
        return f"<an integer of {len(text)} digits>"


def read_untrusted(path: Path) -> tuple[nbformat.NotebookNode | None, str]:
    """The notebook in ``path`` as format 4, or None and the reason it is not one.

    The reason is "" for a format-4 notebook and a note for a converted one.
    """
    try:
        st = path.lstat()
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror})"
    if path.is_symlink():
        return None, "is a symbolic link (not followed)"
    if not path.is_file():
        return None, "is not a file"
    size = st.st_size
    if size == 0:
        return None, "is an empty file"
    if size > MAX_NOTEBOOK_BYTES:
        return None, f"is larger than {MAX_NOTEBOOK_BYTES // 2**20} MB"
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_NOTEBOOK_BYTES + 1)
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror})"
    if len(data) > MAX_NOTEBOOK_BYTES:  # it grew after the size was read
        return None, f"is larger than {MAX_NOTEBOOK_BYTES // 2**20} MB"
    if not data:
        return None, "is an empty file"
    if data[:4] == b"PK\x03\x04" or zipfile.is_zipfile(io.BytesIO(data)):
        return None, "is a zip archive, not a notebook"
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return None, "is not text (not UTF-8)"
    if len(data) > SLIM_ABOVE_BYTES:
        raw, why = _parse_in_child(data)
        if raw is None:
            return None, why
    else:
        try:
            raw = json.loads(text, parse_int=_parse_int)
        except json.JSONDecodeError as exc:
            return None, f"is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        except RecursionError:  # metadata nested thousands deep: the child can read it
            raw, why = _parse_in_child(data, deep=True)
            if raw is None:
                return None, why
    del data, text
    if not isinstance(raw, dict) or not ("cells" in raw or "worksheets" in raw):
        return None, "is JSON but not a notebook (no cells)"
    major = raw.get("nbformat")
    if not isinstance(major, int) or isinstance(major, bool):
        return None, "is JSON but not a notebook (no nbformat number)"
    note = ""
    if major < 4:
        try:
            old = _old_cells_only(raw)
            raw = json.loads(nbformat.writes(nbformat.convert(nbformat.from_dict(old), 4)))
        except Exception as exc:  # noqa: BLE001 - any failure: not a usable notebook
            why = printable(f"{type(exc).__name__}: {exc}", 120)
            return None, f"is in notebook format {major} and could not be converted ({why})"
        note = f"was in notebook format {major}; converted to format 4"
    elif major > 4:
        return None, f"is in notebook format {major}, newer than this grader reads (4)"
    nb = _rebuild(raw)
    if nb is None:
        return None, "is JSON but not a notebook (its cells are not a list)"
    return nb, note


def _old_cells_only(raw: dict) -> dict:
    """A notebook of format 3 with only what is graded (no outputs, no foreign metadata)."""
    sheets = []
    for sheet in raw.get("worksheets") or []:
        if not isinstance(sheet, dict) or not isinstance(sheet.get("cells"), list):
            continue
        cells = []
        for cell in sheet["cells"]:
            if not isinstance(cell, dict) or not isinstance(cell.get("cell_type"), str):
                continue
            new = {"cell_type": cell["cell_type"], "metadata": _grade_meta(cell)}
            for key in ("input", "source"):
                if key in cell:
                    new[key] = _clean(_text(cell[key]))
            if cell["cell_type"] == "code":
                new.update(language="python", outputs=[], collapsed=False)
                new.setdefault("input", "")
            else:
                new.setdefault("source", "")
            if cell["cell_type"] == "heading":
                level = cell.get("level")
                new["level"] = level if isinstance(level, int) and 1 <= level <= 6 else 1
            cells.append(new)
        sheets.append({"cells": cells, "metadata": {}})
    return {"nbformat": 3, "nbformat_minor": 0, "metadata": {}, "worksheets": sheets}


def _clean(text: str) -> str:
    """``text`` writable as UTF-8 (:func:`.escape.writable`: lone surrogates -> U+FFFD)."""
    return writable(text)


def _text(source) -> str:
    if isinstance(source, list):
        return "".join(s for s in source if isinstance(s, str))
    return source if isinstance(source, str) else ""


def _plain(value, depth: int = 0):
    """A copy of a JSON value no deeper than MAX_METADATA_DEPTH; raise ValueError if deeper."""
    if depth > MAX_METADATA_DEPTH:
        raise ValueError("nested too deeply")
    if isinstance(value, dict):
        return {_clean(str(k)): _plain(v, depth + 1) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v, depth + 1) for v in value]
    if isinstance(value, str):
        return _clean(value)
    if value is None or isinstance(value, bool | int | float):
        return value
    raise ValueError("not JSON")


def _grade_meta(cell: dict) -> dict:
    """The cell's metadata with only its nbgrader part (copied if plain, else its grade_id)."""
    meta = cell.get("metadata")
    nbg = meta.get("nbgrader") if isinstance(meta, dict) else None
    if not isinstance(nbg, dict):
        return {}
    try:
        return {"nbgrader": _plain(nbg)}
    except ValueError:
        gid = nbg.get("grade_id")
        return {"nbgrader": {"grade_id": _clean(gid)}} if isinstance(gid, str) else {}


_ATTACHMENT_REF = re.compile(r"attachment:([^\s()<>\"']*)")
_BASE64 = re.compile(r"[A-Za-z0-9+/\n\r]*={0,2}[\n\r]*")


def _attachments(value, budget: list[int]) -> dict:
    """The pasted images of a markdown cell that are kept (see the module docstring)."""
    kept: dict = {}
    if not isinstance(value, dict):
        return kept
    for name, bundle in list(value.items())[:50]:
        if not isinstance(name, str) or not name or len(name) > 200 or not name.isprintable():
            continue
        if not isinstance(bundle, dict):
            continue
        for mime in ATTACHMENT_TYPES:
            data = bundle.get(mime)
            if not isinstance(data, str) or len(data) > MAX_ATTACHMENT_BYTES:
                continue
            if len(data) > budget[0] or not _BASE64.fullmatch(data):
                continue
            budget[0] -= len(data)
            kept[name] = {mime: data}
            break
    return kept


def _neutralise(source: str, kept: dict) -> str:
    """``attachment:NAME`` references to attachments that were not kept, made inert."""
    return _ATTACHMENT_REF.sub(
        lambda m: m.group(0) if m.group(1) in kept else f"attachment-not-kept:{m.group(1)}",
        source,
    )


def _rebuild(raw: dict) -> nbformat.NotebookNode | None:
    cells = raw.get("cells")
    if not isinstance(cells, list):
        return None
    nb = nbformat.v4.new_notebook()
    meta = raw.get("metadata")
    if isinstance(meta, dict) and isinstance(meta.get("kernelspec"), dict):
        try:
            nb.metadata["kernelspec"] = _plain(meta["kernelspec"])
        except ValueError:
            nb.metadata["kernelspec"] = {"name": "(unreadable)"}
    make = {
        "code": nbformat.v4.new_code_cell,
        "markdown": nbformat.v4.new_markdown_cell,
        "raw": nbformat.v4.new_raw_cell,
    }
    budget = [MAX_ATTACHMENTS_BYTES]
    for cell in cells:
        if not isinstance(cell, dict):
            continue
        kind = cell.get("cell_type")
        if not isinstance(kind, str) or kind not in make:
            continue
        new = make[kind](_clean(_text(cell.get("source", ""))))
        new.metadata.update(_grade_meta(cell))
        if kind == "markdown":
            kept = _attachments(cell.get("attachments"), budget)
            if kept:
                new.attachments = kept
            new.source = _neutralise(new.source, kept)
        nb.cells.append(new)
    return nb


def _grade_id(cell) -> str | None:
    meta = cell.metadata.get("nbgrader")
    gid = meta.get("grade_id") if isinstance(meta, dict) else None
    return gid if isinstance(gid, str) else None


def _with_type(cell, kind: str):
    make = {
        "code": nbformat.v4.new_code_cell,
        "markdown": nbformat.v4.new_markdown_cell,
        "raw": nbformat.v4.new_raw_cell,
    }[kind]
    new = make(cell.source if kind != "markdown" else _neutralise(cell.source, {}))
    new.metadata = cell.metadata
    return new


def _as_released(
    cell: nbformat.NotebookNode, original: nbformat.NotebookNode, gid: str, shown: str, log: Intake
) -> nbformat.NotebookNode:
    """The hand-in's graded ``cell`` with the release's nbgrader metadata and cell type
    (a note says what was changed)."""
    wanted = json.loads(json.dumps(original.metadata["nbgrader"]))
    handed = cell.metadata.get("nbgrader", {})
    changed = sorted(k for k in set(wanted) | set(handed) if handed.get(k) != wanted.get(k))
    if changed and set(handed) <= {"grade_id"}:
        log.note(
            f"{shown}: the nbgrader metadata of {gid!r} was missing or unreadable (nested "
            "too deeply); the release's is used"
        )
    elif changed:
        keys = _listing([printable(k, 30) for k in changed])
        log.note(
            f"{shown}: the nbgrader metadata of {gid!r} was changed ({keys}); the release's is used"
        )
    cell.metadata["nbgrader"] = wanted
    if cell.cell_type != original.cell_type:
        log.note(
            f"{shown}: cell {gid!r} was turned into a {cell.cell_type} cell; it is a "
            f"{original.cell_type} cell again"
        )
        cell = _with_type(cell, original.cell_type)
    return cell


def restructure(nb, release, name: str, log: Intake) -> nbformat.NotebookNode:
    """Put graded cells in the release's order, one per grade id, with the release's nbgrader
    metadata and cell type; the release kernelspec."""
    shown = printable(name, 80)
    release_cells = {_grade_id(c): c for c in release.cells if _grade_id(c)}
    order = [g for g in map(_grade_id, release.cells) if g]
    head: list = []
    groups: dict[str, list] = {}
    current = head
    seen_order: list[str] = []
    dropped = False
    for cell in nb.cells:
        gid = _grade_id(cell)
        if gid is not None and gid not in release_cells:
            cell.metadata.pop("nbgrader")
            log.note(
                f"{shown}: a cell claimed the unknown grade id {printable(gid, 60)!r}; "
                "it is graded as code"
            )
            gid = None
        if gid is not None and gid in groups:
            cell.metadata.pop("nbgrader")
            log.note(f"{shown}: grade id {gid!r} appears twice; the second copy is plain code")
            gid = None
        if gid is None:
            if "nbgrader" in cell.metadata:
                del cell.metadata["nbgrader"]
                if not dropped:
                    dropped = True
                    log.note(
                        f"{shown}: nbgrader metadata without a grade id of the release was "
                        "dropped; those cells are graded as the student's own cells"
                    )
            current.append(cell)
            continue
        cell = _as_released(cell, release_cells[gid], gid, shown, log)
        groups[gid] = current = [cell]
        seen_order.append(gid)
    present = [g for g in order if g in groups]
    if seen_order != present:
        log.note(f"{shown}: graded cells were out of order; put back in the release's order")
    # graded (test) cells that are missing: put back as released, where nbgrader would put
    # them (its own repair fails when none of them is left); a missing solution cell is not
    # put back (a stub could replace the student's own definition in a cell of theirs)
    missing = [
        g
        for g in order
        if g not in groups and release_cells[g].metadata["nbgrader"].get("grade") is True
    ]
    if missing:
        for gid in missing:
            groups[gid] = [nbformat.from_dict(json.loads(json.dumps(release_cells[gid])))]
        log.note(
            f"{shown}: {len(missing)} test cell(s) were missing "
            f"({_listing([printable(g, 60) for g in missing])}); the release's are used"
        )
    out = nbformat.v4.new_notebook()
    out.metadata = json.loads(json.dumps(release.metadata))
    out.cells = head + [cell for gid in order if gid in groups for cell in groups[gid]]
    return out


def _entries(folder: Path) -> list[Path]:
    """The entries of ``folder`` (none if it is missing, not a folder or a symbolic link)."""
    if folder.is_symlink() or not folder.is_dir():
        return []
    try:
        return sorted(folder.iterdir())
    except OSError:
        return []


def _is_notebook_file(p: Path) -> bool:
    return p.suffix == ".ipynb" and not p.is_symlink() and p.is_file()


def _timestamp(submitted: Path, out: Path, log: Intake) -> None:
    """Copy ``timestamp.txt`` if it is a time stamp nbgrader reads; else write its file time."""
    stamp = submitted / "timestamp.txt"
    if stamp.is_symlink() or not stamp.is_file():
        return
    try:
        with open(stamp, "rb") as handle:
            data = handle.read(201)
        mtime = stamp.lstat().st_mtime
    except OSError:
        return
    text = ""
    if len(data) <= 200:
        try:
            text = data.decode("utf-8").strip()
        except UnicodeDecodeError:
            text = ""
    if text and text.isprintable():
        try:
            from nbgrader.utils import parse_utc

            parse_utc(text)
        except Exception:  # noqa: BLE001 - whatever dateutil refuses
            text = ""
    if text and text.isprintable():
        (out / "timestamp.txt").write_bytes(data)
        return
    text = datetime.fromtimestamp(mtime, UTC).strftime(TIMESTAMP_FORMAT)
    log.note(f"timestamp.txt is not a time stamp; the time of the file is used ({text})")
    (out / "timestamp.txt").write_text(text + "\n", encoding="utf-8")


def _load_release(release: Path) -> dict[str, nbformat.NotebookNode]:
    return {
        p.stem: nbformat.read(p, as_version=4)
        for p in sorted(release.glob("*.ipynb"))
        if not p.is_symlink() and p.is_file()
    }


def _write(nb, path: Path) -> None:
    nbformat.write(nb, path)


def _intake(submitted: Path, releases: dict, out: Path, log: Intake) -> None:
    folder_link = submitted.is_symlink() or submitted.parent.is_symlink()
    if folder_link:
        log.note("the submission folder is a symbolic link; it is not read")
    entries = [] if folder_link else _entries(submitted)
    handed = {p.stem: p for p in entries if _is_notebook_file(p)}
    expected = list(releases)
    missing = [s for s in expected if s not in handed]
    extra = [s for s in handed if s not in expected]
    read: dict[str, tuple] = {s: read_untrusted(handed[s]) for s in expected if s in handed}
    chosen: dict[str, tuple[str, tuple]] = {s: (s, read[s]) for s in read}
    if len(missing) == 1 and extra:
        want = {_grade_id(c) for c in releases[missing[0]].cells} - {None}
        holders = []
        for s in extra[:MAX_RENAME_CANDIDATES]:
            got = read_untrusted(handed[s])
            if got[0] is not None and want & {_grade_id(c) for c in got[0].cells}:
                holders.append((s, got))
        if len(holders) == 1:
            stem, got = holders[0]
            chosen[missing[0]] = (stem, got)
            log.note(
                f"{printable(stem, 80)}.ipynb graded as {printable(missing[0], 80)}.ipynb "
                "(it was renamed)"
            )
            extra.remove(stem)
            missing = []
    for stem in extra[:MAX_LISTED]:
        log.note(f"{printable(stem, 80)}.ipynb is not part of the assignment; ignored")
    if len(extra) > MAX_LISTED:
        log.note(f"{len(extra) - MAX_LISTED} more notebooks are not part of the assignment")
    others = [p.name for p in entries if p.suffix != ".ipynb" and p.name != "timestamp.txt"]
    if others:
        log.note("ignored (not notebooks of the assignment): " + _listing(sorted(others)))
    for stem, release_nb in releases.items():
        if stem not in chosen:
            nb, problem = None, "is missing"
            handed_name = f"{printable(stem, 80)}.ipynb"
        else:
            handed_name = f"{printable(chosen[stem][0], 80)}.ipynb"
            nb, problem = chosen[stem][1]
        if nb is None:
            log.note(f"{handed_name} {problem}: graded as the blank notebook (0 points)")
            log.blank.append(stem)
            nb = nbformat.from_dict(json.loads(json.dumps(release_nb)))
        else:
            if problem:
                log.note(f"{handed_name} {problem}")
            if nb.metadata.get("kernelspec") != release_nb.metadata.get("kernelspec"):
                log.note(f"{handed_name}: kernel set back to the release's")
            nb = restructure(nb, release_nb, handed_name, log)
        _write(nb, out / f"{stem}.ipynb")
    if not folder_link:
        _timestamp(submitted, out, log)


def intake(submitted: Path, release: Path, out: Path) -> Intake:
    """Write the notebooks to grade for one student into ``out`` (see the module docstring).

    ``submitted`` is the student's ``submitted/<student>/<assignment>/`` (only read),
    ``release`` the assignment's release folder, ``out`` an empty scratch folder. Whatever
    the hand-in holds, this returns; only a fault of the machine (the release unreadable,
    ``out`` not writable) raises.
    """
    log = Intake()
    out.mkdir(parents=True, exist_ok=True)
    releases = _load_release(release)
    try:
        _intake(submitted, releases, out, log)
    except Exception as exc:  # noqa: BLE001 - a hand-in must never stop the class
        for leftover in out.iterdir():
            if leftover.is_file():
                leftover.unlink()
        why = printable(f"{type(exc).__name__}: {exc}", 160)
        log.notes.clear()
        log.blank = list(releases)
        log.note(f"the hand-in could not be read ({why}): graded as the blank notebook (0 points)")
        for stem, release_nb in releases.items():
            _write(release_nb, out / f"{stem}.ipynb")
    if log.notes:
        text = "**Notes of the grader on this hand-in**\n\n" + "\n".join(
            f"- {n[len(NOTE) :]}" for n in log.notes
        )
        for stem in releases:
            path = out / f"{stem}.ipynb"
            nb = nbformat.read(path, as_version=4)
            nb.cells.insert(0, nbformat.v4.new_markdown_cell(text))
            _write(nb, path)
    return log


def _main(argv: list[str]) -> int:  # pragma: no cover - a debugging aid
    if len(argv) != 3:
        sys.stderr.write("usage: python -m robotsense.course.intake SUBMITTED RELEASE OUT\n")
        return 2
    log = intake(Path(argv[0]), Path(argv[1]), Path(argv[2]))
    sys.stdout.write(json.dumps({"notes": log.notes, "blank": log.blank}) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_main(sys.argv[1:]))
