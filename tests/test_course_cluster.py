"""``course grade A --cluster tcp://HOST:PORT``: a class graded on a Dask cluster on loopback.

A scheduler (``dask scheduler``) and plain ``dask worker`` processes run on 127.0.0.1, each
worker with its working directory in its own copy of the checkout (``lib/`` and
``nbgrader_config.py``, imported from there through ``PYTHONPATH``) and this environment's
Python. The class is six hand-ins of 01_sensors built with :mod:`autograde_helpers`: the
solutions filled in, the blank release and four mistakes of the bank
(:mod:`wrong_banks`), each in a different function.

1. The same class is graded by a local ``course grade --jobs 2`` and on two workers; one
   worker is killed with SIGKILL (with every process it started, as a machine that goes
   down) while it runs a student's kernel, after the first result arrived. Every student's
   total and every test cell's score must equal the local run's, every autograded folder
   must exist, and the printed table must be the local one.
2. A worker whose copy differs by one byte is refused with a message naming it and the
   file: with a good worker beside it, the student is graded on the good one; once the good
   one is gone, the run stops with that message and grades nobody.

The parent and the local run import the same snapshot of ``lib/`` as the workers (so that an
edit of the tree during the test cannot make the copies differ). Every process started
here is killed at the end, also when a test fails. Skipped only when dask's distributed is
not importable (``pip install -e '.[cluster]'``).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import nbformat
import pytest
from autograde_helpers import (
    fill_release,
    notebook_path,
    source_notebook,
)

from robotsense.course import classbuild
from wrong_banks import BANK

distributed = pytest.importorskip(
    "distributed", reason="dask distributed is not installed (pip install -e '.[cluster]')"
)

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENT = "01_sensors"
BIN = Path(sys.executable).parent
#: Seconds any one step here may take before the test gives up (a hung cluster).
LIMIT = 600.0
#: Words in the command line of a student's kernel (the sandbox's launcher, IPython's).
KERNEL_MARKS = ("robotsense.course.kernel", "ipykernel_launcher")


# ----------------------------------------------------------------------- processes
def _children() -> dict[int, list[int]]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").glob("[0-9]*"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            stat = (entry / "stat").read_text()
            children.setdefault(int(stat.rsplit(")", 1)[1].split()[1]), []).append(int(entry.name))
    return children


def tree(pid: int) -> list[int]:
    """``pid`` and every process below it."""
    children, found, todo = _children(), [pid], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def cmdline(pid: int) -> str:
    with contextlib.suppress(OSError):
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    return ""


def kill_tree(pid: int) -> None:
    """SIGKILL ``pid`` and everything it started, at once (a machine going down)."""
    for p in tree(pid):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(p, signal.SIGKILL)


class Cluster:
    """Scheduler and workers on loopback, each a process group of its own, all killed at
    :meth:`stop`."""

    def __init__(self, base: Path, env: dict[str, str]):
        self.base, self.env = base, env
        self.procs: list[subprocess.Popen] = []
        self.address = ""

    def _start(self, args: list[str], cwd: Path, env: dict[str, str], log: str):
        with open(self.base / log, "wb") as out:
            proc = subprocess.Popen(
                [str(BIN / "dask"), *args],
                cwd=cwd,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self.procs.append(proc)
        return proc

    def scheduler(self) -> str:
        info = self.base / "scheduler.json"
        proc = self._start(
            ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
            + ["--scheduler-file", str(info)],
            self.base,
            self.env,
            "scheduler.log",
        )
        deadline = time.monotonic() + LIMIT
        while not self.address:
            assert proc.poll() is None, self.log("scheduler.log")
            assert time.monotonic() < deadline, "the scheduler did not start"
            with contextlib.suppress(OSError, ValueError, KeyError):
                self.address = json.loads(info.read_text())["address"]
            time.sleep(0.2)
        return self.address

    def worker(self, name: str, checkout: Path) -> subprocess.Popen:
        env = dict(self.env, PYTHONPATH=str(checkout / "lib"))
        args = ["worker", self.address, "--name", name, "--nthreads", "1", "--no-nanny"]
        args += ["--host", "127.0.0.1", "--no-dashboard", "--memory-limit", "0"]
        return self._start(args, checkout, env, f"{name}.log")

    def wait_for_workers(self, n: int) -> None:
        with distributed.Client(self.address, timeout=LIMIT, set_as_default=False) as client:
            client.wait_for_workers(n, timeout=LIMIT)

    def log(self, name: str) -> str:
        return (self.base / name).read_text(errors="replace")[-4000:]

    def stop(self) -> None:
        from robotsense.course.cluster import remove_stale_runs

        for proc in reversed(self.procs):
            kill_tree(proc.pid)
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        remove_stale_runs()  # the scratch courses of the killed workers


@pytest.fixture
def cluster(tmp_path: Path, snapshot: Path) -> Iterator[Cluster]:
    base = tmp_path / "cluster"
    base.mkdir()
    c = Cluster(base, course_env(snapshot))
    try:
        yield c
    finally:
        c.stop()


# -------------------------------------------------------------------- the checkout
def copy_checkout(src: Path, dest: Path) -> Path:
    """What a worker needs of a checkout: ``lib/`` and ``nbgrader_config.py``."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    shutil.copytree(src / "lib", dest / "lib", ignore=ignore)
    shutil.copy2(src / "nbgrader_config.py", dest / "nbgrader_config.py")
    return dest


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory) -> Path:
    """One copy of the checkout, taken once: the parent and every worker import it."""
    return copy_checkout(ROOT, tmp_path_factory.mktemp("checkout"))


