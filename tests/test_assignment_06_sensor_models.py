"""Assignment 06_sensor_models: structure, full marks for the solution (and for a correct
beam model written with a Python loop over the readings), 0 for the blank notebook, and
every wrong implementation of the bank caught by the cell it names.

The autograding tests share one ``nbgrader autograde`` run of all submissions (module
fixture ``graded``).
"""

from __future__ import annotations

from types import SimpleNamespace

import autograde_helpers as checks
import pytest
from wrong_implementations import BANK

from robotsense import mle, sensor_models

#: The library functions the tasks are compared with: the sensor models, and the
#: maximum-likelihood choice of a pose of the applied task (robotsense.mle).
LIBRARY = SimpleNamespace(
    **{n: getattr(sensor_models, n) for n in sensor_models.__all__},
    most_likely_candidate=mle.most_likely_candidate,
)

ASSIGNMENT = "06_sensor_models"
WRONG = BANK[ASSIGNMENT]
#: Bank entries of the applied task (which may use the student's log_likelihood).
ALONE = [i for i, w in enumerate(WRONG) if w.function == "most_likely_candidate"]

#: A correct beam model that loops over the readings with math functions (no arrays
#: inside): the tests must give it full marks.
LOOP_BEAM = """
def beam_model(z, z_exp, params):
    z, ze = np.broadcast_arrays(np.asarray(z, dtype=float), np.asarray(z_exp, dtype=float))
    z_max, s, lam = params.z_max, params.sigma_hit, params.lambda_short
    if np.any(~(z >= 0)) or np.any(~(ze >= 0)) or np.any(ze > z_max):
        raise ValueError("z must be >= 0 and z_exp in [0, z_max]")

    def cdf(t):
        return 0.5 * (1.0 + math.erf(t / math.sqrt(2.0)))

    out = np.empty(z.shape)
    for index in np.ndindex(*z.shape):
        r, e = float(z[index]), float(ze[index])
        hit = 0.0
        if r <= z_max:
            eta = 1.0 / (cdf((z_max - e) / s) - cdf(-e / s))
            hit = eta * math.exp(-0.5 * ((r - e) / s) ** 2) / math.sqrt(2 * math.pi * s * s)
        short = lam * math.exp(-lam * r) / (1.0 - math.exp(-lam * e)) if r <= e and e > 0 else 0.0
        at_max = 1.0 if r >= z_max else 0.0
        rand = 1.0 / z_max if r < z_max else 0.0
        out[index] = (params.w_hit * hit + params.w_short * short + params.w_max * at_max
                      + params.w_rand * rand)
    return float(out) if out.ndim == 0 else out
"""


def test_has_at_least_five_tasks_and_fifteen_points():
    checks.check_tasks_and_points(ASSIGNMENT, min_tasks=5, min_points=15)


def test_each_solution_cell_defines_one_library_function_with_its_signature():
    checks.check_solution_cells(ASSIGNMENT, LIBRARY)


def test_solutions_import_nothing_but_numpy_and_math():
    checks.check_solutions_use_numpy_only(ASSIGNMENT)


def test_every_function_has_visible_and_hidden_tests():
    checks.check_tests_per_function(ASSIGNMENT)


def test_test_cells_use_only_the_function_they_test():
    """The condition for grading the bank packed (pack=True below)."""
    checks.check_test_cells_use_only_their_function(ASSIGNMENT)


def test_visible_tests_check_signature_bad_input_and_type():
    for name, task in checks.tasks_of(checks.source_notebook(ASSIGNMENT)).items():
        (visible,) = task.visible
        assert f"grading.check_signature({name}," in visible.source, name
        assert f"grading.check_raises({name}," in visible.source, name
        assert f"type_of_{name}" in visible.source, name


def test_every_test_cell_runs_on_past_a_failure_in_jupyterlab():
    for cell in checks.graded_test_cells(checks.source_notebook(ASSIGNMENT)).values():
        assert "raises-exception" in cell.metadata.get("tags", []), cell.id


def test_the_student_notebook_names_no_document_students_do_not_have():
    text = "\n".join(c.source for c in checks.release_notebook(ASSIGNMENT).cells)
    for phrase in ("ALGORITHMS.md", "seed 00", "lecture notes", "slide", "contract"):
        assert phrase not in text, phrase


def test_wrong_implementation_bank_is_complete():
    checks.check_bank(ASSIGNMENT, min_entries=8)


def test_the_bank_covers_every_graded_function():
    functions = set(checks.tasks_of(checks.source_notebook(ASSIGNMENT)))
    assert {w.function for w in WRONG} == functions


def test_the_underflow_is_tested_on_a_scan_whose_raw_product_is_zero():
    """The visible log-likelihood test must hold a scan whose product of densities is 0."""
    tasks = checks.tasks_of(checks.source_notebook(ASSIGNMENT))
    (cell,) = tasks["log_likelihood"].visible
    assert "2000" in cell.source and "underflows to 0" in cell.source


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    source, release = checks.source_notebook(ASSIGNMENT), checks.release_notebook(ASSIGNMENT)
    extra = {"loops": checks.fill_release(release, source, {"beam_model": LOOP_BEAM})}
    # the applied task may call the student's log_likelihood of task 3: its wrong variants
    # are graded alone too, so that a packed wrong log_likelihood cannot hide their hint
    for index in ALONE:
        extra[f"alone{index:02d}"] = checks.fill_release(
            release, source, {WRONG[index].function: WRONG[index].source}
        )
    return checks.grade_assignment(
        ASSIGNMENT,
        tmp_path_factory.mktemp("grading") / "course",
        extra=extra,
        pack=True,  # wrong variants of different functions share a submission (fast)
    )


@pytest.mark.slow
@pytest.mark.parametrize("student", ["solution", "filled", "loops"])
def test_solution_scores_full_marks(graded, student):
    checks.check_full_marks(graded[student])


@pytest.mark.slow
def test_blank_notebook_scores_zero_on_not_implemented_error(graded):
    checks.check_blank(graded["blank"])


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(WRONG)), ids=[w.label for w in WRONG])
def test_wrong_implementation_loses_points_in_its_cell(graded, index):
    student = f"alone{index:02d}" if index in ALONE else checks.student_id(index)
    checks.check_wrong(graded[student], WRONG[index])
