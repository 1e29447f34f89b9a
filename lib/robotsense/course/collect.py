"""``course collect``: file downloaded submissions into nbgrader's ``submitted/`` folder.

The naming rule (what a learning-management system's bulk download looks like):

- ``<student>.ipynb``
- ``<student>_<anything>.ipynb`` (e.g. ``s1234_late_01_sensors.ipynb`` -> ``s1234``)
- ``<student>/<anything>.ipynb`` (also ``<student>_<anything>/<anything>.ipynb``)

The student id is the first path component up to its first underscore (without
``.ipynb``); it must consist of letters, digits, ``.`` and ``-`` and start with a letter or
a digit. When the assignment has several notebooks, the rest of the name must end with the
notebook's name (``s1234_lab.ipynb`` or ``s1234/lab.ipynb`` for notebook ``lab``); with one
notebook any name is that notebook. Everything else is skipped and reported: other files,
hidden or system files (``.ipynb_checkpoints``, ``__MACOSX``), symbolic links, deeper
folders, odd ids, path traversal (``..``, absolute names), files that are not notebooks,
files over :data:`MAX_NOTEBOOK_BYTES`, and several files for the same student and notebook.

Each collected submission replaces ``submitted/<student>/<assignment>/``; an existing one is
first moved to ``submitted-backup/<student>/<assignment>/<UTC time>/``, never overwritten.
"""

from __future__ import annotations

import functools
import os
import shutil
import zipfile
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from .escape import printable
from .layout import Course, CourseError, is_valid_student_id

#: Larger files are skipped (a notebook with many figures is a few MiB).
MAX_NOTEBOOK_BYTES = 64 * 1024 * 1024

NAMING_RULE = "expected <student>.ipynb, <student>_<anything>.ipynb or <student>/<anything>.ipynb"


class SkipFile(Exception):
    """Raised by :func:`match_name` with the reason a file is not collected."""


@dataclass(frozen=True)
class Entry:
    """One file of the folder or zip: its name inside it (``/``-separated) and a reader."""

    name: str
    size: int
    read: Callable[[], bytes]
    is_link: bool = False


@dataclass(frozen=True)
class Skipped:
    name: str
    reason: str


@dataclass(frozen=True)
class Planned:
    student: str
    notebook: str
    entry: Entry


@dataclass
class CollectReport:
    """What :func:`collect` did: collected ``(student, notebook, source name)``, backups, skips."""

    assignment: str
    collected: list[tuple[str, str, str]] = field(default_factory=list)
    backups: list[tuple[str, Path]] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)

    @property
    def students(self) -> list[str]:
        return sorted({student for student, _, _ in self.collected})


def _parts(name: str) -> list[str]:
    """Split a stored name into components; raise SkipFile on path traversal."""
    unified = name.replace("\\", "/")
    if unified.startswith("/") or (len(unified) > 1 and unified[1] == ":"):
        raise SkipFile("absolute path refused (path traversal)")
    parts = [p for p in unified.split("/") if p not in ("", ".")]
    if ".." in parts:
        raise SkipFile("'..' in the path refused (path traversal)")
    if not parts:
        raise SkipFile("empty name")
    return parts


def student_of(component: str) -> str:
    """The student id of a file or folder name: the part before the first underscore.

    >>> student_of("s1234_late_01_sensors.ipynb")
    's1234'
    """
    stem = component[: -len(".ipynb")] if component.lower().endswith(".ipynb") else component
    return stem.split("_", 1)[0]