def course_env(checkout: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(checkout / "lib"), MPLBACKEND="Agg")
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"
    return env


def run_course(checkout: Path, course: Path, *args: str) -> subprocess.Popen:
    """The installed ``course`` script, importing ``checkout``'s library."""
    return subprocess.Popen(
        [str(BIN / "course"), "--course-dir", str(course), *args],
        env=course_env(checkout),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def finish(proc: subprocess.Popen) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=LIMIT)
    finally:
        kill_tree(proc.pid)
    return proc.returncode, out, err


# ----------------------------------------------------------------------- the class
@pytest.fixture(scope="module")
def class_course(tmp_path_factory) -> Path:
    """A course with 01_sensors released and six hand-ins in ``submitted/``."""
    course = classbuild.scratch_course(tmp_path_factory.mktemp("class") / "course", ROOT)
    classbuild.generate(course, [ASSIGNMENT])
    release_file = notebook_path(course, "exercises", ASSIGNMENT)
    release = nbformat.read(release_file, as_version=4)
    source = source_notebook(ASSIGNMENT)
    wrongs, functions = [], set()
    for wrong in BANK[ASSIGNMENT]:
        if wrong.function not in functions and len(wrongs) < 4:
            wrongs.append(wrong)
            functions.add(wrong.function)
    hand_ins = {"s1-right": fill_release(release, source), "s2-blank": release}
    for number, wrong in enumerate(wrongs, start=3):
        hand_ins[f"s{number}-wrong"] = fill_release(release, source, {wrong.function: wrong.source})
    for student, nb in hand_ins.items():
        folder = course / "submitted" / student / ASSIGNMENT
        folder.mkdir(parents=True)
        nbformat.write(nb, folder / release_file.name)
    return course


def scores(course: Path) -> dict[str, tuple[float, dict[str, float]]]:
    """{student: (total, {test cell: score})} from the course's gradebook."""
    from nbgrader.api import Gradebook

    out = {}
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        for student in gb.students:
            sub = gb.find_submission(ASSIGNMENT, student.id)
            cells = {g.name: float(g.score) for nb in sub.notebooks for g in nb.grades}
            out[student.id] = (float(sub.score), cells)
    return out


def autograded(course: Path) -> set[str]:
    folder = course / "autograded"
    return (
        {p.name for p in folder.iterdir() if (p / ASSIGNMENT).is_dir()}
        if folder.is_dir()
        else set()
    )


# ------------------------------------------------------------------------- tests
@pytest.mark.slow
def test_a_class_graded_on_two_workers_one_killed_mid_class_equals_a_local_grade(
    class_course, snapshot, cluster, tmp_path
):
    local = shutil.copytree(class_course, tmp_path / "local")
    remote = shutil.copytree(class_course, tmp_path / "remote")
    students = {p.name for p in (class_course / "submitted").iterdir()}

    began = time.monotonic()
    code, local_table, err = finish(
        run_course(snapshot, local, "grade", ASSIGNMENT, "--jobs", "2", "--no-progress")
    )
    local_seconds = time.monotonic() - began
    assert code == 0, local_table + err
    expected = scores(local)
    assert sorted(expected) == sorted(students)
    totals = {s: t for s, (t, _) in expected.items()}
    assert totals["s1-right"] > 0 and totals["s2-blank"] == 0, totals
    assert all(totals[s] < totals["s1-right"] for s in students if s.endswith("wrong")), totals

    address = cluster.scheduler()
    victim = cluster.worker("w1", copy_checkout(snapshot, tmp_path / "w1"))
    cluster.worker("w2", copy_checkout(snapshot, tmp_path / "w2"))
    cluster.wait_for_workers(2)

    began = time.monotonic()
    parent = run_course(snapshot, remote, "grade", ASSIGNMENT, "--cluster", address)
    try:
        deadline = time.monotonic() + LIMIT
        while not autograded(remote):  # the first result is in the course
            assert parent.poll() is None, parent.communicate()
            assert time.monotonic() < deadline, "no result from the cluster"
            time.sleep(0.1)
        # kill w1 while it runs a student's kernel (it takes the next student at once)
        while not any(k in cmdline(p) for p in tree(victim.pid) for k in KERNEL_MARKS):
            assert parent.poll() is None, "the class was done before a worker could be killed"
            assert time.monotonic() < deadline, "w1 never ran a kernel"
            time.sleep(0.05)
        done_before = autograded(remote)
        kill_tree(victim.pid)
        victim.wait()
    finally:
        code, table, err = finish(parent)
    print(f"local --jobs 2: {local_seconds:.0f} s; cluster: {time.monotonic() - began:.0f} s")
    assert len(done_before) < len(students), "w1 was killed after the class was graded"
    assert code == 0, table + err + cluster.log("w2.log")
    assert scores(remote) == expected
    assert autograded(remote) == students
    assert table == local_table, f"{table}\n--- local ---\n{local_table}"
    assert "6 of 6 submission(s) graded" in table
    assert "grading 01_sensors" in err and "6/6" in err, err  # the progress bar


