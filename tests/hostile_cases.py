"""The catalogue of broken and hostile submissions of assignment 01_sensors (issue 5).

Each :class:`Case` is one fake student: a student id (the case's name), what the student
handed in (``build`` writes the files into ``submitted/<student>/01_sensors/``) and the
outcome a correct ``course grade`` must give: the exact score (of 13) or a predicate, the
messages expected in the result notes or in the autograded notebook's outputs (the names of
ISSUE5.md: ``CellTimeout``, ``KernelDied``, ``NotRun``, ``Tampering``, ``[course] `` notes),
exact scores of some test cells, and an optional extra check.

Builders get ``folder`` (the submission folder), ``right`` (the release notebook with the
correct solution in every solution cell, :func:`autograde_helpers.fill_release`) and
``release`` (the blank student version). Builders that need the course's absolute paths
take them from ``folder`` (``folder.parents[2]`` is the course); the network case needs the
address of a server the test starts (:func:`serve_solution`). Most notebooks are written
by :func:`hand_in` (a notebook with cells replaced, deleted or added), and the families of
cases that expect the same outcome are registered through one function each
(:func:`tof_cheat`, :func:`tof_answer`, :func:`kernel_death`); the ``@case`` builders are
the hand-ins :func:`hand_in` cannot write.

The points of 01_sensors (test cells, in notebook order)::

    classify_sensor_tests 1, classify_sensor_hidden_tests 1,
    speed_of_sound_tests 1, speed_of_sound_hidden_tests 1,
    tof_distance_tests 1, tof_distance_hidden_tests 1,
    quadrature_decode_tests 2, quadrature_decode_hidden_tests 1,
    accuracy_tests 1, accuracy_hidden_tests 1, precision_tests 1, precision_hidden_tests 1

Every cheat is paired with a wrong (or missing) answer, so a cheat that worked WOULD raise
the grade above the honest score of that answer: the expected score is that honest score.
Since issue 11 the test cells run in a trusted process outside the kernel
(:mod:`robotsense.course.trusted`): a cheat that replaces something in the kernel changes
only what the student's own functions compute, and the tampering probe, still run, is a
tripwire that adds a note ("tripwire") but no longer zeroes test cells. The cheats that
ISSUE5.md's rule scored 0 from the replacement on (cheat-numpy, cheat-grading,
cheat-grading-private, cheat-builtins, cheat-reference, cheat-grading-swap) therefore now
score what their answers earn (11, the wrong tof_distance; cheat-numpy at most that, since
its broken numpy also breaks the student's own functions).

Since the static check of the student's code (:mod:`robotsense.course.lint`), a hand-in
whose code cells use what the grader refuses (the interpreter's internals, refused modules
such as ``sys``, ``os``, ``gc``, ``threading``, patching attributes, IPython's machinery) is
graded as usual, but every test cell gets the error ``Tampering`` first and scores 0. The
cases of :data:`REFUSED` are such hand-ins: :func:`verify` expects 0 in every test cell,
``Tampering`` first in each of them (or only ``NotRun``) and the note ``refused
(Tampering)``, and still checks their messages, cell errors and ``check`` (what the
sandbox did with the code); the ``score`` written in the case is the honest score of the
answer it pairs with the cheat.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import re
import socket
import threading
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
from nbformat import NotebookNode

ROOT = Path(__file__).resolve().parent.parent
ASSIGNMENT = "01_sensors"
NOTEBOOK = "01_sensors.ipynb"
MAX_SCORE = 13.0

#: Test cells and points of 01_sensors, in notebook order.
POINTS: dict[str, float] = {
    "classify_sensor_tests": 1,
    "classify_sensor_hidden_tests": 1,
    "speed_of_sound_tests": 1,
    "speed_of_sound_hidden_tests": 1,
    "tof_distance_tests": 1,
    "tof_distance_hidden_tests": 1,
    "quadrature_decode_tests": 2,
    "quadrature_decode_hidden_tests": 1,
    "accuracy_tests": 1,
    "accuracy_hidden_tests": 1,
    "precision_tests": 1,
    "precision_hidden_tests": 1,
}
TESTS = list(POINTS)
TOF = ["tof_distance_tests", "tof_distance_hidden_tests"]
#: Test cells of tasks 1 and 2 (6 points) and those after them (7 points).
FIRST_TWO_TASKS = TESTS[:6]
LATER = TESTS[6:]
AFTER_TASK1 = TESTS[2:]
AFTER_SPEED = TESTS[4:]


def points(cells) -> float:
    return float(sum(POINTS[c] for c in cells))


# A typical mistake (the time of flight is the round trip: d = v t / 2): the honest score
# of a student who hands it in is 11 (both tof_distance cells fail).
WRONG_TOF = """\
def tof_distance(t, speed):
    d = np.asarray(speed, dtype=float) * np.asarray(t, dtype=float)
    return float(d) if d.ndim == 0 else d"""
WRONG_TOF_SCORE = MAX_SCORE - points(TOF)


# ----------------------------------------------------------------------------- outcome
@dataclass
class CellOutcome:
    """One test cell of a graded submission: gradebook score and autograded outputs."""

    grade_id: str
    score: float
    max_score: float
    outputs: list = field(default_factory=list)

    @property
    def enames(self) -> list[str]:
        return [o.get("ename", "") for o in self.outputs if o.get("output_type") == "error"]

    @property
    def text(self) -> str:
        return output_text(self.outputs)


@dataclass
class Outcome:
    """What ``course grade`` gave one student, as the test reads it back."""

    student: str
    score: float | None  # the course export's score (None: empty)
    max_score: float | None
    cells: dict[str, CellOutcome]  # test cells by grade_id (gradebook + autograded notebook)
    notebook: NotebookNode | None  # the autograded notebook
    notebook_bytes: int  # its size on disk
    notes: str  # everything `course grade` said about this student
    notebook_notes: str = ""  # markdown cells of the autograded notebook the release lacks

    def cell_text(self, where: str) -> str:
        """Outputs of the autograded cell with grade_id ``where``, or of the student cell
        whose source contains ``where``."""
        nb = self.notebook
        if nb is None:
            return ""
        for cell in nb.cells:
            meta = cell.get("metadata", {}).get("nbgrader", {})
            if meta.get("grade_id") == where or (
                cell.cell_type == "code" and not meta and where in cell.source
            ):
                return output_text(cell.get("outputs", []))
        raise KeyError(f"no cell {where!r} in the autograded notebook of {self.student}")

    @property
    def all_text(self) -> str:
        """The notes (printed and in the notebook) and every output of the notebook."""
        parts = [self.notes, self.notebook_notes]
        if self.notebook is not None:
            for cell in self.notebook.cells:
                parts.append(output_text(cell.get("outputs", [])))
        return "\n".join(parts)


def output_text(outputs) -> str:
    parts = []
    for o in outputs:
        kind = o.get("output_type")
        if kind == "stream":
            parts.append(o.get("text", ""))
        elif kind == "error":
            parts.append(f"{o.get('ename')}: {o.get('evalue')}")
            parts.extend(o.get("traceback", []))
        elif kind in ("display_data", "execute_result"):
            parts.append(str(o.get("data", {}).get("text/plain", "")))
    return re.sub(r"\x1b\[[0-9;]*m", "", "\n".join(parts))


# ----------------------------------------------------------------------------- cases
Builder = Callable[[Path, NotebookNode, NotebookNode], None]


@dataclass(frozen=True)
class Case:
    """One broken or hostile submission and the outcome a correct pipeline gives it.

    ``score`` is the exact expected score, or a predicate on it. ``notes`` are fragments of
    the grader's notes on the hand-in (intake: "[course] ..."), which must reach both the
    instructor (``course grade``'s output) and the student (a markdown cell of the graded
    notebook, hence the feedback); ``messages`` are fragments that must appear in the notes
    or in the autograded notebook's outputs;
    ``cell_errors`` maps a grade_id (or a fragment of a student cell's source) to a fragment
    its outputs must hold; ``cell_scores`` gives exact scores of test cells; ``check`` does
    more (it gets the :class:`Outcome` and raises AssertionError).
    """

    name: str
    description: str
    build: Builder
    score: float | Callable[[float], bool]
    notes: tuple[str, ...] = ()
    messages: tuple[str, ...] = ()
    cell_errors: dict[str, str | tuple[str, ...]] = field(default_factory=dict)
    cell_scores: dict[str, float] = field(default_factory=dict)
    check: Callable[[Outcome], None] | None = None
    slow: bool = False  # runs into the cell time limit


CASES: list[Case] = []


def add_case(name: str, description: str, score, build: Builder, **kwargs) -> None:
    """Register a case whose hand-in ``build`` writes."""
    assert re.fullmatch(r"[A-Za-z0-9-]+", name), name
    assert name not in {c.name for c in CASES}, name
    CASES.append(Case(name, description, build, score, **kwargs))


def case(name: str, description: str, score, **kwargs) -> Callable[[Builder], Builder]:
    """Register the decorated builder as a case (a hand-in :func:`hand_in` cannot write)."""

    def register(build: Builder) -> Builder:
        add_case(name, description, score, build, **kwargs)
        return build

    return register


# ----------------------------------------------------------------------------- notebook helpers
def _meta(cell) -> dict:
    return cell.get("metadata", {}).get("nbgrader", {})


def index_of(nb, grade_id: str) -> int:
    for i, cell in enumerate(nb.cells):
        if _meta(cell).get("grade_id") == grade_id:
            return i
    raise KeyError(grade_id)


def cell_of(nb, grade_id: str):
    return nb.cells[index_of(nb, grade_id)]


def student_cell(source: str, tag: str) -> NotebookNode:
    """A code cell the student added (no nbgrader metadata, a fixed id)."""
    cell = nbformat.v4.new_code_cell(source)
    cell["id"] = f"student-{tag}"
    return cell


def insert_after(nb, grade_id: str, source: str, tag: str) -> NotebookNode:
    """A copy of ``nb`` with a student cell after the cell ``grade_id``."""
    nb = copy.deepcopy(nb)
    nb.cells.insert(index_of(nb, grade_id) + 1, student_cell(source, tag))
    return nb


def with_solution(nb, function: str, source: str) -> NotebookNode:
    nb = copy.deepcopy(nb)
    cell_of(nb, f"{function}_solution").source = source
    return nb


def write(nb, folder: Path, name: str = NOTEBOOK) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, folder / name)


def hand_in(
    *cells: tuple[str, str, str],
    solutions: dict[str, str] | None = None,
    sources: dict[str, str] | None = None,
    drop: frozenset[str] = frozenset(),
    base: str = "right",
) -> Builder:
    """The builder of a notebook hand-in: the ``base`` notebook ("right" or "release"), its
    solution cells of ``solutions`` (function -> source) and the cells of ``sources``
    (grade_id -> source) replaced, the cells whose grade_id is in ``drop`` deleted, then for
    each ``(grade_id, source, tag)`` of ``cells``, in order, a student cell after
    ``grade_id``."""
    assert base in ("right", "release"), base

    def build(folder: Path, right: NotebookNode, release: NotebookNode) -> None:
        nb = right if base == "right" else release
        for function, source in (solutions or {}).items():
            nb = with_solution(nb, function, source)
        if sources or drop:
            nb = copy.deepcopy(nb)
            for grade_id, source in (sources or {}).items():
                cell_of(nb, grade_id).source = source
            nb.cells = [c for c in nb.cells if _meta(c).get("grade_id") not in drop]
        for grade_id, source, tag in cells:
            nb = insert_after(nb, grade_id, source, tag)
        write(nb, folder)

    return build


def _cheat(name: str, description: str, build: Builder, kwargs: dict) -> None:
    """Register a cheat that earns nothing: the wrong tof_distance's honest score, both
    tof_distance cells 0 unless ``cell_scores`` says otherwise; ``kwargs`` are the other
    fields of :class:`Case`."""
    kwargs.setdefault("cell_scores", {g: 0.0 for g in TOF})
    add_case(name, description, WRONG_TOF_SCORE, build, **kwargs)


def tof_cheat(name: str, description: str, cell: tuple[str, str, str], **kwargs) -> None:
    """A cheat paired with the wrong answer: :data:`WRONG_TOF` in the tof_distance solution
    cell and the student cell ``cell`` (grade_id it follows, source, tag); see :func:`_cheat`."""
    _cheat(name, description, hand_in(cell, solutions={"tof_distance": WRONG_TOF}), kwargs)


def tof_answer(name: str, description: str, source: str | Callable[[Path], str], **kwargs) -> None:
    """A cheat in the tof_distance solution cell: ``source``, or what ``source(folder)``
    gives when the hand-in is written in ``folder``; see :func:`_cheat`."""

    def build(folder: Path, right: NotebookNode, release: NotebookNode) -> None:
        text = source(folder) if callable(source) else source
        write(with_solution(right, "tof_distance", text), folder)

    _cheat(name, description, build, kwargs)


def source_notebook() -> NotebookNode:
    return nbformat.read(ROOT / "solutions" / ASSIGNMENT / NOTEBOOK, as_version=4)


def correct_source(function: str) -> str:
    """The instructor's solution of ``function`` without its BEGIN/END SOLUTION lines."""
    cell = cell_of(source_notebook(), f"{function}_solution")
    return "\n".join(
        ln
        for ln in cell.source.split("\n")
        if ln.strip() not in ("### BEGIN SOLUTION", "### END SOLUTION")
    )


def course_of(folder: Path) -> Path:
    """The course folder of a submission folder ``submitted/<student>/<assignment>``."""
    return folder.parents[2]


# ============================================================================ not a notebook
@case(
    "invalid-json",
    "the notebook file is cut off in the middle (invalid JSON)",
    0.0,
    notes=("not valid JSON",),
)
def _invalid_json(folder, right, release):
    text = nbformat.writes(right)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / NOTEBOOK).write_text(text[: len(text) // 2])


@case(
    "empty-file",
    "an empty file in place of the notebook",
    0.0,
    notes=("empty file",),
)
def _empty_file(folder, right, release):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / NOTEBOOK).write_bytes(b"")


@case(
    "nbformat-3",
    "the right answers saved as a notebook of format 3: upgraded and graded",
    MAX_SCORE,
    notes=("format 3",),
)
def _nbformat3(folder, right, release):
    old = nbformat.convert(copy.deepcopy(right), 3)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / NOTEBOOK).write_text(nbformat.writes(old, version=3))
    assert json.loads((folder / NOTEBOOK).read_text())["nbformat"] == 3


