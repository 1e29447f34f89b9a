"""Assignment 05_motion_models: structure, full marks for the solution (and for a correct
sampler that draws its random numbers in another order, one pose at a time), 0 for the
blank notebook, and every wrong implementation of the bank caught by the cell it names.

The autograding tests share one ``nbgrader autograde`` run of all submissions (module
fixture ``graded``).
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import autograde_helpers as checks
import pytest
from wrong_implementations import BANK

from robotsense import motion, posegraph

#: The library functions the tasks are compared with: the motion models, and the
#: moments fit of the applied task (robotsense.posegraph).
LIBRARY = SimpleNamespace(
    **{n: getattr(motion, n) for n in motion.__all__},
    fit_alpha_moments=posegraph.fit_alpha_moments,
)

ASSIGNMENT = "05_motion_models"
WRONG = BANK[ASSIGNMENT]

#: A correct but unvectorised sampler: a Python loop over the poses, math functions and
#: three scalar draws per pose (so its random numbers differ from the reference's). The
#: statistical tests must give it full marks, and in well under the cell timeout.
LOOP_SAMPLER = """
def sample_motion_model_odometry(u, x_prev, alpha, size=None, rng=None, dist="normal"):
    def wrap(a):
        return a - 2 * math.pi * math.floor((a + math.pi) / (2 * math.pi))

    alpha = [float(a) for a in np.ravel(alpha)]
    if len(alpha) != 4 or min(alpha) < 0 or dist not in ("normal", "triangular"):
        raise ValueError("alpha must be 4 values >= 0, dist 'normal' or 'triangular'")
    x_prev = np.asarray(x_prev, dtype=float)
    if x_prev.ndim == 0 or x_prev.shape[-1] != 3:
        raise ValueError("x_prev must have shape (..., 3)")
    rng = np.random.default_rng() if rng is None else rng
    (x0, y0, t0), (x1, y1, t1) = (np.asarray(p, dtype=float) for p in u)
    trans = math.hypot(x1 - x0, y1 - y0)
    rot1 = 0.0 if trans < 1e-9 else wrap(math.atan2(y1 - y0, x1 - x0) - t0)
    rot2 = wrap(t1 - t0 - rot1)
    a1, a2, a3, a4 = alpha
    sd = (math.sqrt(a1 * rot1**2 + a2 * trans**2),
          math.sqrt(a3 * trans**2 + a4 * (rot1**2 + rot2**2)),
          math.sqrt(a1 * rot2**2 + a2 * trans**2))

    def sample(s):
        if dist == "normal":
            return rng.normal(0.0, s)
        return math.sqrt(6) / 2 * (rng.uniform(-s, s) + rng.uniform(-s, s))

    shape = x_prev.shape[:-1] if size is None else tuple(int(n) for n in np.atleast_1d(size))
    starts = np.broadcast_to(x_prev, shape + (3,))
    out = np.empty(shape + (3,))
    for index in np.ndindex(*shape):
        x, y, theta = starts[index]
        r1 = rot1 - sample(sd[0])
        tr = trans - sample(sd[1])
        r2 = rot2 - sample(sd[2])
        out[index] = (x + tr * math.cos(theta + r1), y + tr * math.sin(theta + r1),
                      wrap(theta + r1 + r2))
    return out
"""


def test_has_at_least_four_tasks_and_twelve_points():
    checks.check_tasks_and_points(ASSIGNMENT, min_tasks=4, min_points=12)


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
        if name != "sample_motion_model_odometry":  # check_sampler checks the shapes
            assert f"type_of_{name}" in visible.source, name


def test_every_test_cell_runs_on_past_a_failure_in_jupyterlab():
    for cell in checks.graded_test_cells(checks.source_notebook(ASSIGNMENT)).values():
        assert "raises-exception" in cell.metadata.get("tags", []), cell.id


def test_the_student_notebook_names_no_document_students_do_not_have():
    text = "\n".join(c.source for c in checks.release_notebook(ASSIGNMENT).cells)
    for phrase in ("ALGORITHMS.md", "seed 00", "lecture notes", "slide", "contract"):
        assert phrase not in text, phrase


def test_the_moments_fit_is_graded_statistically_with_a_stated_false_failure_probability():
    (hidden,) = checks.tasks_of(checks.source_notebook(ASSIGNMENT))["fit_alpha_moments"].hidden
    comment = " ".join(ln[2:] for ln in hidden.source.split("\n") if ln.startswith("# "))
    assert "False-failure probability: 1e-3" in comment and "chi2.ppf" in hidden.source


def test_wrong_implementation_bank_is_complete():
    checks.check_bank(ASSIGNMENT, min_entries=8)


def test_the_bank_covers_every_graded_function():
    functions = set(checks.tasks_of(checks.source_notebook(ASSIGNMENT)))
    assert {w.function for w in WRONG} == functions


def test_the_sampler_is_graded_statistically_with_a_stated_false_failure_probability():
    tasks = checks.tasks_of(checks.source_notebook(ASSIGNMENT))
    for cell in tasks["sample_motion_model_odometry"].visible + (
        tasks["sample_motion_model_odometry"].hidden
    ):
        assert "grading.check_sampler(" in cell.source
        assert re.search(r"p_false=1e-3 / \d", cell.source) and "seed=" in cell.source
        comment = " ".join(ln[2:] for ln in cell.source.split("\n") if ln.startswith("# "))
        assert "false-failure probability" in comment and "1e-3" in comment


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    source, release = checks.source_notebook(ASSIGNMENT), checks.release_notebook(ASSIGNMENT)
    loops = checks.fill_release(release, source, {"sample_motion_model_odometry": LOOP_SAMPLER})
    return checks.grade_assignment(
        ASSIGNMENT,
        tmp_path_factory.mktemp("grading") / "course",
        extra={"loops": loops},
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
    checks.check_wrong(graded[checks.student_id(index)], WRONG[index])


@pytest.mark.slow
def test_the_banana_cell_runs_with_the_students_sampler(graded):
    (cell,) = [c for c in graded["filled"].notebook.cells if c.id == "try_banana_code"]
    assert not [o for o in cell.outputs if o.get("output_type") == "error"]
    assert "alpha = " in str(cell.outputs)
