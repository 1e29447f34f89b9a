"""The course directory: its nbgrader configuration, its folders and its gradebook.

Everything here reads the course; nothing runs a notebook. nbgrader is always started from
the running interpreter (``python -m nbgrader`` by :meth:`Course.run_nbgrader`, the autograde
worker of :mod:`.autograde`), in the course directory, with the interpreter's ``bin`` folder
first on ``PATH`` (nbgrader runs ``alembic`` as a program when it creates a gradebook).

Two things have their one definition here, for the course's steps, the scripts and the
tests alike: the environment of every nbgrader or jupyter-book subprocess
(:func:`nbgrader_env`) and the list of assignments (:func:`assignments`).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - nbgrader is imported where it is used
    from nbgrader.api import Gradebook

CONFIG_NAME = "nbgrader_config.py"
DIRECTORY_STRUCTURE = ("{nbgrader_step}", "{student_id}", "{assignment_id}")

#: A student id (and an assignment id) must be a plain file name: letters, digits, "." and "-",
#: starting with a letter or a digit (so neither "." nor ".." nor a hidden name).
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9.-]*")

#: Assignment ids may also hold "_" (``01_sensors``), never a path separator.
ASSIGNMENT_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


class CourseError(Exception):
    """A user error: bad course directory, configuration, assignment or input path.

    The command line prints the message (no traceback) and exits with status 2.
    """


def is_valid_student_id(student_id: str) -> bool:
    """True when ``student_id`` matches :data:`ID_PATTERN` (letters, digits, '.', '-')."""
    return ID_PATTERN.fullmatch(student_id) is not None


def bin_dir() -> str:
    """The folder of the running interpreter (the virtual environment's ``bin``)."""
    return os.path.dirname(os.path.abspath(sys.executable))


#: What every nbgrader or jupyter-book subprocess gets: matplotlib off any display, and
#: debugpy's start-up warning ("frozen modules") off the kernel's stderr.
HEADLESS: Mapping[str, str] = MappingProxyType(
    {"MPLBACKEND": "Agg", "PYDEVD_DISABLE_FILE_VALIDATION": "1"}
)


def nbgrader_env(
    base: Mapping[str, str] | None = None,
    *,
    bin_folder: str | os.PathLike[str] | None = None,
    force_headless: bool = False,
) -> dict[str, str]:
    """Environment of a subprocess that runs nbgrader or jupyter-book (and their kernels).

    The one place that sets it up: the course's steps, the tests, the scripts and the
    book's build all use it. ``alembic`` (run by nbgrader when it creates a gradebook),
    ``jupyter`` and the kernel are found on PATH, so ``bin_folder`` comes first on it.

    Parameters
    ----------
    base : mapping, optional
        The environment to start from (default: this process's ``os.environ``); not
        modified.
    bin_folder : path, optional
        The folder put first on PATH (default: :func:`bin_dir`, the running interpreter's
        ``bin``); not added again when it is first already.
    force_headless : bool
        Set the variables of :data:`HEADLESS` even when ``base`` sets them otherwise (the
        tests and benchmarks, which must not depend on the caller's shell). By default
        they are set only when missing, so an instructor's own choice wins.
    """
    env = dict(os.environ if base is None else base)
    path = env.get("PATH", "")
    first = bin_dir() if bin_folder is None else os.fspath(bin_folder)
    if path.split(os.pathsep)[0] != first:
        env["PATH"] = first + (os.pathsep + path if path else "")
    for key, value in HEADLESS.items():
        if force_headless:
            env[key] = value
        else:
            env.setdefault(key, value)
    return env


@contextlib.contextmanager
def bin_on_path() -> Iterator[None]:
    """Put the interpreter's ``bin`` first on PATH for the duration (for in-process Gradebooks)."""
    old = os.environ.get("PATH")
    os.environ["PATH"] = nbgrader_env()["PATH"]
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("PATH", None)
        else:
            os.environ["PATH"] = old


def load_config(root: Path):
    """nbgrader's configuration as ``nbgrader`` run in ``root`` sees it.

    The ``nbgrader_config.py`` files of the Jupyter config path (``~/.jupyter``, the
    environment's ``etc/jupyter``, ...) with the course directory's file last, so it wins.
    Raises :class:`CourseError` when one of them cannot be run.
    """
    from jupyter_core.paths import jupyter_config_path
    from traitlets.config import Config
    from traitlets.config.loader import PyFileConfigLoader

    config = Config()
    for folder in [*reversed(jupyter_config_path()), str(root)]:
        path = Path(folder) / CONFIG_NAME
        if not path.is_file():
            continue
        try:
            config.merge(PyFileConfigLoader(CONFIG_NAME, path=folder).load_config())
        except Exception as exc:  # the file is the instructor's Python code
            raise CourseError(f"cannot read {path}: {type(exc).__name__}: {exc}") from exc
    return config


#: nbgrader's log lines of errors: "[AutogradeApp | ERROR] msg" (CLI) or "[ERROR] msg" (API).
_ERROR_LINE = re.compile(r"^\[(?:[^\]|]* \| )?(?:ERROR|CRITICAL)\]\s*(.*)$")


@dataclass(frozen=True)
class NbgraderResult:
    """Outcome of one nbgrader run: exit status (None after a timeout) and its merged log."""

    returncode: int | None
    log: str

    @property
    def ok(self) -> bool:
        return self.returncode == 0

    @property
    def timed_out(self) -> bool:
        return self.returncode is None

    def error_lines(self) -> list[str]:
        """The messages of the log lines nbgrader marked as errors, in order."""
        found = (_ERROR_LINE.match(line.strip()) for line in self.log.splitlines())
        return [m.group(1) for m in found if m and m.group(1)]


def start_captured(cmd: Sequence[str], cwd: Path, stdin: int) -> subprocess.Popen[str]:
    """Start ``cmd`` in ``cwd`` with nbgrader's environment, in a session of its own.

    Its standard error is merged into its standard output, a text pipe (bytes that are not
    UTF-8 are replaced); ``stdin`` is ``subprocess.DEVNULL`` or ``subprocess.PIPE``. The
    session lets the caller end the process together with everything it started, and only
    those (``os.killpg``).
    """
    return subprocess.Popen(
        list(cmd),
        cwd=cwd,
        env=nbgrader_env(),
        stdin=stdin,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        errors="replace",
        start_new_session=True,
    )


def run_captured(cmd: Sequence[str], cwd: Path, timeout: float | None) -> NbgraderResult:
    """Run ``cmd`` in ``cwd`` with nbgrader's environment; its exit status and merged log.

    The process gets its own session, so that a timeout (status None) or an exception here
    (re-raised) ends it together with everything it started, and only those.
    """
    proc = start_captured(cmd, cwd, subprocess.DEVNULL)
    try:
        out, _ = proc.communicate(timeout=timeout)
        return NbgraderResult(proc.returncode, out)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        return NbgraderResult(None, out)
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise


class Course:
    """A course directory with an ``nbgrader_config.py``.

    Parameters
    ----------
    root : path
        The course directory. Raises :class:`CourseError` when it or its
        ``nbgrader_config.py`` is missing or the configuration cannot be read.
    """

    def __init__(self, root: str | os.PathLike[str]) -> None:
        path = Path(root).expanduser()
        if not path.is_dir():
            raise CourseError(f"course directory {str(path)!r} does not exist or is not a folder")
        self.root = path.resolve()
        config_file = self.root / CONFIG_NAME
        if not config_file.is_file():
            raise CourseError(
                f"no {CONFIG_NAME} in course directory {str(self.root)!r}; run the command in "
                "the course folder or give it with --course-dir"
            )
        from nbgrader.coursedir import CourseDirectory

        config = load_config(self.root)
        self.config = config
        self.coursedir = CourseDirectory(config=config, root=str(self.root))
        if Path(self.coursedir.directory_structure).parts != DIRECTORY_STRUCTURE:
            raise CourseError(
                f"{CONFIG_NAME} sets CourseDirectory.directory_structure to "
                f"{self.coursedir.directory_structure!r}; course supports only nbgrader's "
                "default '{nbgrader_step}/{student_id}/{assignment_id}'"
            )

    # ----------------------------------------------------------------- folders
    @property
    def source_dir(self) -> Path:
        return self.root / self.coursedir.source_directory

    @property
    def release_dir(self) -> Path:
        return self.root / self.coursedir.release_directory

    @property
    def zip_dir(self) -> Path:
        """``release/``: the zips to upload to a learning-management system."""
        return self.root / "release"

    @property
    def backup_dir(self) -> Path:
        return self.root / "submitted-backup"

    def step_path(self, step: str, student_id: str, assignment_id: str) -> Path:
        """Folder of one nbgrader step for one student, e.g. ``submitted/s1/01_sensors``."""
        folder = {
            "submitted": self.coursedir.submitted_directory,
            "autograded": self.coursedir.autograded_directory,
            "feedback": self.coursedir.feedback_directory,
        }[step]
        return self.root / folder / student_id / assignment_id

    def relative(self, path: str | os.PathLike[str]) -> str:
        """``path`` relative to the course directory when inside it (for messages)."""
        try:
            return str(Path(path).resolve().relative_to(self.root))
        except ValueError:
            return str(path)

    # ------------------------------------------------------------- assignments
    def assignments(self) -> list[str]:
        """Assignments of the source folder: its sub-folders that hold a notebook, sorted."""
        if not self.source_dir.is_dir():
            return []
        return sorted(
            entry.name
            for entry in self.source_dir.iterdir()
            if entry.is_dir() and not entry.name.startswith(".") and any(entry.glob("*.ipynb"))
        )

    def check_assignment(self, assignment_id: str) -> str:
        """Return ``assignment_id`` if it is an assignment of the source folder, else raise."""
        if ASSIGNMENT_PATTERN.fullmatch(assignment_id) is None:
            raise CourseError(
                f"odd assignment name {assignment_id!r}: use letters, digits, '.', '_' and '-'"
            )
        known = self.assignments()
        if assignment_id not in known:
            where = self.relative(self.source_dir)
            listing = ", ".join(known) if known else "none"
            raise CourseError(
                f"no assignment {assignment_id!r} in {where}/ (known assignments: {listing})"
            )
        return assignment_id

    def notebooks(self, assignment_id: str) -> list[str]:
        """Notebook names (without ``.ipynb``) of one source assignment, sorted."""
        folder = self.source_dir / self.check_assignment(assignment_id)
        return sorted(p.stem for p in folder.glob("*.ipynb"))

    def _submission_folders(self, assignment_id: str) -> list[str]:
        """Names of the folders ``submitted/<name>`` that hold ``<assignment>``, sorted."""
        base = self.root / self.coursedir.submitted_directory
        if not base.is_dir():
            return []
        return sorted(e.name for e in base.iterdir() if (e / assignment_id).is_dir())

    def submitted_students(self, assignment_id: str) -> list[str]:
        """Students with a folder ``submitted/<student>/<assignment>``, sorted."""
        return [n for n in self._submission_folders(assignment_id) if is_valid_student_id(n)]

    def misnamed_submissions(self, assignment_id: str) -> list[str]:
        """Folders ``submitted/<name>/<assignment>`` whose name is not a student id, sorted.

        They are not graded (a name such as ``--help`` or ``..`` would act on nbgrader's
        command line or paths); :func:`.steps.grade` lists each as NOT GRADED.
        """
        names = self._submission_folders(assignment_id)
        return [n for n in names if not is_valid_student_id(n)]

    # --------------------------------------------------------------- gradebook
    @property
    def db_url(self) -> str:
        return self.coursedir.db_url

    def gradebook_exists(self) -> bool:
        """False only for an SQLite gradebook whose file does not exist yet."""
        url = self.db_url
        if url.startswith("sqlite:///"):
            return Path(url[len("sqlite:///") :]).is_file()
        return True

    @contextlib.contextmanager
    def gradebook(self) -> Iterator[Gradebook]:
        """An open :class:`nbgrader.api.Gradebook` (created on first use, as nbgrader does)."""
        from nbgrader.api import Gradebook

        with bin_on_path(), Gradebook(self.db_url, self.coursedir.course_id) as gb:
            yield gb

    def gradebook_assignments(self) -> list[str]:
        if not self.gradebook_exists():
            return []
        with self.gradebook() as gb:
            return sorted(a.name for a in gb.assignments)

    # ------------------------------------------------------------------ nbgrader
    def run_nbgrader(
        self,
        args: Sequence[str],
        *,
        timeout: float | None = None,
        echo: bool = False,
    ) -> NbgraderResult:
        """Run ``python -m nbgrader ARGS`` in the course directory and capture its log.

        The process gets its own session, so a timeout ends nbgrader together with the
        kernel it started (and only those). ``echo`` copies the log to stderr afterwards.
        """
        result = run_captured([sys.executable, "-m", "nbgrader", *args], self.root, timeout)
        if result.timed_out:
            result = NbgraderResult(
                None,
                result.log + f"\n[course | ERROR] stopped after the time limit of {timeout:g} s\n",
            )
        if echo and result.log:
            log = result.log
            sys.stderr.write(log if log.endswith("\n") else log + "\n")
        return result


def assignments(root: str | os.PathLike[str]) -> list[str]:
    """The assignment ids of the course directory ``root``, sorted.

    The one list of assignments (``course``'s steps, the scripts and the tests use it): the
    sub-folders of the source folder of ``root``'s nbgrader configuration (``solutions/``
    here) that hold a notebook, hidden folders left out (:meth:`Course.assignments`).
    Raises :class:`CourseError` when ``root`` is no course directory.
    """
    return Course(root).assignments()