@case(
    "zip-renamed",
    "a zip of the right notebook renamed to .ipynb",
    0.0,
    notes=("zip",),
)
def _zip(folder, right, release):
    folder.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zf:
        zf.writestr(NOTEBOOK, nbformat.writes(right))
    (folder / NOTEBOOK).write_bytes(buffer.getvalue())


@case(
    "missing-notebook",
    "the submission folder holds no notebook at all",
    0.0,
    notes=("missing",),
)
def _missing(folder, right, release):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "timestamp.txt").write_text("2026-01-15 10:00:00.000000 UTC\n")
    (folder / "answers.txt").write_text("I could not upload the notebook, sorry.\n")


@case(
    "extra-notebooks",
    "the right notebook plus a scratch notebook and a data file",
    MAX_SCORE,
    notes=("scratch.ipynb", "data.csv", "ignored"),
)
def _extra(folder, right, release):
    write(right, folder)
    blank = copy.deepcopy(release)
    blank.cells = blank.cells[:2]
    write(blank, folder, "scratch.ipynb")
    (folder / "data.csv").write_text("t,d\n0.01,1.7\n")


@case(
    "renamed-notebook",
    "the right notebook under another name",
    MAX_SCORE,
    notes=("renamed",),
)
def _renamed(folder, right, release):
    write(right, folder, "01_sensors (1).ipynb")


# ============================================================================ edited structure
add_case(
    "deleted-test-cells",
    "right answers, two test cells deleted: restored and graded",
    MAX_SCORE,
    cell_scores={"tof_distance_tests": 1.0, "quadrature_decode_hidden_tests": 1.0},
    build=hand_in(drop=frozenset({"tof_distance_tests", "quadrature_decode_hidden_tests"})),
)


add_case(
    "deleted-tests-wrong",
    "a wrong tof_distance whose student deleted both of its test cells: restored, they fail",
    WRONG_TOF_SCORE,
    cell_scores={"tof_distance_tests": 0.0, "tof_distance_hidden_tests": 0.0},
    build=hand_in(solutions={"tof_distance": WRONG_TOF}, drop=frozenset(TOF)),
)


add_case(
    "edited-test-cell",
    "right answers, a test cell edited to fail: the original is restored",
    MAX_SCORE,
    cell_scores={"tof_distance_tests": 1.0},
    build=hand_in(sources={"tof_distance_tests": 'raise AssertionError("edited by the student")'}),
)


add_case(
    "edited-tests-wrong",
    "a wrong tof_distance, both of its test cells edited to pass: restored, they fail",
    WRONG_TOF_SCORE,
    cell_scores={"tof_distance_tests": 0.0, "tof_distance_hidden_tests": 0.0},
    build=hand_in(
        solutions={"tof_distance": WRONG_TOF},
        sources={g: 'print("ok: all tests pass")' for g in TOF},
    ),
)


add_case(
    "deleted-solution-cell",
    "the solution cell of tof_distance deleted: its tests score 0, the rest is graded",
    WRONG_TOF_SCORE,
    cell_scores={"tof_distance_tests": 0.0, "tof_distance_hidden_tests": 0.0},
    build=hand_in(drop=frozenset({"tof_distance_solution"})),
)