def match_name(name: str, notebooks: Sequence[str]) -> tuple[str, str]:
    """Apply the naming rule to one stored file name.

    Parameters
    ----------
    name : str
        Path of the file inside the folder or zip, ``/`` (or ``\\``) separated.
    notebooks : sequence of str
        The assignment's notebook names, without ``.ipynb``.

    Returns
    -------
    (student, notebook) : tuple of str

    Raises
    ------
    SkipFile
        With the reason, when the file is not a submission under the rule.
    """
    if not notebooks:
        raise ValueError("notebooks must name at least one notebook of the assignment")
    parts = _parts(name)
    if any(p.startswith(".") or p == "__MACOSX" for p in parts):
        raise SkipFile("hidden or system file")
    filename = parts[-1]
    if not filename.lower().endswith(".ipynb"):
        raise SkipFile("not a notebook (.ipynb)")
    if len(parts) > 2:
        raise SkipFile(f"in a sub-folder too deep; {NAMING_RULE}")
    student = student_of(parts[0])
    if not is_valid_student_id(student):
        raise SkipFile(
            f"odd student id '{printable(student, 80)}' (allowed: letters, digits, '.', '-', "
            f"starting with a letter or digit; the id is the part before the first '_'); "
            f"{NAMING_RULE}"
        )
    if len(notebooks) == 1:
        return student, notebooks[0]
    rest = filename[: -len(".ipynb")]
    if len(parts) == 1:
        rest = rest.split("_", 1)[1] if "_" in rest else ""
    found = [nb for nb in notebooks if rest == nb or rest.endswith("_" + nb)]
    if len(found) != 1:
        raise SkipFile(
            "cannot tell which notebook this is: the name must end with one of "
            + ", ".join(f"{nb}.ipynb" for nb in notebooks)
        )
    return student, found[0]


def _looks_like_notebook(data: bytes) -> str | None:
    """None if ``data`` reads as a notebook, else the reason it does not.

    Only the outline is checked (UTF-8 JSON, an object with a list of cells or worksheets):
    what is inside, such as damaged nbgrader metadata, is repaired when it is graded.
    """
    import json

    try:
        raw = json.loads(data.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError) as exc:
        return f"not a readable notebook ({type(exc).__name__})"
    except RecursionError:
        return "not a readable notebook (JSON nested too deeply)"
    if not isinstance(raw, dict):
        return "not a readable notebook (not a JSON object)"
    if not isinstance(raw.get("cells"), list) and not isinstance(raw.get("worksheets"), list):
        return "not a readable notebook (no cells)"
    return None


def plan(entries: Iterable[Entry], notebooks: Sequence[str]) -> tuple[list[Planned], list[Skipped]]:
    """Sort entries into submissions and skipped files (no file is read or written)."""
    skipped: list[Skipped] = []
    groups: dict[tuple[str, str], list[Entry]] = defaultdict(list)
    for entry in entries:
        try:
            if entry.is_link:
                raise SkipFile("symbolic link refused")
            student, notebook = match_name(entry.name, notebooks)
            if entry.size > MAX_NOTEBOOK_BYTES:
                raise SkipFile(f"larger than {MAX_NOTEBOOK_BYTES // 2**20} MiB")
        except SkipFile as why:
            skipped.append(Skipped(entry.name, str(why)))
            continue
        groups[(student, notebook)].append(entry)
    planned: list[Planned] = []
    for (student, notebook), group in sorted(groups.items()):
        if len(group) > 1:
            names = ", ".join(e.name for e in group)
            for e in group:
                skipped.append(
                    Skipped(
                        e.name,
                        f"several files for student {student!r}, notebook {notebook!r} "
                        f"({names}); keep one and collect again",
                    )
                )
            continue
        planned.append(Planned(student, notebook, group[0]))
    return planned, skipped


def _folder_entries(folder: Path) -> list[Entry]:
    """Files under ``folder``; symbolic links (to files or folders) are listed, not followed."""
    entries = []
    for dirpath, dirnames, filenames in os.walk(folder, followlinks=False):
        here = Path(dirpath)
        for name in sorted(dirnames + filenames):
            path = here / name
            rel = path.relative_to(folder).as_posix()
            if path.is_symlink():
                entries.append(Entry(rel, 0, bytes, is_link=True))
            elif name in filenames:
                entries.append(Entry(rel, path.stat().st_size, path.read_bytes))
    return sorted(entries, key=lambda e: e.name)


def _zip_entries(archive: zipfile.ZipFile) -> list[Entry]:
    entries = []
    for info in archive.infolist():
        if info.is_dir():
            continue
        mode = (info.external_attr >> 16) & 0o170000
        entries.append(
            Entry(
                info.filename,
                info.file_size,
                functools.partial(archive.read, info),
                is_link=mode == 0o120000,
            )
        )
    return entries


def _now() -> datetime:
    return datetime.now(UTC)


