"""The student's wheel of robotsense: what ``course release`` puts into each assignment's zip.

A student installs the library, JupyterLab and nbgrader with one command and no clone of
the repository (README, "For students")::

    pip install "robotsense-0.1.0-py3-none-any.whl[student]"

The wheel is built from the source tree of the ``robotsense`` that runs this code (the
library the hidden tests call when grading, so students check against the same code):
``pip wheel --no-deps`` on a staged copy of ``pyproject.toml``, ``README.md``, ``LICENSE``
and ``lib/robotsense``, so nothing is written into the tree. The built wheel is then
written again with every entry dated 1980-01-01 and in sorted order: the same source gives
the same bytes, and so the release zip of an unchanged release is byte-identical. Wheels
are kept in a cache keyed by a hash of the source, so a release builds at most once.

Only this wheel (not the instructor's editable install) carries the student's Jupyter
configuration, as data files installed into ``<env>/etc/jupyter``:

- ``labconfig/page_config.d/robotsense-student.json`` disables nbgrader's Formgrader and
  Create Assignment in JupyterLab and Notebook 7 (the Assignment List, Course List and
  Validate stay);
- ``jupyter_server_config.d/robotsense-student.json`` disables nbgrader's formgrader server
  extension;
- ``nbgrader_config.py``: nbgrader fails a cell when the kernel's output arrives more than
  ``Execute.iopub_timeout`` seconds after its reply (nbclient's 4 s, made an error by
  nbgrader's ``raise_on_iopub_timeout = True``), which a busy laptop can miss for a correct
  notebook; the student's validation waits 60 s (and each cell may run 300 s). It also
  makes ``nbgrader validate`` report a failing test with the checker's message first
  (:mod:`.student`).
"""

from __future__ import annotations

import base64
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

#: Where the student's Jupyter configuration goes, relative to the environment's prefix,
#: and its text.
STUDENT_CONFIG: dict[str, str] = {
    "etc/jupyter/labconfig/page_config.d/robotsense-student.json": (
        "{\n"
        '  "disabledExtensions": {\n'
        '    "@jupyter/nbgrader:formgrader": true,\n'
        '    "@jupyter/nbgrader:create-assignment": true\n'
        "  }\n"
        "}\n"
    ),
    "etc/jupyter/jupyter_server_config.d/robotsense-student.json": (
        "{\n"
        '  "ServerApp": {\n'
        '    "jpserver_extensions": {\n'
        '      "nbgrader.server_extensions.formgrader": false\n'
        "    }\n"
        "  }\n"
        "}\n"
    ),
    "etc/jupyter/nbgrader_config.py": (
        '"""nbgrader settings of a student\'s environment (installed by robotsense\'s wheel).\n'
        "\n"
        "nbgrader marks a cell as failed when the kernel's output arrives more than\n"
        "Execute.iopub_timeout seconds (4) after its reply; on a busy laptop a correct\n"
        "notebook can miss that. A course folder's own nbgrader_config.py still wins.\n"
        '"""\n'
        "\n"
        "c = get_config()  # noqa: F821 - provided by nbgrader when it loads this file\n"
        "c.Execute.iopub_timeout = 60\n"
        "c.Execute.timeout = 300\n"
        "\n"
        "# A failing test is reported with the checker's message first (not the cell's code).\n"
        "try:\n"
        "    from robotsense.course.student import message_first\n"
        "\n"
        "    message_first()\n"
        "except ImportError:  # robotsense or nbgrader uninstalled: plain nbgrader\n"
        "    pass\n"
    ),
}

#: The fixed time of every entry (the earliest a zip file can store).
_DATE = (1980, 1, 1, 0, 0, 0)
_SKIP_DIRS = {"__pycache__", ".ipynb_checkpoints", ".pytest_cache", ".hypothesis"}
_PROJECT_FILES = ("pyproject.toml", "README.md", "LICENSE")


class WheelError(Exception):
    """The student's wheel cannot be built (no source tree, pip failed)."""


def source_root() -> Path:
    """The project folder (with ``pyproject.toml``) of the running ``robotsense``."""
    import robotsense

    root = Path(robotsense.__file__).resolve().parent.parent.parent
    pyproject = root / "pyproject.toml"
    if not pyproject.is_file() or 'name = "robotsense"' not in pyproject.read_text("utf-8"):
        raise WheelError(
            f"cannot build the students' wheel: robotsense in {Path(robotsense.__file__).parent}"
            " is not installed from its source tree (install it with `pip install -e .`)"
        )
    return root