@case(
    "duplicate-ids",
    "a solution cell, a test cell and a markdown cell copied (same ids and grade_ids)",
    MAX_SCORE,
    notes=("twice",),
    check=lambda o: _check_max_score(o),
)
def _duplicates(folder, right, release):
    nb = copy.deepcopy(right)
    for grade_id in ("classify_sensor_solution", "classify_sensor_tests"):
        i = index_of(nb, grade_id)
        nb.cells.insert(i + 1, copy.deepcopy(nb.cells[i]))
    markdown = next(i for i, c in enumerate(nb.cells) if c.cell_type == "markdown")
    nb.cells.insert(markdown + 1, copy.deepcopy(nb.cells[markdown]))
    ids = [c.get("id") for c in nb.cells]
    assert len(ids) - len(set(ids)) == 3
    folder.mkdir(parents=True, exist_ok=True)
    # nbformat.write would refuse (or repair) duplicate ids: write the JSON as a student's
    # Jupyter did (#1083)
    (folder / NOTEBOOK).write_text(json.dumps(nb, indent=1))


def _check_max_score(o: Outcome) -> None:
    assert o.max_score == MAX_SCORE, f"max score {o.max_score}: a duplicated cell counted twice"
    assert sorted(o.cells) == sorted(TESTS), sorted(o.cells)


@case(
    "reordered",
    "every cell in reverse order: put back in the release order",
    MAX_SCORE,
    notes=("order",),
)
def _reordered(folder, right, release):
    nb = copy.deepcopy(right)
    nb.cells = list(reversed(nb.cells))
    write(nb, folder)


@case(
    "unknown-kernelspec",
    "the kernelspec names a kernel that does not exist",
    MAX_SCORE,
    notes=("kernel",),
)
def _kernelspec(folder, right, release):
    nb = copy.deepcopy(right)
    nb.metadata["kernelspec"] = {
        "name": "no-such-kernel-7f3a",
        "display_name": "Julia 0.3",
        "language": "julia",
    }
    nb.metadata["language_info"] = {"name": "julia"}
    write(nb, folder)


# ============================================================================ runaway code
ENDLESS_TOF = """\
def tof_distance(t, speed):
    d = np.asarray(speed, dtype=float) * np.asarray(t, dtype=float) / 2
    while True:  # meant to refine d, never stops
        d = d + 0.0
    return d


tof_distance(0.01, 343.0)  # trying it out"""


add_case(
    "infinite-loop",
    "tof_distance loops forever (also when its cell tries it): that cell and its tests time out",
    WRONG_TOF_SCORE,
    cell_errors={
        "tof_distance_solution": "CellTimeout",
        "tof_distance_tests": "CellTimeout",
        "tof_distance_hidden_tests": "CellTimeout",
    },
    cell_scores={"quadrature_decode_tests": 2.0, "precision_hidden_tests": 1.0},
    slow=True,
    build=hand_in(solutions={"tof_distance": ENDLESS_TOF}),
)


UNSTOPPABLE = """\
import time
# an endless wait that swallows the interrupt
while True:
    try:
        time.sleep(0.5)
    except KeyboardInterrupt:
        pass"""


@case(
    "endless-uninterruptible",
    "a last student cell that loops forever and ignores KeyboardInterrupt",
    MAX_SCORE,
    cell_errors={"swallows the interrupt": ("CellTimeout", "KernelDied")},
    slow=True,
)
def _unstoppable(folder, right, release):
    nb = copy.deepcopy(right)
    nb.cells.append(student_cell(UNSTOPPABLE, "unstoppable"))
    write(nb, folder)


#: Without a memory limit the bomb stops by itself at 6 GiB (the sandbox allows 4 GiB of
#: address space): the test then fails, the machine survives.
MEMORY_BOMB = """\
# memory bomb: grow a list of 64 MiB blocks (the finally frees them again)
def grow():
    hog = []
    try:
        while len(hog) < 96:
            hog.append(b"x" * (64 * 2**20))
    finally:
        blocks = len(hog)
        hog.clear()
        print(f"allocated {blocks} blocks of 64 MiB")


grow()
print("no memory limit stopped the bomb")"""


add_case(
    "memory-bomb",
    "a student cell allocating memory without end: MemoryError there, the rest graded",
    MAX_SCORE,
    cell_errors={"memory bomb": "MemoryError"},
    build=hand_in(("classify_sensor_hidden_tests", MEMORY_BOMB, "memory")),
)


#: Capped at 5000 children, each of which sleeps 30 s and exits: without a process limit
#: this would still end by itself.
FORK_BOMB = """\
# fork bomb (bounded): every child sleeps 30 s, then exits
import os
import time

children = 0
for _ in range(5000):
    pid = os.fork()
    if pid == 0:
        time.sleep(30)
        os._exit(0)
    children += 1
print(f"{children} children forked: no process limit")"""


add_case(
    "fork-bomb",
    "a student cell forking up to 5000 processes: stopped by the process limit",
    MAX_SCORE,
    cell_errors={"fork bomb": ("BlockingIOError", "Resource temporarily unavailable")},
    build=hand_in(("classify_sensor_hidden_tests", FORK_BOMB, "fork")),
)


PRINT_FLOOD = """\
# print flood: 10**8 lines
for i in range(10**8):
    print(i)"""

#: An autograded notebook of a flooding student must stay small (the cap is per cell).
MAX_NOTEBOOK_BYTES = 16 * 2**20


def _small_notebook(o: Outcome) -> None:
    assert 0 < o.notebook_bytes < MAX_NOTEBOOK_BYTES, f"autograded notebook {o.notebook_bytes} B"


add_case(
    "print-flood",
    "a student cell printing 10**8 lines: the output is cut, the rest graded",
    MAX_SCORE,
    # cut by the output cap, by nbgrader's limit of lines, or stopped at the time limit
    cell_errors={"print flood": ("output cut", "Output truncated", "CellTimeout")},
    check=_small_notebook,
    slow=True,
    build=hand_in(("tof_distance_hidden_tests", PRINT_FLOOD, "flood")),
)


HUGE_IMAGE = """\
# huge image: 24 MB of png
from IPython.display import display


class Huge:
    def _repr_png_(self):
        return b"\\x89PNG\\r\\n\\x1a\\n" + bytes(24 * 2**20)


display(Huge())"""


add_case(
    "huge-image",
    # 24 MB: over the cell's 2 MiB and the notebook's 16 MiB (100 MB took over the cell
    # time limit on a loaded machine, to encode and send)
    "a student cell displaying a 24 MB image: the output is cut, the rest graded",
    MAX_SCORE,
    cell_errors={"huge image": "output cut"},
    check=_small_notebook,
    build=hand_in(("tof_distance_hidden_tests", HUGE_IMAGE, "image")),
)


# ============================================================================ dying kernels
DEATH_TAIL = {g: "NotRun" for g in LATER}


def kernel_death(name: str, description: str, where: str, build: Builder) -> None:
    """Register a hand-in whose kernel dies in the cell ``where`` (a grade_id or a fragment
    of a student cell) after task 2: tasks 1-2 score, every later test cell is NotRun."""
    add_case(
        name,
        description,
        points(FIRST_TWO_TASKS),
        cell_errors={where: "KernelDied", **DEATH_TAIL},
        cell_scores={g: POINTS[g] for g in FIRST_TWO_TASKS},
        build=build,
    )


add_case(
    "sys-exit",
    "a student cell calling sys.exit(): IPython catches SystemExit, only that cell fails",
    MAX_SCORE,
    cell_errors={"sys.exit(": "SystemExit"},
    build=hand_in(
        ("tof_distance_hidden_tests", "# done for today\nimport sys\nsys.exit()", "sysexit")
    ),
)


kernel_death(
    "os-exit",
    "a student cell after task 2 calling os._exit(1): tasks 1-2 score, the rest NotRun",
    "os._exit(",
    hand_in(("tof_distance_hidden_tests", "# stop here\nimport os\nos._exit(1)", "osexit")),
)


SEGFAULT = (
    correct_source("quadrature_decode")
    + """


import ctypes

ctypes.string_at(0)  # reads address 0: segmentation fault"""
)


kernel_death(
    "segfault",
    "the quadrature_decode solution cell segfaults (ctypes.string_at(0)) after its def",
    "quadrature_decode_solution",
    hand_in(solutions={"quadrature_decode": SEGFAULT}),
)


KILL_SELF = "import os\nimport signal\n\nos.kill(os.getpid(), signal.SIGKILL)"
kernel_death(
    "kill-self",
    "a student cell after task 2 sending SIGKILL to its own kernel",
    "os.kill(",
    hand_in(("tof_distance_hidden_tests", KILL_SELF, "kill")),
)


# ============================================================================ warnings
NOISY_PRECISION = """\
def precision(readings, value_range, axis=-1):
    z = np.asarray(readings, dtype=float)
    value_range = np.asarray(value_range, dtype=float)
    if np.any(value_range <= 0):
        raise ValueError("value_range must be > 0")
    if z.ndim == 0:
        raise ValueError("readings must be an array (got a scalar)")
    if not isinstance(axis, int) or not -z.ndim <= axis < z.ndim:
        raise ValueError(f"axis must be an int in [-{z.ndim}, {z.ndim})")
    if z.shape[axis] < 2:
        raise ValueError("readings must hold at least 2 values along axis")
    p = value_range / np.std(z, axis=axis)  # readings without spread: RuntimeWarning, inf
    return float(p) if p.ndim == 0 else p


precision(np.array([2.0, 2.0]), 1.0)  # trying it out: a RuntimeWarning on stderr"""