@pytest.mark.slow
def test_a_worker_whose_copy_differs_by_one_byte_is_refused_by_name(
    class_course, snapshot, cluster, tmp_path
):
    course = shutil.copytree(class_course, tmp_path / "course")
    changed = copy_checkout(snapshot, tmp_path / "changed")
    steps = changed / "lib" / "robotsense" / "course" / "steps.py"
    data = steps.read_bytes()
    assert b"thin steps" in data
    steps.write_bytes(data.replace(b"thin steps", b"Thin steps", 1))  # one byte

    address = cluster.scheduler()
    cluster.worker("odd", changed)
    good = cluster.worker("good", copy_checkout(snapshot, tmp_path / "good"))
    cluster.wait_for_workers(2)

    # the student is graded on the good worker; the odd one is refused by name
    began = time.monotonic()
    proc = run_course(
        snapshot, course, "grade", ASSIGNMENT, "--cluster", address, "--student", "s1-right"
    )
    code, out, err = finish(proc)
    print(f"one student beside the odd worker: {time.monotonic() - began:.0f} s")
    assert code == 0, out + err
    assert "1 of 1 submission(s) graded" in out, out
    assert "refused worker tcp://127.0.0.1:" in err, err
    assert "source robotsense/course/steps.py differs" in err, err
    total, _cells = scores(course)["s1-right"]
    assert total > 0 and autograded(course) == {"s1-right"}

    # without the good worker, nobody is graded and the error names the odd one (in this
    # process, whose library is the tree's: the odd copy differs from it in steps.py too)
    from robotsense.course.autograde import GradeOptions
    from robotsense.course.cluster import ClusterError, cluster_each
    from robotsense.course.layout import Course

    kill_tree(good.pid)
    good.wait()
    said: list[str] = []
    options = GradeOptions(cluster=address)
    with pytest.raises(ClusterError) as refused:
        list(cluster_each(Course(course), ASSIGNMENT, ["s2-blank"], options, say=said.append))
    message = str(refused.value)
    assert message.startswith(f"no worker of {address} to grade on: refused worker tcp://"), message
    assert "source robotsense/course/steps.py differs" in message, message
    assert any("source robotsense/course/steps.py differs" in m for m in said), said
    assert autograded(course) == {"s1-right"}


# ------------------------------------------------------------- the pieces, in process
def test_differences_name_each_changed_file_and_package_version():
    from robotsense.course.cluster import differences, refusal

    mine = {"python": "3.11.7", "package numpy": "2.4.6", "source robotsense/a.py": "1"}
    theirs = {"python": "3.11.7", "package numpy": "2.4.5", "source robotsense/a.py": "2"}
    theirs["source robotsense/extra.py"] = "3"
    found = differences(mine, theirs)
    assert found == [
        "package numpy 2.4.5 there, 2.4.6 here",
        "source robotsense/a.py differs",
        "source robotsense/extra.py only on the worker",
    ]
    assert differences(mine, dict(mine)) == []
    del theirs["source robotsense/a.py"]
    assert "source robotsense/a.py missing on the worker" in differences(mine, theirs)
    message = refusal(
        "tcp://10.0.0.7:40123", [f"source robotsense/m{i}.py differs" for i in range(9)]
    )
    assert message.startswith("refused worker tcp://10.0.0.7:40123: ")
    assert "m5.py differs; and 3 more" in message


def test_identity_covers_the_library_files_and_the_packages():
    from robotsense.course.cluster import identity

    found = identity()
    assert "source robotsense/course/cluster.py" in found
    assert "source robotsense/grading/__init__.py" in found
    assert found["package distributed"] == distributed.__version__
    assert not any("__pycache__" in label for label in found)


def test_pack_and_unpack_keep_every_file(tmp_path):
    from robotsense.course.cluster import pack, unpack

    src = tmp_path / "src"
    (src / "sub").mkdir(parents=True)
    (src / "a.ipynb").write_text("{}")
    (src / "sub" / "b.txt").write_bytes(b"\x00\xff")
    unpack(pack(src), tmp_path / "out")
    assert (tmp_path / "out" / "a.ipynb").read_text() == "{}"
    assert (tmp_path / "out" / "sub" / "b.txt").read_bytes() == b"\x00\xff"