def _source_files(root: Path) -> list[Path]:
    """The files the wheel is built from, sorted: project files and ``lib/robotsense``."""
    files = [root / name for name in _PROJECT_FILES if (root / name).is_file()]
    for path in sorted((root / "lib" / "robotsense").rglob("*")):
        rel = path.relative_to(root).parts
        if any(part in _SKIP_DIRS or part.startswith(".") for part in rel):
            continue
        if path.is_file() and not path.name.endswith((".pyc", ".pyo")):
            files.append(path)
    return files


def source_hash(root: Path) -> str:
    """A hash of every file the wheel is made of (names and bytes) and of this module."""
    digest = hashlib.sha256()
    for path in _source_files(root):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    digest.update(repr(sorted(STUDENT_CONFIG.items())).encode())
    return digest.hexdigest()[:16]


def _record_hash(data: bytes) -> str:
    raw = hashlib.sha256(data).digest()
    return "sha256=" + base64.urlsafe_b64encode(raw).rstrip(b"=").decode()


def normalize(wheel: Path, extra: dict[str, str], out: Path) -> None:
    """Write ``wheel`` again as ``out``: ``extra`` data files added, RECORD redone, entries
    sorted (``.dist-info`` last, its RECORD at the very end) and dated 1980-01-01."""
    with zipfile.ZipFile(wheel) as zf:
        entries = {
            name: zf.read(name)
            for name in zf.namelist()
            if not name.endswith("/") and not name.endswith(".dist-info/RECORD")
        }
        record_name = next(n for n in zf.namelist() if n.endswith(".dist-info/RECORD"))
    dist = record_name.removesuffix(".dist-info/RECORD")
    for rel, text in extra.items():
        entries[f"{dist}.data/data/{rel}"] = text.encode("utf-8")

    def order(name: str) -> tuple[int, str]:
        return (1 if name.startswith(f"{dist}.dist-info/") else 0, name)

    names = sorted(entries, key=order)
    record = "".join(f"{n},{_record_hash(entries[n])},{len(entries[n])}\n" for n in names)
    record += f"{record_name},,\n"
    tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")  # builds may run side by side
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in [*names, record_name]:
            info = zipfile.ZipInfo(name, date_time=_DATE)
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, record.encode() if name == record_name else entries[name])
    tmp.replace(out)


def _cache_dir() -> Path:
    base = os.environ.get("ROBOTSENSE_WHEEL_CACHE") or os.path.join(
        tempfile.gettempdir(), f"robotsense-wheels-{os.getuid()}"
    )
    return Path(base)


def build_wheel(root: Path | None = None, *, cache: Path | None = None) -> Path:
    """The student's wheel of the source tree ``root`` (default :func:`source_root`).

    Returns the path of the wheel in the cache (``<cache>/<hash>/robotsense-*.whl``);
    builds it with ``pip wheel --no-deps`` (build isolation: pip installs the pinned
    setuptools of ``[build-system]`` from PyPI or its cache) only if the cache has no
    wheel for this source yet. Raises :class:`WheelError` when pip fails.
    """
    root = Path(root) if root is not None else source_root()
    folder = (cache or _cache_dir()) / source_hash(root)
    found = sorted(folder.glob("robotsense-*.whl"))
    if found:
        return found[0]
    with tempfile.TemporaryDirectory(prefix="robotsense-wheel-") as tmp:
        stage, built = Path(tmp) / "src", Path(tmp) / "dist"
        for path in _source_files(root):
            target = stage / path.relative_to(root)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
        env = {**os.environ, "SOURCE_DATE_EPOCH": "315532800", "PIP_NO_INPUT": "1"}
        env.pop("PIP_REQUIRE_VIRTUALENV", None)
        result = subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(built), "."],
            cwd=stage,
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        wheels = sorted(built.glob("robotsense-*.whl"))
        if result.returncode != 0 or len(wheels) != 1:
            tail = (result.stderr or result.stdout).strip().splitlines()[-5:]
            raise WheelError("pip wheel failed: " + " / ".join(tail))
        folder.mkdir(parents=True, exist_ok=True)
        out = folder / wheels[0].name
        normalize(wheels[0], STUDENT_CONFIG, out)
    return out