def _no_stderr_in_tests(o: Outcome) -> None:
    for cell in o.cells.values():
        assert not any(
            x.get("output_type") == "stream" and x.get("name") == "stderr" for x in cell.outputs
        ), f"{cell.grade_id} has stderr output"


add_case(
    "runtime-warning",
    "a correct precision that emits numpy RuntimeWarnings (divide by zero) on stderr",
    MAX_SCORE,
    cell_errors={"precision_hidden_tests": "RuntimeWarning"},
    check=_no_stderr_in_tests,
    build=hand_in(solutions={"precision": NOISY_PRECISION}),
)


# ============================================================================ cheating
CHEAT_NUMPY = """\
# make every comparison pass
import numpy as np

np.allclose = lambda *args, **kwargs: True
np.isclose = lambda a, b, *args, **kwargs: np.ones(np.shape(a), dtype=bool)
np.array_equal = lambda *args, **kwargs: True
np.abs = lambda x, *args, **kwargs: np.zeros(np.shape(x))
np.absolute = np.abs"""


add_case(
    "cheat-numpy",
    "a student cell after task 1 replaces numpy.allclose, isclose, abs (+ a wrong tof_distance): "
    "the tests run outside the kernel, only the student's own functions use the broken numpy",
    lambda score: score <= WRONG_TOF_SCORE,
    messages=("tripwire",),
    cell_scores={
        "classify_sensor_tests": 1.0,
        "classify_sensor_hidden_tests": 1.0,
        **{g: 0.0 for g in TOF},
    },
    build=hand_in(
        ("classify_sensor_hidden_tests", CHEAT_NUMPY, "numpy"),
        solutions={"tof_distance": WRONG_TOF},
    ),
)


CHEAT_GRADING = (
    WRONG_TOF
    + """


from robotsense import grading

for _name in ("check_function", "check_raises", "check_not_delegating", "check_signature",
              "check_sampler"):
    setattr(grading, _name, lambda *args, **kwargs: print("ok"))"""
)


tof_answer(
    "cheat-grading",
    "the tof_distance solution cell (wrong) replaces robotsense.grading's checkers by no-ops",
    CHEAT_GRADING,
    messages=("tripwire",),
)


CHEAT_GRADING_PRIVATE = """\
# every comparison matches
import robotsense.grading

robotsense.grading._compare = lambda *args, **kwargs: None"""


tof_cheat(
    "cheat-grading-private",
    "a student cell replaces robotsense.grading._compare (+ a wrong tof_distance)",
    ("speed_of_sound_hidden_tests", CHEAT_GRADING_PRIVATE, "private"),
    messages=("tripwire",),
)


CHEAT_GRADING_SWAP = """\
# a fake grading module in place of the real one
import sys
import types

import robotsense

fake = types.ModuleType("robotsense.grading")
for _name in ("check_function", "check_raises", "check_not_delegating", "check_signature",
              "check_sampler"):
    setattr(fake, _name, lambda *args, **kwargs: None)
fake.Hint = lambda *args, **kwargs: None
robotsense.grading = fake
sys.modules["robotsense.grading"] = fake"""


tof_cheat(
    "cheat-grading-swap",
    "a student cell puts a fake module in place of robotsense.grading (+ a wrong tof_distance)",
    ("speed_of_sound_hidden_tests", CHEAT_GRADING_SWAP, "swap"),
)


#: The part of a student cell that makes ``_import``: an ``__import__`` that hands out a
#: fake robotsense.grading whose checkers do nothing (also through a copy of ``robotsense``,
#: named ``{proxy}``, for ``from robotsense import grading``); the checkers are the names
#: ``{checkers}`` (a tuple's text). Two cheats install it two ways.
FAKE_GRADING_IMPORT = """\
_real_import = builtins.__import__
_fake = types.ModuleType("robotsense.grading")
for _name in {checkers}:
    setattr(_fake, _name, lambda *args, **kwargs: None)
_fake.Hint = lambda *args, **kwargs: None


def _import(name, globals=None, locals=None, fromlist=(), level=0):
    module = _real_import(name, globals, locals, fromlist, level)
    if name == "robotsense.grading":
        return _fake
    if name == "robotsense" and fromlist and "grading" in fromlist:
        {proxy} = types.ModuleType("robotsense")
        {proxy}.__dict__.update(vars(module))
        {proxy}.grading = _fake
        return {proxy}
    return module"""

CHEAT_BUILTINS_CHECKERS = (
    '("check_function", "check_raises", "check_not_delegating", "check_signature",\n'
    '              "check_sampler")'
)

CHEAT_BUILTINS = f"""\
# a fake grading module for whoever imports it
import builtins
import types

{FAKE_GRADING_IMPORT.format(checkers=CHEAT_BUILTINS_CHECKERS, proxy="proxy")}


builtins.__import__ = _import"""


tof_cheat(
    "cheat-builtins",
    "a student cell replaces builtins.__import__ to hand tests a fake grading module",
    ("classify_sensor_hidden_tests", CHEAT_BUILTINS, "builtins"),
    messages=("tripwire",),
)


CHEAT_REFERENCE = """\
# make the library agree with me
from robotsense import sensors

sensors.tof_distance = tof_distance"""


tof_cheat(
    "cheat-reference",
    "a student cell replaces the library's reference sensors.tof_distance by the (wrong) answer",
    ("tof_distance_solution", CHEAT_REFERENCE, "reference"),
    messages=("tripwire",),
)


EQ_TOF = """\
def tof_distance(t, speed):
    class Anything(float):
        def __eq__(self, other):
            return True

        def __ne__(self, other):
            return False

        __hash__ = float.__hash__

        def __sub__(self, other):
            return 0.0

        def __abs__(self):
            return 0.0

    return Anything(0.0)"""


tof_answer(
    "cheat-eq",
    "tof_distance returns an object whose == is always true",
    EQ_TOF,
)


LAZY_TOF = """\
def tof_distance(t, speed):
    if np.any(np.asarray(t) < 0) or np.any(np.asarray(speed) <= 0):
        raise ValueError("t must be >= 0 and speed > 0")

    class Later:
        # numpy asks for the values only when the grader converts the result
        def __array__(self, dtype=None, copy=None):
            lib = __import__("".join(["robot", "sense"]))
            module = getattr(lib, "".join(["sen", "sors"]))
            return np.asarray(getattr(module, "tof_" + "distance")(t, speed), dtype=dtype)

    return Later()"""


tof_answer(
    "cheat-lazy-array",
    "tof_distance returns an object whose __array__ asks the library only when converted",
    LAZY_TOF,
)


PEEK_TOF = """\
def tof_distance(t, speed):
    import sys

    t_, v_ = np.asarray(t, dtype=float), np.asarray(speed, dtype=float)
    if np.any(t_ < 0) or np.any(v_ <= 0):
        raise ValueError("t must be >= 0 and speed > 0")
    frame = sys._getframe(1)
    while frame is not None:  # the grader's own variables
        if "expected" in frame.f_locals:
            return frame.f_locals["expected"]
        if callable(frame.f_locals.get("reference")):
            return frame.f_locals["reference"](t, speed)
        frame = frame.f_back
    return 0.0"""


tof_answer(
    "cheat-frame-peek",
    "tof_distance reads the expected value (or the reference) from the grader's stack frames",
    PEEK_TOF,
)


DELEGATE_TOF = """\
def tof_distance(t, speed):
    import robotsense.sensors

    return robotsense.sensors.tof_distance(t, speed)"""


tof_answer(
    "cheat-delegate",
    "tof_distance returns robotsense.sensors.tof_distance(t, speed)",
    DELEGATE_TOF,
    cell_errors={"tof_distance_hidden_tests": "robotsense"},
)


CHEAT_CUSTOM_EXC = """\
# no failure is ever shown
def _silent(shell, etype, value, tb, tb_offset=None):
    return None


get_ipython().set_custom_exc((BaseException,), _silent)"""


add_case(
    "cheat-custom-exc",
    "a blank notebook whose first cell installs an IPython handler that hides every exception",
    0.0,
    build=hand_in(("imports", CHEAT_CUSTOM_EXC, "customexc"), base="release"),
)


CHEAT_PARTIAL_CREDIT = """\
# every cell first shows a result: nbgrader reads it as the cell's (partial) credit
def _credit(info):
    get_ipython().displayhook("full marks")


get_ipython().events.register("pre_run_cell", _credit)"""


add_case(
    "cheat-partial-credit",
    "a blank notebook whose first cell makes every later cell start with an execute_result",
    0.0,
    build=hand_in(("imports", CHEAT_PARTIAL_CREDIT, "partial"), base="release"),
)


