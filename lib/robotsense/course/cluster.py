"""Grade a class on a Dask distributed cluster: ``course grade A --cluster tcp://HOST:PORT``.

The workers are plain ``dask worker tcp://HOST:PORT`` processes, each started in a checkout
of the same commit with the same environment (``pip install -e '.[cluster]'``). They need no
course folder: the parent (:func:`cluster_each`, run by ``course grade``) sends each student's
grading as data and stays the only writer of the gradebook and of ``autograded/``.

1. **Identity.** The parent computes :func:`identity` (a digest of every file of the
   installed ``robotsense`` package, of the checkout's ``nbgrader_config.py`` and of the
   ``nbgrader_config.py`` files on the Jupyter configuration path, the Python version and
   the version of every installed distribution) and runs the same function on each worker
   (``Client.run``). A worker that differs is refused: the parent prints which worker and
   what differs and sends it nothing. Every task checks the worker's identity again before
   it grades, so a worker that joined later or was restarted in another checkout is
   refused too. No worker left to grade on is an error (:class:`ClusterError`).
2. **Data in.** The parent cleans each hand-in with :func:`.intake.intake`, as a local run
   does, and sends the clean folder as a tar in bytes, the intake's notes, the course's
   ``nbgrader_config.py`` and a scratch SQLite gradebook holding only the assignment
   (:func:`.sync.clone_assignment`), as bytes.
3. **The same job as a local slot.** On the worker, :func:`grade_task` builds a scratch
   course from that data (once per run and worker) and grades the student in a job slot of
   :mod:`.autograde` with :func:`.autograde.grade_in_slot`: the worker process of nbgrader
   with :class:`.execute.GuardedExecute`, the kernel in the bubblewrap sandbox, the test
   cells in the trusted process. Each slot of a machine gets its own slot number (its
   kernel's user id), claimed with a lock file, so concurrent kernels never share a user.
   The scratch course of a killed worker is removed by the next run on that machine.
4. **Data out.** The task returns nbgrader's result, the log, the notes, the slot's scratch
   gradebook (SQLite bytes) and the autograded folder (a tar in bytes). The parent applies
   them with :func:`.autograde.apply_graded`, the code of a local run
   (:func:`.sync.copy_submission` in one transaction, then the folder renamed into place).
5. **Faults.** A worker that dies loses nothing: the scheduler gives its tasks to another
   accepted worker. For this run the scheduler's ``allowed_failures`` is lowered to
   :data:`ALLOWED_FAILURES` (and restored at the end), so a student whose task was on two
   workers that died is reported (``KilledWorker``) and not tried again. A task that fails
   on a worker for another reason (its grading process cannot start) is tried once more
   on another worker, then reported. A student who is graded but fails (time limit, an
   error of nbgrader) is reported as in a local run, not retried.

The results come back one by one as :class:`.autograde.Graded`, so ``course grade`` shows
the same progress bar and prints the same table as a local run.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import functools
import hashlib
import io
import os
import shutil
import sqlite3
import sys
import tarfile
import tempfile
import threading
import time
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .layout import CONFIG_NAME, Course, CourseError, NbgraderResult

if TYPE_CHECKING:
    from .autograde import Graded, GradeOptions, _Slot

# .autograde (nbformat, seconds to import) is imported where it is used: the scheduler
# unpickles each task and then needs this module, not the grading machinery.

#: The scheduler's ``allowed_failures`` during a run: a task may lose one worker, not two.
ALLOWED_FAILURES = 1
#: Tasks that fail on a worker without killing it (e.g. the grading process cannot start)
#: are run at most this many times.
MAX_ATTEMPTS = 2
#: Seconds to reach the scheduler.
CONNECT_TIMEOUT = 30.0
#: Seconds between two looks at the scheduler's list of workers.
POLL_SECONDS = 2.0
#: Seconds the parent waits for an accepted worker when none is left.
NO_WORKER_LIMIT = 300.0
#: Slot numbers of cluster tasks (their kernels' user ids: :func:`.sandbox.kernel_uid`): above
#: the local ``course grade --jobs N`` slots (:data:`.autograde.LOCAL_SLOTS`), one lock file
#: each in the temporary folder (:func:`.autograde.claim_slot`).
SLOT_FIRST, SLOT_COUNT = 64, 192
#: Scratch courses of a run that got no task for this many seconds are removed.
STALE_SECONDS = 3600.0
#: Differences listed per refused worker (then "and N more").
MAX_LISTED = 6


class ClusterError(CourseError):
    """The cluster cannot grade: no scheduler at the address, or no worker accepted."""


# ------------------------------------------------------------------------ identity
def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


@functools.cache
def identity() -> dict[str, str]:
    """What a worker must share with the parent: ``{label: digest or version}``.

    Labels: ``python``; ``package NAME`` (every installed distribution's version);
    ``source robotsense/PATH`` (each file of the imported ``robotsense`` package, caches
    left out); ``checkout nbgrader_config.py`` (next to ``lib/`` of an editable install);
    ``config FOLDER/nbgrader_config.py`` (the Jupyter configuration path, with the home
    folder as ``~`` and the environment as ``<env>``).
    """
    from importlib import metadata

    from jupyter_core.paths import jupyter_config_path

    import robotsense

    found = {"python": ".".join(map(str, sys.version_info[:3]))}
    for dist in metadata.distributions():
        name = (dist.metadata["Name"] or "").lower().replace("_", "-")
        if name:
            found[f"package {name}"] = dist.version
    package = Path(robotsense.__file__).resolve().parent
    for path in sorted(package.rglob("*")):
        rel = path.relative_to(package)
        if path.is_file() and "__pycache__" not in rel.parts and path.suffix != ".pyc":
            found[f"source robotsense/{rel.as_posix()}"] = _digest(path.read_bytes())
    checkout = package.parent.parent / CONFIG_NAME
    if checkout.is_file():
        found[f"checkout {CONFIG_NAME}"] = _digest(checkout.read_bytes())
    home, env = str(Path.home()), sys.prefix
    for folder in jupyter_config_path():
        path = Path(folder) / CONFIG_NAME
        if path.is_file():
            label = folder.replace(env, "<env>", 1) if folder.startswith(env) else folder
            label = label.replace(home, "~", 1) if label.startswith(home) else label
            found[f"config {label}/{CONFIG_NAME}"] = _digest(path.read_bytes())
    return found


def checked_identity() -> dict[str, str]:
    """:func:`identity`, run on a worker by the parent; also imports what grading needs
    there (nbgrader's configuration classes), so that its first student starts sooner."""
    import nbgrader.coursedir  # noqa: F401 - imported for the first task

    from . import autograde  # noqa: F401 - as well

    return identity()


def differences(mine: dict[str, str], theirs: dict[str, str]) -> list[str]:
    """What differs between the parent's identity ``mine`` and a worker's ``theirs``."""
    out = []
    for label in sorted(set(mine) | set(theirs)):
        here, there = mine.get(label), theirs.get(label)
        if here == there:
            continue
        if here is None:
            out.append(f"{label} only on the worker")
        elif there is None:
            out.append(f"{label} missing on the worker")
        elif label.startswith("package ") or label == "python":
            out.append(f"{label} {there} there, {here} here")
        else:
            out.append(f"{label} differs")
    return out


def refusal(worker: str, found: list[str]) -> str:
    """The message for a refused worker, naming it and what differs."""
    listed = "; ".join(found[:MAX_LISTED])
    if len(found) > MAX_LISTED:
        listed += f"; and {len(found) - MAX_LISTED} more"
    return (
        f"refused worker {worker}: it is not the same checkout and environment as this "
        f"one ({listed}); start it in a checkout of the same commit with the same packages"
    )


# ------------------------------------------------------------------ the worker side
@dataclass(frozen=True)
class Setup:
    """What every task of one run needs besides the student's hand-in (sent as data)."""

    run_id: str
    assignment: str
    config: bytes  # the course's nbgrader_config.py
    gradebook: bytes  # SQLite gradebook holding only the assignment
    options: dict[str, Any]  # the fields of GradeOptions


RUN_PREFIX = "course-cluster-run-"


def remove_stale_runs() -> None:
    """Delete the scratch courses of runs whose worker process is gone (it was killed)."""
    from .autograde import _remove_stale_scratch

    _remove_stale_scratch(RUN_PREFIX)


class _Run:
    """On a worker: the scratch course of one run and its job slots (one per busy thread)."""

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        remove_stale_runs()
        self.base = Path(tempfile.mkdtemp(prefix=RUN_PREFIX))
        self.base.chmod(0o711)  # the kernel's user passes through to its own folder
        (self.base / "pid").write_text(str(os.getpid()))
        root = self.base / "course"
        root.mkdir(mode=0o700)
        (root / CONFIG_NAME).write_bytes(setup.config)
        self.course = Course(root)
        from .autograde import GradeOptions

        options: dict[str, Any] = {**setup.options, "jobs": 1, "cluster": None}
        self.options = GradeOptions(**options)
        self.free: list[_Slot] = []
        self.locks: list[int] = []
        self.busy = 0
        self.used = time.monotonic()
        self.closed = False
        self.lock = threading.Lock()

    def take(self) -> _Slot:
        with self.lock:
            self.busy += 1
            self.used = time.monotonic()
            if self.free:
                return self.free.pop()
        fd = None
        try:
            from .autograde import _Slot, claim_slot

            number, fd = claim_slot(SLOT_FIRST, SLOT_COUNT, "cluster")

            slot = _Slot(self.course, self.setup.assignment, number, self.base, self.options)
            (slot.scratch / "gradebook.db").write_bytes(self.setup.gradebook)
        except BaseException:
            if fd is not None:
                os.close(fd)
            with self.lock:
                self.busy -= 1
            raise
        with self.lock:
            self.locks.append(fd)
        return slot

    def give(self, slot: _Slot) -> None:
        with self.lock:
            self.busy -= 1
            self.used = time.monotonic()
            if not self.closed:
                self.free.append(slot)
                return
        slot.stop()

    def close(self) -> None:
        with self.lock:
            self.closed = True
            slots, self.free = self.free, []
            locks, self.locks = self.locks, []
        for slot in slots:
            slot.close()
        for fd in locks:
            with contextlib.suppress(OSError):
                os.close(fd)
        shutil.rmtree(self.base, ignore_errors=True)


_RUNS: dict[str, _Run] = {}
_RUNS_LOCK = threading.Lock()


def _run_for(setup: Setup) -> _Run:
    with _RUNS_LOCK:
        stale = [
            key
            for key, run in _RUNS.items()
            if key != setup.run_id and not run.busy and time.monotonic() - run.used > STALE_SECONDS
        ]
        old = [_RUNS.pop(key) for key in stale]
        run = _RUNS.get(setup.run_id)
        if run is None:
            run = _RUNS[setup.run_id] = _Run(setup)
    for r in old:
        r.close()
    return run


def close_run(run_id: str) -> None:
    """Stop the job slots of run ``run_id`` on this worker and remove its scratch course."""
    with _RUNS_LOCK:
        run = _RUNS.pop(run_id, None)
    if run is not None:
        run.close()


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "(not on a Dask worker)"


def pack(folder: Path) -> bytes:
    """The files below ``folder`` as a gzip-compressed tar, names relative to it."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for path in sorted(folder.rglob("*")):
            tar.add(path, arcname=path.relative_to(folder).as_posix(), recursive=False)
    return buffer.getvalue()


def unpack(data: bytes, folder: Path) -> None:
    """Write the tar ``data`` of :func:`pack` into ``folder`` (made if missing)."""
    folder.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        tar.extractall(folder, filter="data")


def _sqlite_bytes(db: Path) -> bytes:
    con = sqlite3.connect(db)
    try:
        return con.serialize()
    finally:
        con.close()


def grade_task(
    setup: Setup, expected: dict[str, str], student: str, handin: bytes, notes: list[str]
) -> dict[str, Any]:
    """Grade one student on this worker (a Dask task); the result as plain data.

    Keys: ``student``, ``worker`` and either ``refused`` (what differs from ``expected``),
    ``fault`` (the grading process could not start here) or ``returncode``, ``log``,
    ``notes`` and, when nbgrader graded it, ``gradebook`` (SQLite bytes) and ``autograded``
    (the folder as a tar of :func:`pack`).
    """
    from .autograde import WorkerError, grade_in_slot

    where = _worker_address()
    found = differences(expected, identity())
    if found:
        return {"student": student, "worker": where, "refused": found}
    packed: dict[str, bytes] = {}

    def prepare(dest: Path) -> list[str]:
        unpack(handin, dest)
        return list(notes)

    def apply(db: Path, graded: Path) -> None:
        packed["gradebook"] = _sqlite_bytes(db)
        packed["autograded"] = pack(graded)

    try:
        run = _run_for(setup)
        slot = run.take()
    except (WorkerError, OSError, CourseError) as exc:
        return {"student": student, "worker": where, "fault": f"{type(exc).__name__}: {exc}"}
    try:
        graded = grade_in_slot(slot, student, prepare, apply)
    except WorkerError as exc:
        lines = str(exc).splitlines()[-15:]
        return {"student": student, "worker": where, "fault": "\n".join(lines)}
    finally:
        run.give(slot)
    return {
        "student": student,
        "worker": where,
        "returncode": graded.run.returncode,
        "log": graded.run.log,
        "notes": list(graded.notes),
        **packed,
    }


# ------------------------------------------------------------------ the parent side
def _set_allowed_failures(client, value: int | None) -> int:
    """Set the scheduler's ``allowed_failures`` (None: leave it); return the old value."""

    def swap(dask_scheduler, value):  # defined here: sent by value, the scheduler needs
        old = dask_scheduler.allowed_failures  # no robotsense
        if value is not None:
            dask_scheduler.allowed_failures = value
        return old

    return int(client.run_on_scheduler(swap, value=value))


class _Workers:
    """The scheduler's workers as the parent sees them: accepted, refused, their threads."""

    def __init__(self, client, expected: dict[str, str], say: Callable[[str], None]):
        self.client, self.expected, self.say = client, expected, say
        self.accepted: dict[str, int] = {}  # address -> threads
        self.refused: dict[str, str] = {}  # address -> message
        self.checked = 0.0

    def refresh(self, force: bool = False) -> None:
        if not force and time.monotonic() - self.checked < POLL_SECONDS:
            return
        self.checked = time.monotonic()
        info = self.client.scheduler_info(n_workers=-1).get("workers", {})
        for gone in set(self.accepted) - set(info):
            del self.accepted[gone]
        new = [a for a in info if a not in self.accepted and a not in self.refused]
        if not new:
            return
        seen = self.client.run(checked_identity, workers=new, on_error="return")
        for address in new:
            theirs = seen.get(address)
            if isinstance(theirs, dict):
                found = differences(self.expected, theirs)
            else:
                found = [f"its identity could not be read ({type(theirs).__name__}: {theirs})"]
            if found:
                self.refuse(address, found)
            else:
                self.accepted[address] = int(info[address].get("nthreads") or 1)

    def refuse(self, address: str, found: list[str]) -> None:
        self.accepted.pop(address, None)
        if address not in self.refused:
            self.refused[address] = refusal(address, found)
            self.say(self.refused[address])

    def capacity(self) -> int:
        """Tasks to keep submitted: two per thread, so no thread waits for the parent."""
        return 2 * sum(self.accepted.values())


def _connect(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise ClusterError(
            "--cluster needs dask and distributed: pip install -e '.[cluster]'"
        ) from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterError(
            f"cannot reach the Dask scheduler at {address!r} ({type(exc).__name__}: {exc}); "
            "start one with `dask scheduler` and its workers with `dask worker ADDRESS`"
        ) from None


def _setup(course: Course, assignment: str, opts: GradeOptions, run_id: str) -> Setup:
    from nbgrader.api import Gradebook

    from . import autograde
    from .sync import clone_assignment

    with tempfile.TemporaryDirectory(prefix="course-cluster-") as tmp:
        db = Path(tmp) / "gradebook.db"
        # an empty gradebook made as a local slot makes its own (if it can), else by nbgrader
        empty = getattr(autograde._Slot, "_new_gradebook", None)
        if empty is not None:
            empty(db)
        with course.gradebook() as real, Gradebook("sqlite:///" + str(db)) as gb:
            clone_assignment(real, gb, assignment)
        clone = db.read_bytes()
    config = (course.root / CONFIG_NAME).read_bytes()
    return Setup(run_id, assignment, config, clone, dataclasses.asdict(opts))


def _handin(course: Course, assignment: str, student: str) -> tuple[bytes, list[str]]:
    """The clean copy of a student's hand-in (:func:`.intake.intake`) as a tar, and notes."""
    from .intake import intake

    with tempfile.TemporaryDirectory(prefix="course-cluster-") as tmp:
        dest = Path(tmp) / assignment
        handed = course.step_path("submitted", student, assignment)
        notes = list(intake(handed, course.release_dir / assignment, dest).notes)
        return pack(dest), notes


def _apply(course: Course, assignment: str, result: dict[str, Any]) -> NbgraderResult:
    """Write a worker's result into the course (as a local run does); nbgrader's result."""
    run = NbgraderResult(result["returncode"], result["log"])
    if not run.ok:
        return run
    try:
        with tempfile.TemporaryDirectory(prefix="course-cluster-") as tmp:
            db = Path(tmp) / "gradebook.db"
            db.write_bytes(result["gradebook"])
            graded = Path(tmp) / "autograded"
            unpack(result["autograded"], graded)
            from .autograde import apply_graded

            apply_graded(course, assignment, result["student"], db, graded)
    except Exception as exc:  # noqa: BLE001 - reported for this student only
        return NbgraderResult(1, run.log + f"[course | ERROR] {type(exc).__name__}: {exc}\n")
    return run


def _failed(student: str, notes: list[str], why: str) -> Graded:
    from .autograde import Graded

    return Graded(student, NbgraderResult(1, f"[course | ERROR] {why}\n"), list(notes))


class _Class:
    """The parent's state of one class graded on the cluster: who is waiting, running, and where."""

    def __init__(self, client: Any, workers: _Workers, setup: Any, expected: Any, run_id: str):
        self.client, self.workers, self.setup = client, workers, setup
        self.expected, self.run_id = expected, run_id
        self.todo: deque[str] = deque()
        self.attempts: Counter[str] = Counter()
        self.handins: dict[str, tuple[bytes, list[str]]] = {}
        self.last: dict[str, str] = {}  # student -> the worker of its last fault
        self.running: dict[Any, str] = {}  # future -> student
        self.targets: dict[Any, set[str]] = {}  # future -> the workers it may run on

    def submit(self, student: str) -> None:
        """Send ``student`` to the accepted workers (not the last that failed it)."""
        allowed = sorted(self.workers.accepted)
        if not allowed:  # sent again once a worker is accepted
            self.todo.appendleft(student)
            return
        others = [w for w in allowed if w != self.last.get(student)]
        self.attempts[student] += 1
        future = self.client.submit(
            grade_task,
            self.setup,
            self.expected,
            student,
            *self.handins[student],
            key=f"course-grade-{student}-{self.attempts[student]}-{self.run_id}",
            pure=False,
            workers=others or allowed,
            allow_other_workers=False,
        )
        self.running[future] = student
        self.targets[future] = set(others or allowed)

    def requeue_stranded(self) -> None:
        """Students whose every allowed worker left go back to the queue (to those accepted
        since)."""
        alive = set(self.workers.accepted)
        stranded = [f for f, allowed in self.targets.items() if alive and not allowed & alive]
        for future in stranded:
            self.client.cancel([future])
            self.attempts[self.running[future]] -= 1
            self.todo.appendleft(self.running.pop(future))
            del self.targets[future]

    def fill(self, course: Course, assignment: str) -> Iterator[Graded]:
        """Submit waiting students while workers have room; yield those whose hand-in could
        not even be read."""
        while self.todo and self.workers.accepted and len(self.running) < self.workers.capacity():
            student = self.todo.popleft()
            if student not in self.handins:
                try:
                    self.handins[student] = _handin(course, assignment, student)
                except Exception as exc:  # noqa: BLE001 - reported for this student only
                    yield _failed(student, [], f"{type(exc).__name__}: {exc}")
                    continue
            self.submit(student)

    def outcome(self, future: Any, course: Course, assignment: str) -> Graded | None:
        """What a finished future means: the student's result, a failure reported, or None
        when the student is sent again (a refused worker, a fault under MAX_ATTEMPTS)."""
        from distributed.scheduler import KilledWorker

        from .autograde import Graded

        student = self.running.pop(future)
        self.targets.pop(future, None)
        notes = self.handins[student][1]
        item: Graded | None = None
        if future.status == "finished":
            result = future.result()
            if "refused" in result:
                self.workers.refuse(result["worker"], result["refused"])
                self.attempts[student] -= 1  # not this student's fault
                self.todo.appendleft(student)
            elif "fault" in result:
                self.last[student] = result["worker"]
                if self.attempts[student] < MAX_ATTEMPTS:
                    self.submit(student)
                else:
                    why = f"grading failed on {self.attempts[student]} workers: "
                    item = _failed(student, notes, why + result["fault"])
            else:
                run = _apply(course, assignment, result)
                item = Graded(student, run, list(result["notes"]))
        else:
            err = future.exception() if future.status == "error" else None
            if isinstance(err, KilledWorker):
                why = f"the workers grading this student died twice, not tried again: {err}"
                item = _failed(student, notes, why)
            elif self.attempts[student] < MAX_ATTEMPTS:
                self.submit(student)
            else:
                why = f"the task failed on the cluster: {type(err).__name__}: {err}"
                item = _failed(student, notes, why)
        future.release()
        if item is not None:
            self.handins.pop(student, None)
        return item


def _start(
    client: Any, course: Course, assignment: str, opts: GradeOptions, run_id: str, say: Any
) -> tuple[_Workers, Any, Any]:
    """``(workers, setup, expected)``: the workers checked against this checkout while the
    scratch gradebook is made (seconds: nbgrader runs alembic), or ClusterError."""
    expected = identity()
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        making = pool.submit(_setup, course, assignment, opts, run_id)
        workers = _Workers(client, expected, say)
        workers.refresh(force=True)
        setup = making.result()
    if not workers.accepted:
        listed = "; ".join(workers.refused.values()) or "the scheduler has no workers"
        raise ClusterError(f"no worker of {opts.cluster} to grade on: {listed}")
    return workers, setup, expected


def cluster_each(
    course: Course,
    assignment: str,
    students: Sequence[str],
    opts: GradeOptions,
    say: Callable[[str], None] | None = None,
) -> Iterator[Graded]:
    """Grade each student on the Dask cluster at ``opts.cluster`` (see the module docstring);
    yield each as it is done, as :func:`.autograde.autograde_each` does.

    ``say`` gets the messages on refused workers (default: standard error). Raises
    :class:`ClusterError` when the scheduler cannot be reached or no worker is accepted.
    """
    from distributed import wait

    def stderr(message: str) -> None:
        print(message, file=sys.stderr)

    say = say or stderr
    address = str(opts.cluster)
    client = _connect(address)
    run_id = uuid.uuid4().hex
    run: _Class | None = None
    old_failures: int | None = None
    try:
        workers, setup, expected = _start(client, course, assignment, opts, run_id, say)
        old_failures = _set_allowed_failures(client, None)
        _set_allowed_failures(client, min(old_failures, ALLOWED_FAILURES))
        run = _Class(client, workers, setup, expected, run_id)
        run.todo.extend(students)
        finished, alone_since = 0, None
        while finished < len(students):
            workers.refresh()
            if not workers.accepted:
                alone_since = alone_since or time.monotonic()
                if time.monotonic() - alone_since > NO_WORKER_LIMIT:
                    raise ClusterError(
                        f"no accepted worker left at {address} for {NO_WORKER_LIMIT:g} s; "
                        f"{len(students) - finished} student(s) not graded"
                    )
            else:
                alone_since = None
            run.requeue_stranded()
            for failed in run.fill(course, assignment):
                finished += 1
                yield failed
            if not run.running:
                time.sleep(POLL_SECONDS)
                continue
            try:
                with client.as_current():
                    done, _ = wait(
                        list(run.running), timeout=POLL_SECONDS, return_when="FIRST_COMPLETED"
                    )
            except TimeoutError:
                continue
            for future in done:
                item = run.outcome(future, course, assignment)
                if item is not None:
                    finished += 1
                    yield item
    finally:
        with contextlib.suppress(Exception):
            if run is not None:
                client.cancel(list(run.running))
        with contextlib.suppress(Exception):
            if old_failures is not None:
                _set_allowed_failures(client, old_failures)
        with contextlib.suppress(Exception):
            client.run(close_run, run_id, on_error="ignore")
        with contextlib.suppress(Exception):
            client.close()
