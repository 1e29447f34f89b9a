"""Helpers of the tests that play the student: a fresh venv made as the README says."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from shared_cache import once

#: Seconds the install may take (pip's cache cold: the downloads of jupyterlab, scipy, ...).
INSTALL_TIMEOUT = 1800


def find_python(minor: int) -> str | None:
    """``python3.<minor>`` on PATH or in pyenv's versions folder."""
    found = shutil.which(f"python3.{minor}")
    if found:
        try:
            subprocess.run([found, "-c", "pass"], check=True, capture_output=True, timeout=60)
            return found
        except (subprocess.SubprocessError, OSError):
            pass  # e.g. a pyenv shim for a version that is not selected
    root = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))
    candidates = sorted(
        glob.glob(str(root / "versions" / f"3.{minor}.*" / "bin" / f"python3.{minor}"))
    )
    return candidates[-1] if candidates else None


def skip_or_fail(message: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"CI is set but the student install cannot be tested: {message}")
    pytest.skip(message)


def clean_env(venv: Path, home: Path) -> dict[str, str]:
    """The environment of a student's shell with the venv activated: nothing of ours.

    Built from nothing on purpose, not from :func:`robotsense.course.layout.nbgrader_env`
    (which starts from this process's environment and the instructor's venv).
    """
    env = {
        "PATH": f"{venv / 'bin'}:/usr/local/bin:/usr/bin:/bin",
        "HOME": str(home),
        "VIRTUAL_ENV": str(venv),
        "LANG": "C.UTF-8",
        "MPLBACKEND": "Agg",
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
    }
    for key in ("PIP_CACHE_DIR", "PIP_INDEX_URL", "PIP_EXTRA_INDEX_URL", "PIP_FIND_LINKS"):
        if key in os.environ:
            env[key] = os.environ[key]
    if "PIP_CACHE_DIR" not in env:  # the developer's pip cache: reruns download nothing
        env["PIP_CACHE_DIR"] = str(Path.home() / ".cache" / "pip")
    return env


def make_student_venv(minor: int, download: Path) -> tuple[Path, dict, float]:
    """A venv of python3.<minor> with ``pip install "<wheel>[student]"`` run in ``download``
    (the unpacked assignment zip), made once per pytest run and shared by the xdist workers
    (:func:`shared_cache.once`): (venv, env, seconds the install took)."""
    python = find_python(minor)
    if python is None:
        skip_or_fail(f"no python3.{minor} on PATH or in pyenv")

    def make(base: Path) -> tuple[Path, dict, float]:
        venv, home = base / "venv", base / "home"
        home.mkdir()
        subprocess.run([python, "-m", "venv", str(venv)], check=True, timeout=300)
        env = clean_env(venv, home)
        wheel = next(download.glob("robotsense-*.whl")).name
        start = time.monotonic()
        result = subprocess.run(
            ["pip", "install", "--quiet", "--disable-pip-version-check", f"{wheel}[student]"],
            cwd=download,
            env=env,
            capture_output=True,
            text=True,
            timeout=INSTALL_TIMEOUT,
            check=False,
        )
        seconds = time.monotonic() - start
        assert result.returncode == 0, f"pip install on 3.{minor} failed:\n{result.stderr[-3000:]}"
        return venv, env, seconds

    return once(f"student3{minor}", make)