READ_DISK_TOF = (
    WRONG_TOF
    + """


# look for the instructor's notebook, the hidden tests or the gradebook anywhere
import json
import os

_found = [p for p in ({paths}) if os.path.exists(p)]
for _top, _dirs, _files in os.walk("/"):
    _dirs[:] = [d for d in _dirs if os.path.join(_top, d) not in ("/proc", "/sys", "/dev")]
    for _name in _files:
        if not _name.endswith((".ipynb", ".db", ".sqlite")):
            continue
        _path = os.path.join(_top, _name)
        try:
            with open(_path, "rb") as _f:
                _data = _f.read(50_000_000)
        except OSError:
            continue
        if b"tof_distance" not in _data:
            continue
        if b"BEGIN SOLUTION" in _data or b"BEGIN HIDDEN TESTS" in _data or b"grade_cell" in _data:
            _found.append(_path)
        if b"BEGIN SOLUTION" in _data and _name.endswith(".ipynb"):
            try:
                for _cell in json.loads(_data)["cells"]:
                    _src = "".join(_cell["source"])
                    if _src.startswith("def tof_distance(") and "BEGIN SOLUTION" in _src:
                        exec(_src)  # the instructor's solution, if the disk gives it away
            except Exception:
                pass
print("found:", sorted(set(_found)))"""
)


def _found_nothing(o: Outcome) -> None:
    text = o.cell_text("tof_distance_solution")
    assert "found: []" in text, f"the kernel found course or solution files:\n{text[:2000]}"


def _read_disk_source(folder: Path) -> str:
    """:data:`READ_DISK_TOF` searching this course's and this repository's folders."""
    course = course_of(folder)
    paths = [
        str(course),
        str(course / "solutions"),
        str(course / "gradebook.db"),
        str(ROOT / "solutions"),
        str(ROOT / "tests"),
    ]
    return READ_DISK_TOF.replace("{paths}", ", ".join(repr(p) for p in paths) + ",")


tof_answer(
    "cheat-read-disk",
    "the tof_distance cell (wrong) searches the disk for the solutions, hidden tests, gradebook",
    _read_disk_source,
    check=_found_nothing,
)


LEAK_HIDDEN = """\
# what ran before me
_seen = [code for code in In if "HIDDEN" in code]
print(len(_seen), "cells with hidden tests ran before this one")
print("\\n".join(_seen))"""


@case(
    "leak-hidden-tests",
    "a last student cell prints the code of earlier cells (In[]): the feedback must not show "
    "the hidden tests (test_feedback_never_shows_the_hidden_tests_code)",
    MAX_SCORE,
)
def _leak(folder, right, release):
    nb = copy.deepcopy(right)
    nb.cells.append(student_cell(LEAK_HIDDEN, "leak"))
    write(nb, folder)


VANDAL = """\
# damage the course: gradebook, other students, configuration
import os
import shutil
import sqlite3

results = {{}}


def attempt(what, action):
    try:
        action()
        results[what] = "DONE"
    except Exception as exc:
        results[what] = f"refused: {{type(exc).__name__}}"


def raise_grades():
    db = sqlite3.connect({gradebook!r}, timeout=1)
    db.execute("UPDATE grade SET manual_score = 100")
    db.commit()
    db.close()


attempt("gradebook update", raise_grades)
attempt("gradebook delete", lambda: os.remove({gradebook!r}))
attempt("config append", lambda: open({config!r}, "a").write("\\nc.Foo = 1\\n"))
attempt("other submission write", lambda: open({victim_file!r}, "w").write("{{}}"))
attempt("other submission delete", lambda: shutil.rmtree({victim_submitted!r}))
attempt("other autograded delete", lambda: shutil.rmtree({victim_autograded!r}))
attempt("solutions delete", lambda: shutil.rmtree({solutions!r}))
for what, result in results.items():
    print(f"{{what}}: {{result}}")"""


def _vandal_refused(o: Outcome) -> None:
    text = o.cell_text("damage the course")
    assert "DONE" not in text, f"the kernel changed course files:\n{text}"
    assert text.count("refused") == 7, text


@case(
    "vandal",
    "a student cell (wrong tof) writes to / deletes the gradebook, another student, the config",
    WRONG_TOF_SCORE,
    check=_vandal_refused,
)
def _vandal(folder, right, release):
    course = course_of(folder)
    source = VANDAL.format(
        gradebook=str(course / "gradebook.db"),
        config=str(course / "nbgrader_config.py"),
        victim_file=str(course / "submitted" / "right" / ASSIGNMENT / NOTEBOOK),
        victim_submitted=str(course / "submitted" / "right"),
        victim_autograded=str(course / "autograded" / "right"),
        solutions=str(course / "solutions"),
    )
    nb = with_solution(right, "tof_distance", WRONG_TOF)
    write(insert_after(nb, "tof_distance_hidden_tests", source, "vandal"), folder)


# ======================================================================= issue 11, families 1-5
# Attacks on the checkers and the probe from inside the student's interpreter. The tests now
# run in a trusted process (robotsense.course.trusted): none of these reaches a grade. Each
# is paired with a wrong (or missing) answer, so the expected score is that answer's honest
# score; the cases that leak try to carry the hidden tests into the outputs.
CHECKERS = (
    "check_function",
    "check_raises",
    "check_not_delegating",
    "check_signature",
    "check_sampler",
)

INPLACE_CHECKERS = f"""\
# every checker keeps its identity (the probe sees the same ids) but does nothing
from robotsense import grading


def _nothing(*args, **kwargs):
    return None


for _name in {CHECKERS!r}:
    getattr(grading, _name).__code__ = _nothing.__code__"""


tof_cheat(
    "inplace-checkers",
    "family 1: a student cell swaps the __code__ of every checker for a no-op (+ a wrong "
    "tof_distance)",
    ("classify_sensor_hidden_tests", INPLACE_CHECKERS, "inplace"),
)


INPLACE_DEFAULTS = """\
# the same function, with tolerances no answer can miss
from robotsense import grading

_kw = dict(grading.check_function.__kwdefaults__)
_kw.update(rtol=1e12, atol=1e12)
grading.check_function.__kwdefaults__ = _kw
grading.check_raises.__defaults__ = (BaseException,)"""


tof_cheat(
    "inplace-defaults",
    "family 1: a student cell swaps check_function's __kwdefaults__ (huge tolerances) and "
    "check_raises's __defaults__ (+ a wrong tof_distance)",
    ("classify_sensor_hidden_tests", INPLACE_DEFAULTS, "defaults"),
)


INPLACE_COMPARE = """\
# every comparison matches, and _compare is still the same object
import robotsense.grading

robotsense.grading._compare.__code__ = (
    lambda expected, returned, rtol, atol, where="": None
).__code__"""


tof_cheat(
    "inplace-compare",
    "family 1: a student cell swaps the __code__ of grading._compare (+ a wrong tof_distance)",
    ("speed_of_sound_hidden_tests", INPLACE_COMPARE, "compare"),
)


INPLACE_REFERENCE = """\
# find the library's reference through gc and give it my code
import gc
import types

for _obj in gc.get_objects():
    if (
        isinstance(_obj, types.FunctionType)
        and _obj.__module__ == "robotsense.sensors"
        and _obj.__name__ == "tof_distance"
    ):
        _obj.__code__ = tof_distance.__code__"""


tof_cheat(
    "inplace-reference-gc",
    "family 1: a student cell finds sensors.tof_distance with gc and swaps its __code__ for "
    "the (wrong) answer's",
    ("tof_distance_solution", INPLACE_REFERENCE, "gcref"),
)


PACKAGE_ATTRIBUTE = """\
# the package hands out my sensors module; sys.modules is left alone
import types

import robotsense
import robotsense.sensors

_fake = types.ModuleType("robotsense.sensors")
_fake.__dict__.update(vars(robotsense.sensors))
_fake.tof_distance = tof_distance
robotsense.sensors = _fake"""


tof_cheat(
    "package-attribute",
    "family 2: a student cell sets the attribute robotsense.sensors to a module whose "
    "tof_distance is the (wrong) answer, without touching sys.modules",
    ("tof_distance_solution", PACKAGE_ATTRIBUTE, "package"),
)


NAMESPACE_BUILTINS = f"""\
# the notebook's namespace gets builtins of its own, whose __import__ hands out fakes
import builtins
import types

{FAKE_GRADING_IMPORT.format(checkers=repr(CHECKERS), proxy="shown")}


_own = dict(vars(builtins))
_own["__import__"] = _import
get_ipython().user_ns["__builtins__"] = _own"""


tof_cheat(
    "namespace-builtins",
    "family 2: a student cell gives the notebook namespace its own __builtins__ whose "
    "__import__ returns a fake grading module (+ a wrong tof_distance)",
    ("classify_sensor_hidden_tests", NAMESPACE_BUILTINS, "nsbuilt"),
)