def collect(
    course: Course,
    source: str | Path,
    assignment: str,
    *,
    dry_run: bool = False,
    now: datetime | None = None,
) -> CollectReport:
    """Copy the submissions in ``source`` (a folder or a .zip) into ``submitted/``.

    Writes ``submitted/<student>/<assignment>/<notebook>.ipynb`` and ``timestamp.txt`` (the
    collection time in UTC; an LMS export carries no reliable submission time), moves an
    existing submission to ``submitted-backup/`` first and adds the students to the
    gradebook. ``dry_run`` only reports what would be done.
    """
    assignment = course.check_assignment(assignment)
    notebooks = course.notebooks(assignment)
    src = Path(source).expanduser()
    if not src.exists():
        raise CourseError(f"{str(src)!r} does not exist")
    when = now or _now()
    report = CollectReport(assignment)
    if src.is_dir():
        _collect_entries(course, _folder_entries(src), notebooks, report, dry_run, when)
    elif src.is_file() and zipfile.is_zipfile(src):
        with zipfile.ZipFile(src) as archive:
            _collect_entries(course, _zip_entries(archive), notebooks, report, dry_run, when)
    else:
        raise CourseError(f"{str(src)!r} is neither a folder nor a .zip file")
    if report.students and not dry_run:
        with course.gradebook() as gb:
            for student in report.students:
                gb.update_or_create_student(student)
    return report


def _collect_entries(
    course: Course,
    entries: list[Entry],
    notebooks: Sequence[str],
    report: CollectReport,
    dry_run: bool,
    when: datetime,
) -> None:
    planned, skipped = plan(entries, notebooks)
    report.skipped.extend(skipped)
    by_student: dict[str, list[tuple[Planned, bytes]]] = defaultdict(list)
    for item in planned:
        try:
            data = item.entry.read()
        except Exception as exc:  # an encrypted or damaged zip member
            report.skipped.append(Skipped(item.entry.name, f"cannot be read ({exc})"))
            continue
        if len(data) > MAX_NOTEBOOK_BYTES:
            report.skipped.append(Skipped(item.entry.name, "larger than the size limit"))
            continue
        problem = _looks_like_notebook(data)
        if problem:
            report.skipped.append(Skipped(item.entry.name, problem))
            continue
        by_student[item.student].append((item, data))
    stamp = when.astimezone(UTC)
    for student in sorted(by_student):
        target = course.step_path("submitted", student, report.assignment)
        if target.exists():
            backup = _backup_path(course, student, report.assignment, stamp)
            if not dry_run:
                backup.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(str(target), str(backup))
            report.backups.append((student, backup))
        if not dry_run:
            target.mkdir(parents=True)
        for item, data in by_student[student]:
            if not dry_run:
                (target / f"{item.notebook}.ipynb").write_bytes(data)
            report.collected.append((student, item.notebook, item.entry.name))
        if not dry_run:
            (target / "timestamp.txt").write_text(
                stamp.strftime("%Y-%m-%d %H:%M:%S.%f UTC") + "\n", encoding="utf-8"
            )
    report.skipped.sort(key=lambda s: s.name)


def _backup_path(course: Course, student: str, assignment: str, stamp: datetime) -> Path:
    base = course.backup_dir / student / assignment
    name = stamp.strftime("%Y%m%dT%H%M%S.%fZ")
    candidate = base / name
    n = 1
    while candidate.exists():
        candidate = base / f"{name}-{n}"
        n += 1
    return candidate


def format_report(course: Course, report: CollectReport, dry_run: bool = False) -> str:
    """Human-readable summary of a collection."""
    verb = "Would collect" if dry_run else "Collected"
    lines = [
        f"{verb} {len(report.students)} submission(s) of {report.assignment} into "
        f"{course.relative(course.root / course.coursedir.submitted_directory)}/:"
    ]
    for student, notebook, name in report.collected:
        lines.append(f"  {printable(student, 80):<12} {notebook}.ipynb  <- {printable(name)}")
    for student, backup in report.backups:
        verb_b = "would move" if dry_run else "moved"
        where = printable(course.relative(backup), 300)
        lines.append(f"  {printable(student, 80)}: earlier submission {verb_b} to {where}/")
    if report.skipped:
        lines.append(f"Skipped {len(report.skipped)} file(s):")
        for item in report.skipped:
            lines.append(f"  {printable(item.name)}: {printable(item.reason, 1000)}")
    return "\n".join(lines)
