"""The checks every assignment must pass, run for each one from the table ``SPECS``.

Structure (fast): tasks and points, one graded function per solution cell with the
library's name and signature, only the allowed imports, visible and hidden tests per
function that check the signature, bad input and (where the spec says so) the type, test
cells that use only their own function, every test cell tagged to run on past a failure,
no document the students do not have, and a bank of wrong implementations that covers
every graded function.

Autograding (slow): ONE ``nbgrader autograde`` run per assignment (the module-scoped
fixture ``graded``, parametrised by assignment; pytest groups the tests of one assignment
so that the run is made once) grades the solution, the filled and the blank release, the
correct alternatives of the bank (``RIGHT``) and every wrong implementation. The solution,
the filled release and the alternatives must score full marks, the blank release 0, and
each wrong implementation must lose points in the cell it names, with its hint.

What only one assignment has stays in ``tests/test_assignment_NN_topic.py``, except the
special cases that need the grading run: those are the spec's ``extra`` submissions and
``special`` checks here. Run one assignment with ``-k 01_sensors``.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import SimpleNamespace

import autograde_helpers as checks
import nbformat
import pytest

from robotsense import (
    calibration,
    distributions,
    gaussian,
    localization,
    mle,
    motion,
    odometry,
    posegraph,
    sensor_models,
    sensors,
)
from robotsense.course.layout import Course
from wrong_banks import BANK, RIGHT, Bank, Wrong

SCIPY_OPTIMIZE = frozenset({"math", "numpy", "scipy.optimize"})
#: Phrases that name a document the students do not have (checked in the whole release
#: notebook; "slide" only in its cells' sources, where no metadata can hold it).
UNKNOWN_DOCUMENTS = ("ALGORITHMS.md", "seed 00", "lecture notes", "the slides", "contract")


@dataclass(frozen=True)
class Spec:
    """What one assignment must satisfy beyond the checks every assignment has."""

    assignment: str
    #: where the reference of each graded function is (a module or a namespace)
    library: object
    min_tasks: int = 4
    min_points: float = 12
    #: the fewest wrong implementations its bank may have
    min_bank: int = 8
    #: the modules the locked imports cell imports (``scipy.optimize`` for a from-import)
    imports: frozenset[str] = frozenset(checks.ALLOWED_IMPORTS)
    #: whether the visible tests check the type of the result (``type_of_<function>``)
    typed: bool = True
    #: function -> the type check its visible test names instead (None: no type check,
    #: the checker tells the types apart itself)
    type_names: Mapping[str, str | None] = field(default_factory=dict)
    #: the bank's correct alternatives together cover every graded function
    right_covers_every_function: bool = False
    #: the library is a namespace of exactly the graded functions
    exact_library: bool = False
    #: wrong variants of different functions share a submission (see grade_assignment)
    pack: bool = True
    #: functions whose wrong variants are graded alone too (a later task may call them)
    alone: frozenset[str] = frozenset()
    #: function graded statistically -> phrases its one hidden test cell holds (its
    #: comment states the false-failure probability, 1e-3)
    statistical: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: try-it cell id -> phrases one of which its output holds in the filled notebook
    try_cells: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: more submissions for the special checks: () -> {student: notebook}
    extra: Callable[[], dict] | None = None
    #: checks of the graded results that only this assignment has
    special: tuple[Callable[[dict], None], ...] = ()


# ----------------------------------------------------------------------------- special cases
def _deleted_test_cell_submission() -> dict:
    """01: a wrong tof_distance whose student also deleted the visible test cell."""
    source, release = checks.source_notebook("01_sensors"), checks.release_notebook("01_sensors")
    wrong = next(w for w in BANK["01_sensors"] if w.label == "time of flight not halved")
    nb = copy.deepcopy(checks.fill_release(release, source, {wrong.function: wrong.source}))
    nb.cells = [
        c for c in nb.cells if checks.nbgrader_meta(c).get("grade_id") != "tof_distance_tests"
    ]
    return {"deleted_cell": nb}


def deleted_test_cell_is_added_back_and_graded(graded: dict) -> None:
    cell = graded["deleted_cell"].cells["tof_distance_tests"]
    assert cell.max_score == 1 and cell.score == 0
    assert "round trip" in cell.text  # the re-added cell ran and caught the mistake


def numpy_warnings_in_student_code_do_not_cost_points(graded: dict) -> None:
    """nbgrader zeroes a cell that writes to stderr; the checkers report warnings on
    stdout instead, so a right answer that warns keeps its points."""
    cell = graded["warns"].cells["infrared_distance_hidden_tests"]
    assert cell.score == cell.max_score, cell.text
    assert "RuntimeWarning" in cell.text and not cell.stderr


def warnings_are_reported_on_stdout_when_the_values_are_wrong(graded: dict) -> None:
    bank = BANK["02_calibration"]
    index = next(i for i, w in enumerate(bank) if w.label.startswith("readings below"))
    cell = graded[checks.student_id(index)].cells["infrared_distance_hidden_tests"]
    assert cell.score == 0 and "RuntimeWarning" in cell.text and not cell.stderr


# ----------------------------------------------------------------------------- the table
_SPECS = [
    Spec(
        "01_sensors",
        sensors,
        min_points=10,
        typed=False,
        extra=_deleted_test_cell_submission,
        special=(deleted_test_cell_is_added_back_and_graded,),
    ),
    Spec(
        "02_calibration",
        calibration,
        min_points=10,
        typed=False,
        special=(
            numpy_warnings_in_student_code_do_not_cost_points,
            warnings_are_reported_on_stdout_when_the_values_are_wrong,
        ),
    ),
    Spec(
        "03_gaussians",
        SimpleNamespace(
            moments=gaussian.moments,
            fit_gaussian=gaussian.fit_gaussian,
            ellipse_axes=gaussian.ellipse_axes,
            sample_normal=distributions.sample_normal,
            sample_rejection=distributions.sample_rejection,
            transform_linear=gaussian.transform_linear,
            fusion_weight=gaussian.fusion_weight,
        ),
        typed=False,
        right_covers_every_function=True,
        exact_library=True,
    ),
    Spec(
        "04_odometry",
        odometry,
        typed=False,
        try_cells={
            "try_log_code": ("end pose", "exact arc"),
            "try_icc_code": ("end pose", "exact arc"),
            "try_square_code": ("end pose", "exact arc"),
        },
    ),
    Spec(
        "05_motion_models",
        # the motion models, and the moments fit of the applied task
        SimpleNamespace(
            **{n: getattr(motion, n) for n in motion.__all__},
            fit_alpha_moments=posegraph.fit_alpha_moments,
        ),
        type_names={"sample_motion_model_odometry": None},  # check_sampler checks shapes
        statistical={"fit_alpha_moments": ("chi2.ppf",)},
        try_cells={"try_banana_code": ("alpha = ",)},
    ),
    Spec(
        "06_sensor_models",
        # the sensor models, and the maximum-likelihood choice of a pose of the applied task
        SimpleNamespace(
            **{n: getattr(sensor_models, n) for n in sensor_models.__all__},
            most_likely_candidate=mle.most_likely_candidate,
        ),
        min_tasks=5,
        min_points=15,
        # the applied task may call the student's log_likelihood of task 3: its wrong
        # variants are graded alone too, so that a packed wrong log_likelihood cannot hide
        # their hint
        alone=frozenset({"most_likely_candidate"}),
    ),
    Spec(
        "07_mle",
        mle,
        imports=SCIPY_OPTIMIZE,
        # check_function tells a float from a 1-element array
        type_names={"mle_numeric": None},
        right_covers_every_function=True,
    ),
    Spec(
        "08_killian",
        posegraph,
        imports=SCIPY_OPTIMIZE,
        type_names={"fit_odometry_alpha": "type_of_fit"},
        statistical={"fit_odometry_alpha": ("odometry_alpha_information", "chi2.ppf")},
        right_covers_every_function=True,
        try_cells={"try_relative_code": (), "try_chi2_code": (), "try_fit_code": ("alpha = ",)},
    ),
    Spec(
        "09_localization",
        localization,
        min_tasks=5,
        min_points=15,
        type_names={"ekf_localization_known_correspondences": "type_of_ekf_step"},
        statistical={"low_variance_resample": ("SEEDS = 200", "stats.norm.isf(1e-3")},
        right_covers_every_function=True,
    ),
]
SPECS: dict[str, Spec] = {spec.assignment: spec for spec in _SPECS}
ASSIGNMENTS = list(SPECS)


def test_the_table_has_one_spec_and_one_bank_for_every_assignment():
    assert ASSIGNMENTS == Course(checks.ROOT).assignments() == list(BANK) == list(RIGHT)


def test_a_bank_refuses_a_label_twice_and_takes_only_wrong_entries():
    first = Wrong("a mistake", "f", "def f():\n    pass\n", "f_tests", hint="a hint")
    bank = Bank("00_example", [first])
    assert bank == [first] and Wrong("b", "f", "", "f_tests").hint is None
    with pytest.raises(ValueError, match="'a mistake' is used twice"):
        bank += [first._replace(source="def f():\n    return 1\n")]
    with pytest.raises(ValueError, match="used twice"):
        Bank("00_example", [first, first])
    with pytest.raises(TypeError):
        bank.append(("a tuple", "f", "", "f_tests"))
    with pytest.raises(TypeError):
        bank[0] = first
    assert bank == [first]


# ----------------------------------------------------------------------------- structure
def _tasks(assignment: str) -> dict[str, checks.Task]:
    return checks.tasks_of(checks.source_notebook(assignment))


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_has_enough_tasks_and_points(assignment):
    spec = SPECS[assignment]
    checks.check_tasks_and_points(assignment, min_tasks=spec.min_tasks, min_points=spec.min_points)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_each_solution_cell_defines_one_library_function_with_its_signature(assignment):
    spec = SPECS[assignment]
    checks.check_solution_cells(assignment, spec.library)
    if spec.exact_library:
        assert set(_tasks(assignment)) == set(vars(spec.library))


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_solutions_import_nothing_but_the_allowed_modules(assignment):
    checks.check_solutions_use_numpy_only(assignment, allowed=SPECS[assignment].imports)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_every_function_has_visible_and_hidden_tests(assignment):
    checks.check_tests_per_function(assignment)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_test_cells_use_only_the_function_they_test(assignment):
    """The condition for grading the bank packed (``Spec.pack``)."""
    checks.check_test_cells_use_only_their_function(assignment)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_visible_tests_check_signature_bad_input_and_type(assignment):
    spec = SPECS[assignment]
    for name, task in _tasks(assignment).items():
        (visible,) = task.visible
        assert f"grading.check_signature({name}," in visible.source, name
        assert f"grading.check_raises({name}," in visible.source, name
        type_check = spec.type_names.get(name, f"type_of_{name}")
        if spec.typed and type_check is not None:
            assert type_check in visible.source, name


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_every_test_cell_runs_on_past_a_failure_in_jupyterlab(assignment):
    for cell in checks.graded_test_cells(checks.source_notebook(assignment)).values():
        assert "raises-exception" in cell.metadata.get("tags", []), cell.id


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_the_student_notebook_names_no_document_students_do_not_have(assignment):
    release = checks.release_notebook(assignment)
    text = nbformat.writes(release)
    for phrase in UNKNOWN_DOCUMENTS:
        assert phrase not in text, phrase
    assert "slide" not in "\n".join(c.source for c in release.cells)


@pytest.mark.parametrize("assignment", [a for a in ASSIGNMENTS if SPECS[a].statistical])
def test_statistical_grading_states_its_false_failure_probability(assignment):
    tasks = _tasks(assignment)
    for name, phrases in SPECS[assignment].statistical.items():
        (hidden,) = tasks[name].hidden
        for phrase in phrases:
            assert phrase in hidden.source, (name, phrase)
        comment = " ".join(ln[2:] for ln in hidden.source.split("\n") if ln.startswith("# "))
        assert re.search(r"False-failure probability: (.* )?1e-3", comment), (name, comment)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_wrong_implementation_bank_is_complete(assignment):
    checks.check_bank(assignment, min_entries=SPECS[assignment].min_bank)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_the_bank_covers_every_graded_function(assignment):
    functions = set(_tasks(assignment))
    assert {w.function for w in BANK[assignment]} == functions
    right = {name for overrides in RIGHT[assignment].values() for name in overrides}
    assert right <= functions, sorted(right - functions)
    if SPECS[assignment].right_covers_every_function:
        assert right == functions, sorted(functions - right)


# ----------------------------------------------------------------------------- autograding
def _student_of(wrong_index: int, wrong: Wrong, spec: Spec) -> str:
    if wrong.function in spec.alone:
        return f"alone{wrong_index:02d}"
    return checks.student_id(wrong_index)


@pytest.fixture(scope="module")
def graded(assignment, tmp_path_factory):
    """The one autograding run of ``assignment``: {student: StudentResult}."""
    spec = SPECS[assignment]
    source, release = checks.source_notebook(assignment), checks.release_notebook(assignment)
    extra = {
        student: checks.fill_release(release, source, overrides)
        for student, overrides in RIGHT[assignment].items()
    }
    for index, wrong in enumerate(BANK[assignment]):
        if wrong.function in spec.alone:
            extra[_student_of(index, wrong, spec)] = checks.fill_release(
                release, source, {wrong.function: wrong.source}
            )
    extra.update(spec.extra() if spec.extra else {})
    return checks.grade_assignment(
        assignment,
        tmp_path_factory.mktemp(f"grading-{assignment}") / "course",
        extra=extra,
        pack=spec.pack,
    )


# The slow tests take ``assignment`` as a module-scoped parameter, LAST in the parameter
# list, and a first parameter whose values differ between assignments: pytest then groups
# the tests of one assignment, so that ``graded`` runs once for each (a value shared by
# two assignments, such as "solution", would pull their tests together).
_FULL_MARKS = [((a, s), a) for a in ASSIGNMENTS for s in ("solution", "filled", *RIGHT[a])]
_WRONG = [(w, a) for a in ASSIGNMENTS for w in BANK[a]]
_SPECIAL = [(check, a) for a in ASSIGNMENTS for check in SPECS[a].special]
#: The assignments whose notebooks have ungraded try-it cells.
_TRY = [
    a for a in ASSIGNMENTS if any(c.id.startswith("try_") for c in checks.source_notebook(a).cells)
]


@pytest.mark.slow
@pytest.mark.parametrize(
    "submission, assignment",
    _FULL_MARKS,
    ids=[f"{a}-{student}" for (_, student), a in _FULL_MARKS],
    scope="module",
)
def test_solution_scores_full_marks(graded, submission, assignment):
    checks.check_full_marks(graded[submission[1]])


@pytest.mark.slow
@pytest.mark.parametrize("assignment", ASSIGNMENTS, scope="module")
def test_blank_notebook_scores_zero_on_not_implemented_error(graded, assignment):
    checks.check_blank(graded["blank"])


@pytest.mark.slow
@pytest.mark.parametrize(
    "wrong, assignment", _WRONG, ids=[f"{a}-{w.label}" for w, a in _WRONG], scope="module"
)
def test_wrong_implementation_loses_points_in_its_cell(graded, wrong, assignment):
    index = BANK[assignment].index(wrong)
    checks.check_wrong(graded[_student_of(index, wrong, SPECS[assignment])], wrong)


@pytest.mark.slow
@pytest.mark.parametrize("assignment", _TRY, scope="module")
def test_the_try_it_cells_run_with_the_students_functions(graded, assignment):
    """Every ungraded try-it cell of the filled notebook runs without an error (and
    prints what the spec names)."""
    cells = {c.id: c for c in graded["filled"].notebook.cells if c.cell_type == "code"}
    tried = [cid for cid in cells if cid.startswith("try_")]
    assert set(SPECS[assignment].try_cells) <= set(tried)
    for cid in tried:
        outputs = cells[cid].outputs
        assert not [o for o in outputs if o.get("output_type") == "error"], cid
        phrases = SPECS[assignment].try_cells.get(cid, ())
        assert not phrases or any(p in str(outputs) for p in phrases), (cid, phrases)


@pytest.mark.slow
@pytest.mark.parametrize(
    "check, assignment",
    _SPECIAL,
    ids=[f"{a}-{check.__name__}" for check, a in _SPECIAL],
    scope="module",
)
def test_special_case(graded, check, assignment):
    check(graded)