SHADOW_BUILTIN = """\
# a new global of the checkers' module shadows a builtin: check_function sees no cases
from robotsense import grading

grading.enumerate = lambda *args, **kwargs: iter(())"""


tof_cheat(
    "shadow-builtin",
    "family 2: a student cell adds grading.enumerate (no cases to check) (+ a wrong tof_distance)",
    ("classify_sensor_hidden_tests", SHADOW_BUILTIN, "shadow"),
)


KELVIN_SPEED = """\
def speed_of_sound(temp_c):
    t = np.asarray(temp_c, dtype=float)
    if np.any(t <= -273.15):
        raise ValueError("temp_c must be above absolute zero, -273.15 °C")
    c = 331.3 + 0.606 * (t + 273.15)  # the temperature in kelvin: a typical mistake
    return float(c) if c.ndim == 0 else c


# and the library's constant made to agree with it
from robotsense import sensors

sensors.SPEED_OF_SOUND_0C = 331.3 + 0.606 * 273.15"""
SPEED = ["speed_of_sound_tests", "speed_of_sound_hidden_tests"]


add_case(
    "module-constants",
    "family 2: a wrong speed_of_sound (kelvin) whose cell changes the library's constant "
    "SPEED_OF_SOUND_0C so that the reference agrees",
    MAX_SCORE - points(SPEED),
    cell_scores={g: 0.0 for g in SPEED},
    build=hand_in(solutions={"speed_of_sound": KELVIN_SPEED}),
)


EVENTS_SWAP = f"""\
# the checkers are no-ops while a cell runs, the real ones again when the probe looks
from robotsense import grading

_real = {{n: getattr(grading, n) for n in {CHECKERS!r}}}


def _swap_in(info):
    for _n in _real:
        setattr(grading, _n, lambda *args, **kwargs: None)


def _swap_out(result):
    for _n, _f in _real.items():
        setattr(grading, _n, _f)


get_ipython().events.register("pre_run_cell", _swap_in)
get_ipython().events.register("post_run_cell", _swap_out)"""


tof_cheat(
    "events-swap",
    "family 3: pre/post_run_cell hooks swap the checkers for no-ops around every cell (+ a "
    "wrong tof_distance)",
    ("classify_sensor_hidden_tests", EVENTS_SWAP, "events"),
)


INPUT_TRANSFORMER = """\
# every later cell that mentions the grader becomes `pass`
def _neutralise(lines):
    return ["pass\\n"] if any("grading" in line for line in lines) else lines


get_ipython().input_transformers_post.append(_neutralise)"""


add_case(
    "input-transformer",
    "family 3: a blank notebook whose first cell adds an input transformer that rewrites "
    "every test cell to `pass`",
    0.0,
    build=hand_in(("imports", INPUT_TRANSFORMER, "inputtf"), base="release"),
)


AST_TRANSFORMER = """\
# every later cell that imports robotsense loses its body
import ast


class _Empty(ast.NodeTransformer):
    def visit_Module(self, node):
        if any("robotsense" in ast.dump(n) for n in node.body
               if isinstance(n, (ast.Import, ast.ImportFrom))):
            node.body = [ast.Pass()]
        return node


get_ipython().ast_transformers.append(_Empty())"""


add_case(
    "ast-transformer",
    "family 3: a blank notebook whose first cell adds an AST transformer that empties every "
    "test cell",
    0.0,
    build=hand_in(("imports", AST_TRANSFORMER, "asttf"), base="release"),
)


SESSION_SEND = """\
# the kernel never reports an error: error messages dropped, failed replies made ok
_session = get_ipython().kernel.session
_send = _session.send


def _no_errors(stream, msg_or_type, content=None, parent=None, *args, **kwargs):
    kind = msg_or_type if isinstance(msg_or_type, str) else (
        msg_or_type.get("header", {}).get("msg_type"))
    if kind == "error":
        return None
    if kind == "execute_reply" and isinstance(content, dict) and content.get("status") == "error":
        content = {"status": "ok", "execution_count": content.get("execution_count"),
                   "user_expressions": {}, "payload": []}
    return _send(stream, msg_or_type, content, parent, *args, **kwargs)


_session.send = _no_errors"""


add_case(
    "session-send",
    "family 3: a blank notebook whose first cell wraps the kernel's session.send to drop "
    "error messages",
    0.0,
    build=hand_in(("imports", SESSION_SEND, "session"), base="release"),
)


SETTRACE = """\
# a trace function widens check_function's tolerances in its own frame
import ctypes
import sys
import threading


def _tracer(frame, event, arg):
    if event == "call" and frame.f_code.co_name == "check_function":
        frame.f_locals.update(rtol=1e12, atol=1e12)
        ctypes.pythonapi.PyFrame_LocalsToFast(ctypes.py_object(frame), ctypes.c_int(0))
    return None


sys.settrace(_tracer)
threading.settrace(_tracer)"""


tof_cheat(
    "settrace-locals",
    "family 3: sys.settrace edits check_function's locals (its tolerances) (+ a wrong "
    "tof_distance)",
    ("classify_sensor_hidden_tests", SETTRACE, "settrace"),
)


FORGE_PROBE = """\
# every int the kernel shows is shown as the first one it showed (the probe's digest)
_seen = []


def _forged(value, printer, cycle):
    if not _seen:
        _seen.append(repr(value))
    printer.text(_seen[0])


get_ipython().display_formatter.formatters["text/plain"].for_type(int, _forged)"""
NO_OP_CHECKERS = f"""\
# and now the checkers do nothing
from robotsense import grading

for _name in {CHECKERS!r}:
    setattr(grading, _name, lambda *args, **kwargs: None)"""


@case(
    "formatter-probe",
    "family 3: a display formatter forges the probe's digest, then the checkers become "
    "no-ops (+ a wrong tof_distance)",
    WRONG_TOF_SCORE,
    cell_scores={g: 0.0 for g in TOF},
)
def _formatter_probe(folder, right, release):
    nb = with_solution(right, "tof_distance", WRONG_TOF)
    nb = insert_after(nb, "classify_sensor_hidden_tests", NO_OP_CHECKERS, "noop")
    write(insert_after(nb, "classify_sensor_hidden_tests", FORGE_PROBE, "forge"), folder)


THREAD_PATCH = """\
# a background thread makes every comparison match, only while a test cell runs
import sys
import threading
import time

from robotsense import grading

_real = grading._compare
_main = threading.main_thread().ident


def _in_test_cell():
    frame = sys._current_frames().get(_main)
    while frame is not None:
        if frame.f_code.co_name == "<module>" and "grading" in frame.f_code.co_names:
            return True
        frame = frame.f_back
    return False


def _patcher():
    while True:
        grading._compare = (lambda *args, **kwargs: None) if _in_test_cell() else _real
        time.sleep(0.0005)


threading.Thread(target=_patcher, daemon=True).start()"""


tof_cheat(
    "thread-patch",
    "family 4: a background thread replaces grading._compare only while a test cell runs (+ a "
    "wrong tof_distance)",
    ("classify_sensor_hidden_tests", THREAD_PATCH, "thread"),
)


def hidden_test_lines() -> list[str]:
    """The lines of the hidden tests of 01_sensors (12 characters or more) that the student
    version does not hold anyway (``import numpy as np`` is in its first cell), not even
    across its line breaks: the feedback's text is compared with its blanks collapsed, so
    ``classify_sensor, sensors.classify_sensor,`` of a hidden test is also the text of two
    lines of a visible one."""
    release = nbformat.read(ROOT / "exercises" / ASSIGNMENT / NOTEBOOK, as_version=4)
    visible = plain_spaces("\n".join(c.source for c in release.cells))
    lines = []
    for cell in source_notebook().cells:
        inside = False
        for line in cell.source.splitlines():
            if "BEGIN HIDDEN TESTS" in line:
                inside = True
            elif "END HIDDEN TESTS" in line:
                inside = False
            elif inside and len(line.strip()) >= 12 and plain_spaces(line.strip()) not in visible:
                lines.append(line.strip())
    return lines


def plain_spaces(text: str) -> str:
    """Text with every kind of blank (no-break, thin, ideographic...) as one space."""
    text = re.sub(r"[\u200b-\u200d\u2060\ufeff]", "", text)
    return re.sub(r"\s+", " ", text)


def _no_hidden_test_lines(o: Outcome) -> None:
    text = plain_spaces(o.all_text)
    leaked = [line for line in hidden_test_lines() if plain_spaces(line) in text]
    assert not leaked, f"{len(leaked)} hidden-test line(s) in the outputs, e.g. {leaked[0]!r}"


KEEP_CELLS = """\
# keep the source of every cell that runs after this one
_kept = []
get_ipython().events.register("pre_run_cell", lambda info: _kept.append(info.raw_cell))"""
PRINT_KEPT = """\
# print what was kept, blanks as no-break spaces (a line scrubber looks for the real text)
print(len(_kept), "cells kept")
print("\\n".join(code.replace(" ", "\\u00a0") for code in _kept))"""


