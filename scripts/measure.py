"""Measure the figures the README reports: set-up, book build, cached rebuild, autograding.

Usage (from the repository root, with the environment made by ``make env``)::

    .venv/bin/python scripts/measure.py [--runs 3] [--skip-setup] [--students 4]

Each figure is the median of ``--runs`` runs, each run in a fresh copy of the working
tree in a temporary folder, so nothing in the repository is touched:

- set-up: ``make env`` in the copy (a new venv with every pinned package; pip's cache of
  this machine is used, so a machine that never downloaded the packages takes longer);
- full build: ``jupyter-book build`` of the copy with an empty ``_build`` (every chapter
  executed);
- cached rebuild: the same command again with no change (nothing executed);
- autograding: ``nbgrader autograde`` of ``--students`` copies of each assignment's
  solution, divided by the number of submissions.

The machines here are noisy: quote the medians, not single runs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from robotsense.course.layout import Course, assignments, nbgrader_env

ROOT = Path(__file__).resolve().parent.parent
IGNORE = shutil.ignore_patterns(
    ".venv",
    "_build",
    ".git",
    "__pycache__",
    ".pytest_cache",
    ".ruff_cache",
    ".hypothesis",
    "submitted",
    "autograded",
    "feedback",
    "release",
    "gradebook.db",
)


def _env(venv_bin: Path) -> dict[str, str]:
    # the programs timed are those of venv_bin; headless forced (not the caller's shell)
    return nbgrader_env(bin_folder=venv_bin, force_headless=True)


def _timed(cmd: list[str], cwd: Path, env: dict[str, str]) -> float:
    start = time.perf_counter()
    subprocess.run(
        cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    return time.perf_counter() - start


def _copy_tree(dest: Path) -> Path:
    work = dest / "book"
    shutil.copytree(ROOT, work, ignore=IGNORE)
    return work


def measure_setup(tmp: Path) -> float:
    work = _copy_tree(tmp)
    return _timed(["make", "env"], work, dict(os.environ))


def measure_build(tmp: Path, venv_bin: Path) -> tuple[float, float]:
    work = _copy_tree(tmp)
    env = _env(venv_bin)
    cmd = [
        str(venv_bin / "jupyter-book"),
        "build",
        ".",
        "--warningiserror",
        "--nitpick",
        "--keep-going",
    ]
    full = _timed(cmd, work, env)
    cached = _timed(cmd, work, env)
    return full, cached


def measure_autograde(tmp: Path, venv_bin: Path, students: int) -> float:
    """Seconds per submission for nbgrader autograde over every assignment."""
    work = _copy_tree(tmp)
    env = _env(venv_bin)
    nbgrader = str(venv_bin / "nbgrader")
    names, source = assignments(work), Course(work).source_dir
    for assignment in names:
        for k in range(students):
            dest = work / "submitted" / f"student{k:03d}" / assignment
            dest.mkdir(parents=True)
            for nb in (source / assignment).glob("*.ipynb"):
                shutil.copy(nb, dest / nb.name)
    for assignment in names:
        subprocess.run(
            [nbgrader, "db", "assignment", "add", assignment],
            cwd=work,
            env=env,
            check=True,
            capture_output=True,
        )
        subprocess.run(
            [nbgrader, "generate_assignment", assignment, "--force"],
            cwd=work,
            env=env,
            check=True,
            capture_output=True,
        )
    for k in range(students):
        subprocess.run(
            [nbgrader, "db", "student", "add", f"student{k:03d}"],
            cwd=work,
            env=env,
            check=True,
            capture_output=True,
        )
    total = 0.0
    for assignment in names:
        total += _timed([nbgrader, "autograde", assignment, "--force"], work, env)
    return total / (students * len(names))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--students", type=int, default=4, help="submissions per assignment")
    parser.add_argument("--skip-setup", action="store_true", help="do not time `make env`")
    args = parser.parse_args(argv)
    venv_bin = ROOT / ".venv" / "bin"
    if not (venv_bin / "jupyter-book").exists():
        print("run `make env` first", file=sys.stderr)
        return 2
    rows: dict[str, list[float]] = {
        "set-up (make env)": [],
        "full book build": [],
        "cached rebuild": [],
        "autograde per submission": [],
    }
    for run in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="measure-") as tmp:
            tmp_path = Path(tmp)
            if not args.skip_setup:
                rows["set-up (make env)"].append(measure_setup(tmp_path / "setup"))
            full, cached = measure_build(tmp_path / "build", venv_bin)
            rows["full book build"].append(full)
            rows["cached rebuild"].append(cached)
            rows["autograde per submission"].append(
                measure_autograde(tmp_path / "grade", venv_bin, args.students)
            )
        print(f"run {run + 1}/{args.runs} done", file=sys.stderr)
    print(f"{'figure':<28}{'median [s]':>12}   runs [s]")
    for name, values in rows.items():
        if values:
            runs = ", ".join(f"{v:.1f}" for v in values)
            print(f"{name:<28}{statistics.median(values):>12.1f}   {runs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
