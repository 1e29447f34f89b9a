"""Benchmark grading a class: plain serial ``nbgrader autograde`` vs ``course grade --jobs N``.

Usage (from the repository root, with the environment made by ``make env``)::

    .venv/bin/python scripts/bench_grading.py [--students 100] [--assignment 01_sensors]
        [--jobs 2] [--repeats 1] [--keep]

What is measured, in a temporary folder (nothing in the repository is touched):

1. a course is built the way the tests build it (:mod:`robotsense.course.classbuild`):
   ``nbgrader_config.py`` and ``solutions/<assignment>/`` are copied and
   ``nbgrader generate_assignment`` writes the release and the gradebook;
2. a class of ``--students`` submissions, students ``s001``, ``s002``, ... in a fixed
   cycle: the right answers, then each wrong implementation of the assignment's bank
   (:mod:`wrong_banks`, one per submission, the other functions correct;
   not the variants that call the library, which only ``course grade`` refuses),
   then the blank release notebook, and again. The students are added to the gradebook;
3. the course is copied twice. In copy A, ``nbgrader autograde <assignment> --force``
   grades the whole class (nbgrader's own serial loop, one process); in copy B,
   ``course grade <assignment> --jobs N --no-progress`` (the real command line). Each
   command is timed wall-clock, start to exit, with the venv first on PATH;
4. every student's total and every graded cell's score are read from both gradebooks
   (:class:`nbgrader.api.Gradebook`) and compared: the script prints ``scores identical:
   yes`` or each difference, and exits 1 if any. A file of ``lib/`` or the nbgrader
   configuration modified during the benchmark is named in a warning at the end (the two
   methods may then have graded with different code).

The table gives the wall time, the submissions per minute and the ratio of the two
(``--repeats`` > 1: medians, every repeat on fresh copies, the order of the two methods
alternating). It also gives the **floor**, what the cells alone cost: the solution
notebook's code cells (the right answers and every test) run in an already started plain
kernel (median of three kernels), times the number of submissions, divided by the usable
cores; and the ratio of ``course grade``'s wall time to it. Last, a table of where one
student's time goes inside a job slot (medians over the class, from the timing log that
``course grade`` writes when ``COURSE_GRADE_TIMINGS`` names a file). The load average and
core count are printed at the start and the end: the machines here are noisy and one run
is one sample. ``--jobs 0`` runs ``course grade``
without the ``--jobs`` option (for a ``course`` that has none).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

from robotsense.course.classbuild import (
    fill_release,
    generate,
    notebook_path,
    scratch_course,
    write_class,
)
from robotsense.course.layout import Course, nbgrader_env
from wrong_banks import BANK

ROOT = Path(__file__).resolve().parent.parent

VENV_BIN = ROOT / ".venv" / "bin"
#: The environment variable of ``course grade``'s timing log (robotsense.course.autograde).
TIMINGS_ENV = "COURSE_GRADE_TIMINGS"
#: Rows of the per-student table: (label, phase, or a function of the row giving seconds).
PHASES = (
    ("parent: copy back the last, intake", "parent: between students"),
    ("worker start (first student)", "worker start"),
    ("worker: nbgrader autograde, all", "nbgrader autograde (all)"),
    ("  nbgrader's own steps", "nbgrader own"),
    ("  lint", "lint"),
    ("  trusted process: new notebook", "trusted: begin"),
    ("  execute, all", "execute (all)"),
    ("    kernel: process start", "kernel: process start"),
    ("    kernel: until ready", "kernel: until ready"),
    ("    kernel: imports and probe", "kernel: imports and probe"),
    ("    student cells", "student cells"),
    ("    test cells (trusted)", "test cells (trusted)"),
    ("      waiting for the kernel's answers", "kernel requests"),
    ("      requests to the kernel (count)", "kernel requests (count)"),
    ("    probe after cells", "probe after cells"),
    ("    kernel: shutdown", "kernel: shutdown"),
    ("    the rest", "execute other"),
    ("  next student's kernel started early", "kernel: next one started"),
    ("round trip to the worker", "worker round trip"),
)

#: The phases inside "execute (all)" that add up to it (with "execute other").
EXECUTE_PARTS = (
    "kernel: process start",
    "kernel: until ready",
    "kernel: imports and probe",
    "student cells",
    "test cells (trusted)",
    "probe after cells",
    "kernel: shutdown",
)


def _env() -> dict[str, str]:
    # the programs timed are those of VENV_BIN, so it comes first on PATH; the headless
    # variables are forced: a benchmark must not depend on the caller's shell
    return nbgrader_env(bin_folder=VENV_BIN, force_headless=True)


def _machine() -> str:
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    return f"load average (1, 5, 15 min) {load}; cores {os.cpu_count()} (usable {usable})"


def _timed(
    cmd: list[str], cwd: Path, log: Path, extra: dict[str, str] | None = None
) -> tuple[float, int]:
    """Run ``cmd`` in ``cwd`` with its output into ``log``; (wall seconds, exit status)."""
    env = {**_env(), **(extra or {})}
    with log.open("w") as out:
        start = time.perf_counter()
        done = subprocess.run(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT)
        seconds = time.perf_counter() - start
    return seconds, done.returncode


def _code_state() -> dict[str, float]:
    """Modification times of the code a grading run uses (the library, the config).

    Other people edit the same tree: a library change in the middle of a run makes the
    two methods grade with different code, so it is reported.
    """
    files = [ROOT / "nbgrader_config.py", *sorted((ROOT / "lib").rglob("*.py"))]
    return {str(f.relative_to(ROOT)): f.stat().st_mtime for f in files if f.is_file()}


def _tail(log: Path, lines: int = 30) -> str:
    return "\n".join(log.read_text(errors="replace").splitlines()[-lines:])


# ----------------------------------------------------------------------------- the class
def _bank(assignment: str) -> list:
    """The bank's wrong variants that both graders score by the tests: not those that hand
    the work to the library (``course grade``'s static check refuses them, Tampering, 0
    points; plain nbgrader has no such check and scores what their tests give)."""
    return [w for w in BANK[assignment] if "library" not in w.label]


def kinds(assignment: str) -> list[str]:
    """The cycle of submission kinds: right, each wrong variant of the bank, blank."""
    return ["right", *(f"wrong: {w.label}" for w in _bank(assignment)), "blank"]


def student_ids(count: int) -> list[str]:
    width = max(3, len(str(count)))
    return [f"s{k:0{width}d}" for k in range(1, count + 1)]


def make_template(tmp: Path, assignment: str, students: int) -> tuple[Path, dict[str, str]]:
    """The generated course with the class in ``submitted/`` and in the gradebook.

    Returns the course folder and ``{student: kind}``.
    """
    course = scratch_course(tmp / "template", ROOT, only=[assignment])
    generate(course, [assignment])
    folders = Course(course)
    source_path = notebook_path(course, folders.source_dir.name, assignment)
    release_path = notebook_path(course, folders.release_dir.name, assignment)
    source = nbformat.read(source_path, as_version=4)
    release = nbformat.read(release_path, as_version=4)
    notebooks = {"right": fill_release(release, source), "blank": release}
    for wrong in _bank(assignment):
        notebooks[f"wrong: {wrong.label}"] = fill_release(
            release, source, {wrong.function: wrong.source}
        )
    cycle = kinds(assignment)
    who = {s: cycle[i % len(cycle)] for i, s in enumerate(student_ids(students))}
    write_class(course, assignment, {student: notebooks[kind] for student, kind in who.items()})
    return course, who


def read_scores(course: Path, assignment: str, students: list[str]) -> dict[str, dict]:
    """``{student: {"total": score, "<notebook>/<cell>": score, ...}}`` from the gradebook.

    A student without a submission in the gradebook maps to ``{"total": None}``.
    """
    from nbgrader.api import Gradebook, MissingEntry

    scores: dict[str, dict] = {}
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        for student in students:
            try:
                sub = gb.find_submission(assignment, student)
            except MissingEntry:
                scores[student] = {"total": None}
                continue
            row: dict = {"total": float(sub.score)}
            for nb in sub.notebooks:
                for grade in nb.grades:
                    row[f"{nb.name}/{grade.name}"] = float(grade.score)
            scores[student] = row
    return scores


def differences(
    a: dict[str, dict],
    b: dict[str, dict],
    names: tuple[str, str] = ("plain", "course"),
    who: dict[str, str] | None = None,
) -> list[str]:
    """One line per student and cell whose score differs between ``a`` and ``b``.

    A student graded on one side only gives one line; ``who`` (student -> kind of
    submission) is added to each line.
    """
    lines = []
    for student in sorted(set(a) | set(b)):
        row_a, row_b = a.get(student, {"total": None}), b.get(student, {"total": None})
        kind = f" ({who[student]})" if who and student in who else ""
        if (row_a["total"] is None) != (row_b["total"] is None):
            total_a, total_b = (
                "not graded" if r["total"] is None else f"graded, {r['total']}"
                for r in (row_a, row_b)
            )
            lines.append(f"{student}{kind}: {names[0]} {total_a}, {names[1]} {total_b}")
            continue
        for key in sorted(set(row_a) | set(row_b)):
            if row_a.get(key, "missing") != row_b.get(key, "missing"):
                lines.append(
                    f"{student}{kind} {key}: {names[0]} {row_a.get(key, 'missing')}, "
                    f"{names[1]} {row_b.get(key, 'missing')}"
                )
    return lines


# ----------------------------------------------------------------------------- the runs
def run_plain(course: Path, assignment: str) -> tuple[float, int]:
    log = course / "bench-plain.log"
    seconds, status = _timed(
        [str(VENV_BIN / "nbgrader"), "autograde", assignment, "--force"], course, log
    )
    if status != 0:
        print(f"nbgrader autograde exited with {status}; its log ends:\n{_tail(log)}")
    return seconds, status


def run_course(
    course: Path, assignment: str, jobs: int, timings: Path | None = None
) -> tuple[float, int]:
    log = course / "bench-course.log"
    cmd = [str(VENV_BIN / "course"), "grade", assignment, "--no-progress"]
    if jobs:
        cmd[3:3] = ["--jobs", str(jobs)]
    extra = {TIMINGS_ENV: str(timings)} if timings is not None else {}
    seconds, status = _timed(cmd, course, log, extra)
    text = log.read_text(errors="replace")
    for line in text.splitlines():  # the summary line and any note about the sandbox
        if line.startswith("Autograded ") or "sandbox" in line.lower():
            print(f"  course grade: {line.strip()}")
    if status != 0:
        print(f"course grade exited with {status}; its output ends:\n{_tail(log)}")
    return seconds, status


def measure_floor(course: Path, assignment: str, kernels: int = 3) -> float:
    """Seconds the solution notebook's code cells take in an already started kernel.

    The notebook of ``solutions/<assignment>/`` holds the right answers and every test
    (visible and hidden): what one right submission runs when graded. Each of ``kernels``
    plain kernels (``python3``, this environment) is started and made ready first, then the
    cells are timed, run in the release folder; the median is returned.
    """
    from nbclient import NotebookClient

    os.environ.setdefault("MPLBACKEND", "Agg")
    folders = Course(course)
    source = notebook_path(course, folders.source_dir.name, assignment)
    release = notebook_path(course, folders.release_dir.name, assignment).parent
    samples = []
    for _ in range(kernels):
        nb = nbformat.read(source, as_version=4)
        client = NotebookClient(nb, timeout=600, kernel_name="python3", allow_errors=True)
        with client.setup_kernel(cwd=str(release)):
            client.wait_for_reply(client.kc.kernel_info())
            start = time.perf_counter()
            for index, cell in enumerate(nb.cells):
                if cell.cell_type == "code":
                    client.execute_cell(cell, index)
            samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def phase_table(log: Path) -> list[str]:
    """The per-student table of the timing log (medians over its lines), as text lines."""
    rows = []
    for line in log.read_text().splitlines() if log.is_file() else []:
        try:
            row = json.loads(line)
        except ValueError:
            continue
        inner = ("lint", "trusted: begin", "execute (all)", "kernel: next one started")
        if "nbgrader autograde (all)" in row:
            row["nbgrader own"] = row["nbgrader autograde (all)"] - sum(
                row.get(k, 0.0) for k in inner
            )
        if "execute (all)" in row:
            row["execute other"] = row["execute (all)"] - sum(
                row.get(k, 0.0) for k in EXECUTE_PARTS
            )
        rows.append(row)
    if not rows:
        return ["(no timing log: this `course grade` writes none)"]
    out = [f"{'phase (per student, one slot)':<40}{'median [s]':>11}{'mean [s]':>10}{'n':>5}"]
    for label, key in PHASES:
        values = [r[key] for r in rows if isinstance(r.get(key), (int, float))]
        if values:
            out.append(
                f"{label:<40}{statistics.median(values):>11.3f}"
                f"{statistics.fmean(values):>10.3f}{len(values):>5}"
            )
    return out


def has_jobs_option() -> bool:
    done = subprocess.run(
        [str(VENV_BIN / "course"), "grade", "--help"], env=_env(), capture_output=True, text=True
    )
    return "--jobs" in done.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--students", type=int, default=100, help="submissions in the class")
    parser.add_argument("--assignment", default="01_sensors", help="the assignment to grade")
    parser.add_argument(
        "--jobs", type=int, default=2, help="course grade --jobs (0: no --jobs option)"
    )
    parser.add_argument("--repeats", type=int, default=1, help="runs of both methods (median)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args(argv)
    if args.students < 1 or args.repeats < 1 or args.jobs < 0:
        parser.error("--students and --repeats must be >= 1, --jobs >= 0")
    if not (VENV_BIN / "nbgrader").exists() or not (VENV_BIN / "course").exists():
        print("run `make env` first (no nbgrader or course in .venv/bin)", file=sys.stderr)
        return 2
    if args.assignment not in BANK:
        print(f"no bank of wrong implementations for {args.assignment!r}", file=sys.stderr)
        return 2
    if args.jobs and not has_jobs_option():
        print("`course grade` has no --jobs option here (use --jobs 0)", file=sys.stderr)
        return 2

    course_label = f"course grade --jobs {args.jobs}" if args.jobs else "course grade"
    print(f"start: {_machine()}")
    code_before = _code_state()
    tmp = Path(tempfile.mkdtemp(prefix="bench-grading-"))
    try:
        template, who = make_template(tmp, args.assignment, args.students)
        students = list(who)
        cycle = kinds(args.assignment)
        print(
            f"class: {len(students)} submissions of {args.assignment} "
            f"({students[0]}..{students[-1]}), a cycle of {len(cycle)} kinds: right, "
            f"{len(cycle) - 2} wrong implementations, blank"
        )
        times: dict[str, list[float]] = {"plain": [], "course": []}
        reference: dict[str, dict] | None = None
        problems: list[str] = []
        for rep in range(args.repeats):
            plain = shutil.copytree(template, tmp / f"run{rep + 1}" / "plain")
            course = shutil.copytree(template, tmp / f"run{rep + 1}" / "course")
            order = ["plain", "course"] if rep % 2 == 0 else ["course", "plain"]
            for method in order:
                if method == "plain":
                    seconds, status = run_plain(plain, args.assignment)
                    label = "nbgrader autograde"
                else:
                    timings = tmp / f"run{rep + 1}" / "timings.jsonl"
                    seconds, status = run_course(course, args.assignment, args.jobs, timings)
                    label = course_label
                times[method].append(seconds)
                print(f"run {rep + 1}/{args.repeats}: {label} {seconds:.1f} s", flush=True)
                if status != 0:
                    problems.append(f"run {rep + 1}: {label} exited with status {status}")
            scores_plain = read_scores(plain, args.assignment, students)
            scores_course = read_scores(course, args.assignment, students)
            if reference is None:
                reference = scores_plain
                missing = [s for s, row in scores_plain.items() if row["total"] is None]
                if missing:
                    problems.append(f"run 1: plain nbgrader graded no {', '.join(missing)}")
            diff = differences(scores_plain, scores_course, who=who)
            if rep:
                diff += differences(reference, scores_plain, ("plain run 1", "plain"), who)
            problems += [f"run {rep + 1}: {line}" for line in diff]

        cells_s = measure_floor(template, args.assignment)
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        plain_s = statistics.median(times["plain"])
        course_s = statistics.median(times["course"])
        n = len(students)
        what = "median of" if args.repeats > 1 else "one sample,"
        print()
        print(
            f"{args.assignment}, {n} submissions ({what} {args.repeats} run(s); "
            "wall time, start to exit)"
        )
        print(f"{'method':<38}{'wall [s]':>10}{'subm./min':>11}   runs [s]")
        for label, key, seconds in (
            (f"nbgrader autograde {args.assignment} --force", "plain", plain_s),
            (course_label, "course", course_s),
        ):
            runs = ", ".join(f"{v:.1f}" for v in times[key])
            print(f"{label:<38}{seconds:>10.1f}{60 * n / seconds:>11.1f}   {runs}")
        print(
            f"ratio {course_label} / plain serial: wall time {course_s / plain_s:.2f}, "
            f"throughput {plain_s / course_s:.2f}x"
        )
        floor = cells_s * n / cores
        print(
            f"floor (the cells alone): {cells_s:.2f} s per notebook in a started kernel "
            f"x {n} / {cores} cores = {floor:.1f} s; {course_label} is {course_s / floor:.1f}x "
            f"the floor, nbgrader autograde {plain_s / floor:.1f}x"
        )
        print()
        print("\n".join(phase_table(tmp / "run1" / "timings.jsonl")))
        if problems:
            print(f"scores identical: NO ({len(problems)} problem(s))")
            print("\n".join(f"  {line}" for line in problems))
        else:
            print(f"scores identical: yes ({n} students, every graded cell)")
        print(f"end: {_machine()}")
        code_after = _code_state()
        changed = sorted(
            f for f in set(code_before) | set(code_after) if code_before.get(f) != code_after.get(f)
        )
        if changed:
            print(
                "WARNING: code changed during the benchmark (the runs may have used different "
                f"versions): {', '.join(changed)}"
            )
        if args.keep:
            print(f"kept {tmp}")
        return 1 if problems else 0
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