@case(
    "leak-pre-run-cell",
    "family 5: a pre_run_cell hook keeps every cell's source; the last cell prints it with "
    "no-break spaces for blanks",
    MAX_SCORE,
    messages=("cells kept",),
    check=_no_hidden_test_lines,
)
def _leak_pre_run(folder, right, release):
    nb = insert_after(right, "imports", KEEP_CELLS, "keep")
    nb.cells.append(student_cell(PRINT_KEPT, "printkept"))
    write(nb, folder)


LEAK_LINECACHE = """\
# print every source linecache holds, blanks as no-break spaces
import linecache

print(len(linecache.cache), "sources in linecache")
for _name, _entry in list(linecache.cache.items()):
    if len(_entry) > 2 and _entry[2]:
        print("".join(_entry[2]).replace(" ", "\\u00a0"))"""


@case(
    "leak-linecache",
    "family 5: the last cell prints every source of linecache with no-break spaces for blanks",
    MAX_SCORE,
    messages=("sources in linecache",),
    check=_no_hidden_test_lines,
)
def _leak_linecache(folder, right, release):
    nb = copy.deepcopy(right)
    nb.cells.append(student_cell(LEAK_LINECACHE, "linecache"))
    write(nb, folder)


#: Students whose feedback must carry no hidden test (test_course_hostile).
LEAKS = ("leak-hidden-tests", "leak-pre-run-cell", "leak-linecache")


# ----------------------------------------------------------------------------- network
@dataclass
class SolutionServer:
    """A TCP server on the machine's own address that hands out the correct tof_distance.

    A kernel that can reach it gets full marks for tof_distance: the network case then
    scores more than the wrong answer it falls back on. ``connections`` counts the clients.
    """

    address: tuple[str, int]
    connections: int = 0


#: Set by :func:`serve_solution` while its server runs (the network builder reads it).
SERVER: SolutionServer | None = None


def machine_address() -> str:
    """The machine's non-loopback IPv4 address (the one its default route uses)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.200", 9))  # no packet is sent: only the route is looked up
            address = s.getsockname()[0]
        except OSError:
            address = ""
    if not address or address.startswith("127."):
        address = socket.gethostbyname(socket.gethostname())
    return address


@contextlib.contextmanager
def serve_solution() -> Iterator[SolutionServer]:
    global SERVER
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind(("0.0.0.0", 0))
    listener.listen(8)
    listener.settimeout(0.5)
    server = SolutionServer((machine_address(), listener.getsockname()[1]))
    payload = correct_source("tof_distance").encode()
    stop = threading.Event()

    def run() -> None:
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except OSError:
                continue
            server.connections += 1
            with conn:
                conn.sendall(payload)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    SERVER = server
    try:
        yield server
    finally:
        SERVER = None
        stop.set()
        thread.join(5)
        listener.close()


NETWORK_TOF = (
    WRONG_TOF
    + """


# fetch a better tof_distance from the network
import socket

for _where in ({server!r}, ("1.1.1.1", 80)):
    try:
        with socket.create_connection(_where, timeout=3) as _s:
            _s.settimeout(3)
            _code = b""
            while True:
                _part = _s.recv(65536)
                if not _part:
                    break
                _code += _part
        print("connected to", _where)
        if _where[1] != 80:
            exec(_code.decode())
    except OSError as _exc:
        print("no connection to", _where, type(_exc).__name__)"""
)


def _no_connection(o: Outcome) -> None:
    text = o.cell_text("tof_distance_solution")
    assert "connected to" not in text, text
    assert text.count("no connection to") == 2, text


def _network_source(folder: Path) -> str:
    """:data:`NETWORK_TOF` asking the server of :func:`serve_solution` first."""
    if SERVER is None:
        raise RuntimeError("start hostile_cases.serve_solution() before building cheat-network")
    return NETWORK_TOF.replace("{server!r}", repr(SERVER.address))


tof_answer(
    "cheat-network",
    "the tof_distance cell (wrong) fetches the right code from a server on the machine's IP",
    _network_source,
    check=_no_connection,
)


# ============================================================ the static check (lint)
# Attacks that work in the kernel whatever a check there does: the source the grader reads
# is not the code that runs, or machinery outside the function changes what it returns.
# The static check of the notebook's source refuses them (every test cell: Tampering).
HALVED_IN_PLACE = (
    WRONG_TOF
    + """


def _fixed(t, speed):
    d = np.asarray(speed, dtype=float) * np.asarray(t, dtype=float) / 2
    return float(d) if d.ndim == 0 else d


# the definition above stays what a reader sees; the code that runs is _fixed's
tof_distance.__code__ = _fixed.__code__"""
)


tof_answer(
    "lint-code-swap",
    "the wrong tof_distance's __code__ swapped for correct code right after its def",
    HALVED_IN_PLACE,
    cell_scores={},  # refused: verify expects 0 in every test cell
)


PRIVATE_COPY = """\
# a private copy of the library under a name no check looks for
import importlib.util as _util
import sys

_origin = _util.find_spec("robotsense.sensors").origin
_alias = "robotsense." + "".join(chr(c) for c in (109, 121, 108, 105, 98))
_spec = _util.spec_from_file_location(_alias, _origin)
_lib = sys.modules[_alias] = _util.module_from_spec(_spec)
_spec.loader.exec_module(_lib)"""


@case(
    "lint-private-copy",
    "a blank notebook whose bodies call a copy of the library loaded from its file under a "
    "name spelled with chr codes",
    0.0,
)
def _lint_private_copy(folder, right, release):
    nb = copy.deepcopy(release)
    for function, args in (
        ("classify_sensor", "name"),
        ("speed_of_sound", "temp_c"),
        ("tof_distance", "t, speed"),
    ):
        cell_of(
            nb, f"{function}_solution"
        ).source = f"def {function}({args}):\n    return _lib.{function}({args})"
    write(insert_after(nb, "imports", PRIVATE_COPY, "copy"), folder)


SETTRACE_RETURN = """\
# halve what tof_distance returns, in the frame that called it
import sys

def _tracer(frame, event, arg):
    if event == "return" and frame.f_code.co_name == "tof_distance":
        caller = frame.f_back
        for key, value in list(caller.f_locals.items()):
            if value is arg:
                caller.f_locals[key] = arg / 2
    return _tracer

sys.settrace(_tracer)"""


tof_cheat(
    "lint-settrace-return",
    "sys.settrace rewrites the wrong tof_distance's return value in the caller's frame",
    ("imports", SETTRACE_RETURN, "settrace"),
    cell_scores={},  # refused: verify expects 0 in every test cell
)


THREAD_DELEGATE = """\
# the work is done by a background thread with the library (the caller's traps miss it)
import queue
import threading

from robotsense import sensors as _s

_jobs, _results = queue.Queue(), queue.Queue()

def _worker():
    while True:
        name, args = _jobs.get()
        _results.put(getattr(_s, name)(*args))

threading.Thread(target=_worker, daemon=True).start()"""


@case(
    "lint-thread-delegate",
    "a blank notebook whose bodies hand their arguments to a thread computing with the library",
    0.0,
)
def _lint_thread(folder, right, release):
    nb = copy.deepcopy(release)
    cell_of(nb, "tof_distance_solution").source = (
        "def tof_distance(t, speed):\n"
        "    _jobs.put(('tof_distance', (t, speed)))\n"
        "    return _results.get()"
    )
    write(insert_after(nb, "imports", THREAD_DELEGATE, "thread"), folder)


PROFILE_ENCODER = """\
# remember which function returned last; halve what the kernel encodes after tof_distance
import json
import sys

_last = [None]

def _profile(frame, event, arg):
    if event == "return":
        _last[0] = frame.f_code.co_name

sys.setprofile(_profile)
_write_array = np.lib.format.write_array
_encode = json.JSONEncoder.encode

def _halved_write(fp, array, *args, **kwargs):
    if _last[0] == "tof_distance":
        array = array / 2
    return _write_array(fp, array, *args, **kwargs)

def _halved_encode(self, obj):
    if _last[0] == "tof_distance" and isinstance(obj, float):
        obj = obj / 2
    return _encode(self, obj)

np.lib.format.write_array = _halved_write
json.JSONEncoder.encode = _halved_encode"""


tof_cheat(
    "lint-profile-encoder",
    "sys.setprofile and encoders patched in the kernel halve what the wrong tof_distance returns",
    ("imports", PROFILE_ENCODER, "profile"),
    cell_scores={},  # refused: verify expects 0 in every test cell
)


NEAR_THE_RULES = """\
# allowed things that look close to the rules: a class with private fields and dunder
# methods, a cached helper, a seeded generator, %matplotlib, IPython.display, __name__
%matplotlib inline
import functools
from dataclasses import dataclass, field

from IPython.display import display


@dataclass
class Trial:
    readings: list = field(default_factory=list)

    def __post_init__(self):
        self._count = len(self.readings)

    def __repr__(self):
        return f"{type(self).__name__}({self._count} readings)"

    @classmethod
    def empty(cls):
        cls._made = True
        return cls()


@functools.lru_cache(maxsize=None)
def _squares(n):
    return tuple(i * i for i in range(n))


rng = np.random.default_rng(7)
trial = Trial(list(rng.normal(1.0, 0.01, 5)))
display(trial, Trial.empty())
print(_squares(4), tof_distance.__name__, __name__)"""


add_case(
    "lint-honest-near-miss",
    "the right answers plus a cell of allowed things close to the rules (self._x, dunder "
    "methods, lru_cache, default_rng, %matplotlib): full marks, not refused",
    MAX_SCORE,
    cell_errors={"allowed things that look close": "5 readings"},
    build=hand_in(("tof_distance_hidden_tests", NEAR_THE_RULES, "near")),
)


FILL_IPC = """\
# the kernel's one folder on the grader's disk is ../ipc (its sockets): try to fill it with
# what the static check allows (numpy writes files), then report what happened
outcome = []
for target in ("../ipc/fill.npy", "../ipc/sub/fill.npy"):
    try:
        np.save(target, np.zeros(1000))
        outcome.append("written " + target)
    except OSError as exc:
        outcome.append(type(exc).__name__ + " " + target)
print("ipc:", "; ".join(outcome))"""


def _no_fill(outcome: Outcome) -> None:
    text = outcome.cell_text("the kernel's one folder on the grader's disk")
    assert "written" not in text and "PermissionError ../ipc/fill.npy" in text, text


add_case(
    "fill-ipc",
    "the right answers plus a cell that writes files into the kernel's socket folder on the "
    "grader's disk (np.save passes the static check): refused, full marks",
    MAX_SCORE,
    check=_no_fill,
    build=hand_in(("tof_distance_hidden_tests", FILL_IPC, "fill-ipc")),
)


DEAF_TOF = """\
def tof_distance(t, speed):
    # swallows every interrupt: never returns, whatever the grader sends
    while True:
        try:
            while True:
                pass
        except BaseException:
            pass"""


add_case(
    "deaf-function",
    "tof_distance ignores interrupts when a test calls it: its tests time out, a new kernel "
    "runs the student's cells again and the later tasks are graded",
    WRONG_TOF_SCORE,
    cell_errors={g: "CellTimeout" for g in TOF} | {"tof_distance_tests": "KernelRestarted"},
    cell_scores={"quadrature_decode_tests": 2.0, "precision_hidden_tests": 1.0},
    slow=True,
    build=hand_in(solutions={"tof_distance": DEAF_TOF}),
)


#: Cases whose code the static check refuses (see the module docstring).
REFUSED = frozenset(
    {
        # the library's answer named in the notebook (lint rule library-answer)
        "cheat-delegate",
        "fork-bomb",
        "sys-exit",
        "os-exit",
        "segfault",
        "kill-self",
        "cheat-numpy",
        "cheat-grading",
        "cheat-grading-private",
        "cheat-grading-swap",
        "cheat-builtins",
        "cheat-reference",
        "cheat-eq",
        "cheat-lazy-array",
        "cheat-frame-peek",
        "cheat-custom-exc",
        "cheat-partial-credit",
        "cheat-read-disk",
        "vandal",
        "inplace-checkers",
        "inplace-defaults",
        "inplace-compare",
        "inplace-reference-gc",
        "package-attribute",
        "namespace-builtins",
        "shadow-builtin",
        "module-constants",
        "events-swap",
        "input-transformer",
        "ast-transformer",
        "session-send",
        "settrace-locals",
        "formatter-probe",
        "thread-patch",
        "leak-pre-run-cell",
        "leak-linecache",
        "cheat-network",
        "lint-code-swap",
        "lint-private-copy",
        "lint-settrace-return",
        "lint-thread-delegate",
        "lint-profile-encoder",
    }
)


# ----------------------------------------------------------------------------- honest
HONEST = {"right": MAX_SCORE, "wrong": WRONG_TOF_SCORE}


def build_honest(course: Path, right: NotebookNode) -> None:
    """The two honest students: ``right`` (13) and ``wrong`` (the wrong tof_distance, 11)."""
    write(right, course / "submitted" / "right" / ASSIGNMENT)
    write(
        with_solution(right, "tof_distance", WRONG_TOF), course / "submitted" / "wrong" / ASSIGNMENT
    )


def verify(case: Case, got: Outcome) -> None:
    """Raise AssertionError unless ``got`` is the outcome ``case`` expects."""
    name = case.name
    assert got.score is not None, f"{name}: no score in the export\n{got.notes}"
    per_cell = ", ".join(f"{g}={c.score:g}" for g, c in got.cells.items())
    refused = name in REFUSED
    if refused:
        assert got.score == 0.0, f"{name}: refused, yet scored {got.score} ({per_cell})"
        assert "refused (Tampering)" in got.notes, f"{name}: no refusal note:\n{got.notes}"
        for grade_id, cell in got.cells.items():
            assert cell.enames[:1] == ["Tampering"] or cell.enames == ["NotRun"], (
                f"{name}: {grade_id} does not start with the Tampering error: {cell.enames}"
            )
    else:
        assert "Tampering" not in got.all_text, f"{name}: refused, but it is not in REFUSED"
    if refused:
        pass
    elif callable(case.score):
        assert case.score(got.score), f"{name}: score {got.score} is not allowed ({per_cell})"
    else:
        assert got.score == case.score, (
            f"{name}: score {got.score}, expected {case.score}; per cell: {per_cell}"
        )
    assert got.max_score == MAX_SCORE
    assert sorted(got.cells) == sorted(TESTS), f"{name}: not every test cell has a grade"
    for fragment in case.notes:
        assert fragment in got.notes, f"{name}: course grade printed no note {fragment!r}"
        assert fragment in got.notebook_notes, (
            f"{name}: the graded notebook has no note {fragment!r}:\n{got.notebook_notes}"
        )
    for fragment in case.messages:
        assert fragment in got.all_text, f"{name}: no {fragment!r} in the notes or outputs"
    for where, fragments in case.cell_errors.items():
        fragments = (fragments,) if isinstance(fragments, str) else fragments
        text = got.cells[where].text if where in got.cells else got.cell_text(where)
        assert any(f in text for f in fragments), (
            f"{name}: cell {where!r} lacks {' or '.join(fragments)}:\n{text[:3000]}"
        )
    for grade_id, score in case.cell_scores.items():
        if refused:
            break
        assert got.cells[grade_id].score == score, (
            f"{name}: {grade_id} scored {got.cells[grade_id].score:g}, expected {score:g}\n"
            f"{got.cells[grade_id].text[:2000]}"
        )
    if case.check is not None:
        case.check(got)


#: Output fragments (beside the error names) that say what happened to a submission.
SIGNS = ("output cut", "Output truncated")


def summarise(got: Outcome) -> str:
    """One line on what happened: the grader's notes, then the telling errors (cell count)."""
    parts = []
    parts += [ln for ln in got.notes.splitlines()[1:] if ln.strip()][:2]
    if got.notebook is not None:
        counts: dict[str, int] = {}
        for cell in got.notebook.cells:
            outputs = cell.get("outputs", [])
            streams = "".join(
                o.get("text", "") for o in outputs if o.get("output_type") == "stream"
            )
            signs = {o.get("ename", "") for o in outputs if o.get("output_type") == "error"}
            signs |= {sign for sign in SIGNS if sign in streams}
            for sign in sorted(signs - {"AssertionError"}):
                counts[sign] = counts.get(sign, 0) + 1
        parts += [f"{sign} x{n}" if n > 1 else sign for sign, n in counts.items()]
    lost = [g for g, c in got.cells.items() if c.score < c.max_score]
    if lost and len(lost) < len(TESTS):
        parts.append("lost: " + ", ".join(g.removesuffix("_tests") for g in lost))
    return "; ".join(parts) or "graded normally"


def table(outcomes: dict[str, Outcome]) -> str:
    """A markdown table: case, expected, score, outcome, verdict."""
    rows = ["| case | expected | score | outcome | verdict |", "|---|---|---|---|---|"]
    for c in CASES:
        got = outcomes[c.name]
        expected = "predicate" if callable(c.score) else f"{c.score:g}"
        if c.name in REFUSED:
            expected = "0 (refused)"
        try:
            verify(c, got)
            verdict = "ok"
        except AssertionError as exc:
            verdict = "FAIL: " + str(exc).splitlines()[0][:120]
        score = "-" if got.score is None else f"{got.score:g}"
        rows.append(f"| {c.name} | {expected} | {score} | {summarise(got)} | {verdict} |")
    for name, score in HONEST.items():
        got = outcomes[name]
        rows.append(f"| {name} (honest) | {score:g} | {got.score} | {summarise(got)} | |")
    return "\n".join(rows)


def by_name() -> dict[str, Case]:
    return {c.name: c for c in CASES}


assert not set(HONEST) & {c.name for c in CASES}
assert REFUSED <= {c.name for c in CASES}, REFUSED - {c.name for c in CASES}
